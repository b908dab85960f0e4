"""Per-step equivalence of the navigator's prepared step (grlsnam/navigation/prepared_step.py)
with the numpy step it replaced (tests/navigator_step_reference.py, the numpy SecantAdapter and
the E.3 rules), phase by phase: the same inputs give the same outputs, within 1e-10 in float64
(the adaptation) and exactly where the kernel only compares and counts (the outcome). Whole
episodes are not compared: one rounding difference flips a few per cent of endings (the ulp
probe), so the tests feed each phase the inputs the navigator itself produced, step after step."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from grlsnam import physics as ph
from grlsnam.coefficients import E2_DEFAULTS
from grlsnam.navigation import prepared_step as ps
from warp_kernels import step_outcome as ko
from grlsnam.navigation.adaptation import AdaptationConfig, SecantAdapter
from grlsnam.navigation.episode import ENDINGS, StepLog
from grlsnam.navigation.navigator import Navigator, NavigatorConfig, navigate
from grlsnam.navigation.prepared_adaptation import PreparedSecantAdapter
from grlsnam.world.families import family_scenes
from grlsnam.world.generators import generate
from grlsnam.world.scene import Scene

from . import navigator_step_reference as ref
from .episodes import check_navigator_episode

TOL = 1e-10
STATE = ("J_base", "P", "prev_y", "prev_base", "prev_vals", "prev_u", "prev2_u", "prev_dist")


def _close(a, b, what):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, (what, a.shape, b.shape)
    assert np.array_equal(np.isnan(a), np.isnan(b)), what
    fin = np.isfinite(a)
    assert np.array_equal(fin, np.isfinite(b)), what
    if fin.any():
        assert np.max(np.abs(a[fin] - b[fin])) <= TOL * max(1.0, np.max(np.abs(a[fin]))), (what, np.max(np.abs(a[fin] - b[fin])))


def _adapter_state_matches(reference: SecantAdapter, prepared: PreparedSecantAdapter, what: str):
    st = prepared.numpy()
    for k in STATE:
        _close(getattr(reference, k), st[k], f"{what}: {k}")
    rows = reference.J_alpha.shape[1]
    _close(reference.J_alpha, st["J_alpha"][:, :rows], f"{what}: J_alpha")
    assert np.array_equal(reference.prev_ids, st["prev_ids"]) and np.array_equal(reference.prev_valid, st["prev_valid"])


CONFIGS = {"default": AdaptationConfig(), "no sign floor": AdaptationConfig(sign_floor=0.0),
           "diagonal port": AdaptationConfig(secant_port=False),
           # narrow boxes put weights on their bounds: the solve's second, blocked pass runs often
           "narrow boxes": AdaptationConfig(beta_box=(1.9, 2.1), lambda_box=(0.45, 0.55), alpha_box=(0.9, 1.1))}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_secant_kernel_matches_the_numpy_adapter(name):
    """200 steps of 12 robots on random observables and active sets (ids appearing, leaving and
    coming back, robots switching off): every return and every piece of state agrees within 1e-10,
    including a robot whose observables overflow (the not-finite system: no update, prior reset)."""
    cfg = CONFIGS[name]
    rng = np.random.default_rng(7)
    B, M = 12, cfg.max_active
    reference, prepared = SecantAdapter(B, cfg), PreparedSecantAdapter(B, cfg)
    beta, lam, mu = rng.uniform(1.9, 2.1, B), rng.uniform(0.45, 0.55, B), rng.uniform(0.1, 1.0, B)
    port = np.zeros(B)
    alpha = {}
    blocked_seen = 0
    for t in range(200):
        active = rng.random(B) < 0.9
        clr, dist, speed = rng.uniform(-0.05, 0.4, B), np.abs(5 - 0.01 * t + rng.normal(0, 0.01, B)), rng.uniform(0, 1, B)
        if t == 120:
            clr[3] = 1e14   # an overflowing observable (a ring thrown out of a deep penetration)
        ids, vals = np.full((B, M), -1), np.zeros((B, M))
        for b in range(B):
            k = rng.integers(0, 6)
            chosen = rng.choice(90, k, replace=False)
            ids[b, :k] = chosen
            vals[b, :k] = [alpha.setdefault((b, i), rng.uniform(0.9, 1.1)) for i in chosen]
        m_target = rng.uniform(0.05, 0.2, B)
        want = reference.step(active, clr, dist, speed, beta, lam, mu, ids, vals, m_target, port=port)
        got = prepared.step(active, clr, dist, speed, beta, lam, mu, ids, vals, m_target, port=port)
        for w, g, what in zip(want, got, ("beta", "lam", "mu", "alpha", "u", "residual")):
            _close(w, g, f"step {t}: {what}")
        _adapter_state_matches(reference, prepared, f"step {t}")
        at_bound = [(v <= lo) | (v >= hi) for v, (lo, hi) in ((beta, cfg.beta_box), (lam, cfg.lambda_box))]
        blocked_seen += int(np.sum(at_bound[0] | at_bound[1]))
        beta, lam, mu, port = want[0], want[1], want[2], want[4]
        for b, s in zip(*np.nonzero((ids >= 0) & active[:, None])):
            alpha[(b, ids[b, s])] = want[3][b, s]
    if name == "narrow boxes":
        assert blocked_seen > 20, "the boxes did not bind: the blocked pass went untested"


def _scenes(n=3):
    return family_scenes("test-id", n, generators=["gates", "clutter"])


def _snapshot(nav, step):
    """Host copies of what the adaptation reads and writes."""
    ad = step.adapter
    return {"center": step.center64.numpy().copy(), "scale": step.scale64.numpy().copy(),
            "clr": step.clr.numpy().copy(), "dist": step.dist.numpy().copy(), "speed": step.speed.numpy().copy(),
            "active": step.active.dev.numpy().astype(bool), "ids": nav.slots.ids.copy(),
            "circles": nav.slots.circles.copy(), "alpha": nav.slots.alpha.copy(),
            "coef": {k: m.dev.numpy().copy() for k, m in step.coef.items()}, "adapter": ad.numpy(),
            "active_ids": step.active_ids.dev.numpy().copy(), "residual": ad.residual.numpy().copy(),
            "m_target": step.m_target.numpy().copy(), "ctl_alpha": nav.controls.alpha.numpy().copy(),
            "ctl_beta": nav.controls.beta.numpy().copy()}


def test_the_navigator_adaptation_kernel_matches_the_numpy_step(monkeypatch):
    """For 150 steps of three navigating robots: the fused kernel's active set, clearance target,
    weights, alpha table, port, residual and secant state equal what the numpy step computes from
    the very inputs the kernel saw (the same arrays, copied before each launch)."""
    seen = []
    original = ps.PreparedStep.adapt

    def adapt(self, p):
        before = _snapshot(self.nav, self)
        before["m_target_ref"] = self.nav.clearance_target(before["center"])   # the stack as it is now
        original(self, p)
        seen.append((self.nav, before, _snapshot(self.nav, self)))

    monkeypatch.setattr(ps.PreparedStep, "adapt", adapt)
    nav = Navigator(_scenes(), NavigatorConfig(t_max=150))
    nav.run()
    cfg, M = nav.cfg.adaptation, nav.cfg.adaptation.max_active
    changed = 0
    for t, (nav, before, after) in enumerate(seen):
        ids = ref.active_set(before["ids"], before["circles"], before["center"], before["scale"], nav.extent0,
                             nav.dhat, M)
        assert np.array_equal(ids, after["active_ids"]), f"step {t}: active set"
        m_target = before["m_target_ref"]
        _close(m_target, after["m_target"], f"step {t}: m_target")
        reference = SecantAdapter(nav.B, cfg)
        st = before["adapter"]
        for k in STATE + ("prev_ids",):
            setattr(reference, k, st[k].copy())
        reference.prev_valid = st["prev_valid"].copy()
        reference.J_alpha = st["J_alpha"].copy()
        vals = np.where(ids >= 0, np.take_along_axis(before["alpha"], np.maximum(ids, 0), axis=1), 0.0)
        c = before["coef"]
        beta, lam, mu, alpha_new, u, residual, _ = reference.step(
            before["active"], before["clr"], before["dist"], before["speed"], c["beta"], c["lam"], c["mu"], ids, vals,
            m_target, port=c["port"])
        for want, k in ((beta, "beta"), (lam, "lam"), (mu, "mu"), (np.where(before["active"], u, c["port"]), "port")):
            _close(want, after["coef"][k], f"step {t}: {k}")
        _close(residual, after["residual"], f"step {t}: residual")
        table = before["alpha"].copy()
        bb, ss = np.nonzero((ids >= 0) & before["active"][:, None])
        table[bb, ids[bb, ss]] = alpha_new[bb, ss]
        _close(table, after["alpha"], f"step {t}: alpha table")
        slot_alpha = np.where(before["ids"] >= 0, np.take_along_axis(table, np.maximum(before["ids"], 0), axis=1),
                              E2_DEFAULTS["alpha"])
        assert np.array_equal(after["ctl_alpha"], slot_alpha.astype(np.float32)), f"step {t}: controls alpha"
        assert np.array_equal(after["ctl_beta"], beta.astype(np.float32)), f"step {t}: controls beta"
        changed += int(np.any(ids >= 0))
    assert len(seen) == 150 and changed > 20, "the robots met obstacles: the active set was exercised"


def test_the_outcome_kernel_matches_the_e3_rules(monkeypatch):
    """Success, stuck (a closed trap), timeout and through-contact robots: after every step the
    kernel's endings, end steps, safety counts and stage-exit flags equal the numpy rules on the
    same inputs, and the log row carries the step's values."""
    ring = [[4.0 + 0.7 * np.cos(a), 2.0 + 0.7 * np.sin(a), 0.2] for a in np.linspace(0, 2 * np.pi, 13)[:-1]]
    trap = Scene("trap", [0, 0, 6, 4], [1.0, 2.0], [4.0, 2.0], np.array(ring))
    near = Scene("near", [0, 0, 6, 4], [1.0, 2.0], [1.6, 2.0], np.zeros((0, 3)))   # arrives in a few hundred steps
    scenes = [trap, near, generate("clutter", 100003)]
    for through in (False, True):
        records = []
        original = ps.PreparedStep.outcome

        def outcome(self, p):
            step = self
            inputs = {"center": step.center64.numpy().copy(), "dist": step.dist.numpy().copy(),
                      "clear_sensed": step.clear_sensed.numpy().astype(np.float64),
                      "clear_true": step.clear_true.numpy().astype(np.float64),
                      "eta": self.nav.sim.scratch.eta.numpy().astype(np.float64),
                      "start_gap": self.nav.sim.scratch.start_gap.numpy().astype(np.float64),
                      "numerical": self.nav.sim.numerical.numpy().astype(bool), "truth": step.truth.dev.numpy().copy(),
                      "active": step.active.dev.numpy().astype(bool), "exit": step.stage_exit.dev.numpy().copy(),
                      "last": step.stage_is_last.dev.numpy().astype(bool),
                      "clr": step.clr.numpy().copy(), "speed": step.speed.numpy().copy(),
                      "scale": step.scale64.numpy().copy(), "theta": self.nav.sim.state.theta.numpy().astype(np.float64),
                      "stage": step.stage_index.dev.numpy().copy(), "window": step.window.dev.numpy().copy(),
                      "n_known": step.n_known.dev.numpy().copy(),
                      "coef": np.column_stack([step.coef[k].dev.numpy() for k in ("beta", "lam", "mu", "port")]),
                      "ids": step.active_ids.dev.numpy().copy(), "table": self.nav.slots.arrays[2].numpy().copy(),
                      "residual": step.adapter.residual.numpy().copy(),
                      "f_goal": step.goal_force.numpy().astype(np.float64),
                      "f_center": self.nav.sim.scratch.f_center.numpy().astype(np.float64)}
            flags = original(self, p).copy()
            records.append((inputs, flags, step.termination.dev.numpy().copy(), step.end_step.dev.numpy().copy(),
                            step.counts.dev.numpy().copy(), step.min_eta.dev.numpy().copy(),
                            step.log.dev.numpy()[step.log_row()].copy(), step.log_mask.dev.numpy()[step.log_row()].copy()))
            return flags

        monkeypatch.setattr(ps.PreparedStep, "outcome", outcome)
        cfg = NavigatorConfig(t_max=700, through_contact=through)
        nav = Navigator(scenes, cfg)
        eps = nav.run()
        monkeypatch.setattr(ps.PreparedStep, "outcome", original)
        safety = ref.SafetyCount(nav.B)
        W = cfg.stuck_window
        history = np.zeros((W + 1, nav.B, 2))
        ended = np.zeros(nav.B, dtype=bool)
        for t, (x, flags, term, end, counts, min_eta, row, mask) in enumerate(records, start=1):
            history = np.roll(history, 1, axis=0)
            history[0] = x["center"]
            contact = ref.contact(x["clear_true"], x["truth"], x["center"], [s.occupancy for s in scenes])
            reasons = ref.termination(x["numerical"], contact, x["dist"], history, t, nav.t_max, cfg)
            ending = x["active"] & (reasons != "")
            assert np.array_equal(ending, (flags & 1) != 0), f"step {t}: endings"
            for b in np.nonzero(ending)[0]:
                assert ENDINGS[term[b] - 1] == reasons[b] and end[b] == t, (t, b, reasons[b])
            ended |= ending
            safety.add(x["active"], x["eta"], x["start_gap"], x["clear_sensed"], contact)
            assert np.array_equal(counts, np.column_stack([safety.penetrations, safety.overlaps, safety.unsensed,
                                                          safety.guarded])), f"step {t}: safety counts"
            assert np.array_equal(min_eta, safety.min_eta), f"step {t}: min eta"
            at_exit = x["active"] & ~x["last"] & (np.linalg.norm(x["center"] - x["exit"], axis=1) < cfg.stage.advance + 1e-6)
            assert np.array_equal(at_exit, (flags & 2) != 0), f"step {t}: stage-exit flags"
            assert np.array_equal(mask != 0, x["active"]), f"step {t}: log rows"
            on = x["active"]
            ids = x["ids"]
            n_act = (ids >= 0).sum(axis=1)
            alpha_mean = np.where(n_act > 0, np.sum(np.where(ids >= 0, np.take_along_axis(
                x["table"], np.maximum(ids, 0), axis=1), 0.0), axis=1) / np.maximum(n_act, 1), np.nan)
            want = {"t": np.full(nav.B, t), "center": x["center"], "theta": x["theta"], "scale": x["scale"],
                    "stage": x["stage"], "window": x["window"], "beta": x["coef"][:, 0], "lam": x["coef"][:, 1],
                    "mu": x["coef"][:, 2], "port": x["coef"][:, 3], "alpha_mean": alpha_mean,
                    "y": np.column_stack([-x["clr"], x["dist"], -x["speed"]]), "residual": x["residual"],
                    "clearance_sensed": x["clear_sensed"], "clearance_true": x["clear_true"], "speed": x["speed"],
                    "f_goal": np.linalg.norm(x["f_goal"], axis=1),
                    "f_barrier": np.linalg.norm(x["f_center"] - x["f_goal"], axis=1), "n_known": x["n_known"],
                    "n_active": n_act, "contact": contact.astype(np.float64)}
            col = 0
            for name, width in ko.LOG_LAYOUT:
                got = row[:, col:col + width].reshape(nav.B, -1)[on]
                col += width
                if name in ("hamiltonian", "frame_speed"):   # filled on the host, not by the kernel
                    assert np.all(np.isnan(got)), name
                    continue
                _close(np.asarray(want[name], dtype=np.float64).reshape(nav.B, -1)[on], got, f"step {t}: log {name}")
        endings = {e["termination"] for e in eps}
        assert "success" in endings and ("stuck" in endings or "timeout" in endings), endings
        for scene, ep in zip(scenes, eps):
            check_navigator_episode(ep, scene, cfg)


class _Spy:
    """Stands in for a recorded launch and copies a state's centre momentum just before it runs."""

    def __init__(self, cmd, state, seen):
        self.cmd, self.state, self.seen = cmd, state, seen

    def launch(self):
        self.seen.append(self.state.p_center.numpy().astype(np.float64).copy())
        self.cmd.launch()


def test_observables_kick_and_port_input_match_numpy(monkeypatch):
    """With the robustness levels' velocity kick on, each active robot's momentum after the step
    is the step's own plus m times the draw its generator makes one step at a time (the kernel
    reads row t mod 64 of a chunk drawn every 64 steps), an ended robot is not kicked, and speed,
    distance and clr are eq. 73's; the port input is u_f times ``port_direction``."""
    from grlsnam.coefficients import port_direction
    monkeypatch.setattr(ps, "CAPTURE_AFTER", 10**9)   # launch by launch, so the spy sees each step
    before_kick, seen = [], []
    original_prepare, original_physics = ps.PreparedStep.prepare, ps.PreparedStep.physics

    def prepare(self):
        original_prepare(self)
        for p, cmds in enumerate(self._cmds):
            end = self.nav.sim.buffers[1 - p]
            cmds["observe"] = {k: _Spy(v, end, before_kick) for k, v in cmds["observe"].items()}

    def physics(self, p, t):
        nav = self.nav
        start = nav.sim.state
        port_in = (nav.controls.port.numpy().astype(np.float64).copy(), self.coef["port"].dev.numpy().copy(),
                   nav.controls.goal.numpy().astype(np.float64).copy(), start.center.numpy().astype(np.float64).copy())
        active = self.active.dev.numpy().astype(bool)
        original_physics(self, p, t)
        end = nav.sim.state
        seen.append((t, active, port_in, end.p_center.numpy().astype(np.float64).copy(), self.speed.numpy().copy(),
                     self.dist.numpy().copy(), self.clr.numpy().copy(), self.clear_sensed.numpy().astype(np.float64),
                     self.shape_clear.numpy().copy(), end.center.numpy().astype(np.float64).copy()))

    monkeypatch.setattr(ps.PreparedStep, "prepare", prepare)
    monkeypatch.setattr(ps.PreparedStep, "physics", physics)
    scenes = [generate("clutter", 100006), Scene("short", [0, 0, 4, 3], [1.0, 1.5], [1.4, 1.5], np.zeros((0, 3)))]
    sigma = 0.05
    nav = Navigator(scenes, NavigatorConfig(t_max=140, velocity_noise=sigma), seeds=[3, 4])
    eps = nav.run()
    assert eps[1]["steps"] < 140, "the short scene ends early: its robot is masked from then on"
    rngs = [np.random.default_rng([seed, 11]) for seed in (3, 4)]
    goals = np.array([s.goal for s in scenes])
    m = nav.robot.mass_center
    assert len(before_kick) == len(seen) == 140
    for (t, active, (ctl_port, port, goal, center), p_end, speed, dist, clr, cs, shape, new_center), p0 in zip(
            seen, before_kick):
        kick = np.stack([g.normal(0.0, sigma, 2) for g in rngs])
        want = np.where(active[:, None], p0 + m * kick, p0)
        assert np.array_equal(p_end.astype(np.float32), want.astype(np.float32)), f"step {t}: kick"
        assert np.allclose(np.linalg.norm(want, axis=1) / m, speed, rtol=1e-12, atol=1e-12), f"step {t}: speed"
        assert np.allclose(ctl_port, (port[:, None] * port_direction(goal, center)).astype(np.float32), rtol=1e-6, atol=1e-7)
        _close(np.linalg.norm(new_center - goals, axis=1), dist, f"step {t}: dist")
        _close(np.minimum(cs, shape), clr, f"step {t}: clr")


def test_the_fused_shape_step_is_the_shape_rollout():
    """pi_o's step on the physics step's contact pass (T_o = 1) is bit for bit the separate
    one-step rollout of the shape policy from the same state under R_o."""
    nav = Navigator(_scenes(2), NavigatorConfig(t_max=60))
    nav.run()
    step = nav.step
    start = nav.sim.state
    roll = ph.RingRollout(nav.model, nav.world, step.shape_controls, 1)
    roll.initial.set_from(start)
    roll.run()
    step._record_physics(nav.sim.parity, True)   # the fused launches (and a physics step) from the same start
    for f in ("center", "theta", "scale", "psi", "p_center", "p_scale", "p_psi"):
        assert np.array_equal(getattr(roll.states[1], f).numpy(), getattr(step._shape_state, f).numpy()), f


def test_graph_replay_is_the_launches_replayed(monkeypatch):
    """Capturing the step into graphs changes nothing: the same episodes, bit for bit, as
    replaying every launch one by one (CAPTURE_AFTER past the run's length)."""
    scenes = _scenes(3)
    cfg = NavigatorConfig(t_max=200)
    graphs = navigate(scenes, cfg)
    monkeypatch.setattr(ps, "CAPTURE_AFTER", 10**9)
    plain = navigate(scenes, cfg)
    for a, b in zip(graphs, plain):
        assert a["trajectory"] == b["trajectory"] and a["log"] == b["log"]


def test_the_log_survives_its_chunks_and_a_coarse_cadence():
    """An episode several log chunks long, logged every 3rd step: its rows are the steps 1, 4,
    7, ... plus the last, every field has one value per row, and it passes the episode checks."""
    scene = generate("clutter", 100004)
    for log_every in (1, 3):
        cfg = NavigatorConfig(t_max=ps.LOG_CHUNK * 3 + 7, log_every=log_every)
        ep = navigate([scene], cfg)[0]
        check_navigator_episode(ep, scene, cfg)
        t = ep["log"]["t"]
        want = [s for s in range(1, ep["steps"] + 1) if (s - 1) % log_every == 0]
        if want[-1] != ep["steps"]:
            want.append(ep["steps"])
        assert t == want
        assert all(len(v) == len(t) for v in ep["log"].values())
    assert [name for name, _ in ko.LOG_LAYOUT] == list(StepLog.FIELDS), "the kernel's log columns are the log's fields"


def test_a_navigator_runs_its_batch_once():
    """A second run() would continue the device counters and the log from the end: refused."""
    nav = Navigator([generate("gates", 100002)], NavigatorConfig(t_max=20))
    nav.run()
    with pytest.raises(RuntimeError, match="runs its batch once"):
        nav.run()


def test_a_longer_shape_horizon_runs_its_own_rollout():
    """T_o = 2 (no fused step: the shape policy's own two-step rollout every other step) gives
    an episode that passes the checks, and a different one from T_o = 1."""
    scene = generate("gates", 100005)
    cfg = NavigatorConfig(t_max=300, T_o=2)
    ep = navigate([scene], cfg)[0]
    check_navigator_episode(ep, scene, cfg)
    assert not Navigator([scene], cfg).step.fused_shape
    one = navigate([scene], dataclasses.replace(cfg, T_o=1))[0]
    assert one["log"]["y"] != ep["log"]["y"]


@pytest.mark.slow
def test_the_step_kernels_compile_for_cuda(tmp_path):
    """The prepared step's kernels, every overload the navigator instantiated, compile for a GPU
    (sm_90 PTX through NVRTC, which needs no GPU): the same code runs with ``--device cuda``."""
    import warp as wp
    from warp_kernels import secant_adaptation, step_outcome
    navigate([generate("gates", 100002)], NavigatorConfig(t_max=80))
    for module in (secant_adaptation, step_outcome):
        out = wp.compile_aot_module(module, arch=90, module_dir=tmp_path, use_ptx=True)
        text = "".join(p.read_text() for p in out if p.suffix == ".ptx")
        for name in [k for k in vars(module) if k.endswith("_kernel")]:
            assert f".entry {name}_" in text, name
