"""The three submodule policies behind one query/response protocol (Definition 3.1, Fig. 1, E.4-E.7).

A :class:`PolicyQuery` carries the local Hamiltonian terms (the weights it may use), the initial
state and the horizon; a :class:`PolicyResponse` carries the short rollout z_{0:T}, the scores
s_{0:T} (the dynamics drift: generalized forces, or dE/dy for the sensor) and the QoIs:
  sensor  pi_y (every T_y): Delta E, the newly detected obstacles             (QoI_y, eq. 47)
  frame   pi_f (every T_f): velocities v_l = M^-1 p_l of a rollout under R_f = beta E_goal + sum alpha b
  shape   pi_o (every T_o): clearances min_i d_i(q_l) of a rollout under R_o = lambda E_obj + sum alpha b
          (the navigator's prepared step runs it: grlsnam.navigation.prepared_step)
All energies and rollouts run in Warp, batched over the navigator's B robots.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import warp as wp

import warp_kernels  # noqa: F401
from warp_kernels import sensor_energy as se
from warp_kernels.types import concrete, make_struct

from .. import physics as ph


@dataclass
class PolicyQuery:
    terms: dict            # weights of the local Hamiltonian (numpy arrays over the batch)
    state: ph.RingState    # initial state z_0 (Warp arrays, batch B)
    horizon: int


@dataclass
class PolicyResponse:
    z: list                # states along the rollout (RingState Warp arrays), or sensor states y_l
    scores: list           # drift per step (the step's generalized forces), or dE/dy
    qoi: dict = field(default_factory=dict)


@dataclass(frozen=True)
class SensorConfig:
    s_h: float = 0.5
    s_a: float = 0.5
    alpha_b: float = 0.2
    sigma_b: float = 0.5
    alpha_f: float = 0.3
    sigma_f: float = 0.6
    alpha_d: float = 1.0
    step: float = 0.1
    h_min: float = 0.3     # window margin beyond the ring, m
    h_max: float = 1.2
    a_min: float = 0.0     # look-ahead along the heading, m
    a_max: float = 0.6
    max_obstacles: int = 64
    max_free: int = 16


class SensorPolicy:
    """pi_y: adapts y = (h, a) by a short gradient flow of E_y (Warp) and senses the window."""

    def __init__(self, batch: int, config: SensorConfig = SensorConfig(), adapt: bool = True,
                 dhat: float = ph.RingParams.dhat):
        self.cfg, self.batch, self.adapt = config, batch, adapt
        h0 = dhat   # the first window's margin: the robot's d_hat (its one home, RingParams.dhat)
        T = wp.float64
        self.kernel = concrete(se.sensor_flow_kernel, T)
        self.prm = make_struct(se.SENSOR_PARAMS, config, scalar=T)
        self.y = wp.array(np.tile([h0, 0.0], (batch, 1)), dtype=T)
        self.obs = wp.zeros((batch, config.max_obstacles), dtype=wp.vec2d)
        self.obs_count = wp.zeros(batch, dtype=wp.int32)
        self.free = wp.zeros((batch, config.max_free), dtype=wp.vec2d)
        self.free_count = wp.zeros(batch, dtype=wp.int32)
        self.centers = wp.zeros(batch, dtype=wp.vec2d)
        self.headings = wp.zeros(batch, dtype=wp.vec2d)
        self.extents = wp.zeros(batch, dtype=T)
        self._prepared = {}   # steps -> (launch recorded once, trajectory, scores, energy)

    def _launch(self, steps: int):
        """The flow's launch for ``steps`` iterations, recorded once on arrays that stay bound."""
        if steps not in self._prepared:
            B = self.batch
            traj = wp.zeros((B, steps + 1, 2), dtype=wp.float64)
            scores = wp.zeros((B, steps + 1, 2), dtype=wp.float64)
            energy = wp.zeros((B, steps + 1), dtype=wp.float64)
            cmd = wp.launch(self.kernel, dim=B,
                            inputs=[self.prm, self.centers, self.headings, self.extents, self.obs, self.obs_count,
                                    self.free, self.free_count, steps],
                            outputs=[self.y, traj, scores, energy], record_cmd=True)
            self._prepared[steps] = (cmd, traj, scores, energy)
        return self._prepared[steps]

    def query(self, centers, headings, extents, known_obstacles: list, free_points: list, n_iter: int) -> PolicyResponse:
        """``known_obstacles[b]`` (n, 3) near robot b; ``free_points[b]`` (m, 2) known-free points ahead."""
        B, cfg = self.batch, self.cfg
        obs = np.zeros((B, cfg.max_obstacles, 2))
        cnt = np.zeros(B, dtype=np.int32)
        fr = np.zeros((B, cfg.max_free, 2))
        fcnt = np.zeros(B, dtype=np.int32)
        for b in range(B):
            k = known_obstacles[b]
            if len(k):
                near = k[np.argsort(np.linalg.norm(k[:, :2] - centers[b], axis=1))[: cfg.max_obstacles]]
                obs[b, : len(near)] = near[:, :2]
                cnt[b] = len(near)
            f = np.asarray(free_points[b]).reshape(-1, 2)[: cfg.max_free]
            fr[b, : len(f)] = f
            fcnt[b] = len(f)
        ph.write(self.obs, obs)
        ph.write(self.obs_count, cnt)
        ph.write(self.free, fr)
        ph.write(self.free_count, fcnt)
        ph.write(self.centers, centers)
        ph.write(self.headings, headings)
        ph.write(self.extents, extents)
        cmd, traj, scores, energy = self._launch(n_iter if self.adapt else 0)
        cmd.launch()
        return PolicyResponse(z=list(traj.numpy().copy().transpose(1, 0, 2)),
                              scores=list(scores.numpy().copy().transpose(1, 0, 2)),
                              qoi={"energy": energy.numpy().copy(), "y": self.y.numpy().copy()})


class RolloutPolicy:
    """A batched short rollout of the ring under a local Hamiltonian (the frame policy's; the
    navigator's shape policy runs as part of its prepared step)."""

    def __init__(self, model: ph.RingModel, world: ph.RingWorld, horizon: int, use_goal: bool, use_shape: bool,
                 use_port: bool):
        self.model, self.world, self.horizon = model, world, horizon
        self.use_goal, self.use_shape, self.use_port = use_goal, use_shape, use_port
        self.controls = ph.RingControls.constant(model, world.batch, world.n_max)
        self.rollout = ph.RingRollout(model, world, self.controls, horizon)
        self._zeros = np.zeros(world.batch)
        self._zeros2 = np.zeros((world.batch, 2))

    def query(self, q: PolicyQuery) -> PolicyResponse:
        """The rollout from ``q.state`` under ``q.terms``; QoI: the last state's velocities."""
        c, t = self.controls, q.terms
        ph.write(c.goal, t["goal"])
        ph.write(c.beta, t["beta"] if self.use_goal else self._zeros)
        ph.write(c.lam, t["lam"] if self.use_shape else self._zeros)
        ph.write(c.alpha, t["alpha"])
        ph.write(c.alpha_raster, t["alpha_raster"])
        ph.write(c.mu, t["mu"] if self.use_goal else self._zeros)
        ph.write(c.port, t["port"] if self.use_port else self._zeros2)
        ph.write(c.active, t["active"])
        self.rollout.initial.set_from(q.state)
        self.rollout.run()
        m_o = self.model.params.mass_center
        qoi = {"velocities": self.rollout.states[-1].p_center.numpy() / m_o}
        return PolicyResponse(z=self.rollout.states, scores=self.rollout.scratch, qoi=qoi)


def frame_policy(model, world, horizon: int = 5) -> RolloutPolicy:
    """pi_f: R_f = beta E_goal + sum alpha b, with dissipation mu and the port (E.6)."""
    return RolloutPolicy(model, world, horizon, use_goal=True, use_shape=False, use_port=True)
