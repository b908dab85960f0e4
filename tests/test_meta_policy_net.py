"""The meta-policy network: constraints, permutation behaviour, masks, checkpoints, and the loss
gradient with respect to its parameters through the Warp bridge (float64 finite differences)."""

import numpy as np
import pytest
import torch
import warp as wp

from grlsnam.physics import bridge
from grlsnam import physics as ph
from grlsnam.errors import GrlsnamInputError
from grlsnam.navigation.meta_policy import Tokens
from grlsnam.learning.meta_policy_net import LearnedMetaPolicy, MetaPolicyConfig, SetEncoderMetaPolicy, load_checkpoint, save_checkpoint, tokens_to_tensors


def random_tokens(rng, n):
    return Tokens(np.column_stack([rng.normal(0, 1, (n, 2)), rng.uniform(0.1, 0.5, n), rng.uniform(0, 1, n),
                                   np.zeros(n)]), rng.normal(0, 0.3, 5), rng.normal(0, 2, 3))


def test_outputs_start_at_the_constant_policy_inside_the_adaptation_box():
    from grlsnam.navigation.adaptation import AdaptationConfig
    from grlsnam.coefficients import E2_DEFAULTS

    torch.manual_seed(0)
    net = SetEncoderMetaPolicy(MetaPolicyConfig(width=32, layers=2, heads=4))
    rng = np.random.default_rng(0)
    out = net(*tokens_to_tensors([random_tokens(rng, 5), random_tokens(rng, 2)], 8))
    assert torch.all(out["alpha"][1, 2:] == 0), "padded tokens get no alpha"
    # the initial biases decode to E.2 (lambda 1.0 sits on its bound: kept 2 % of the box inside)
    for k, tol in (("beta", 0.15), ("mu", 0.05), ("port", 0.1)):
        assert abs(float(out[k].detach().mean()) - E2_DEFAULTS[k]) < tol, k
    assert 1.0 < float(out["lam"].detach().mean()) < 1.2
    assert abs(float(out["alpha"][0, :5].detach().mean()) - E2_DEFAULTS["alpha"]) < 0.3
    # one box for the network and the adaptation: a proposal survives the adapter's projection
    c = AdaptationConfig()
    for k, box in (("beta", c.beta_box), ("lam", c.lambda_box), ("mu", c.mu_box)):
        v = out[k].detach().numpy()
        assert np.all((v > box[0]) & (v < box[1])), k
    with torch.no_grad():
        for p in net.parameters():
            p.mul_(50.0)  # saturate the heads: outputs reach the box edges, never beyond
        sat = net(*tokens_to_tensors([random_tokens(rng, 3)], 8))
    assert float(sat["beta"].max()) <= c.beta_box[1] and float(sat["beta"].min()) >= c.beta_box[0]
    assert float(sat["alpha"][0, :3].max()) <= c.alpha_box[1] and float(sat["port"].abs().max()) <= c.u_max


def test_the_best_constant_network_ignores_its_inputs_and_round_trips(tmp_path):
    """network.constant: five trainable numbers, a proposal that no token moves (a network whose
    output followed its input would fail), starting at E.2, saved and loaded like the network."""
    from grlsnam.coefficients import E2_DEFAULTS

    net = SetEncoderMetaPolicy(MetaPolicyConfig(constant=True)).double()
    assert sum(p.numel() for p in net.parameters()) == 5
    rng = np.random.default_rng(1)
    a = net(*tokens_to_tensors([random_tokens(rng, 6), random_tokens(rng, 2)], 8, torch.float64))
    b = net(*tokens_to_tensors([random_tokens(rng, 3), random_tokens(rng, 7)], 8, torch.float64))
    for k in ("beta", "lam", "mu", "port"):
        assert torch.equal(a[k], b[k]) and a[k][0] == a[k][1], k
    assert torch.all(a["alpha"][0, :6] == a["alpha"][0, 0]) and torch.all(a["alpha"][0, 6:] == 0)
    assert abs(a["beta"][0].item() - E2_DEFAULTS["beta"]) < 0.1 and abs(a["alpha"][0, 0].item() - E2_DEFAULTS["alpha"]) < 0.2
    # gradients reach the five numbers (the same optimiser trains them)
    (a["beta"].sum() + a["alpha"].sum() + a["port"].sum()).backward()
    assert torch.count_nonzero(net.constant_logits.grad) == 3   # beta, alpha, port; not lam, mu
    with torch.no_grad():
        net.constant_logits.add_(torch.tensor([0.5, -0.3, 0.2, 1.0, -0.7], dtype=torch.float64))
    path = save_checkpoint(tmp_path / "c.pt", net.float())
    back, _ = load_checkpoint(path)
    assert back.config.constant and torch.equal(back.constant_logits, net.constant_logits)
    pol = LearnedMetaPolicy(back)
    p1, p2 = pol.propose(random_tokens(rng, 4)), pol.propose(random_tokens(rng, 9))
    assert (p1.beta, p1.lam, p1.mu, p1.port) == (p2.beta, p2.lam, p2.mu, p2.port) and p1.alpha[0] == p2.alpha[8]
    with pytest.raises(GrlsnamInputError, match="network.constant"):
        MetaPolicyConfig(constant=1)


def test_best_constant_is_a_meta_policy_name_everywhere():
    """--meta-policy best-constant and a suite's "meta_policy": "best-constant" resolve to the shipped
    context-free reference; "learned" to the shipped network."""
    from grlsnam.learning.choice import load_meta_policy, meta_policy_path
    from grlsnam.learning.meta_policy_net import best_constant_checkpoint, default_checkpoint

    assert meta_policy_path("best-constant", "f") == best_constant_checkpoint()
    assert meta_policy_path("learned", "f") == default_checkpoint()
    assert load_meta_policy(meta_policy_path("best-constant", "f")).net.config.constant
    assert not load_meta_policy(meta_policy_path("learned", "f")).net.config.constant
    with pytest.raises(GrlsnamInputError, match="best-constant"):
        meta_policy_path("best-constants", "f")


def test_permuting_obstacles_permutes_alpha_only():
    torch.manual_seed(1)
    net = SetEncoderMetaPolicy(MetaPolicyConfig(width=32)).double().eval()
    rng = np.random.default_rng(1)
    tok = random_tokens(rng, 6)
    perm = rng.permutation(6)
    tok2 = Tokens(tok.obstacles[perm], tok.robot, tok.goal)
    a = net(*tokens_to_tensors([tok], 8, torch.float64))
    b = net(*tokens_to_tensors([tok2], 8, torch.float64))
    assert torch.allclose(a["alpha"][0, :6][perm], b["alpha"][0, :6], atol=1e-12)
    for k in ("beta", "lam", "mu", "port"):
        assert torch.allclose(a[k], b[k], atol=1e-12)
    # padding more slots changes nothing either
    c = net(*tokens_to_tensors([tok], 12, torch.float64))
    assert torch.allclose(a["beta"], c["beta"], atol=1e-12) and torch.allclose(a["alpha"][0, :6], c["alpha"][0, :6], atol=1e-12)


def _turned(tok: Tokens, angle: float, mirror: bool) -> Tokens:
    """The same scene rotated by ``angle`` (and mirrored about the world x axis first): every planar
    vector of the tokens turned, the rest kept."""
    c, s = np.cos(angle), np.sin(angle)
    m = np.array([[1.0, 0.0], [0.0, -1.0 if mirror else 1.0]])
    R = np.array([[c, -s], [s, c]]) @ m
    ob = tok.obstacles.copy()
    ob[:, :2] = ob[:, :2] @ R.T
    robot, goal = tok.robot.copy(), tok.goal.copy()
    robot[:2], goal[:2] = R @ robot[:2], R @ goal[:2]
    return Tokens(ob, robot, goal)


@pytest.mark.parametrize("frame", ["goal", "world"])
def test_the_goal_frame_network_proposes_the_same_for_a_turned_or_mirrored_scene(frame):
    """frame="goal": rotating or mirroring the whole scene changes no output (the physics does not
    care either). The world-frame network, which reads the vectors as given, must change, or the
    test could not tell the two apart."""
    torch.manual_seed(3)
    net = SetEncoderMetaPolicy(MetaPolicyConfig(width=32, frame=frame)).double().eval()
    with torch.no_grad():   # heads far from their small initial weights, so outputs vary with the input
        for h in (net.head_robot, net.head_alpha, net.head_port):
            h.weight.mul_(30.0)
    rng = np.random.default_rng(4)
    tok = random_tokens(rng, 6)
    base = {k: v.detach() for k, v in net(*tokens_to_tensors([tok], 8, torch.float64)).items()}
    worst = 0.0
    for angle, mirror in ((0.7, False), (2.9, True), (-1.3, True), (0.0, True)):
        out = {k: v.detach() for k, v in net(*tokens_to_tensors([_turned(tok, angle, mirror)], 8, torch.float64)).items()}
        worst = max(worst, *(float((out[k] - base[k]).abs().max()) for k in ("beta", "lam", "mu", "port", "alpha")))
    if frame == "goal":
        assert worst < 1e-10
    else:
        assert worst > 1e-3
    # a goal on the centre has no direction: the world frame's x is taken, outputs stay finite
    at_goal = Tokens(tok.obstacles, tok.robot, np.zeros(3))
    assert all(torch.isfinite(v).all() for v in net(*tokens_to_tensors([at_goal], 8, torch.float64)).values())
    with pytest.raises(GrlsnamInputError, match="network.frame"):
        MetaPolicyConfig(frame="robot")


def test_learned_policy_implements_the_interface():
    net = SetEncoderMetaPolicy(MetaPolicyConfig(width=16, max_obstacles=4))
    pol = LearnedMetaPolicy(net)
    prop = pol.propose(random_tokens(np.random.default_rng(2), 6))
    assert len(prop.alpha) == 6 and prop.beta >= 0 and np.all(prop.alpha >= 0)


def test_checkpoint_roundtrip_and_refusals(tmp_path):
    net = SetEncoderMetaPolicy(MetaPolicyConfig(width=16))
    p = save_checkpoint(tmp_path / "m.pt", net, {"seed": 3})
    net2, extra = load_checkpoint(p)
    assert extra == {"seed": 3}
    for (k, v), (k2, v2) in zip(net.state_dict().items(), net2.state_dict().items()):
        assert k == k2 and torch.equal(v, v2)
    with pytest.raises(GrlsnamInputError, match="checkpoint.config"):
        load_checkpoint(p, MetaPolicyConfig(width=32))
    other = torch.load(p, weights_only=True)
    other["config"]["width"] = 32        # another architecture than the weights
    torch.save(other, tmp_path / "arch.pt")
    with pytest.raises(GrlsnamInputError, match="checkpoint.state_dict"):
        load_checkpoint(tmp_path / "arch.pt")
    other = torch.load(p, weights_only=True)
    other["config"]["colour"] = "red"
    torch.save(other, tmp_path / "key.pt")
    with pytest.raises(GrlsnamInputError, match="checkpoint.config"):
        load_checkpoint(tmp_path / "key.pt")
    other = torch.load(p, weights_only=True)
    next(iter(other["state_dict"].values())).fill_(float("nan"))
    torch.save(other, tmp_path / "nan.pt")
    with pytest.raises(GrlsnamInputError, match="non-finite"):
        load_checkpoint(tmp_path / "nan.pt")
    bad = torch.load(p, weights_only=True)
    bad["version"] = "0.0.0"
    torch.save(bad, tmp_path / "old.pt")
    with pytest.raises(GrlsnamInputError, match="checkpoint.version"):
        load_checkpoint(tmp_path / "old.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(GrlsnamInputError, match="checkpoint"):
        load_checkpoint(tmp_path / "junk.pt")


def test_loss_gradient_wrt_network_parameters_through_the_bridge():
    """eq. 48-style tracking loss of a Warp rollout whose weights come from a tiny network:
    autograd (network) x tape (physics) against central finite differences in float64."""
    torch.manual_seed(0)
    net = SetEncoderMetaPolicy(MetaPolicyConfig(width=8, layers=1, heads=2, max_obstacles=2)).double()
    model = ph.RingModel(ph.RingParams(), wp.float64)
    circles = [np.array([[0.7, 0.1, 0.3], [-0.4, 0.6, 0.2]])]
    world = ph.RingWorld.build(model, circles)
    engine = bridge.RolloutEngine(model, world, goal=(1.5, 0.3), horizon=3)
    tok = Tokens(np.column_stack([circles[0][:, :2], circles[0][:, 2], [0.05, 0.1], [0.0, 0.0]]),
                 np.array([0.0, 0.0, 1.0, 0.0, 0.0]), np.array([1.5, 0.3, 1.53]))
    inputs = tokens_to_tensors([tok], 2, torch.float64)
    z = lambda *s: torch.zeros(*s, dtype=torch.float64)
    init = dict(center=z(1, 2), theta=z(1), scale=torch.ones(1, dtype=torch.float64), psi=z(1, 20, 2),
                p_center=torch.tensor([[0.2, 0.0]], dtype=torch.float64), p_theta=z(1), p_scale=z(1), p_psi=z(1, 20, 2))
    q_ref = torch.tensor([0.2, 0.05], dtype=torch.float64)

    def loss_fn():
        out = net(*inputs)
        ctrl = dict(beta=out["beta"], lam=out["lam"], alpha=out["alpha"], mu=out["mu"],
                    port=torch.stack([out["port"], torch.zeros_like(out["port"])], -1))
        traj = bridge.warp_rollout(engine, init, ctrl)
        return ((traj["center"][1:] - q_ref) ** 2).sum() + 0.1 * (traj["p_center"][-1] ** 2).sum() \
            + 0.01 * ((out["mu"] - 0.2) ** 2).sum()

    params = [p for p in net.parameters() if p.requires_grad]
    loss = loss_fn()
    grads = torch.autograd.grad(loss, params)
    g_ad = torch.cat([g.reshape(-1) for g in grads])
    rng = np.random.default_rng(0)
    flat = [(i, j) for i, p in enumerate(params) for j in range(p.numel())]
    pick = [flat[k] for k in rng.choice(len(flat), 40, replace=False)]
    eps = 1e-6
    fd, ad = [], []
    offsets = np.cumsum([0] + [p.numel() for p in params])
    with torch.no_grad():
        for i, j in pick:
            p = params[i].view(-1)
            old = p[j].item()
            p[j] = old + eps
            up = loss_fn().item()
            p[j] = old - eps
            down = loss_fn().item()
            p[j] = old
            fd.append((up - down) / (2 * eps))
            ad.append(g_ad[offsets[i] + j].item())
    fd, ad = np.array(fd), np.array(ad)
    assert np.linalg.norm(fd) > 1e-6
    assert np.linalg.norm(ad - fd) / np.linalg.norm(fd) < 1e-5


def test_navigate_cli_accepts_a_checkpoint(tmp_path):
    import json
    import subprocess
    import sys

    p = save_checkpoint(tmp_path / "m.pt", SetEncoderMetaPolicy(MetaPolicyConfig(width=16)))
    r = subprocess.run([sys.executable, "-m", "grlsnam", "navigate", "--generator", "gates", "--seed", "100004",
                        "--meta-policy", str(p), "--t-max", "60", "--quiet", "--out", str(tmp_path / "nav")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "nav" / "episode.json").read_text())["meta_policy"] == "m"
    bad = subprocess.run([sys.executable, "-m", "grlsnam", "navigate", "--generator", "gates", "--seed", "1",
                          "--meta-policy", str(tmp_path / "none.pt"), "--out", str(tmp_path / "x")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--meta-policy" in bad.stderr


class _Recording:
    """A meta-policy that answers like ``inner`` and keeps every token set it was asked about."""

    def __init__(self, inner):
        self.inner, self.name, self.asked = inner, "recording", []

    def propose(self, tokens):
        self.asked.append(tokens)
        return self.inner.propose(tokens)


def test_shipped_learned_policy_depends_on_its_context_where_the_best_constant_cannot():
    """On the tokens the navigator really asks about (held-out train scenes, with and without
    noise), the shipped network's u_f, beta and alpha spread by more than a stated amount (about half
    of what docs/training.md measures): the best-constant reference (and any near-constant network)
    has none. No head but lambda's sits within 1 % of a bound on more than 5 % of its outputs (a
    collapsed head sits there); lambda sits on the box's lower bound, E.2's value, as the teacher's
    does on most windows (docs/training.md). What the network does not do is tested nowhere: its
    alpha barely moves with an obstacle's distance and its mu barely with sigma
    (``python -m training.context_probe`` measures both)."""
    from grlsnam.coefficients import near_bound
    from grlsnam.world.families import family_scenes
    from grlsnam.learning.meta_policy_net import default_checkpoint
    from grlsnam.navigation.navigator import NavigatorConfig, navigate
    from grlsnam.navigation.sensing import SensingNoise

    net, extra = load_checkpoint(default_checkpoint())
    assert default_checkpoint().stat().st_size < 5_000_000 and extra["step"] >= 100 and not net.config.constant
    rec = _Recording(LearnedMetaPolicy(net))
    scenes = family_scenes("train", 2, start=1000)
    for sigma in (0.0, 0.1):
        navigate(scenes, NavigatorConfig(t_max=200, noise=SensingNoise.from_level(sigma), velocity_noise=sigma), rec)
    assert len(rec.asked) >= 10
    with torch.no_grad():
        inputs = tokens_to_tensors(rec.asked, net.config.max_obstacles)
        out = {k: v.numpy() for k, v in net(*inputs).items()}
    assert np.std(out["port"]) > 0.04 and np.ptp(out["port"]) > 0.18, np.std(out["port"])
    assert np.std(out["beta"]) > 0.015, np.std(out["beta"])
    mask = inputs[1].numpy()
    assert np.ptp(out["alpha"][mask]) > 0.4, np.ptp(out["alpha"][mask])
    vals = {k: out[k] for k in ("beta", "mu", "port")} | {"alpha": out["alpha"][mask]}
    for k, v in vals.items():
        assert near_bound(k, v).mean() < 0.05, (k, float(np.mean(v)))
