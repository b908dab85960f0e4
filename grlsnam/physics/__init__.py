"""The ring physics on Warp (paper Sec. 3, Algorithm 1), one concept per module: the model
(``model``: constants, basis tables, kernels), one time step's state (``state``), the controls
(``controls``), the obstacles (``world``), one step's scratch and launches (``step``), rollouts and
the forward simulator (``rollout``), numpy queries (``queries``); the torch bridge (``bridge``),
finite-difference gradient checks (``gradcheck``) and recorded tapes (``recorded_tape``).
``grlsnam.physics`` re-exports the public names: ``from grlsnam import physics as ph; ph.RingModel``."""

from warp_kernels.bspline import bspline_basis_kernel, ring_geometry_kernel
from warp_kernels.conservative_advance import step_fraction_kernel
from warp_kernels.distance import min_clearance_kernel, raster_distance_kernel
from warp_kernels.generalized_force import contact_force_kernel, generalized_force_kernel
from warp_kernels.goal import goal_force_kernel
from warp_kernels.integrator import symplectic_euler_kernel
from warp_kernels.ipc_barrier import ipc_barrier_kernel
from warp_kernels.ring_energy import ring_energy_kernel, ring_sums_kernel
from warp_kernels.trajectory_loss import state_tracking_loss_kernel

from ..coefficients import E2_DEFAULTS
from ..errors import GrlsnamInputError
from ..robot import RING_PARAM_RANGES, STATE_FIELDS, RingParams
from .controls import RingControls
from .model import DTYPES, NP_DTYPES, RingModel, cached_model
from .queries import (PreparedQuery, batch_ring_samples, energies, goal_force, ipc_barrier, min_clearance,
                      raster_sdf_at, ring_samples)
from .recorded_tape import RecordedTape
from .rollout import RingRollout, RingSimulator
from .state import HostMirror, RingState, write
from .step import (StepScratch, launch_energy, launch_forces, launch_step, launch_sums, launch_tracking_loss,
                   reusing_contact_launches)
from .world import RingWorld

__all__ = [
    # the model, its state, controls and world
    "DTYPES", "NP_DTYPES", "RingModel", "cached_model", "RingState", "write", "RingControls", "RingWorld",
    # one step and rollouts
    "StepScratch", "launch_energy", "launch_forces", "launch_step", "launch_sums", "launch_tracking_loss",
    "RingRollout", "RingSimulator", "RecordedTape",
    # queries
    "PreparedQuery", "batch_ring_samples", "energies", "goal_force", "ipc_barrier", "min_clearance",
    "raster_sdf_at", "ring_samples",
    # the parameters, defaults and errors of the public paths
    "RingParams", "RING_PARAM_RANGES", "STATE_FIELDS", "E2_DEFAULTS", "GrlsnamInputError",
    # the kernels
    "bspline_basis_kernel", "contact_force_kernel", "generalized_force_kernel", "goal_force_kernel",
    "ipc_barrier_kernel", "min_clearance_kernel", "raster_distance_kernel", "ring_energy_kernel",
    "ring_geometry_kernel", "ring_sums_kernel", "state_tracking_loss_kernel", "step_fraction_kernel",
    "symplectic_euler_kernel",
]
