"""GRL-SNAM itself: the Hamiltonian navigator (Algorithm 3) with its meta-policy and online
adaptation, a batch of scenes stepped in lockstep (robots never interact: a batch's episodes equal
single runs)."""

from __future__ import annotations

from .base import EpisodeSettings, Method


class GrlsnamMethod(Method):
    name = "grlsnam"
    summary = "GRL-SNAM: the ring's surrogate Hamiltonian integrated by the navigator (Algorithm 3)"
    # the ablations and variants a suite entry's "navigator" object may switch (NavigatorConfig's fields)
    switches = frozenset({"adapt", "port", "deform", "sensor_adapt", "through_contact", "waypoints", "goal_per_sample"})
    takes_meta_policy = True
    batched = True

    def run(self, scenes, seeds, settings: EpisodeSettings) -> list[dict]:
        from ..navigation.navigator import NavigatorConfig, navigate

        cfg = NavigatorConfig(t_max=settings.t_max, noise=settings.noise, velocity_noise=settings.velocity_noise,
                              **settings.switches)
        return navigate(list(scenes), cfg, settings.meta_policy, seeds=list(seeds), progress=settings.progress)
