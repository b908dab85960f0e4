"""Named scene families, defined in one place.

* ``train``    - default generator settings, seeds 0 ..
* ``test-id``  - the same distribution, disjoint seeds (from 100000)
* ``test-ood`` - denser, narrower, other layouts, seeds from 200000 (for ``paper``: the authors'
  case 2, ``sample_obstacles_case2_harder``)
``paper-case2`` is the authors' case 2 in every family (so that it can be tuned on train scenes),
``paper-e1`` case 2 with their e1.py start/goal draw (their experiment draws both of its splits
from case 2).
Scene i of a family uses generator ``generators[i % len(generators)]`` and seed base + i.
"""

from __future__ import annotations

from ..errors import GrlsnamInputError
from .generators import ClutterConfig, GatesConfig, PaperApproxConfig, PaperConfig, SineCorridorConfig, generate
from .scene import Scene

CASE2, E1 = PaperConfig(case=2), PaperConfig(case=2, placement="e1")
FAMILIES = {
    "train": {"seed_base": 0, "configs": {
        "gates": GatesConfig(), "clutter": ClutterConfig(), "sine-corridor": SineCorridorConfig(),
        "paper": PaperConfig(), "paper-case2": CASE2, "paper-e1": E1, "paper-approx": PaperApproxConfig()}},
    "test-id": {"seed_base": 100_000, "configs": {
        "gates": GatesConfig(), "clutter": ClutterConfig(), "sine-corridor": SineCorridorConfig(),
        "paper": PaperConfig(), "paper-case2": CASE2, "paper-e1": E1, "paper-approx": PaperApproxConfig()}},
    "test-ood": {"seed_base": 200_000, "configs": {
        "gates": GatesConfig(n_gates=(3, 5), narrow_gap=(0.42, 0.55), p_narrow=0.8, width=4.0),
        "clutter": ClutterConfig(n_obstacles=(22, 30), radius=(0.2, 0.7), spacing=0.95, width=4.2),
        "sine-corridor": SineCorridorConfig(amplitude=(1.4, 2.0), wavelength=(3.5, 5.0),
                                            half_width=(0.45, 0.6), n_clusters=(2, 4)),
        "paper": CASE2, "paper-case2": CASE2, "paper-e1": E1,
        "paper-approx": PaperApproxConfig(gap=(0.42, 0.50), n_intruders=(4, 6))}},
}
# the generators a family cycles through unless a split names its own (``paper`` is only drawn
# when asked for: adding it here would renumber every existing family scene)
GENERATOR_ORDER = ("gates", "clutter", "sine-corridor")


def family_scenes(family: str, n: int, generators=None, start: int = 0) -> list[Scene]:
    """The first ``n`` scenes (from index ``start``) of a family, deterministically."""
    if family not in FAMILIES:
        raise GrlsnamInputError("family", family, f"unknown family; choose from {sorted(FAMILIES)}")
    spec = FAMILIES[family]
    gens = tuple(generators or GENERATOR_ORDER)
    for g in gens:
        if g not in spec["configs"]:
            raise GrlsnamInputError("generator", g, f"unknown generator; choose from {sorted(spec['configs'])}")
    out = []
    for i in range(start, start + n):
        g = gens[i % len(gens)]
        scene = generate(g, spec["seed_base"] + i, spec["configs"][g])
        scene.name = f"{family}-{g}-{spec['seed_base'] + i}"
        scene.meta["family"] = family
        out.append(scene)
    return out
