"""Declarative evaluation suites (``eval/suites/*.json``, format ``grlsnam-suite/1``).

A suite names splits (a scene family with a count, dungeon maps, or scene files), methods (names,
or variants ``{"name", "method", "navigator": {...}}``), trials per scene (trial 0 uses the
scene's start, later trials jitter it by up to ``start_jitter`` m, seeded) and optional
perturbation levels ``{"name", "noise": sigma, "dynamics": scale}`` (robustness, Table 6).
"""

from __future__ import annotations

import hashlib
import json
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from grlsnam.baselines.registry import METHODS
from grlsnam.errors import GrlsnamInputError
from grlsnam.families import FAMILIES

FORMAT = "grlsnam-suite/1"
SUITE_DIR = Path(__file__).parent / "suites"
NAV_SWITCHES = {"adapt", "port", "deform", "sensor_adapt"}


@dataclass
class Suite:
    name: str
    splits: list
    methods: list          # dicts {"name", "method", "navigator"}
    trials: int = 1
    start_jitter: float = 0.3
    perturbations: list = field(default_factory=lambda: [{"name": "nominal", "noise": 0.0, "dynamics": 1.0}])
    description: str = ""


def _method_entry(m, i, base: Path | None = None):
    if isinstance(m, str):
        if m not in METHODS:
            raise GrlsnamInputError(f"methods[{i}]", m, f"unknown method; choose from {list(METHODS)}")
        return {"name": m, "method": m, "navigator": {}, "meta_policy": None}
    if not isinstance(m, dict) or "name" not in m or "method" not in m:
        raise GrlsnamInputError(f"methods[{i}]", m, "must be a method name or {name, method, navigator}")
    if m["method"] not in METHODS:
        raise GrlsnamInputError(f"methods[{i}].method", m["method"], f"unknown method; choose from {list(METHODS)}")
    nav = m.get("navigator", {})
    bad = sorted(set(nav) - NAV_SWITCHES)
    if bad:
        raise GrlsnamInputError(f"methods[{i}].navigator.{bad[0]}", nav[bad[0]], f"unknown switch; choose from {sorted(NAV_SWITCHES)}")
    mp = m.get("meta_policy")
    if mp is not None:
        p = Path(mp) if Path(mp).is_absolute() or base is None else (base / mp).resolve()
        if not p.exists():
            raise GrlsnamInputError(f"methods[{i}].meta_policy", mp, "checkpoint not found")
        mp = str(p)
    return {"name": str(m["name"]), "method": m["method"], "navigator": dict(nav), "meta_policy": mp}


def suite_from_dict(d: dict, base: Path) -> Suite:
    if not isinstance(d, dict):
        raise GrlsnamInputError("suite", type(d).__name__, "must be a JSON object")
    if d.get("format") != FORMAT:
        raise GrlsnamInputError("format", d.get("format"), f"expected {FORMAT!r}")
    for key in ("name", "splits", "methods"):
        if key not in d:
            raise GrlsnamInputError(key, None, "missing required field")
    splits = []
    for i, s in enumerate(d["splits"]):
        if not isinstance(s, dict) or "name" not in s:
            raise GrlsnamInputError(f"splits[{i}]", s, "must be an object with a name")
        if "family" in s:
            if s["family"] not in FAMILIES:
                raise GrlsnamInputError(f"splits[{i}].family", s["family"], f"unknown family; choose from {sorted(FAMILIES)}")
            n = s.get("n", 10)
            if not isinstance(n, int) or n < 1:
                raise GrlsnamInputError(f"splits[{i}].n", n, "must be an integer >= 1")
            first = s.get("first", 0)
            if isinstance(first, bool) or not isinstance(first, int) or first < 0:
                raise GrlsnamInputError(f"splits[{i}].first", first, "must be an integer >= 0 (index of the first scene)")
            splits.append({"name": s["name"], "family": s["family"], "n": n, "generators": s.get("generators"),
                           "first": first})
        elif "dungeon" in s:
            paths = [str((base / p).resolve()) if not Path(p).is_absolute() else p for p in s["dungeon"]]
            for j, p in enumerate(paths):
                if not Path(p).exists():
                    raise GrlsnamInputError(f"splits[{i}].dungeon[{j}]", p, "file not found")
            splits.append({"name": s["name"], "dungeon": paths, "resolution": float(s.get("resolution", 0.05))})
        elif "scenes" in s:
            paths = [str((base / p).resolve()) if not Path(p).is_absolute() else p for p in s["scenes"]]
            for j, p in enumerate(paths):
                if not Path(p).exists():
                    raise GrlsnamInputError(f"splits[{i}].scenes[{j}]", p, "file not found")
            splits.append({"name": s["name"], "scenes": paths})
        else:
            raise GrlsnamInputError(f"splits[{i}]", s, "needs 'family', 'dungeon' or 'scenes'")
    methods = [_method_entry(m, i, base) for i, m in enumerate(d["methods"])]
    trials = d.get("trials", 1)
    if not isinstance(trials, int) or trials < 1:
        raise GrlsnamInputError("trials", trials, "must be an integer >= 1")
    perts = d.get("perturbations") or [{"name": "nominal", "noise": 0.0, "dynamics": 1.0}]
    for i, p in enumerate(perts):
        if not (0 <= float(p.get("noise", 0.0)) <= 1) or not (0 < float(p.get("dynamics", 1.0)) <= 2):
            raise GrlsnamInputError(f"perturbations[{i}]", p, "noise in [0, 1], dynamics in (0, 2]")
    return Suite(d["name"], splits, methods, trials, float(d.get("start_jitter", 0.3)), perts, d.get("description", ""))


def load_suite(name_or_path: str) -> Suite:
    p = Path(name_or_path)
    if not p.suffix:
        p = SUITE_DIR / f"{name_or_path}.json"
    if not p.exists():
        raise GrlsnamInputError("--suite", name_or_path, f"no such suite (built in: {sorted(q.stem for q in SUITE_DIR.glob('*.json'))})")
    try:
        d = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise GrlsnamInputError("--suite", str(p), f"invalid JSON at line {exc.lineno}") from None
    return suite_from_dict(d, p.parent)


def job_seed(key: str) -> int:
    return zlib.crc32(key.encode()) & 0x7FFFFFFF


def _file_digest(path, cache: dict) -> str:
    if path not in cache:
        try:
            cache[path] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
        except OSError:
            cache[path] = "unreadable"
    return cache[path]


def job_digest(job: dict, files: dict) -> str:
    """A digest of everything that determines an episode: the scene (its file's bytes, or family,
    generators and index), the method's configuration (a meta-policy checkpoint's bytes too), the
    perturbation, trial, start jitter, seed and the package version."""
    from grlsnam import __version__

    ref = job["scene_ref"]
    parts = {"scene": ref, "method": job["method"], "perturbation": job["perturbation"], "trial": job["trial"],
             "start_jitter": job["start_jitter"], "seed": job["seed"], "version": __version__}
    for k in ("scene_file", "dungeon"):
        if k in ref:
            parts["scene"] = {k: _file_digest(ref[k], files)} | {a: b for a, b in ref.items() if a != k}
    if job["method"].get("meta_policy"):
        parts["checkpoint"] = _file_digest(job["method"]["meta_policy"], files)
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:12]


def jobs(suite: Suite) -> list[dict]:
    """Every (split, scene, method, trial, perturbation) of a suite, each with a stable seed and a
    key that ends in the digest of what determines the episode (``--resume`` reuses a record only
    for the very same work)."""
    out, files = [], {}
    for sp in suite.splits:
        if "family" in sp:
            first = sp.get("first", 0)
            refs = [{"family": sp["family"], "index": first + i, "generators": sp["generators"]} for i in range(sp["n"])]
        elif "dungeon" in sp:
            refs = [{"dungeon": p, "resolution": sp["resolution"]} for p in sp["dungeon"]]
        else:
            refs = [{"scene_file": p} for p in sp["scenes"]]
        for si, ref in enumerate(refs):
            for m in suite.methods:
                for trial in range(suite.trials):
                    for pert in suite.perturbations:
                        name = f"{sp['name']}|{si}|{m['name']}|{trial}|{pert['name']}"
                        job = {"seed": job_seed(name), "split": sp["name"], "scene_index": si, "scene_ref": ref,
                               "method": m, "trial": trial, "perturbation": pert, "start_jitter": suite.start_jitter}
                        job["digest"] = job_digest(job, files)
                        out.append({"key": f"{name}|{job['digest']}", **job})
    return out
