"""The online adaptation's safeguards (grlsnam/navigation/adaptation.py): the arrival taper of the targets, the
prior's sign kept by the secant entries, the box-aware least squares and the port secant's causal
pairing (eq. 85)."""

import numpy as np
import pytest

from grlsnam.navigation.adaptation import PRIOR_ALPHA, PRIOR_BASE, AdaptationConfig, SecantAdapter, arrival_taper
from grlsnam.navigation.navigator import navigate
from grlsnam.world.scene import scene_from_dict


def _step(ad, clr, dist, speed, beta, lam, mu, ids=(), vals=(), port=None):
    one = lambda v: np.array([v], dtype=float)
    return ad.step(np.array([True]), one(clr), one(dist), one(speed), one(beta), one(lam), one(mu),
                   [list(ids)], [list(vals)], port=None if port is None else one(port))


def test_targets_taper_on_arrival():
    """Far from the goal a slow robot is asked for v_min and eps_prog; 3 cm from it, for a tenth
    (a constant v_min would ask it to drive through its goal)."""
    c = AdaptationConfig()
    ad = SecantAdapter(2, c)
    dy = ad.targets(np.array([0.5, 0.5]), np.array([3.0, 0.03]), np.array([0.0, 0.0]))
    assert dy[0, 2] == pytest.approx(-c.v_min) and dy[1, 2] == pytest.approx(-c.v_min * 0.03 / c.arrive_distance)
    assert dy[0, 1] == 0.0   # first step: no previous distance, no shortfall
    ad.prev_dist = np.array([3.0, 0.03])          # no progress since the last step
    dy = ad.targets(np.array([0.5, 0.5]), np.array([3.0, 0.03]), np.array([0.0, 0.0]))
    assert dy[0, 1] == pytest.approx(-c.eps_prog) and dy[1, 1] == pytest.approx(-c.eps_prog * 0.1)
    assert np.array_equal(arrival_taper(np.array([0.0, 0.15, 0.3, 9.0]), 0.3), [0.0, 0.5, 1.0, 1.0])


@pytest.mark.parametrize("floor", [0.1, 0.0])
def test_secant_entries_keep_the_prior_sign(floor):
    """A coincidence (beta rising while the ring slows down on its own) would teach the secant that
    more beta means slower; with the sign floor the speed row's beta entry stays negative (more
    beta, faster) at floor x its prior; without it (floor 0) the same data turn it round."""
    ad = SecantAdapter(1, AdaptationConfig(sign_floor=floor))
    beta, speed = 2.0, 0.5
    for _ in range(60):
        beta, lam, mu, *_ = _step(ad, 0.5, 3.0, speed, beta, 1.0, 0.1)
        beta = float(beta[0]) + 0.02
        speed -= 0.01
    entry = ad.J_base[0, 2, 0]
    if floor > 0:
        assert entry == pytest.approx(floor * PRIOR_BASE[2, 0])
        assert np.all(np.sign(ad.J_base[0])[PRIOR_BASE != 0] == np.sign(PRIOR_BASE)[PRIOR_BASE != 0])
    else:
        assert entry > 0


def test_a_weight_at_its_bound_hands_its_step_to_the_others():
    """alpha at its lower bound cannot go lower: the least squares drops it and solves again over
    beta, lambda and mu, exactly the reduced system's answer (eq. 79 on the free columns), not the
    full system's answer clipped (where alpha's share of the step is lost)."""
    c = AdaptationConfig()
    lo = c.alpha_box[0]
    out = _step(SecantAdapter(1, c), 0.6, 3.0, 0.0, 2.0, 2.0, 0.5, ids=[3], vals=[lo])
    assert out[3][0, 0] == lo
    dy = out[6][0]
    kappa = np.array([c.kappa_beta, c.kappa_lambda, c.kappa_mu])
    base = np.array([2.0, 2.0, 0.5])

    def solve(J):
        return np.linalg.solve(J.T @ J + c.lambda_zeta * np.eye(J.shape[1]), J.T @ dy)

    reduced = base + kappa * solve(PRIOR_BASE)                    # columns beta, lambda, mu
    np.testing.assert_allclose([out[0][0], out[1][0], out[2][0]], reduced, rtol=1e-12)
    full = solve(np.column_stack([PRIOR_BASE[:, :2], PRIOR_ALPHA, PRIOR_BASE[:, 2]]))  # beta, lambda, alpha, mu
    assert full[2] < 0, "the demand pushes alpha below its bound"
    clipped = base + kappa * full[[0, 1, 3]]
    assert np.abs(reduced - clipped).max() > 1e-3


def test_port_secant_pairs_each_change_with_the_port_that_caused_it():
    """A plant whose speed answers the applied port with gain g (speed = 0.3 + g u): the port
    secant pairs each dy with the change of the applied port that produced it, so P's speed
    entry converges to -g and the other rows to 0. Pairing dy with the *next* port change
    (one step late, the old code) does not find g."""
    g = 0.5
    rng = np.random.default_rng(3)
    ad = SecantAdapter(1, AdaptationConfig(rho_port=0.8))
    applied = rng.uniform(-1, 1, 150)
    for u in applied:
        _step(ad, 0.5, 3.0, 0.3 + g * u, 2.0, 1.0, 0.1, port=u)
    np.testing.assert_allclose(ad.P[0, :, 0], [0.0, 0.0, -g], atol=1e-6)


def _goal_beside_an_obstacle(gap: float, radius: float):
    return scene_from_dict({
        "format": "grlsnam-scene/1", "name": f"goal-{gap}-from-r{radius}", "bounds": [-1, -3, 7, 3],
        "start": [0, 0], "goal": [4, 0], "robot": {"rest_radius": 0.35},
        "obstacles": [{"center": [4.15, gap + radius], "radius": radius}]})


@pytest.mark.parametrize("gap,radius", [(0.30, 0.5), (0.25, 0.8), (0.28, 0.35)])
def test_a_goal_next_to_an_obstacle_is_reached(gap, radius):
    """Goals 0.25-0.30 m from an obstacle's surface (the smallest ring fits with 5-10 cm to spare):
    the barrier used to hold the ring 6-15 cm off the goal until "stuck" (the margin asked for
    there could not be given, and beta fell as the ring slowed down on arrival). Which of several
    starts a millimetre apart arrive is chaotic; most must (8 of 8 did for each goal)."""
    from tests.episodes import check_navigator_episode, jittered

    scenes = jittered(_goal_beside_an_obstacle(gap, radius), 4)
    eps = navigate(scenes)
    for scene, ep in zip(scenes, eps):
        check_navigator_episode(ep, scene)
    assert sum(ep["success"] for ep in eps) >= 3, [ep["termination"] for ep in eps]


def test_boxes_rise_with_the_sensing_noise():
    """Under sensing noise the mu and alpha boxes move linearly from the noise-free box (sigma 0:
    the config itself, so a noise-free run is untouched) to noise_*_box at noise_full and beyond;
    the navigator runs with them (its record and its log's mu and alpha stay inside them) and
    noise_boxes off keeps the noise-free box."""
    from grlsnam.coefficients import BOX
    from grlsnam.errors import GrlsnamInputError
    from grlsnam.navigation.navigator import NavigatorConfig
    from grlsnam.navigation.sensing import SensingNoise
    from grlsnam.world.families import family_scenes

    c = AdaptationConfig()
    assert c.under_noise(0.0) is c and c.mu_box == BOX["mu"] and c.alpha_box == BOX["alpha"]
    half = c.under_noise(c.noise_full / 2)
    assert half.mu_box == pytest.approx((1.0, 2.0)) and half.alpha_box == pytest.approx((2.0, 20.0))
    assert c.under_noise(3 * c.noise_full).mu_box == c.noise_mu_box == (2.0, 3.0)
    assert c.under_noise(c.noise_full).alpha_box == c.noise_alpha_box == (3.5, 20.0)
    off = AdaptationConfig(noise_boxes=False)
    assert off.under_noise(0.1) is off
    scene = family_scenes("train", 1, start=2000)
    for sigma, adaptation, mu_box, alpha_lo in [(0.0, c, [0.0, 1.0], 0.5), (0.1, c, [2.0, 3.0], 3.5),
                                                 (0.1, off, [0.0, 1.0], 0.5)]:
        cfg = NavigatorConfig(noise=SensingNoise.from_level(sigma), adaptation=adaptation, t_max=60)
        ep = navigate(scene, cfg, seeds=[0])[0]
        assert ep["config"]["mu_box"] == mu_box and ep["config"]["alpha_box"][0] == alpha_lo
        mu = np.array(ep["log"]["mu"])
        assert mu.min() >= mu_box[0] - 1e-9 and mu.max() <= mu_box[1] + 1e-9
        alpha = np.array(ep["log"]["alpha_mean"], dtype=float)
        assert np.all(alpha[np.isfinite(alpha)] >= alpha_lo - 1e-9)
    with pytest.raises(GrlsnamInputError, match="adaptation.noise_mu_box"):
        AdaptationConfig(noise_mu_box=(3.0, 2.0))
    with pytest.raises(GrlsnamInputError, match="adaptation.noise_full"):
        AdaptationConfig(noise_full=0.0)
    for bad, name in [({"mu_box": 1}, "adaptation.mu_box"), ({"noise_full": "a"}, "adaptation.noise_full"),
                      ({"noise_boxes": "no"}, "adaptation.noise_boxes")]:
        with pytest.raises(GrlsnamInputError, match=name):
            AdaptationConfig(**bad)


def test_a_suite_entry_switches_the_noise_rules():
    """``"navigator": {"noise_boxes": false, "tentative_plans": false}`` in a suite entry reaches the
    navigator's adaptation and stage configs (the other settings kept), and a field given beside
    the switches wins over a switch of the same name."""
    from grlsnam.methods.navigator import GrlsnamMethod, navigator_config
    from grlsnam.navigation.stages import StageConfig

    assert {"noise_boxes", "tentative_plans"} <= GrlsnamMethod.switches
    cfg = navigator_config({"noise_boxes": False, "tentative_plans": False, "adapt": False}, t_max=9,
                           stage=StageConfig(margin=0.05))
    assert not cfg.adaptation.noise_boxes and not cfg.stage.tentative_plans and not cfg.adapt
    assert cfg.stage.margin == 0.05 and cfg.t_max == 9 and cfg.adaptation.mu_box == AdaptationConfig().mu_box
    plain = navigator_config({})
    assert plain.adaptation.noise_boxes and plain.stage.tentative_plans
    assert navigator_config({"through_contact": False}, through_contact=True).through_contact
