"""Conservative advancement (warp_kernels.conservative_advance): no ring sample ever crosses a sensed
surface, whatever the push; a step far from every surface is plain symplectic Euler, bit for bit."""

import numpy as np
import pytest
import warp as wp

from grlsnam import physics as ph
from grlsnam.navigation.meta_policy import ConstantMetaPolicy
from grlsnam.navigation.navigator import NavigatorConfig, navigate
from grlsnam.robot import RingParams
from grlsnam.world.scene import Scene
from warp_kernels.conservative_advance import KEEP


def _random_worlds(rng, batch, n_obs=6):
    """Random circles round each robot's path from (0, 0) towards a goal 4 m away, the first one
    straight across that path so every ring is driven into it."""
    circles, goals = [], []
    for _ in range(batch):
        ang = rng.uniform(-np.pi, np.pi)
        u = np.array([np.cos(ang), np.sin(ang)])
        goal = 4.0 * u
        first = [*(rng.uniform(0.9, 1.4) * u), rng.uniform(0.25, 0.6)]
        rest = [[*(rng.uniform(0.8, 3.5) * u + rng.normal(0, 0.5, 2)), rng.uniform(0.1, 0.5)] for _ in range(n_obs - 1)]
        c = np.array([first] + rest)
        # no circle may overlap the ring at rest at the start (radius 0.35 x 1.5 at the largest scale)
        c = c[np.linalg.norm(c[:, :2], axis=1) - c[:, 2] > 0.6]
        circles.append(c)
        goals.append(goal)
    return circles, np.array(goals)


def _drive(params, circles, goals, beta, steps, rng, kick=0.0, dtype=wp.float32):
    """Step B rings towards their goals with goal weight ``beta`` (B,) and random momentum kicks;
    returns the per-step (start gap, end clearance, eta) arrays (steps, B)."""
    model = ph.RingModel(params, dtype)
    world = ph.RingWorld.build(model, circles)
    ctl = ph.RingControls.constant(model, len(circles), world.n_max, goal=goals, beta=beta, mu=0.0)
    sim = ph.RingSimulator(model, world, ctl)
    gaps, clear, etas = [], [], []
    for _ in range(steps):
        if kick:
            p = sim.state.p_center.numpy().astype(np.float64)
            ph.write(sim.state.p_center, p + params.mass_center * rng.normal(0.0, kick, p.shape))
        sim.step()
        gaps.append(sim.scratch.start_gap.numpy().copy())
        etas.append(sim.scratch.eta.numpy().copy())
        clear.append(ph.min_clearance(model, world, sim.state))
        assert np.all(np.isfinite(sim.state.center.numpy())) and np.all(np.isfinite(sim.state.psi.numpy()))
    return np.array(gaps), np.array(clear), np.array(etas)


def test_no_sample_crosses_a_sensed_surface_over_200_random_worlds():
    """200 rings driven into random obstacles at goal weights up to 25 x the adaptation box's largest
    beta, with velocity kicks: not one step that starts outside the world ends inside it. The plain
    step in the same worlds does penetrate (the test would fail with the guard switched off)."""
    rng = np.random.default_rng(20261218)
    circles, goals = _random_worlds(rng, 200)
    beta = rng.uniform(1.0, 100.0, 200)
    gaps, clear, etas = _drive(RingParams(), circles, goals, beta, 250, rng, kick=0.2)
    assert np.all(gaps[0] > 0)
    started_outside = gaps > 0
    assert not np.any(started_outside & (clear < 0)), np.min(clear)
    assert np.min(clear) >= 0
    assert (etas < 1).any(axis=0).mean() > 0.5           # the guard acted in most worlds ...
    assert np.all(etas[gaps > 0.5] == 1)                  # ... and only on steps that start near contact
    _, plain, plain_eta = _drive(RingParams(safe_step=0), circles, goals, beta, 250, np.random.default_rng(20261218),
                                 kick=0.2)
    assert np.all(plain_eta == 1) and (plain < 0).any(axis=0).mean() > 0.2


def test_float64_guard_holds_too():
    rng = np.random.default_rng(5)
    circles, goals = _random_worlds(rng, 16)
    gaps, clear, _ = _drive(RingParams(), circles, goals, np.full(16, 60.0), 200, rng, dtype=wp.float64)
    assert np.min(clear) >= 0 and np.all(gaps > 0)


def test_far_from_every_surface_the_step_is_plain_euler_bit_for_bit():
    """With nothing within reach, the guarded step and the plain step give the same bits."""
    def run(safe):
        model = ph.RingModel(RingParams(safe_step=safe))
        world = ph.RingWorld.build(model, [np.array([[30.0, 30.0, 0.5]])] * 3)
        ctl = ph.RingControls.constant(model, 3, 1, goal=[[3.0, 0.0], [0.0, -2.0], [1.0, 1.0]], beta=3.0)
        sim = ph.RingSimulator(model, world, ctl)
        for _ in range(120):
            sim.step()
        assert np.all(sim.scratch.eta.numpy() == 1)
        return sim.state.numpy()
    a, b = run(1), run(0)
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_a_fast_ring_is_stopped_short_of_the_wall():
    """A ring thrown at 20 m/s at a circle 0.2 m away: the step is cut (eta < 1), the ring ends
    no closer than the allowance lets it (it keeps 10 % of its distance), never inside."""
    model = ph.RingModel(RingParams())
    world = ph.RingWorld.build(model, [np.array([[0.35 + 0.2 + 0.5, 0.0, 0.5]])])
    ctl = ph.RingControls.constant(model, 1, 1, goal=(0.0, 0.0), beta=0.0, mu=0.0)
    sim = ph.RingSimulator(model, world, ctl)
    sim.state.assign(p_center=[[20.0 * model.params.mass_center, 0.0]])
    d0 = ph.min_clearance(model, world, sim.state)[0]
    sim.step()
    eta = sim.scratch.eta.numpy()[0]
    d1 = ph.min_clearance(model, world, sim.state)[0]
    assert 0 < eta < 1 and abs(sim.scratch.start_gap.numpy()[0] - d0) < 1e-6
    assert d1 >= KEEP * d0 - 1e-6 and d1 < d0
    # the momentum is cut with the displacement (the step stays symplectic Euler's, scaled)
    moved = sim.state.center.numpy()[0, 0]
    assert abs(moved - sim.state.p_center.numpy()[0, 0] * model.params.dt / model.params.mass_center) < 1e-5


def test_a_ring_inside_an_estimate_cannot_go_deeper_and_can_leave():
    """A map update can put an estimate on the ring: pushed into it the ring goes no deeper; pulled
    away from it, it leaves (it is not frozen where it stands)."""
    def depths(goal):
        model = ph.RingModel(RingParams())
        world = ph.RingWorld.build(model, [np.array([[0.6, 0.0, 0.3]])])   # overlaps the ring at rest
        ctl = ph.RingControls.constant(model, 1, 1, goal=goal, beta=50.0, alpha=0.0, mu=0.0)
        sim = ph.RingSimulator(model, world, ctl)
        out = [ph.min_clearance(model, world, sim.state)[0]]
        for _ in range(100):
            sim.step()
            out.append(ph.min_clearance(model, world, sim.state)[0])
        return np.array(out), sim.state.center.numpy()[0]

    into, _ = depths((3.0, 0.0))
    assert into[0] < 0 and np.all(np.diff(into) >= -1e-6)
    away, centre = depths((-3.0, 0.0))
    assert away[0] < 0 and away[-1] > 0.05 and centre[0] < -0.1


def test_a_ring_slides_along_a_circle_a_centimetre_away():
    """Motion along a surface is not cut where the bound allows it: a ring 1 cm below a large circle,
    moving along it at 0.3 m/s, keeps its whole step and travels as far as the plain step takes it."""
    def run(safe):
        model = ph.RingModel(RingParams(safe_step=safe), wp.float64)
        top = ph.ring_samples((0.0, 0.0), 0.0, 1.0)[:, 1].max()
        world = ph.RingWorld.build(model, [np.array([[0.0, top + 0.01 + 3.0, 3.0]])])
        ctl = ph.RingControls.constant(model, 1, 1, goal=(0.0, 0.0), beta=0.0, alpha=0.0, mu=0.0)
        sim = ph.RingSimulator(model, world, ctl)
        sim.state.assign(p_center=[[0.3 * model.params.mass_center, 0.0]])
        etas, clear = [], []
        for _ in range(20):
            sim.step()
            etas.append(sim.scratch.eta.numpy()[0])
            clear.append(ph.min_clearance(model, world, sim.state)[0])
        return np.array(etas), min(clear), sim.state.center.numpy()[0, 0]

    etas, clear, x = run(1)
    _, _, x_plain = run(0)
    assert np.all(etas == 1) and clear > 0.005 and x == x_plain > 0.05


def test_taped_rollout_differentiates_through_a_guarded_step():
    """The fraction is data for the adjoint: the tape's gradient with respect to the start momentum
    equals the finite difference of the same rollout where the fraction does not change, and is finite."""
    model = ph.RingModel(RingParams(), wp.float64)
    world = ph.RingWorld.build(model, [np.array([[1.0, 0.0, 0.5]])])
    ctl = ph.RingControls.constant(model, 1, 1, goal=(0.0, 0.0), beta=0.0, mu=0.0)
    roll = ph.RingRollout(model, world, ctl, 3, requires_grad=True)

    def final_x(px):
        roll.initial.assign(p_center=[[px, 0.0]])
        roll.run()
        return roll.states[-1].center.numpy()[0, 0], roll.scratch[0].eta.numpy()[0]

    px = 30.0
    x, eta = final_x(px)
    assert eta < 1
    roll.tape.backward(grads={roll.states[-1].center: wp.array([[1.0, 0.0]], dtype=wp.vec2d)})
    g = roll.initial.p_center.grad.numpy()[0, 0]
    h = 1e-6
    (xp, ep), (xm, em) = final_x(px + h), final_x(px - h)
    assert ep == em == eta          # the fraction is the same either side: the difference sees it fixed
    assert np.isfinite(g) and abs(g - (xp - xm) / (2 * h)) < 1e-6 * max(1.0, abs(g))


def _trap(offset=(0.0, 0.0)):
    ring = [[4.0 + 0.7 * np.cos(a), 2.0 + 0.7 * np.sin(a), 0.2] for a in np.linspace(0, 2 * np.pi, 13)[:-1]]
    return Scene("trap", [0, 0, 6, 4], [1.0 + offset[0], 2.0 + offset[1]], [4.0, 2.0], np.array(ring))


@pytest.mark.parametrize("offset", [(0.0, 0.0), (1e-6, 1e-6), (-1e-6, -1e-6)])
def test_ring_driven_into_a_closed_trap_at_the_largest_beta_never_penetrates(offset):
    """The adversarial push: the goal inside a closed ring of circles, beta held at the box's
    largest value with no adaptation and no stuck rule, for 2000 steps. Every circle is sensed and
    exactly (no noise), so neither the sensed nor the true map may be entered, on any trajectory."""
    from grlsnam.coefficients import BOX
    cfg = NavigatorConfig(t_max=2000, adapt=False, stuck_window=10_000)
    ep = navigate([_trap(offset)], cfg, meta_policy=ConstantMetaPolicy(beta=BOX["beta"][1]))[0]
    assert not ep["success"] and ep["steps"] == 2000 and ep["termination"] == "timeout"
    assert ep["sensed_penetrations"] == 0 and ep["collisions"] == 0 and ep["min_clearance"] > 0
    assert ep["sensed_overlaps"] == 0 and ep["true_contacts_unsensed"] == 0


@pytest.mark.slow   # about a minute on 2 cores; the default suite keeps the 200-world physics test above
def test_no_navigator_episode_enters_the_sensed_map_over_200_random_scenes():
    """200 random scenes of every generator (the train family), 250 steps of Algorithm 3 in two
    batches: one at the box's largest beta without adaptation (a hard push into the first gates),
    one under the severe level's sensing noise and velocity kicks (estimates move under the ring).
    Not one step enters the sensed map, whatever each episode's ending; the guard had work to do."""
    from grlsnam.coefficients import BOX
    from grlsnam.navigation.sensing import SensingNoise
    from grlsnam.world.families import family_scenes

    scenes = family_scenes("train", 200, start=5000)
    push = NavigatorConfig(t_max=250, adapt=False)
    noisy = NavigatorConfig(t_max=250, noise=SensingNoise.from_level(0.10), velocity_noise=0.10)
    eps = (navigate(scenes[:100], push, meta_policy=ConstantMetaPolicy(beta=BOX["beta"][1]), seeds=range(100))
           + navigate(scenes[100:], noisy, seeds=range(100)))
    assert sum(ep["sensed_penetrations"] for ep in eps) == 0
    assert sum(ep["guarded_steps"] for ep in eps) > 0
    for ep in eps[:100]:   # exact sensing: a true-map contact can only be with an obstacle not yet sensed
        assert ep["true_contacts_unsensed"] == ep["collisions"] and ep["sensed_overlaps"] == 0
