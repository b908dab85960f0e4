"""Offline meta-policy training (Algorithm 2); lands with the training issue."""
