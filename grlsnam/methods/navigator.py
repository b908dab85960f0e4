"""GRL-SNAM itself: the Hamiltonian navigator (Algorithm 3) with its meta-policy and online
adaptation, a batch of scenes stepped in lockstep (robots never interact: a batch's episodes equal
single runs)."""

from __future__ import annotations

from .base import EpisodeSettings, Method


class GrlsnamMethod(Method):
    name = "grlsnam"
    summary = "GRL-SNAM: the ring's surrogate Hamiltonian integrated by the navigator (Algorithm 3)"
    # the ablations and variants a suite entry's "navigator" object may switch: NavigatorConfig's
    # fields, and the two noise rules of its adaptation and stage manager (NESTED_SWITCHES)
    switches = frozenset({"adapt", "port", "deform", "sensor_adapt", "through_contact", "waypoints", "goal_per_sample",
                          "noise_boxes", "tentative_plans"})
    takes_meta_policy = True
    batched = True

    def run(self, scenes, seeds, settings: EpisodeSettings) -> list[dict]:
        from ..navigation.navigator import navigate

        cfg = navigator_config(settings.switches, t_max=settings.t_max, noise=settings.noise,
                               velocity_noise=settings.velocity_noise)
        return navigate(list(scenes), cfg, settings.meta_policy, seeds=list(seeds), progress=settings.progress)


# switch -> the NavigatorConfig field (a nested config) that holds it
NESTED_SWITCHES = {"noise_boxes": "adaptation", "tentative_plans": "stage"}


def navigator_config(switches: dict, **fields):
    """The NavigatorConfig of a suite entry's switches (``noise_boxes`` and ``tentative_plans`` set
    on the navigator's adaptation and stage configs) and the given fields, which win over a switch
    of the same name; a nested config given in ``fields`` keeps its other settings."""
    from dataclasses import replace

    from ..navigation.navigator import NavigatorConfig

    flat = {k: v for k, v in switches.items() if k not in NESTED_SWITCHES and k not in fields}
    for k, field in NESTED_SWITCHES.items():
        if k in switches:
            fields[field] = replace(fields.get(field) or getattr(NavigatorConfig(), field), **{k: switches[k]})
    return NavigatorConfig(**flat, **fields)
