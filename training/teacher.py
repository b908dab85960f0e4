"""The offline solver of Algorithm 2 (paper §C.4, "three offline solvers"): for each training
window, the coefficients zeta = (beta, lambda, alpha_i, mu, u_f) that minimise a scenario QoI
objective, found by gradient descent through the Warp tape of a T-step rollout.

It is *not* the navigator: the navigator only supplies start states. A window is a start state
(q0, p0) on a ``train``-family scene, the target point ``lead`` metres ahead along the stage's
planned path, and the clearance the passage allows there. The teacher sees the true map (true
circles near the start and the walls); the student later sees only what the navigator sensed.

Objective per window (weights in :class:`TeacherConfig`, documented in docs/training.md), with
c_t the centre, d_t the soft clearance of state t (-ln(S_t + e^{-kappa d_cap}) / kappa, ring
boundary to the true obstacles), m the clearance target and e = noise_margin * sigma the robust
margin at the window's sensing-noise level sigma:

  J = w_goal  mean_t ||c_t - x*||^2 / ||c_0 - x*||^2            (get there, and soon)
    + w_clear mean_t [min(m_pass, m_safe) + e - d_t]_+^2 / m_safe^2  (keep the margin the passage allows)
    + w_pen   mean_t [d_pen - d_t]_+^2 / d_pen^2                  (never penetrate)
    + w_smooth mean_t ||v_{t+1} - v_t||^2                         (move smoothly)
    + w_detour [sum_t ||c_{t+1} - c_t|| - (||c_0 - x*|| - ||c_T - x*||)]_+ / ||c_0 - x*||
                                                                  (path not spent on progress: SPL's loss)
    + w_prior  sum_k ((zeta_k - zeta_E2,k) / box width_k)^2       (unobserved directions stay at E.2)

zeta lives in the adaptation's box (``grlsnam.coefficients.BOX``) through a sigmoid (alpha in log
space), starts at E.2, and Adam runs ``iterations`` steps on all windows of a batch at once (one
batched rollout per step). The best iterate per window is kept, so the teacher's objective is
never worse than the constant policy's on its own windows; :func:`evaluate` measures both.

Under the robustness levels (``kick_samples`` > 0): a window recorded at sensing-noise level sigma
is rolled out ``kick_samples`` times, each with its own seeded draw of the level's velocity kicks
(N(0, sigma) m/s on the centre every step, the navigator's ``velocity_noise``, entering the
symplectic Euler step as the momentum impulse m kick: where the navigator kicks the momentum after
a step, here the kick already moves the centre in the step it enters, one step sooner), and J is
the mean over these rollouts:
one zeta per window that holds up under the disturbance the navigator will meet there. The
trajectory references (q_ref, v_ref) and the scores are the rollout without kicks.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from tqdm import tqdm

from grlsnam import physics as ph
from grlsnam.physics.bridge import STATE_INPUTS, RolloutEngine, warp_rollout
from grlsnam.coefficients import E2_DEFAULTS, box_width, from_unconstrained, port_direction, to_unconstrained
from grlsnam.errors import require_ints, require_numbers

DTYPE = torch.float64
SCALAR_COEFFS = ("beta", "lam", "mu", "port")
# the settings that define the objective J (the rest are the solver's): training's task term and
# the held-out J must use one J, so the dataset's and the validation set's must agree on these
OBJECTIVE_FIELDS = ("w_goal", "w_clear", "w_pen", "w_smooth", "w_prior", "w_detour", "m_safe", "d_pen", "noise_margin")


@dataclass(frozen=True)
class TeacherConfig:
    horizon: int = 40              # steps (1.2 s at tau = 0.03)
    lead: float = 0.6              # m: target distance along the stage path (the navigator's lookahead)
    iterations: int = 30
    lr: float = 0.2                # Adam, on the unconstrained coefficients
    batch: int = 128               # windows per batched rollout
    max_true_obstacles: int = 16   # nearest true circles in the teacher's world
    w_goal: float = 1.0
    w_clear: float = 2.0
    w_pen: float = 20.0
    w_smooth: float = 0.05
    w_prior: float = 0.02
    w_detour: float = 0.0          # the path length not spent on progress to x* (0: off, the shipped teacher)
    m_safe: float = 0.15
    d_pen: float = 0.02            # m: the penetration hinge starts this far outside the surface
    noise_margin: float = 0.0      # the clearance margin grows by this times the window's sensing-noise level sigma
    reach_tolerance: float = 0.15  # m: a window is solved when c_t comes this close to x* with no penetration
    kick_samples: int = 0          # rollouts per noisy window under the level's velocity kicks (0: none)
    kick_seed: int = 0

    def __post_init__(self):
        require_ints(self, "teacher", ("horizon", "iterations", "batch", "max_true_obstacles"))
        require_ints(self, "teacher", ("kick_samples", "kick_seed"), minimum=0)
        require_numbers(self, "teacher", [name for name, v in asdict(self).items() if isinstance(v, float)])
        require_numbers(self, "teacher", ("lr", "lead", "d_pen", "m_safe"), positive=True)


def kick_impulses(windows: list, owner: np.ndarray, horizon: int, mass: float, kicks: int, seed: int,
                  first: int = 0) -> np.ndarray | None:
    """(T, R, 2) momentum impulses of R rollouts (``owner``: each rollout's window): m N(0, sigma)
    per step for the rollouts of a window at noise level sigma > 0 (seeded by the window's index
    ``first + i`` and the rollout's number), zero for noise-free windows; None without kicks."""
    if kicks <= 0:
        return None
    out = np.zeros((horizon, len(owner), 2))
    copy = np.zeros(len(windows), dtype=np.int64)
    for r, i in enumerate(owner):
        sigma = float(windows[i].get("noise", 0.0))
        if sigma > 0:
            rng = np.random.default_rng([seed, first + int(i), int(copy[i])])
            out[:, r] = mass * rng.normal(0.0, sigma, (horizon, 2))
        copy[i] += 1
    return out


class WindowBatch:
    """A batch of windows as one batched Warp world: true circles, the walls raster, targets.

    With ``kicks`` > 0 each noisy window is rolled out ``kicks`` times under its own velocity-kick
    draws (:func:`kick_impulses`); ``owner`` maps each rollout to its window, the coefficients are
    one per window, and :meth:`window_mean` averages a per-rollout quantity per window."""

    def __init__(self, model: ph.RingModel, windows: list, rasters: list, horizon: int, kicks: int = 0,
                 seed: int = 0, first: int = 0):
        self.windows = windows
        reps = [kicks if kicks > 0 and float(w.get("noise", 0.0)) > 0 else 1 for w in windows]
        self.owner = np.repeat(np.arange(len(windows)), reps)
        rolled = [windows[i] for i in self.owner]
        circles = [np.asarray(w["true_circles"]).reshape(-1, 3) for w in windows]
        self.n_circles = np.array([len(c) for c in circles])
        self.world = ph.RingWorld.build(model, [circles[i] for i in self.owner], rasters,
                                        [int(w["raster"]) for w in rolled])
        self.target = np.stack([np.asarray(w["target"], dtype=np.float64) for w in rolled])
        impulses = kick_impulses(windows, self.owner, horizon, model.params.mass_center, kicks, seed, first)
        self.engine = RolloutEngine(model, self.world, self.target, horizon, impulses=impulses)
        self.kicked = impulses is not None
        self.init = {k: torch.as_tensor(np.stack([np.asarray(w["q0"][k], dtype=np.float64) for w in rolled]))
                     for k in STATE_INPUTS}
        c0 = self.init["center"].numpy()
        self.heading = torch.as_tensor(port_direction(self.target, c0))
        self.m_target = torch.as_tensor([float(w["m_target"]) for w in rolled], dtype=DTYPE)
        self.noise = torch.as_tensor([float(w.get("noise", 0.0)) for w in rolled], dtype=DTYPE)
        n_max = self.world.n_max
        self.alpha_mask = torch.as_tensor(np.arange(n_max)[None, :] < self.n_circles[self.owner][:, None])
        self._owner = torch.as_tensor(self.owner)
        self._count = torch.as_tensor(np.bincount(self.owner, minlength=len(windows)), dtype=DTYPE)

    def per_rollout(self, zeta: dict) -> dict:
        """Per-window coefficients -> one row per rollout."""
        return {k: v[self._owner] for k, v in zeta.items()}

    def window_mean(self, x: torch.Tensor) -> torch.Tensor:
        """A per-rollout quantity (R,) -> its mean over each window's rollouts (B,)."""
        return torch.zeros(len(self.windows), dtype=x.dtype).index_add(0, self._owner, x) / self._count

    def controls(self, zeta: dict) -> dict:
        """zeta per rollout: beta, lam, mu, port (R,) and alpha (R, n_max) -> the bridge's controls."""
        return {"beta": zeta["beta"], "lam": zeta["lam"], "alpha": zeta["alpha"], "mu": zeta["mu"],
                "port": zeta["port"][:, None] * self.heading}

    def rollout(self, zeta: dict) -> dict:
        """The rollouts of per-window coefficients ``zeta``."""
        return warp_rollout(self.engine, self.init, self.controls(self.per_rollout(zeta)))


def soft_clearance(model: ph.RingModel, soft_sum: torch.Tensor) -> torch.Tensor:
    """d_t = -ln(S_t + e^{-kappa d_cap}) / kappa: the soft minimum clearance, capped at d_cap."""
    p = model.params
    return -torch.log(soft_sum + np.exp(-p.soft_kappa * p.soft_dcap)) / p.soft_kappa


def objective(model: ph.RingModel, batch: WindowBatch, zeta: dict, traj: dict, cfg: TeacherConfig) -> dict:
    """Per-window objective terms (B,) and their weighted sum ``J``: each the mean over the window's
    rollouts (a noise-free window, or any window without kick samples, has just one)."""
    terms = rollout_objective(model, batch, batch.per_rollout(zeta), traj, cfg)
    return {k: batch.window_mean(v) for k, v in terms.items()}


def rollout_objective(model: ph.RingModel, batch: WindowBatch, zeta: dict, traj: dict, cfg: TeacherConfig) -> dict:
    """The objective's terms per rollout (R,), ``zeta`` per rollout."""
    target = torch.as_tensor(batch.target)
    c = traj["center"]                                          # (T+1, B, 2)
    d0 = ((c[0] - target) ** 2).sum(-1).clamp_min(0.05 ** 2)
    goal = (((c[1:] - target) ** 2).sum(-1) / d0).mean(0)
    d = soft_clearance(model, traj["soft_sum"])                 # (T, B)
    extra = cfg.noise_margin * batch.noise               # a robust margin under sensing noise and kicks
    m = torch.minimum(batch.m_target, torch.full_like(batch.m_target, cfg.m_safe)) + extra
    clear = (torch.relu(m - d) ** 2).mean(0) / cfg.m_safe ** 2
    pen = (torch.relu(cfg.d_pen - d) ** 2).mean(0) / cfg.d_pen ** 2
    v = traj["p_center"] / model.params.mass_center
    smooth = ((v[1:] - v[:-1]) ** 2).sum(-1).mean(0)
    prior = sum(((zeta[k] - E2_DEFAULTS[k]) / box_width(k)) ** 2 for k in SCALAR_COEFFS)
    da = ((zeta["alpha"] - E2_DEFAULTS["alpha"]) / box_width("alpha")) ** 2 * batch.alpha_mask
    prior = prior + da.sum(1) / batch.alpha_mask.sum(1).clamp_min(1)
    J = cfg.w_goal * goal + cfg.w_clear * clear + cfg.w_pen * pen + cfg.w_smooth * smooth + cfg.w_prior * prior
    terms = {"goal": goal, "clear": clear, "pen": pen, "smooth": smooth, "prior": prior}
    if cfg.w_detour:   # off in the shipped teacher: not computed on the training's hot path
        terms["detour"] = path_detour(c, target, d0.sqrt())
        J = J + cfg.w_detour * terms["detour"]
    return {"J": J, **terms}


def path_detour(c: torch.Tensor, target: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """[path length - progress to the target]_+ / scale per rollout, for centres ``c`` (T+1, B, 2):
    0 on a straight run at the target, the length spent elsewhere otherwise (SPL's loss, per window)."""
    def norm(x):
        return torch.sqrt((x ** 2).sum(-1) + 1e-12)
    length = norm(c[1:] - c[:-1]).sum(0)
    progress = norm(c[0] - target) - norm(c[-1] - target)
    return torch.relu(length - progress) / scale


def constant_zeta(batch: WindowBatch) -> dict:
    B, n = len(batch.windows), batch.world.n_max
    z = {k: torch.full((B,), E2_DEFAULTS[k], dtype=DTYPE) for k in SCALAR_COEFFS}
    z["alpha"] = torch.full((B, n), E2_DEFAULTS["alpha"], dtype=DTYPE)
    return z


def solve_batch(model: ph.RingModel, batch: WindowBatch, cfg: TeacherConfig) -> dict:
    """Adam on the unconstrained coefficients of every window at once; the best iterate per window."""
    start = constant_zeta(batch)
    free = {k: torch.as_tensor(to_unconstrained(k, v.numpy()), dtype=DTYPE).requires_grad_(True)
            for k, v in start.items()}
    opt = torch.optim.Adam(free.values(), lr=cfg.lr)
    best_J = torch.full((len(batch.windows),), np.inf, dtype=DTYPE)
    best = {k: v.clone() for k, v in start.items()}
    J0 = None
    for _ in range(cfg.iterations + 1):
        zeta = {k: from_unconstrained(k, v) for k, v in free.items()}
        terms = objective(model, batch, zeta, batch.rollout(zeta), cfg)
        J = terms["J"]
        if J0 is None:
            J0 = J.detach().clone()
        better = torch.isfinite(J.detach()) & (J.detach() < best_J)
        best_J = torch.where(better, J.detach(), best_J)
        for k in best:
            m = better if best[k].dim() == 1 else better[:, None]
            best[k] = torch.where(m, zeta[k].detach(), best[k])
        opt.zero_grad()
        torch.nan_to_num(J, nan=0.0, posinf=0.0).sum().backward()
        for v in free.values():  # a non-finite gradient (a rollout that blew up) moves nothing
            if v.grad is not None:
                v.grad = torch.nan_to_num(v.grad, nan=0.0, posinf=0.0, neginf=0.0)
        opt.step()
    return {"zeta": best, "J": best_J, "J_constant": J0}


def evaluate(model: ph.RingModel, batch: WindowBatch, zeta: dict, cfg: TeacherConfig) -> dict:
    """Rollout of fixed coefficients: objective, final distance to x*, the hard minimum clearance
    along the rollout (ring boundary to the true obstacles) and the window's success (x* reached
within the tolerance at some step, no penetration). ``batch``: one without kick samples."""
    if batch.kicked:
        raise ValueError("evaluate scores the rollout without kicks: pass a WindowBatch without kick samples")
    with torch.no_grad():
        traj = batch.rollout(zeta)
        terms = objective(model, batch, zeta, traj, cfg)
    c = traj["center"].numpy()
    dist = np.linalg.norm(c - batch.target[None], axis=2)
    hard = hard_clearance(model, batch, traj)
    return {"J": terms["J"].numpy(), "final_distance": dist[-1], "closest_distance": dist.min(axis=0),
            "min_clearance": hard, "success": (dist.min(axis=0) <= cfg.reach_tolerance) & (hard > 0),
            "trajectory": traj}


def hard_clearance(model: ph.RingModel, batch: WindowBatch, traj: dict) -> np.ndarray:
    """Minimum over the rollout's states of the exact ring-to-obstacle clearance (B,)."""
    B = len(batch.windows)
    state = ph.RingState.zeros(model, B)
    out = np.full(B, np.inf)
    for t in range(traj["center"].shape[0]):
        state.assign(**{k: traj[k][t].numpy() for k in ("center", "theta", "scale", "psi")})
        out = np.minimum(out, ph.min_clearance(model, batch.world, state).astype(np.float64))
    return out


def solve(model: ph.RingModel, windows: list, rasters: list, cfg: TeacherConfig = TeacherConfig(),
          progress: bool = False) -> dict:
    """Teacher coefficients and rollouts for every window (batches of ``cfg.batch``), plus the
    constant policy's and the teacher's scores on the same windows."""
    keys = ("J", "J_solved", "final_distance", "closest_distance", "min_clearance", "success")
    res = {"teacher": {k: [] for k in keys}, "constant": {k: [] for k in keys}, "zeta": [], "trajectory": []}
    starts = range(0, len(windows), cfg.batch)
    for s in tqdm(starts, desc="teacher", unit="batch", disable=not progress):
        part = windows[s:s + cfg.batch]
        wb = WindowBatch(model, part, rasters, cfg.horizon, cfg.kick_samples, cfg.kick_seed, first=s)
        sol = solve_batch(model, wb, cfg)
        nominal = wb if cfg.kick_samples <= 0 else WindowBatch(model, part, rasters, cfg.horizon)
        for name, zeta, J_kicks in (("teacher", sol["zeta"], sol["J"]), ("constant", constant_zeta(wb), sol["J_constant"])):
            ev = evaluate(model, nominal, zeta, cfg)   # scores and references: the rollout without kicks
            ev["J_solved"] = J_kicks.numpy()          # the objective solved for (under kicks, if any)
            for k in keys:
                res[name][k].append(ev[k])
            if name == "teacher":
                traj = ev["trajectory"]
        for b in range(len(wb.windows)):
            n = int(wb.n_circles[b])
            res["zeta"].append({k: float(sol["zeta"][k][b]) for k in SCALAR_COEFFS}
                               | {"alpha": sol["zeta"]["alpha"][b, :n].numpy().copy()})
            res["trajectory"].append({k: traj[k][:, b].numpy().copy() for k in ("center", "theta", "scale", "p_center")})
    for name in ("teacher", "constant"):
        res[name] = {k: np.concatenate(v) if v else np.zeros(0) for k, v in res[name].items()}
    return res
