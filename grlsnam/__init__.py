"""grlsnam: GRL-SNAM (geometric RL with differential Hamiltonians for navigation and mapping) on NVIDIA Warp."""

__version__ = "0.1.0"
