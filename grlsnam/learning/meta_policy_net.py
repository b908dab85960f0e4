"""The learned meta-policy g_xi (paper §3.2, E.8): a permutation-invariant set encoder over tokens.

Tokens (``grlsnam.navigation.meta_policy.build_tokens``): one per wall or obstacle (dx, dy, radius, surface
distance, type), one robot token (vx, vy, scale, shape RMS, sensing noise), one goal token (dx, dy,
distance), each embedded to width d and typed. A transformer encoder (self-attention, no
positional encoding, key-padding masks for absent obstacles) mixes them; heads read
  beta, lambda, mu  from the robot token,
  alpha_i           from each obstacle token,
  u_f               from the goal token,
each squashed by a sigmoid into the adaptation's box (``grlsnam.coefficients.BOX``; alpha in log
space), so no proposal is clipped by the adaptation and none can sit beyond a bound.
Permuting the obstacle tokens permutes the alpha_i and changes nothing else (no positions, and
attention is permutation-equivariant). The authors used 2 layers, 4 heads, width 64.

``frame="goal"`` (the default, issue 27) reads every planar vector of the tokens (obstacle offsets,
velocity, goal offset) in the goal's frame, x along x_g - c_t, and averages the heads' unconstrained
outputs over the token set and its mirror image about that axis (:func:`goal_frame`): the proposal
is then the same for a scene and any rotation or reflection of it, as the physics is, so the
network need not learn that from a few thousand windows. ``frame="world"`` is the earlier network,
which reads the world-frame vectors as they are.

With ``constant=True`` the same class is the *best-constant* reference (issue 27): five learned
numbers (the heads' unconstrained outputs, one alpha for every obstacle) and no encoder, so its
proposal ignores the tokens. Trained by the same optimiser on the same windows and objective as the
network (``training/configs/best_constant.json``), it is what a context-dependent g_xi must beat.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from .. import __version__
from ..errors import GrlsnamInputError, is_int, is_number
from ..coefficients import E2_DEFAULTS, from_unconstrained, to_unconstrained
from ..navigation.meta_policy import GOAL_FEATURES, OBSTACLE_FEATURES, ROBOT_FEATURES, MetaPolicy, Proposal, Tokens

CHECKPOINT_FORMAT = "grlsnam-meta-policy/3"   # /3: the config's ``frame``
FRAMES = ("goal", "world")
INIT_MARGIN = 0.02      # initial outputs sit at least this fraction of the box inside a bound


@dataclass(frozen=True)
class MetaPolicyConfig:
    width: int = 64
    layers: int = 2
    heads: int = 4
    max_obstacles: int = 16
    dropout: float = 0.0
    constant: bool = False   # the best-constant reference: outputs that ignore the tokens
    frame: str = "goal"      # "goal": tokens read in the goal's frame, mirror-averaged; "world": as given

    def __post_init__(self):
        for name, top in (("width", 1024), ("layers", 16), ("heads", 64), ("max_obstacles", 256)):
            v = getattr(self, name)
            if not is_int(v) or not 1 <= v <= top:
                raise GrlsnamInputError(f"network.{name}", v, f"must be an integer in [1, {top}]")
        if self.width % self.heads:
            raise GrlsnamInputError("network.heads", self.heads, f"must divide width {self.width}")
        if not is_number(self.dropout) or not 0 <= self.dropout < 1:
            raise GrlsnamInputError("network.dropout", self.dropout, "must be in [0, 1)")
        if not isinstance(self.constant, bool):
            raise GrlsnamInputError("network.constant", self.constant, "must be true or false")
        if self.frame not in FRAMES:
            raise GrlsnamInputError("network.frame", self.frame, f"must be one of {', '.join(FRAMES)}")


CONSTANT_ORDER = ("beta", "lam", "mu", "alpha", "port")   # the constant reference's five numbers


def _rotate(xy: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    """(..., 2) vectors in the frame whose x axis is (cos, sin); cos, sin broadcast over the leading dims."""
    x, y = xy[..., 0], xy[..., 1]
    return torch.stack([cos * x + sin * y, cos * y - sin * x], dim=-1)


def goal_frame(obstacles: torch.Tensor, robot: torch.Tensor, goal: torch.Tensor):
    """The token tensors with their planar vectors (obstacle dx, dy; velocity; goal offset) in the
    goal's frame, x along the goal offset (the world frame's x where the goal offset is 0), and the
    same set mirrored about that axis: two (obstacles, robot, goal) triples."""
    g = goal[:, :2]
    norm = torch.linalg.vector_norm(g, dim=-1)
    safe = torch.where(norm > 1e-12, norm, torch.ones_like(norm))
    cos = torch.where(norm > 1e-12, g[:, 0] / safe, torch.ones_like(norm))
    sin = torch.where(norm > 1e-12, g[:, 1] / safe, torch.zeros_like(norm))
    ob = torch.cat([_rotate(obstacles[..., :2], cos[:, None], sin[:, None]), obstacles[..., 2:]], dim=-1)
    rb = torch.cat([_rotate(robot[:, :2], cos, sin), robot[:, 2:]], dim=-1)
    gl = torch.cat([_rotate(goal[:, :2], cos, sin), goal[:, 2:]], dim=-1)
    flip = torch.tensor([1.0, -1.0], dtype=obstacles.dtype, device=obstacles.device)

    def mirror(t):
        return torch.cat([t[..., :2] * flip, t[..., 2:]], dim=-1)
    return (ob, rb, gl), (mirror(ob), mirror(rb), mirror(gl))


class SetEncoderMetaPolicy(nn.Module):
    def __init__(self, config: MetaPolicyConfig = MetaPolicyConfig()):
        super().__init__()
        self.config = config
        # start near the constant policy of E.2
        init = {k: float(to_unconstrained(k, E2_DEFAULTS[k], INIT_MARGIN)) for k in E2_DEFAULTS}
        if config.constant:
            self.constant_logits = nn.Parameter(torch.tensor([init[k] for k in CONSTANT_ORDER]))
            return
        d = config.width
        self.embed_obstacle = nn.Linear(OBSTACLE_FEATURES, d)
        self.embed_robot = nn.Linear(ROBOT_FEATURES, d)
        self.embed_goal = nn.Linear(GOAL_FEATURES, d)
        self.type_embedding = nn.Parameter(torch.zeros(3, d))
        layer = nn.TransformerEncoderLayer(d, config.heads, dim_feedforward=2 * d, dropout=config.dropout,
                                           batch_first=True)
        self.encoder = nn.TransformerEncoder(layer, config.layers, enable_nested_tensor=False)
        self.head_robot = nn.Linear(d, 3)     # beta, lambda, mu
        self.head_alpha = nn.Linear(d, 1)
        self.head_port = nn.Linear(d, 1)
        with torch.no_grad():
            self.head_robot.bias.copy_(torch.tensor([init["beta"], init["lam"], init["mu"]]))
            self.head_alpha.bias.fill_(init["alpha"])
            self.head_port.bias.fill_(init["port"])
            for h in (self.head_robot, self.head_alpha, self.head_port):
                h.weight.mul_(0.1)

    def forward(self, obstacles: torch.Tensor, mask: torch.Tensor, robot: torch.Tensor, goal: torch.Tensor) -> dict:
        """obstacles (B, N, 5), mask (B, N) True where a token exists, robot (B, 5), goal (B, 3)."""
        if self.config.constant:
            z = dict(zip(CONSTANT_ORDER, self.constant_logits))
            B = robot.shape[0]
            out = {k: from_unconstrained(k, z[k]).expand(B) for k in ("beta", "lam", "mu", "port")}
            out["alpha"] = from_unconstrained("alpha", z["alpha"]) * mask.to(self.constant_logits.dtype)
            return out
        if self.config.frame == "goal":
            views = goal_frame(obstacles, robot, goal)
            r, a, u = (sum(parts) / 2 for parts in zip(*(self._logits(*v, mask) for v in views)))
        else:
            r, a, u = self._logits(obstacles, robot, goal, mask)
        return {"beta": from_unconstrained("beta", r[:, 0]), "lam": from_unconstrained("lam", r[:, 1]),
                "mu": from_unconstrained("mu", r[:, 2]), "alpha": from_unconstrained("alpha", a) * mask,
                "port": from_unconstrained("port", u)}

    def _logits(self, obstacles, robot, goal, mask):
        """The heads' unconstrained outputs: (B, 3) beta, lambda, mu; (B, N) alpha_i; (B,) u_f."""
        ob = self.embed_obstacle(obstacles) + self.type_embedding[0]
        rb = (self.embed_robot(robot) + self.type_embedding[1])[:, None]
        gl = (self.embed_goal(goal) + self.type_embedding[2])[:, None]
        x = torch.cat([rb, gl, ob], dim=1)
        pad = torch.cat([torch.zeros_like(mask[:, :2]), ~mask], dim=1)
        h = self.encoder(x, src_key_padding_mask=pad)
        return self.head_robot(h[:, 0]), self.head_alpha(h[:, 2:]).squeeze(-1), self.head_port(h[:, 1]).squeeze(-1)


def tokens_to_tensors(tokens: list[Tokens], max_obstacles: int, dtype=torch.float32):
    """Pad a batch of :class:`Tokens` (nearest obstacles first, at most ``max_obstacles``)."""
    B = len(tokens)
    ob = torch.zeros(B, max_obstacles, OBSTACLE_FEATURES, dtype=dtype)
    mask = torch.zeros(B, max_obstacles, dtype=torch.bool)
    for b, t in enumerate(tokens):
        o = np.asarray(t.obstacles, dtype=np.float64).reshape(-1, OBSTACLE_FEATURES)[:max_obstacles]
        ob[b, : len(o)] = torch.as_tensor(o, dtype=dtype)
        mask[b, : len(o)] = True
    robot = torch.as_tensor(np.stack([t.robot for t in tokens]), dtype=dtype)
    goal = torch.as_tensor(np.stack([t.goal for t in tokens]), dtype=dtype)
    return ob, mask, robot, goal


class LearnedMetaPolicy(MetaPolicy):
    """The navigator's :class:`MetaPolicy` interface around a trained network."""

    def __init__(self, net: SetEncoderMetaPolicy, name: str = "learned"):
        self.net = net.eval()
        self.name = name

    def propose(self, tokens: Tokens) -> Proposal:
        n = len(tokens.obstacles)
        cap = self.net.config.max_obstacles
        with torch.no_grad():
            out = self.net(*tokens_to_tensors([tokens], cap))
        alpha = out["alpha"][0, : min(n, cap)].numpy().astype(np.float64)
        if n > cap:  # tokens beyond the cap (the farthest circles) get E.2's alpha
            alpha = np.concatenate([alpha, np.full(n - cap, E2_DEFAULTS["alpha"])])
        return Proposal(float(out["beta"][0]), float(out["lam"][0]), alpha, float(out["mu"][0]), float(out["port"][0]))


def default_checkpoint() -> Path:
    """The shipped checkpoint (``grlsnam/checkpoints/meta_policy_default.pt``)."""
    return Path(__file__).resolve().parent.parent / "checkpoints" / "meta_policy_default.pt"


def best_constant_checkpoint() -> Path:
    """The shipped best-constant reference (``grlsnam/checkpoints/meta_policy_best_constant.pt``),
    trained by ``training/configs/best_constant.json``."""
    return default_checkpoint().with_name("meta_policy_best_constant.pt")


def save_checkpoint(path, net: SetEncoderMetaPolicy, extra: dict | None = None) -> Path:
    """Atomic ``torch.save`` of the state dict with its config, format and package version."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"format": CHECKPOINT_FORMAT, "version": __version__, "config": asdict(net.config),
               "state_dict": net.state_dict(), "extra": extra or {}}
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(path, expect_config: MetaPolicyConfig | None = None) -> tuple[SetEncoderMetaPolicy, dict]:
    """Load with ``weights_only=True``; refuse another format, version or (if given) config."""
    path = Path(path)
    if not path.exists():
        raise GrlsnamInputError("checkpoint", str(path), "file not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling problem is bad input
        raise GrlsnamInputError("checkpoint", str(path), f"cannot load ({type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise GrlsnamInputError("checkpoint.format", payload.get("format") if isinstance(payload, dict) else None,
                                f"expected {CHECKPOINT_FORMAT!r}")
    if payload.get("version") != __version__:
        raise GrlsnamInputError("checkpoint.version", payload.get("version"), f"this is grlsnam {__version__}")
    raw = payload.get("config")
    if not isinstance(raw, dict) or set(raw) - set(MetaPolicyConfig.__dataclass_fields__):
        raise GrlsnamInputError("checkpoint.config", raw, "missing or with unknown keys")
    cfg = MetaPolicyConfig(**raw)
    if expect_config is not None and cfg != expect_config:
        raise GrlsnamInputError("checkpoint.config", raw, f"expected {asdict(expect_config)}")
    net = SetEncoderMetaPolicy(cfg)
    state = payload.get("state_dict")
    if not isinstance(state, dict):
        raise GrlsnamInputError("checkpoint.state_dict", type(state).__name__, "missing")
    try:
        net.load_state_dict(state)
    except (RuntimeError, TypeError) as exc:
        raise GrlsnamInputError("checkpoint.state_dict", str(path), f"does not fit the config ({str(exc).splitlines()[0]})") from None
    if not all(torch.isfinite(p).all() for p in net.parameters()):
        raise GrlsnamInputError("checkpoint.state_dict", str(path), "has non-finite weights")
    return net, payload.get("extra", {})
