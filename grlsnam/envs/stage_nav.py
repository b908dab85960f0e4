"""``grlsnam/StageNav-v0``: one StageNav episode as a Gymnasium environment (a batch of one of
:class:`~grlsnam.envs.core.StageNavCore`).

Observation: a flat ``Box`` (``grlsnam.envs.observation``, its index table
``observation_layout``); action: a ``Box`` in [-1, 1]^k (k = 2 for ``kin`` and ``dyn``, 5 for
``coeff``). When an episode ends, ``info["episode_record"]`` holds its record,
``info["termination"]`` its reason and ``info["is_success"]`` the record's ``success`` (what SB3's
``EvalCallback`` and ``Monitor`` read). ``render_mode="rgb_array"``: ``render()`` draws the current
state (matplotlib, Agg) as an (H, W, 3) uint8 image.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..errors import GrlsnamInputError
from ..robot import RingParams
from .core import EnvConfig, ScenePool, StageNavCore
from .observation import OBS_CLIP


def make_spaces(core: StageNavCore):
    obs = spaces.Box(-OBS_CLIP, OBS_CLIP, shape=(core.obs_dim,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(core.action_dim,), dtype=np.float32)
    return obs, act


def as_pool(scenes) -> ScenePool:
    """A ScenePool; a list of scenes, each a :class:`~grlsnam.world.scene.Scene` or the path (str or
    Path) of a JSON scene file (one alone is a list of one); or None (train scenes 0-499)."""
    if isinstance(scenes, ScenePool):
        return scenes
    if scenes is None:
        return ScenePool.family_range("train", 0, 500)
    return ScenePool(scenes)


RENDER_MODES = ("rgb_array",)
RENDER_SIZE = (480, 360)   # pixels (width, height) of a rendered frame, the same for every scene


class StageNavEnv(gym.Env):
    # render_fps: one frame per decision (action_repeat x tau = 5 x 0.03 s by default; each
    # environment's own in its instance metadata)
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 1.0 / (EnvConfig.action_repeat * RingParams().dt)}

    def __init__(self, scenes=None, control: str | None = None, config: EnvConfig | None = None,
                 method: str | None = None, render_mode: str | None = None):
        super().__init__()
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise GrlsnamInputError("render_mode", render_mode, f"unknown render mode; choose from {list(RENDER_MODES)} "
                                                                "or None")
        if config is not None and control is not None and control != config.control:
            raise GrlsnamInputError("control", control, f"disagrees with the config's control {config.control!r}")
        cfg = config if config is not None else EnvConfig(control=control or "kin")
        self.pool = as_pool(scenes)
        self.core = StageNavCore(self.pool, cfg, batch=1, method=method)
        self.observation_space, self.action_space = make_spaces(self.core)
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / (cfg.action_repeat * self.core.robot.dt)}
        self._ended: str | None = None   # the termination of the episode that ended last step

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self.core.seed(seed)
        options = options or {}
        obs = self.core.reset_slot(0, options.get("scene"), options.get("episode_seed"))
        self._ended = None
        return obs, {"scene": self.core.scenes[0].name}

    def step(self, action):
        obs, rew, term, trunc, recs = self.core.step(np.asarray(action)[None])
        info = {}
        if recs[0] is not None:
            info = {"termination": recs[0]["termination"], "episode_record": recs[0],
                    "is_success": bool(recs[0]["success"])}
            self._ended = recs[0]["termination"]
        return obs[0], float(rew[0]), bool(term[0]), bool(trunc[0]), info

    def render(self):
        """``rgb_array``: the current state as an (H, W, 3) uint8 image (None without a render mode)."""
        if self.render_mode is None:
            return None
        if self.core.scenes[0] is None:
            raise RuntimeError("StageNav: reset an episode before rendering it")
        return render_frame(self.core, 0, self._ended)


def render_frame(core: StageNavCore, b: int = 0, ended: str | None = None, size=RENDER_SIZE) -> np.ndarray:
    """Slot b of ``core`` drawn with matplotlib's Agg canvas (no pyplot: the caller's backend is
    left alone): the true map (grey), what the robot has sensed (orange outlines: the belief map's
    circles; orange cells: its raster), the path so far, the body (green), the stage waypoint (+)
    and the goal (red star). An (H, W, 3) uint8 array of ``size`` (width, height) pixels."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PatchCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon, Rectangle

    scene, belief = core.scenes[b], core.beliefs[b]
    dpi = 80
    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.02, 0.02, 0.96, 0.9))
    x0, y0, x1, y1 = (float(v) for v in scene.bounds)
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1.5, ec="k"))
    if scene.occupancy is not None:
        ex = scene.occupancy.extent
        ax.imshow(scene.occupancy.grid, origin="lower", extent=(ex[0], ex[2], ex[1], ex[3]), cmap="Greys",
                  vmin=0, vmax=1.6, interpolation="nearest")
        known = belief.known_raster()
        if known is not None and known.grid.any():
            rgba = np.zeros((*known.grid.shape, 4))
            rgba[known.grid] = (1.0, 0.5, 0.0, 0.6)
            ax.imshow(rgba, origin="lower", extent=(ex[0], ex[2], ex[1], ex[3]), interpolation="nearest")
    if len(scene.obstacles):
        ax.add_collection(PatchCollection([Circle((x, y), r) for x, y, r in scene.obstacles],
                                          fc="0.7", ec="none"))
    sensed = belief.map_circles()
    sensed = sensed[sensed[:, 2] > 0] if len(sensed) else sensed
    if len(sensed):
        ax.add_collection(PatchCollection([Circle((x, y), r) for x, y, r in sensed],
                                          fc="none", ec="tab:orange", lw=1.2))
    path = np.asarray(core._traj[b])
    ax.plot(path[:, 0], path[:, 1], "-", color="tab:blue", lw=1.0)
    ax.add_patch(Polygon(core.body.outline(b), closed=True, fc="tab:green", ec="darkgreen", alpha=0.6, lw=1.0))
    ax.plot(*core.waypoint[b], "+", color="tab:purple", ms=9, mew=1.5)
    ax.plot(*scene.goal, "*", color="tab:red", ms=14)
    ax.set_xlim(x0 - 0.1, x1 + 0.1)
    ax.set_ylim(y0 - 0.1, y1 + 0.1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    status = f", {ended}" if ended else ""
    ax.set_title(f"{scene.name}: step {int(core.t[b])}{status}", fontsize=9)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


ENV_ID = "grlsnam/StageNav-v0"


def register() -> None:
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="grlsnam.envs.stage_nav:StageNavEnv")
