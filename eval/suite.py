"""Declarative evaluation suites (``eval/suites/*.json``, format ``grlsnam-suite/1``).

A suite names splits (a scene family with a count, dungeon maps, or scene files), methods (names,
or variants ``{"name", "method", "navigator": {...}}``), trials per scene (trial 0 uses the
scene's start, later trials jitter it by up to ``start_jitter`` m, seeded) and optional
perturbation levels ``{"name", "noise": sigma, "dynamics": scale}`` (robustness, Table 6).
"""

from __future__ import annotations

import hashlib
import json
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from grlsnam import jsonio
from grlsnam import methods as registry
from grlsnam.jsonio import resolve_path as _resolve
from grlsnam.errors import GrlsnamInputError, is_int, is_number
from grlsnam.world.families import FAMILIES

FORMAT = "grlsnam-suite/1"
PAPER_TABLES = ("table1", "table6")   # the paper's printed tables a report can show beside ours
SUITE_DIR = Path(__file__).parent / "suites"


@dataclass
class Suite:
    name: str
    splits: list
    methods: list          # dicts {"name", "method", "navigator"}
    trials: int = 1
    start_jitter: float = 0.3
    perturbations: list = field(default_factory=lambda: [{"name": "nominal", "noise": 0.0, "dynamics": 1.0}])
    description: str = ""
    reference: str | None = None   # the method entry the report's paired tests compare with (None: the first)
    paper_tables: tuple = ()       # the paper's printed tables the report shows beside ours (its protocol only)


MAX_SCENES, MAX_TRIALS = 10_000, 1_000
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]*")


def _str_list(v, field: str) -> list:
    if not isinstance(v, list) or not v or not all(isinstance(x, str) for x in v):
        raise GrlsnamInputError(field, v, "must be a non-empty list of strings")
    return v


def _method_entry(m, i, base: Path | None = None):
    """A suite's method entry, validated against the registered method's contract (its switches,
    meta-policy and parameter schema)."""
    if isinstance(m, str):
        registry.get(m, f"methods[{i}]")
        return {"name": m, "method": m, "navigator": {}, "meta_policy": None}
    if not isinstance(m, dict) or "name" not in m or "method" not in m:
        raise GrlsnamInputError(f"methods[{i}]", m, "must be a method name or {name, method, navigator}")
    if not isinstance(m["name"], str) or not m["name"]:
        raise GrlsnamInputError(f"methods[{i}].name", m["name"], "must be a non-empty string")
    unknown = sorted(set(m) - {"name", "method", "navigator", "meta_policy", "params"})
    if unknown:
        raise GrlsnamInputError(f"methods[{i}].{unknown[0]}", m[unknown[0]], "unknown key")
    method = registry.get(m["method"], f"methods[{i}].method")
    nav = m.get("navigator", {})
    if not isinstance(nav, dict):
        raise GrlsnamInputError(f"methods[{i}].navigator", nav, "must be an object of switches")
    bad = sorted(set(nav) - method.switches)
    if bad:
        choices = f"choose from {sorted(method.switches)}" if method.switches else f"{method.name} has none"
        raise GrlsnamInputError(f"methods[{i}].navigator.{bad[0]}", nav[bad[0]], f"unknown switch; {choices}")
    for k, v in nav.items():
        if not isinstance(v, bool):
            raise GrlsnamInputError(f"methods[{i}].navigator.{k}", v, "must be true or false")
    mp = m.get("meta_policy")
    if mp is not None:
        if not method.takes_meta_policy:
            raise GrlsnamInputError(f"methods[{i}].meta_policy", mp, f"{method.name} takes no meta-policy")
        from grlsnam.learning.choice import meta_policy_path

        # constant, learned or a checkpoint file; a bad one is bad input now, not an error in every episode
        p = meta_policy_path(mp, f"methods[{i}].meta_policy", base)
        mp = None if p is None else str(p)
    entry = {"name": m["name"], "method": m["method"], "navigator": dict(nav), "meta_policy": mp}
    if "params" in m:  # only when given: the digests of entries without it stay as they were
        entry["params"] = method.check_params(m["params"], f"methods[{i}].params", base)
    return entry


def _paths(s: dict, key: str, i: int, base: Path | None) -> list:
    out = []
    for j, p in enumerate(_str_list(s[key], f"splits[{i}].{key}")):
        q = _resolve(p, base)
        if not q.is_file():
            raise GrlsnamInputError(f"splits[{i}].{key}[{j}]", p, "file not found")
        out.append(str(q))
    return out


def check_scene(scene):
    """Refuse, before any episode, a scene whose planning raster (A*, SPL reference) would not fit
    in memory: bad input, not an episode error."""
    from grlsnam.baselines.astar import AStarConfig

    scene.grid_shape(AStarConfig().resolution)
    return scene


def load_checked(load, path, field: str):
    """``check_scene(load(path))``, its error naming which file of several (``field``, the path) is
    bad before what is wrong in it."""
    try:
        return check_scene(load(path))
    except GrlsnamInputError as exc:
        raise GrlsnamInputError(f"{field} {path}", exc.value, f"{exc.field}: {exc.reason}") from None


def _split(s, i: int, base: Path | None) -> dict:
    from grlsnam.world.dungeon import load_dungeon
    from grlsnam.world.scene import load_scene

    if not isinstance(s, dict) or not isinstance(s.get("name"), str) or not s["name"]:
        raise GrlsnamInputError(f"splits[{i}]", s, "must be an object with a name")
    if "family" in s:
        if s["family"] not in FAMILIES:
            raise GrlsnamInputError(f"splits[{i}].family", s["family"], f"unknown family; choose from {sorted(FAMILIES)}")
        n = s.get("n", 10)
        if not is_int(n) or not 1 <= n <= MAX_SCENES:
            raise GrlsnamInputError(f"splits[{i}].n", n, f"must be an integer in [1, {MAX_SCENES}]")
        first = s.get("first", 0)
        if not is_int(first) or first < 0:
            raise GrlsnamInputError(f"splits[{i}].first", first, "must be an integer >= 0 (index of the first scene)")
        gens = s.get("generators")
        if gens is not None:
            known = FAMILIES[s["family"]]["configs"]
            for g in _str_list(gens, f"splits[{i}].generators"):
                if g not in known:
                    raise GrlsnamInputError(f"splits[{i}].generators", g, f"unknown generator; choose from {sorted(known)}")
        return {"name": s["name"], "family": s["family"], "n": n, "generators": gens, "first": first}
    if "dungeon" in s:
        res = s.get("resolution", 0.05)
        if not is_number(res) or not 0.005 <= res <= 1.0:
            raise GrlsnamInputError(f"splits[{i}].resolution", res, "must be a number in [0.005, 1] m per pixel")
        paths = _paths(s, "dungeon", i, base)
        for j, p in enumerate(paths):   # a bad map is bad input, not an episode error
            load_checked(lambda q: load_dungeon(q, float(res)), p, f"splits[{i}].dungeon[{j}]")
        return {"name": s["name"], "dungeon": paths, "resolution": float(res)}
    if "scenes" in s:
        paths = _paths(s, "scenes", i, base)
        for j, p in enumerate(paths):
            load_checked(load_scene, p, f"splits[{i}].scenes[{j}]")
        return {"name": s["name"], "scenes": paths}
    raise GrlsnamInputError(f"splits[{i}]", s, "needs 'family', 'dungeon' or 'scenes'")


def _unique(names: list, field: str):
    seen = set()
    for i, n in enumerate(names):
        if n in seen:
            raise GrlsnamInputError(f"{field}[{i}]", n, "duplicate name")
        seen.add(n)


def suite_from_dict(d: dict, base: Path) -> Suite:
    """Validate a suite (every field, every scene file and map it references) and build it."""
    if not isinstance(d, dict):
        raise GrlsnamInputError("suite", type(d).__name__, "must be a JSON object")
    if d.get("format") != FORMAT:
        raise GrlsnamInputError("format", d.get("format"), f"expected {FORMAT!r}")
    for key in ("name", "splits", "methods"):
        if key not in d:
            raise GrlsnamInputError(key, None, "missing required field")
    unknown = sorted(set(d) - {"format", "name", "description", "splits", "methods", "trials", "start_jitter",
                               "perturbations", "reference", "paper_tables"})
    if unknown:
        raise GrlsnamInputError(unknown[0], d[unknown[0]], "unknown key")
    if not isinstance(d["name"], str) or not NAME.fullmatch(d["name"]) or ".." in d["name"]:
        raise GrlsnamInputError("name", d["name"], "must be a plain name (letters, digits, . _ + -): it names the output folder")
    if not isinstance(d["splits"], list) or not d["splits"]:
        raise GrlsnamInputError("splits", d["splits"], "must be a non-empty list")
    splits = [_split(s, i, base) for i, s in enumerate(d["splits"])]
    _unique([s["name"] for s in splits], "splits")
    if not isinstance(d["methods"], list) or not d["methods"]:
        raise GrlsnamInputError("methods", d["methods"], "must be a non-empty list")
    methods = [_method_entry(m, i, base) for i, m in enumerate(d["methods"])]
    _unique([m["name"] for m in methods], "methods")
    trials = d.get("trials", 1)
    if not is_int(trials) or not 1 <= trials <= MAX_TRIALS:
        raise GrlsnamInputError("trials", trials, f"must be an integer in [1, {MAX_TRIALS}]")
    jitter = d.get("start_jitter", 0.3)
    if not is_number(jitter) or not 0 <= jitter <= 5:
        raise GrlsnamInputError("start_jitter", jitter, "must be a number in [0, 5] m")
    perts = d.get("perturbations", [{"name": "nominal", "noise": 0.0, "dynamics": 1.0}])
    if not isinstance(perts, list) or not perts:
        raise GrlsnamInputError("perturbations", perts, "must be a non-empty list of {name, noise, dynamics}")
    for i, p in enumerate(perts):
        if not isinstance(p, dict) or not isinstance(p.get("name"), str) or set(p) - {"name", "noise", "dynamics"}:
            raise GrlsnamInputError(f"perturbations[{i}]", p, "must be an object {name, noise, dynamics}")
        noise, dyn = p.get("noise", 0.0), p.get("dynamics", 1.0)
        if not (is_number(noise) and 0 <= noise <= 1) or not (is_number(dyn) and 0 < dyn <= 2):
            raise GrlsnamInputError(f"perturbations[{i}]", p, "noise in [0, 1], dynamics in (0, 2]")
    _unique([p["name"] for p in perts], "perturbations")
    desc = d.get("description", "")
    if not isinstance(desc, str):
        raise GrlsnamInputError("description", desc, "must be a string")
    reference = d.get("reference")
    if reference is not None and reference not in [m["name"] for m in methods]:
        raise GrlsnamInputError("reference", reference, f"must name one of the suite's methods {[m['name'] for m in methods]}")
    paper = d.get("paper_tables", [])
    if not isinstance(paper, list) or not all(isinstance(x, str) for x in paper) or not set(paper) <= set(PAPER_TABLES):
        raise GrlsnamInputError("paper_tables", paper, f"must be a list of {list(PAPER_TABLES)} (for a suite run on the "
                                "paper's protocol)")
    return Suite(d["name"], splits, methods, trials, float(jitter), perts, desc, reference, tuple(paper))


def load_suite(name_or_path: str) -> Suite:
    p = Path(name_or_path)
    if not p.suffix:
        if p.is_dir() and not (SUITE_DIR / f"{name_or_path}.json").exists():
            raise GrlsnamInputError("--suite", name_or_path, "is a folder, not a suite file")
        p = SUITE_DIR / f"{name_or_path}.json"
    if not p.exists():
        raise GrlsnamInputError("--suite", name_or_path, f"no such suite (built in: {sorted(q.stem for q in SUITE_DIR.glob('*.json'))})")
    return suite_from_dict(jsonio.read(p, "--suite"), p.parent)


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
    perturbation, trial, start jitter, seed, the package version and the metrics' version."""
    from grlsnam import __version__
    from grlsnam.navigation.metrics import METRICS_VERSION

    ref = job["scene_ref"]
    method = {k: v for k, v in job["method"].items() if k != "meta_policy"}  # the checkpoint counts by its bytes
    parts = {"scene": ref, "method": method, "perturbation": job["perturbation"], "trial": job["trial"],
             "start_jitter": job["start_jitter"], "seed": job["seed"], "start_seed": job["start_seed"],
             "version": __version__, "metrics": METRICS_VERSION}
    for k in ("scene_file", "dungeon"):
        if k in ref:
            parts["scene"] = {k: _file_digest(ref[k], files)} | {a: b for a, b in ref.items() if a != k}
    if job["method"].get("meta_policy"):
        parts["checkpoint"] = _file_digest(job["method"]["meta_policy"], files)
    # files of the method's own (a deep-RL policy and its record) count by their bytes, shipped or given
    for part, path in registry.get(job["method"]["method"]).digest_files(job["method"].get("params")).items():
        parts[part] = _file_digest(str(path), files)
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
                        # the jittered start depends on the scene and trial only: every method of
                        # a trial starts from the same place (like for like)
                        job = {"seed": job_seed(name), "start_seed": job_seed(f"{sp['name']}|{si}|{trial}|start"),
                               "split": sp["name"], "scene_index": si, "scene_ref": ref,
                               "method": m, "trial": trial, "perturbation": pert, "start_jitter": suite.start_jitter}
                        job["digest"] = job_digest(job, files)
                        out.append({"key": f"{name}|{job['digest']}", **job})
    return out
