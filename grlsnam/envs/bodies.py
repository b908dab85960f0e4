"""The three action parameterisations of the deep-RL baselines (paper §4, "Deep RL baselines"),
each a batch of B robots stepped in lockstep:

* ``kin``   :class:`KinematicDisc` - the action is a velocity command (v_max a); the rigid disc of
  r_rest moves kinematically under the local baselines' saturation (|dv| <= a_max tau, |v| <= v_max).
* ``dyn``   :class:`PointMass` - the action is a force (gamma_o v_max a, |a| clipped to 1) on a
  damped point mass of the ring's centre mass M_o and damping gamma_o: p' = F - gamma_o p / M_o
  (the ring's centre equation without the energy terms), so the terminal speed is at most v_max.
* ``kin-point`` :class:`KinematicPoint`, ``dyn-point`` :class:`DampedPoint` - the same two
  controls on the paper's robot for its deep-RL rows, the authors' point robot of the classic
  baselines' ``-point`` variants (:mod:`grlsnam.baselines.local`): a point that collides when it
  touches an obstacle, whose plans and free-space rule keep ``point_margin`` (0.105 m) clear; the
  sensing window is the disc's (identical sensing).
* ``coeff`` :class:`RingBody` - the action is the Hamiltonian's coefficients (beta, lambda, alpha,
  mu, u_f) mapped into the adaptation's box, and the step is the Warp ring physics (eq. 45/46,
  deformation included) on the sensed map: the physics GRL-SNAM integrates, without its
  meta-policy and online adaptation.

Every body reports its true clearance and contact the navigator's way: ring (or disc) boundary to
the *true* map, and a centre inside a true obstacle is a contact; a point's clearance is its
centre's.
"""

from __future__ import annotations

import numpy as np

from .. import physics as ph
from ..navigation.local_loop import saturate
from ..coefficients import E2_DEFAULTS, from_fraction, port_direction, to_fraction
from ..errors import GrlsnamInputError
from ..navigation.navigator import sensed_raster, world_raster
from ..world.scene import Scene

COEFF_NAMES = ("beta", "lam", "alpha", "mu", "port")


def coefficients_from_action(action) -> dict:
    """An action in [-1, 1]^5 -> the coefficients in the adaptation's box (BOX, one definition with
    the navigator): affine, or geometric for the log-scaled alpha. Non-finite entries take E.2's."""
    a = np.clip(np.nan_to_num(np.asarray(action, dtype=np.float64), nan=0.0), -1.0, 1.0)
    f = 0.5 * (a + 1.0)
    return {name: from_fraction(name, f[..., i]) for i, name in enumerate(COEFF_NAMES)}


def action_from_coefficients(**values) -> np.ndarray:
    """Inverse of :func:`coefficients_from_action` (E.2's value for any coefficient not given)."""
    return np.array([2.0 * float(to_fraction(name, values.get(name, E2_DEFAULTS[name]))) - 1.0
                     for name in COEFF_NAMES])


class KinematicDisc:
    """``kin``: a velocity-commanded rigid disc of r_rest (the local baselines' robot)."""

    action_dim = 2

    def __init__(self, robot: ph.RingParams, batch: int, v_max: float, a_max: float):
        self.robot, self.B, self.v_max, self.a_max = robot, batch, v_max, a_max
        self.x = np.zeros((batch, 2))
        self.v = np.zeros((batch, 2))
        self.cmd = np.zeros((batch, 2))
        self.hit_radius = robot.rest_radius     # what must not touch an obstacle
        self.plan_radius = robot.rest_radius    # what the plans and the free-space rule keep clear

    def reset(self, b: int, scene: Scene):
        self.x[b], self.v[b], self.cmd[b] = scene.start, 0.0, 0.0

    def set_action(self, actions: np.ndarray, live: np.ndarray):
        self.cmd[live] = self.v_max * np.asarray(actions, dtype=np.float64)[live]

    def set_waypoints(self, waypoints: np.ndarray, live: np.ndarray):
        pass

    def set_obstacles(self, b: int, belief):
        pass

    def substep(self, live: np.ndarray):
        dt = self.robot.dt
        v = saturate(self.v[live], self.cmd[live], dt, self.a_max, self.v_max)
        self.v[live] = v
        self.x[live] = self.x[live] + v * dt

    def extent(self) -> np.ndarray:
        """The radius (B,) the sensing window is measured from: r_rest (the disc's, for a point too)."""
        return np.full(self.B, self.robot.rest_radius)

    def clear_radius(self) -> np.ndarray:
        """The radius (B,) of the disc the belief map marks free around the robot."""
        return np.full(self.B, self.plan_radius)

    def shape(self):
        """(scale, shape-offset RMS) per robot: a rigid disc is always (1, 0)."""
        return np.ones(self.B), np.zeros(self.B)

    def outline(self, b: int, n: int = 48) -> np.ndarray:
        """The boundary (n, 2) of robot b's body: the disc of r_rest (a point: its margin's circle)."""
        ang = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
        return self.x[b] + self.plan_radius * np.column_stack([np.cos(ang), np.sin(ang)])

    def numerical(self) -> np.ndarray:
        return ~np.all(np.isfinite(self.x) & np.isfinite(self.v), axis=1)

    def true_clearance(self, scenes, live: np.ndarray):
        """(clearance (B,), contact (B,)) of the body to the true map (NaN for robots not live): the
        disc's boundary, or the point itself."""
        c = np.full(self.B, np.nan)
        for b in np.nonzero(live)[0]:
            c[b] = float(scenes[b].clearance(self.x[b])[0]) - self.hit_radius
        return c, np.nan_to_num(c, nan=1.0) < 0


class PointMass(KinematicDisc):
    """``dyn``: a force-commanded damped point mass (centre mass and damping of the ring), a disc of
    r_rest for contacts."""

    def __init__(self, robot: ph.RingParams, batch: int, v_max: float, a_max: float):
        super().__init__(robot, batch, v_max, a_max)
        self.f_max = robot.gamma_center * v_max   # a full action holds v_max against the damping

    def set_action(self, actions: np.ndarray, live: np.ndarray):
        a = np.asarray(actions, dtype=np.float64)[live]
        n = np.linalg.norm(a, axis=1, keepdims=True)
        self.cmd[live] = self.f_max * a / np.maximum(n, 1.0)   # |F| <= f_max in every direction

    def substep(self, live: np.ndarray):
        r = self.robot
        p = r.mass_center * self.v[live]
        p = p + (self.cmd[live] - r.gamma_center * p / r.mass_center) * r.dt   # symplectic Euler: p first
        self.v[live] = p / r.mass_center
        self.x[live] = self.x[live] + self.v[live] * r.dt


def _as_point(body, margin: float):
    """Make a disc body the authors' point robot: contacts of the point itself, ``margin`` kept clear."""
    if not margin > 0:
        raise GrlsnamInputError("point_margin", margin, "must be > 0")
    body.hit_radius, body.plan_radius = 0.0, float(margin)


class KinematicPoint(KinematicDisc):
    """``kin-point``: the ``kin`` velocity command on the authors' point robot (``point_margin`` clear)."""

    def __init__(self, robot: ph.RingParams, batch: int, v_max: float, a_max: float, point_margin: float = 0.105):
        super().__init__(robot, batch, v_max, a_max)
        _as_point(self, point_margin)


class DampedPoint(PointMass):
    """``dyn-point``: the ``dyn`` force on the damped point mass, as the authors' point robot."""

    def __init__(self, robot: ph.RingParams, batch: int, v_max: float, a_max: float, point_margin: float = 0.105):
        super().__init__(robot, batch, v_max, a_max)
        _as_point(self, point_margin)


class RingBody:
    """``coeff``: the Warp ring under the coefficients the action sets; goal = the stage waypoint,
    port u_f along the heading to it (as the navigator), sensed circles within d_hat + margin of the
    ring in the physics slots, the walls (and the sensed raster of a raster world) as its SDF."""

    action_dim = len(COEFF_NAMES)

    def __init__(self, robot: ph.RingParams, batch: int, max_obstacles: int = 48, physics_margin: float = 0.4):
        self.robot, self.B, self.N = robot, batch, max_obstacles
        self.margin = physics_margin
        self.model = ph.cached_model(robot)
        self.extent0 = robot.rest_radius * robot.shrink
        self.controls = ph.RingControls.constant(self.model, batch, max_obstacles)
        self.coeff = {name: np.full(batch, E2_DEFAULTS[name]) for name in COEFF_NAMES}
        self.waypoints = np.zeros((batch, 2))
        self._shape = (1, 1)
        self._rasters = [(np.ones((1, 1)), np.zeros(2), 1.0)] * batch
        self._raster_version = np.full(batch, -1)   # the belief version each sensed raster was made from
        self._build(self._shape)

    def _build(self, shape):
        """(Re)build world and simulator with a raster capacity of ``shape`` cells; every robot keeps
        its state, physics circles and numerical flag (only the raster stack grows)."""
        old = None
        if hasattr(self, "sim"):
            w = self.world
            old = (self.sim.state.numpy(), w.obs_center.numpy(), w.obs_radius.numpy(), w.obs_count.numpy(),
                   self.sim.numerical.numpy())
        self._shape = shape
        rasters = [(np.pad(s, ((0, shape[0] - s.shape[0]), (0, shape[1] - s.shape[1])), mode="edge"), o, r)
                   for s, o, r in self._rasters]
        circles = [np.zeros((self.N, 3))] * self.B
        self.world = ph.RingWorld.build(self.model, circles, rasters, list(range(self.B)))
        self.world.obs_count.zero_()
        self.sim = ph.RingSimulator(self.model, self.world, self.controls)
        if old is not None:
            state, centers, radii, counts, flags = old
            self.sim.state.assign(**state)
            self.world.obs_center.assign(centers)
            self.world.obs_radius.assign(radii)
            self.world.obs_count.assign(counts)
            self.sim.numerical.assign(flags)

    def _set_raster(self, b: int, raster):
        sdf = raster[0]
        self._rasters[b] = raster
        if sdf.shape[0] > self._shape[0] or sdf.shape[1] > self._shape[1]:
            self._build((max(sdf.shape[0], self._shape[0]), max(sdf.shape[1], self._shape[1])))
            return
        grid = self.world.sdf.numpy()
        grid[b] = np.pad(sdf, ((0, self._shape[0] - sdf.shape[0]), (0, self._shape[1] - sdf.shape[1])), mode="edge")
        self.world.sdf.assign(grid)
        origin = self.world.raster_origin.numpy()
        res = self.world.raster_res.numpy()
        origin[b], res[b] = raster[1], raster[2]
        self.world.raster_origin.assign(origin)
        self.world.raster_res.assign(res)

    def reset(self, b: int, scene: Scene):
        self._set_raster(b, world_raster(scene, true_map=False))
        self._raster_version[b] = -1
        st = self.sim.state.numpy()
        for name in st:
            st[name][b] = 0.0
        st["center"][b], st["scale"][b] = scene.start, scene.start_scale
        self.sim.state.assign(**st)
        count = self.world.obs_count.numpy()
        count[b] = 0
        self.world.obs_count.assign(count)
        flags = self.sim.numerical.numpy()
        flags[b] = 0   # a new episode starts clean of the last one's numerical failure
        self.sim.numerical.assign(flags)
        for name in COEFF_NAMES:
            self.coeff[name][b] = E2_DEFAULTS[name]

    def set_action(self, actions: np.ndarray, live: np.ndarray):
        values = coefficients_from_action(np.asarray(actions, dtype=np.float64))
        for name in COEFF_NAMES:
            self.coeff[name][live] = values[name][live]
        c = self.controls
        c.beta.assign(self.coeff["beta"])
        c.lam.assign(self.coeff["lam"])
        c.mu.assign(self.coeff["mu"])
        c.alpha.assign(np.repeat(self.coeff["alpha"][:, None], c.alpha.shape[1], axis=1))
        c.alpha_raster.assign(self.coeff["alpha"])

    def set_waypoints(self, waypoints: np.ndarray, live: np.ndarray):
        self.waypoints[live] = waypoints[live]
        x = self.sim.state.center.numpy().astype(np.float64)
        self.controls.goal.assign(self.waypoints)
        self.controls.port.assign(self.coeff["port"][:, None] * port_direction(self.waypoints, x))
        self.controls.active.assign(live.astype(np.int32))

    def set_obstacles(self, b: int, belief):
        """The sensed raster of a raster world into robot b's SDF (first: growing the raster stack
        rebuilds the world), then the known circles within d_hat + margin of the ring into its
        physics slots (the N nearest when there are more), as the navigator's physics set."""
        if belief.scene.occupancy is not None and belief.version != self._raster_version[b]:
            self._raster_version[b] = belief.version
            self._set_raster(b, sensed_raster(belief.scene, belief))
        x = self.sim.state.center.numpy()[b].astype(np.float64)
        ids = belief.near(x, self.extent()[b] + self.robot.dhat + self.margin, self.N)
        circ = belief.known[ids] if len(ids) else np.zeros((0, 3))
        centers, radii, count = self.world.obs_center.numpy(), self.world.obs_radius.numpy(), self.world.obs_count.numpy()
        centers[b], radii[b] = 0.0, 1.0
        centers[b, : len(circ)], radii[b, : len(circ)], count[b] = circ[:, :2], circ[:, 2], len(circ)
        self.world.obs_center.assign(centers)
        self.world.obs_radius.assign(radii)
        self.world.obs_count.assign(count)

    def substep(self, live: np.ndarray):
        self.sim.step()

    @property
    def x(self) -> np.ndarray:
        return self.sim.state.center.numpy().astype(np.float64)

    @property
    def v(self) -> np.ndarray:
        return self.sim.state.p_center.numpy().astype(np.float64) / self.robot.mass_center

    def extent(self) -> np.ndarray:
        return self.sim.state.scale.numpy().astype(np.float64) * self.extent0

    def clear_radius(self) -> np.ndarray:
        return self.extent()

    def shape(self):
        st = self.sim.state
        psi = st.psi.numpy().astype(np.float64)
        return st.scale.numpy().astype(np.float64), np.sqrt(np.mean(psi ** 2, axis=(1, 2)))

    def numerical(self) -> np.ndarray:
        return self.sim.numerical.numpy().astype(bool)

    def outline(self, b: int) -> np.ndarray:
        """The boundary (K, 2) of ring b: its world samples (scale, pose and shape)."""
        return ph.batch_ring_samples(self.model, self.sim.state)[b].astype(np.float64)

    def true_clearance(self, scenes, live: np.ndarray):
        """Ring samples to the true map; a centre inside a true obstacle (a wrapped ring) is a contact."""
        c = np.full(self.B, np.nan)
        contact = np.zeros(self.B, dtype=bool)
        if not live.any():
            return c, contact
        samples = ph.batch_ring_samples(self.model, self.sim.state).astype(np.float64)
        x = self.x
        for b in np.nonzero(live)[0]:
            d = scenes[b].clearance(np.vstack([samples[b], x[b][None]]))   # the samples, then the centre
            c[b] = float(d[:-1].min())
            contact[b] = c[b] < 0 or float(d[-1]) < 0
        return c, contact


BODIES = {"kin": KinematicDisc, "dyn": PointMass, "coeff": RingBody, "kin-point": KinematicPoint,
          "dyn-point": DampedPoint}
POINT_BODIES = (KinematicPoint, DampedPoint)
CONTROLS = tuple(BODIES)
