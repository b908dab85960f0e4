"""grlsnam: GRL-SNAM (geometric RL with differential Hamiltonians for navigation and mapping) on NVIDIA Warp."""

__version__ = "0.1.0"

from ._moved import install as _install_moved

_install_moved()   # grlsnam.navigator, grlsnam.scene, ... : the paths before the package layout
