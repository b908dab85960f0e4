"""The global references: A* on the whole true map for the rigid disc and for the deformable ring
(paper G.2, :mod:`grlsnam.baselines.astar`); they sense nothing, so noise does not apply."""

from __future__ import annotations

from .base import EpisodeSettings, Method


class AStarMethod(Method):
    def __init__(self, name: str, rigid: bool, summary: str):
        self.name, self.rigid, self.summary = name, rigid, summary

    def run(self, scenes, seeds, settings: EpisodeSettings) -> list[dict]:
        from ..baselines.astar import run_astar

        return [run_astar(scene, rigid=self.rigid) for scene in scenes]
