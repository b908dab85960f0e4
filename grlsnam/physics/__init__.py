"""The ring physics on Warp (paper Sec. 3, Algorithm 1): the model, state, world and controls, the
batched step and rollouts (``model``), the torch bridge (``bridge``), finite-difference gradient
checks (``gradcheck``) and recorded tapes (``recorded_tape``). ``grlsnam.physics`` re-exports the
model's public names: ``from grlsnam import physics as ph; ph.RingModel``."""

from .model import *  # noqa: F401,F403  (the public names of grlsnam.physics)
