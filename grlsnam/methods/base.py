"""The contract every method keeps (GRL-SNAM, each classic baseline, each deep-RL policy): a name,
its parameter schema, how it runs a batch of episodes under identical sensing, and what the
evaluation report shows for it. A method is one object registered in :mod:`.registry`; the suite
validation, the runner, the report and the command line ask the registry, never a name string."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import GrlsnamInputError
from ..navigation.sensing import SensingNoise


@dataclass(frozen=True)
class EpisodeSettings:
    """What an episode of any method runs with: the sensing noise (identical for every method), the
    robustness level's velocity kicks, a step limit (None: the navigator's rule, E.3), the method's
    own switches (``Method.switches``), a meta-policy (``Method.takes_meta_policy``), its validated
    parameters (``Method.check_params``) and whether to show a progress bar."""

    noise: SensingNoise = field(default_factory=SensingNoise)
    velocity_noise: float = 0.0
    t_max: int | None = None
    switches: dict = field(default_factory=dict)
    meta_policy: object = None
    params: dict | None = None
    progress: bool = False


class Method:
    """One method. Subclasses set the class attributes and write :meth:`run`."""

    name: str = ""
    summary: str = ""                 # one line: what it is (``grlsnam eval --help``, docs/architecture.md)
    switches: frozenset = frozenset()  # switch names a suite's ``"navigator": {...}`` may set (all true/false)
    takes_meta_policy: bool = False   # a suite's ``"meta_policy"``, ``navigate --meta-policy``
    batched: bool = False             # ``run`` steps a batch of scenes in lockstep (the runner groups its jobs)
    report_sections: tuple = ()       # extra report sections that list it (``"deep-rl"``: the algorithm x control table)

    def check_params(self, params, where: str, base: Path | None = None) -> dict:
        """The validated ``params`` of a suite entry (``where`` names the field in errors; relative
        paths are relative to ``base``, the suite's folder). By default a method takes none."""
        raise GrlsnamInputError(where, params, f"{self.name} takes no params")

    def digest_files(self, params: dict | None) -> dict:
        """Files besides the suite's own whose bytes determine this method's episodes ({part: path}):
        they count in each job's digest, so ``--resume`` never reuses an episode of other weights."""
        return {}

    def run(self, scenes: list, seeds: list, settings: EpisodeSettings) -> list[dict]:
        """One episode record per scene (``grlsnam.navigation.episode.summarize``'s fields), the
        sensing of scene b seeded by ``seeds[b]``; a batch of one unless ``batched``."""
        raise NotImplementedError

    def run_one(self, scene, seed: int = 0, settings: EpisodeSettings = EpisodeSettings()) -> dict:
        return self.run([scene], [seed], settings)[0]
