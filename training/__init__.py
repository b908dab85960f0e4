"""Offline meta-policy training (Algorithm 2): the teacher, the window dataset and the training loop."""

TENSORBOARD_EXTRA = "pip install 'grlsnam[tensorboard]'"   # what both trainers name when TensorBoard is missing
