"""Offline meta-policy training (Algorithm 2): the teacher, the window dataset and the training loop."""
