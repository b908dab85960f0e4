"""An evaluation's one self-contained page, ``report.html``: the report's tables (``report.md``
rendered by ``markdown``), its figures (``fig*.png``, embedded as base64 PNG) and a replay of
every trial-0 episode with a time slider (inline SVG moved by plain JavaScript from the episodes'
data embedded as JSON; no server, no network). ``#ep=K&t=SECONDS`` in the URL opens episode K at
that time (``&view=replay``: the replay alone), and the slider keeps the hash up to date.

It also holds what reads an evaluation's output folder back (:class:`RunFolder`): its records,
the scene of each (the record's ``scene_ref`` when the runner writes one, else the suite that
report.md's command line names, matched by the record's key) and its trace (``traces/``, trial 0).
``grlsnam show`` draws one episode of a folder through it.
"""

from __future__ import annotations

import argparse
import base64
import dataclasses
import html
import io
import json
import re
import shlex
from pathlib import Path

import numpy as np

from grlsnam import jsonio
from grlsnam.errors import GrlsnamInputError


class RunFolder:
    """A ``grlsnam eval`` output folder read back: ``records`` (episodes.jsonl, in file order)."""

    def __init__(self, out_dir, field: str = "RESULTS"):
        self.path = Path(out_dir)
        self.field = field
        episodes = self.path / "episodes.jsonl"
        if not episodes.is_file():
            raise GrlsnamInputError(field, str(out_dir), "has no episodes.jsonl: not a grlsnam eval output folder")
        from .runner import read_done

        self.records = list(read_done(episodes).values())   # the runner's own reader (a line cut by a kill skipped)
        if not self.records:
            raise GrlsnamInputError(field, str(out_dir), "episodes.jsonl holds no episode")
        self._refs = None
        self._scenes = {}

    # ------------------------------------------------------------------ finding a record
    def find(self, scene: str, method: str, trial: int = 0, split: str | None = None,
             perturbation: str | None = None) -> dict:
        """The record of one episode; an unknown value is a one-line error listing what is there."""
        recs = [r for r in self.records if r.get("error") is None and "scene" in r]   # an error record has no episode
        here = list(dict.fromkeys(r["scene"] for r in recs))
        recs = [r for r in recs if r["scene"] == scene]
        if not recs:
            raise GrlsnamInputError("--scene", scene, f"not a scene of the episodes in {self.path}; scenes there: {here}")
        splits = list(dict.fromkeys(r["split"] for r in recs))
        if split is not None:
            recs = [r for r in recs if r["split"] == split]
            if not recs:
                raise GrlsnamInputError("--split", split, f"scene {scene} is in splits {splits}")
        elif len(splits) > 1:
            raise GrlsnamInputError("--scene", scene, f"is in several splits {splits}: name one with --split")
        methods = list(dict.fromkeys(r["method"] for r in recs))
        recs = [r for r in recs if r["method"] == method]
        if not recs:
            raise GrlsnamInputError("--method", method, f"not a method run on scene {scene}; methods there: {methods}")
        trials = sorted({int(r["trial"]) for r in recs})
        recs = [r for r in recs if int(r["trial"]) == trial]
        if not recs:
            raise GrlsnamInputError("--trial", trial, f"not a trial of {method} on {scene}; trials there: {trials}")
        perts = list(dict.fromkeys(r.get("perturbation", "nominal") for r in recs))
        pick = perturbation if perturbation is not None else perts[0]
        recs = [r for r in recs if r.get("perturbation", "nominal") == pick]
        if not recs:
            raise GrlsnamInputError("--perturbation", perturbation, f"perturbations there: {perts}")
        rec = recs[-1]
        if rec.get("error") or not rec.get("trajectory"):
            raise GrlsnamInputError("--method", method, f"its episode on {scene} (trial {trial}) ended in an error: "
                                    f"{rec.get('error') or 'no trajectory'}")
        return rec

    # ------------------------------------------------------------------ a record's scene and trace
    def _suite_refs(self) -> dict:
        """{(split, scene index): scene_ref} of the suite that report.md's command line names (a
        job's scene depends on its split and scene index only)."""
        if self._refs is not None:
            return self._refs
        from .evaluate import build_suite
        from .suite import jobs

        report = self.path / "report.md"
        m = re.search(r"by `(grlsnam eval[^`]*)`", report.read_text()) if report.is_file() else None
        if m is None:
            raise GrlsnamInputError(self.field, str(self.path), "its records carry no scene_ref and it has no report.md "
                                    "naming the suite: the scenes cannot be recovered")
        ap = argparse.ArgumentParser(add_help=False)
        ap.add_argument("--suite")
        ap.add_argument("--scenes", nargs="+")
        args, _ = ap.parse_known_args(shlex.split(m.group(1))[2:])
        try:
            suite = build_suite(args.suite, args.scenes)
        except GrlsnamInputError as exc:
            raise GrlsnamInputError(self.field, str(self.path), f"the suite of its command `{m.group(1)}` cannot be "
                                    f"loaded from here ({exc}): the scenes cannot be recovered") from None
        self._refs = {(j["split"], j["scene_index"]): j["scene_ref"] for j in jobs(suite)}
        return self._refs

    def scene_of(self, rec: dict):
        """The scene the record's episode ran on (its start as the episode's first point: a later
        trial's start is jittered)."""
        from .runner import load_scene_ref

        ref = rec.get("scene_ref")
        if ref is None:
            ref = self._suite_refs().get((rec["split"], rec["scene_index"]))
            if ref is None:
                raise GrlsnamInputError("--scene", rec["scene"], f"the suite no longer has scene {rec['scene_index']} "
                                        f"of split {rec['split']}: its scene cannot be recovered")
        tag = json.dumps(ref, sort_keys=True)
        if tag not in self._scenes:
            self._scenes[tag] = load_scene_ref(ref)
        scene = self._scenes[tag]
        if scene.name != rec["scene"]:
            raise GrlsnamInputError("--scene", rec["scene"], f"the suite's scene {ref} is now {scene.name!r}: "
                                    "the scene of this run cannot be recovered")
        start = rec["trajectory"][0]
        if start and all(v is not None for v in start) and not np.allclose(start, scene.start):
            scene = dataclasses.replace(scene, start=np.asarray(start, dtype=np.float64))
        return scene

    def episode(self, rec: dict) -> dict:
        """The record with its trace's heavy fields (log, rings, stage frames...) when it has one."""
        from .runner import trace_name

        ep = dict(rec)
        f = self.path / "traces" / (trace_name(rec["key"]) + ".json")
        if f.is_file():
            for k, v in json.loads(f.read_text()).items():
                ep.setdefault(k, v)
        return ep


def robot_of(rec: dict) -> str:
    """The robot a record's method drives (``"point"`` for the point variants, else ``"disc"``)."""
    from grlsnam.methods import find

    method = find(rec.get("method_kind") or rec.get("method", ""))
    return getattr(method, "robot", "disc") if method is not None else "disc"


# ---------------------------------------------------------------------------------------- the page
def _r(x, nd=3):
    """Rounded plain floats for the page's JSON (None for a non-finite one)."""
    a = np.round(np.asarray(x, dtype=np.float64), nd)
    return [None if not np.isfinite(v) else float(v) for v in a.ravel()] if a.ndim else (
        None if not np.isfinite(a) else float(a))


def _png_base64(grid: np.ndarray) -> str:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.where(grid, 150, 255).astype(np.uint8)).save(buf, format="PNG")   # row 0 = the lowest y
    return base64.b64encode(buf.getvalue()).decode()


def scene_data(scene) -> dict:
    d = {"name": scene.name, "bounds": _r(scene.bounds), "start": _r(scene.start), "goal": _r(scene.goal),
         "obstacles": [_r(o) for o in scene.obstacles]}
    if scene.occupancy is not None:
        ex = scene.occupancy.extent
        d["raster"] = {"png": _png_base64(scene.occupancy.grid), "extent": _r(ex)}
    return d


def replay_data(scene, ep: dict, robot: str, label: str, scene_id: str, max_frames: int = 300) -> dict:
    """One episode's replay: its frames (step, centre, body radius, ring, window, stage) from
    :class:`grlsnam.viz.episode_view.Timeline`."""
    from grlsnam.viz.episode_view import NEVER, Timeline

    tl = Timeline(scene, ep, robot)
    steps, _, _ = tl.plan(1.0, max_frames)
    idx = tl.indices(steps)
    c = tl.traj[idx]
    rings = [{"t": int(g["t"]), "c": _r(tl.center(int(g["t"]))), "p": _r(g["points"])} for g in tl.rings]
    ring_of = (np.maximum(np.searchsorted(tl.ring_t, steps, side="right") - 1, 0).tolist() if rings
               else [-1] * len(steps))
    stage_of = []
    for t in steps:
        fr, _ = tl.stage(t)
        stage_of.append(-1 if fr is None else next(k for k, f in enumerate(tl.frames) if f is fr))
    return {
        "label": label, "scene": scene_id, "method": ep.get("method"), "termination": ep.get("termination"),
        "success": bool(ep.get("success")), "steps": ep.get("steps"), "dt": tl.dt, "end": tl.end,
        "spl": ep.get("spl"), "path_length": ep.get("path_length"), "body": tl.kind, "body_label": tl.label,
        "sources": tl.sources,
        "t": [int(t) for t in steps], "x": _r(c[:, 0]), "y": _r(c[:, 1]),
        "r": _r(tl.radius[idx]), "ring": ring_of, "rings": rings,
        "windows": np.round(tl.windows, 3).tolist(), "senses": tl.senses,
        "sensed": [-1 if s == NEVER else int(s) for s in tl.first_sensed],
        "stages": [{"corners": _r(f["corners"]), "exit": _r(f["exit"])} for f in tl.frames], "stage": stage_of,
    }


def write_html(out_dir, max_frames: int = 300) -> Path:
    """Write ``out_dir/report.html`` from the folder's report.md, fig*.png, episodes.jsonl and
    traces; returns its path."""
    import markdown

    run = RunFolder(out_dir, "out_dir")
    out = run.path
    md = (out / "report.md").read_text() if (out / "report.md").is_file() else "# grlsnam evaluation\n\n(no report.md)\n"
    body = markdown.markdown(md, extensions=["tables"])
    title = md.splitlines()[0].lstrip("# ").strip() if md.strip() else "grlsnam evaluation"
    figs = []
    for f in sorted(out.glob("fig*.png")):
        b64 = base64.b64encode(f.read_bytes()).decode()
        figs.append(f'<figure><img alt="{html.escape(f.name)}" src="data:image/png;base64,{b64}">'
                    f"<figcaption>{html.escape(f.name)}</figcaption></figure>")
    scenes, replays, skipped = {}, [], []
    for rec in run.records:
        if int(rec.get("trial", 0)) != 0:
            continue
        if rec.get("error") or not rec.get("trajectory"):
            skipped.append(f"{rec.get('key')}: {rec.get('error') or 'no trajectory'}")
            continue
        try:
            scene = run.scene_of(rec)
        except GrlsnamInputError as exc:
            skipped.append(f"{rec.get('key')}: {exc}")
            continue
        sid = f"{rec['split']}|{rec['scene_index']}"
        scenes.setdefault(sid, scene_data(scene))
        label = f"{rec['split']} / {rec['scene']} / {rec['method']}"
        if rec.get("perturbation", "nominal") != "nominal":
            label += f" / {rec['perturbation']}"
        replays.append(replay_data(scene, run.episode(rec), robot_of(rec), label, sid, max_frames))
    data = json.dumps({"scenes": scenes, "episodes": replays}, allow_nan=False, separators=(",", ":"))
    data = data.replace("</", "<\\/")   # nothing in the data can close the script element
    skipped_html = ("<p>Not replayed: " + "; ".join(html.escape(s) for s in skipped) + "</p>") if skipped else ""
    page = PAGE.format(title=html.escape(title), report=body, figures="\n".join(figs) or "<p>(no figures)</p>",
                       data=data, skipped=skipped_html, n=len(replays))
    return jsonio.write_text(out / "report.html", page, encoding="utf-8")   # atomic: nothing half-written


PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>{title}</title>
<script>
window.onerror = function (msg, src, line, col) {{
  var e = document.getElementById("js-errors");
  if (e) {{ e.textContent += "error: " + msg + " (line " + line + ":" + col + ")\\n"; e.hidden = false; }}
}};
</script>
<style>
body {{ font-family: sans-serif; margin: 1.5em auto; max-width: 1200px; padding: 0 1em; color: #222; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.85em; }}
th, td {{ border: 1px solid #bbb; padding: 2px 6px; text-align: left; }}
th {{ background: #eee; }}
figure {{ display: inline-block; margin: 0.5em; vertical-align: top; }}
figure img {{ max-width: 560px; border: 1px solid #ddd; }}
#js-errors {{ color: #b00; }}
#view {{ width: 100%; height: auto; border: 1px solid #ccc; background: #fff; }}
#controls {{ display: flex; gap: 1em; align-items: center; flex-wrap: wrap; margin: 0.5em 0; }}
#time {{ flex: 1; min-width: 300px; }}
#clock {{ font-family: monospace; font-size: 1.1em; min-width: 7em; }}
.legend span {{ margin-right: 1.2em; font-size: 0.85em; white-space: nowrap; }}
.sw {{ display: inline-block; width: 1.4em; height: 0.8em; margin-right: 0.3em; vertical-align: middle; }}
</style></head>
<body>
<pre id="js-errors" hidden></pre>
<nav><a href="#report">tables</a> | <a href="#figures">figures</a> | <a href="#replays">episode replays</a></nav>
<section id="report">
{report}
</section>
<section id="figures"><h2>The figures</h2>
{figures}
</section>
<section id="replays"><h2>Episode replays (trial 0, {n} episodes)</h2>
<p>The true map (dashed: not sensed yet), the belief map as it grew (filled), the sensing window, the
stage frame and its exit, the path so far and the robot (the ring's logged outline, else its disc or
the point robot's margin). <code>#ep=K&amp;t=SECONDS</code> in the address opens episode K at that time (add
<code>&amp;view=replay</code> for the replay alone).</p>
{skipped}
<div id="controls">
<label>episode <select id="episode"></select></label>
<button id="play" type="button">play</button>
<label>speed <select id="speed"><option>0.25</option><option>0.5</option><option selected>1</option>
<option>2</option><option>4</option><option>8</option></select> x real time</label>
<input id="time" type="range" min="0" max="0" step="1" value="0" aria-label="time">
<span id="clock">t = 0.0 s</span>
</div>
<div id="info"></div>
<svg id="view" xmlns="http://www.w3.org/2000/svg" viewBox="0 0 1 1"></svg>
<div class="legend">
<span><i class="sw" style="border:1px dashed #999"></i>true map, not sensed yet</span>
<span><i class="sw" style="background:#404040"></i>belief map (sensed by then; A*: the true map)</span>
<span id="legend-window"><i class="sw" style="border:2px solid #9467bd"></i>sensing window</span>
<span id="legend-stage"><i class="sw" style="border:2px solid #1f77b4"></i>stage frame, &#x2715; exit</span>
<span><i class="sw" style="border-top:2px solid #ff7f0e"></i>path so far</span>
<span><i class="sw" style="border:2px solid #2ca02c;border-radius:50%"></i><b id="legend-robot" style="font-weight:normal">robot</b></span>
<span><b style="color:#2ca02c">&#x25CF;</b> start</span><span><b style="color:#d62728">&#x2605;</b> goal</span>
</div>
</section>
<script type="application/json" id="replay-data">{data}</script>
<script>
(function () {{
  "use strict";
  var DATA = JSON.parse(document.getElementById("replay-data").textContent);
  var NS = "http://www.w3.org/2000/svg";
  var svg = document.getElementById("view"), sel = document.getElementById("episode");
  var slider = document.getElementById("time"), clock = document.getElementById("clock");
  var info = document.getElementById("info"), playBtn = document.getElementById("play");
  var speedSel = document.getElementById("speed");
  var ep = null, k = 0, els = {{}}, playing = false, last = null, tNow = 0;

  function el(name, attrs, parent) {{
    var e = document.createElementNS(NS, name);
    for (var a in attrs) e.setAttribute(a, attrs[a]);
    (parent || svg).appendChild(e);
    return e;
  }}
  function pts(list) {{ return list.map(function (p) {{ return p[0].toFixed(3) + "," + p[1].toFixed(3); }}).join(" "); }}
  function pairs(flat) {{ var out = []; for (var i = 0; i + 1 < flat.length; i += 2) out.push([flat[i], flat[i + 1]]); return out; }}
  var line = {{ "vector-effect": "non-scaling-stroke", fill: "none" }};
  function merge(a, b) {{ var o = {{}}; for (var x in a) o[x] = a[x]; for (var y in b) o[y] = b[y]; return o; }}

  DATA.episodes.forEach(function (e, i) {{
    var o = document.createElement("option");
    o.value = String(i);
    o.textContent = e.label + " (" + e.termination + ", " + e.steps + " steps)";
    sel.appendChild(o);
  }});

  function build(i) {{
    ep = DATA.episodes[i];
    var sc = DATA.scenes[ep.scene], b = sc.bounds;
    while (svg.firstChild) svg.removeChild(svg.firstChild);
    var pad = 0.1, w = b[2] - b[0] + 2 * pad, h = b[3] - b[1] + 2 * pad;
    svg.setAttribute("viewBox", [b[0] - pad, -(b[3] + pad), w, h].join(" "));
    var g = el("g", {{ transform: "scale(1,-1)" }});
    els = {{ g: g }};
    if (sc.raster) {{
      var ex = sc.raster.extent;
      el("image", {{ href: "data:image/png;base64," + sc.raster.png, x: ex[0], y: ex[1], width: ex[2] - ex[0],
                     height: ex[3] - ex[1], preserveAspectRatio: "none", style: "image-rendering:pixelated" }}, g);
    }}
    el("rect", merge(line, {{ x: b[0], y: b[1], width: b[2] - b[0], height: b[3] - b[1], stroke: "#000", "stroke-width": 1.5 }}), g);
    els.obs = sc.obstacles.map(function (o) {{
      return el("circle", merge(line, {{ cx: o[0], cy: o[1], r: o[2], stroke: "#999", "stroke-width": 1,
                                         "stroke-dasharray": "4 3", class: "obstacle" }}), g);
    }});
    els.stage = el("polygon", merge(line, {{ id: "stage", stroke: "#1f77b4", "stroke-width": 1.2, "stroke-opacity": 0.6 }}), g);
    els.exit = el("path", merge(line, {{ id: "exit", stroke: "#1f77b4", "stroke-width": 2.5 }}), g);
    els.window = el("rect", merge(line, {{ id: "window", stroke: "#9467bd", "stroke-width": 1.5 }}), g);
    els.path = el("polyline", merge(line, {{ id: "path", stroke: "#ff7f0e", "stroke-width": 1.5 }}), g);
    els.robot = el("polygon", merge(line, {{ id: "robot", stroke: "#2ca02c", "stroke-width": 2,
                                             "stroke-dasharray": ep.body === "point" ? "5 3" : "none" }}), g);
    var u = Math.max(0.06, Math.max(w, h) / 150);   // markers that stay visible on a large map
    els.dot = el("circle", {{ id: "robot-centre", r: u / 2, fill: "#2ca02c" }}, g);
    el("circle", {{ cx: sc.start[0], cy: sc.start[1], r: u, fill: "#2ca02c" }}, g);
    el("path", merge(line, {{ d: star(sc.goal[0], sc.goal[1], 2 * u), fill: "#d62728", stroke: "#d62728" }}), g);
    slider.max = String(ep.t.length - 1);
    document.getElementById("legend-window").hidden = !ep.senses;   // the legend lists what is drawn
    document.getElementById("legend-stage").hidden = !ep.stages.length;
    document.getElementById("legend-robot").textContent = ep.body_label;
    info.textContent = ep.label + ": " + ep.termination + " after " + ep.steps + " steps (" +
      (ep.steps * ep.dt).toFixed(1) + " s)" + (ep.spl == null ? "" : ", SPL " + ep.spl.toFixed(3)) +
      "; robot: " + ep.body_label + "; windows: " + ep.sources.windows + "; belief: " + ep.sources.belief;
  }}
  function star(x, y, r) {{
    var d = "";
    for (var i = 0; i < 10; i++) {{
      var a = Math.PI / 2 + i * Math.PI / 5, q = i % 2 ? r * 0.45 : r;
      d += (i ? "L" : "M") + (x + q * Math.cos(a)).toFixed(3) + " " + (y + q * Math.sin(a)).toFixed(3);
    }}
    return d + "Z";
  }}
  function outline(j) {{
    var x = ep.x[j], y = ep.y[j], n = 48, p = [];
    if (ep.body === "ring" && ep.ring[j] >= 0) {{
      var g = ep.rings[ep.ring[j]], q = pairs(g.p);
      return q.map(function (s) {{ return [s[0] - g.c[0] + x, s[1] - g.c[1] + y]; }});
    }}
    for (var i = 0; i < n; i++) {{ var a = 2 * Math.PI * i / n; p.push([x + ep.r[j] * Math.cos(a), y + ep.r[j] * Math.sin(a)]); }}
    return p;
  }}
  function show(j) {{
    k = Math.max(0, Math.min(ep.t.length - 1, j));
    var t = ep.t[k];
    slider.value = String(k);
    clock.textContent = "t = " + (t * ep.dt).toFixed(1) + " s";
    els.obs.forEach(function (c, i) {{
      var s = ep.sensed[i], known = s >= 0 && s <= t;
      c.setAttribute("fill", known ? "#404040" : "none");
      c.setAttribute("stroke-opacity", known ? 0 : 1);
      c.setAttribute("class", known ? "obstacle sensed" : "obstacle");
    }});
    var w = null;
    for (var i = 0; i < ep.windows.length && ep.windows[i][0] <= t; i++) w = ep.windows[i];
    if (w) {{
      els.window.setAttribute("x", w[1] - w[3]); els.window.setAttribute("y", w[2] - w[3]);
      els.window.setAttribute("width", 2 * w[3]); els.window.setAttribute("height", 2 * w[3]);
      els.window.removeAttribute("visibility");
    }} else els.window.setAttribute("visibility", "hidden");
    var s = ep.stage[k];
    if (s >= 0) {{
      var f = ep.stages[s], e = f.exit, d = 0.08;
      els.stage.setAttribute("points", pts(pairs(f.corners)));
      els.exit.setAttribute("d", "M" + (e[0] - d) + " " + (e[1] - d) + "L" + (e[0] + d) + " " + (e[1] + d) +
                            "M" + (e[0] - d) + " " + (e[1] + d) + "L" + (e[0] + d) + " " + (e[1] - d));
      els.stage.removeAttribute("visibility"); els.exit.removeAttribute("visibility");
    }} else {{ els.stage.setAttribute("visibility", "hidden"); els.exit.setAttribute("visibility", "hidden"); }}
    var trail = [];
    for (var i2 = 0; i2 <= k; i2++) trail.push([ep.x[i2], ep.y[i2]]);
    els.path.setAttribute("points", pts(trail));
    els.robot.setAttribute("points", pts(outline(k)));
    els.dot.setAttribute("cx", ep.x[k]); els.dot.setAttribute("cy", ep.y[k]);
    document.body.setAttribute("data-replay", ep.label + " @ " + (t * ep.dt).toFixed(2));
  }}
  function frameAt(seconds) {{
    var step = seconds / ep.dt, j = 0;
    while (j + 1 < ep.t.length && ep.t[j + 1] <= step + 1e-9) j++;
    return j;
  }}
  function setHash() {{
    var h = "#ep=" + sel.value + "&t=" + (ep.t[k] * ep.dt).toFixed(2) + (/view=replay/.test(location.hash) ? "&view=replay" : "");
    if (history.replaceState) history.replaceState(null, "", h);
  }}
  function fromHash() {{
    var m = /ep=(\\d+)/.exec(location.hash), n = /t=([0-9.]+)/.exec(location.hash);
    var i = m ? Math.min(parseInt(m[1], 10), DATA.episodes.length - 1) : 0;
    if (!DATA.episodes.length) return;
    sel.value = String(i);
    build(i);
    show(n ? frameAt(parseFloat(n[1])) : 0);
    var only = /view=replay/.test(location.hash);   // the replay alone (a link to one episode, a screenshot)
    ["report", "figures"].forEach(function (id) {{ document.getElementById(id).hidden = only; }});
    document.querySelector("nav").hidden = only;
  }}
  function tick(now) {{
    if (!playing) return;
    if (last !== null) tNow += (now - last) / 1000 * parseFloat(speedSel.value);
    last = now;
    var j = frameAt(tNow);
    show(j);
    if (j >= ep.t.length - 1) {{ playing = false; playBtn.textContent = "play"; setHash(); return; }}
    requestAnimationFrame(tick);
  }}
  sel.addEventListener("change", function () {{ build(parseInt(sel.value, 10)); show(0); setHash(); }});
  slider.addEventListener("input", function () {{ show(parseInt(slider.value, 10)); setHash(); }});
  playBtn.addEventListener("click", function () {{
    playing = !playing; playBtn.textContent = playing ? "pause" : "play";
    if (playing) {{ if (k >= ep.t.length - 1) k = 0; tNow = ep.t[k] * ep.dt; last = null; requestAnimationFrame(tick); }}
    else setHash();
  }});
  window.addEventListener("hashchange", fromHash);
  fromHash();
}})();
</script>
</body></html>
"""
