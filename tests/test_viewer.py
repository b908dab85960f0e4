"""Looking at an episode (issue 32): ``navigate --animate`` for every method and its SPL, the
rollout figure's legend and robot disc, the GIF (belief map as it grew, sensing window, stage,
time stamp, legend, real time or a stated speed-up), legends that cover no data (trace, loss
curve), and ``grlsnam show`` on an evaluation folder."""

import json
import shutil
import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from grlsnam.navigation.sensing import circle_overlaps_window
from grlsnam.world.scene import load_scene

OBSTACLES = [[2.0, 0.25, 0.25], [2.0, 2.15, 0.25], [3.0, 0.45, 0.3], [3.0, 1.95, 0.3], [4.6, 0.25, 0.2],
             [1.2, 2.2, 0.15]]
FAR = 4   # (4.6, 0.25): no window reaches it before the robot is past x = 3.6


def run(*args):
    return subprocess.run([sys.executable, "-m", "grlsnam", *args], capture_output=True, text=True)


def write_tiny(path):
    path.write_text(json.dumps({"format": "grlsnam-scene/1", "name": "tiny", "bounds": [0, 0, 5, 2.4],
                                "start": [0.6, 1.2], "goal": [4.4, 1.2],
                                "obstacles": [{"center": o[:2], "radius": o[2]} for o in OBSTACLES]}))
    return path


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_tiny(tmp_path_factory.mktemp("scene") / "tiny.json")


@pytest.fixture(scope="module")
def cbf_run(tiny, tmp_path_factory):
    """``navigate --method cbf --animate`` once: (its folder, the process)."""
    out = tmp_path_factory.mktemp("nav") / "cbf"
    r = run("navigate", "--scene", str(tiny), "--method", "cbf", "--animate", "--quiet", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out, r


@pytest.fixture(scope="module")
def cbf_episode(tiny):
    """A cbf episode's record on the tiny scene."""
    from grlsnam import methods

    return methods.get("cbf").run_one(load_scene(tiny), 0, methods.EpisodeSettings())


def gif_durations(path) -> list:
    im = Image.open(path)
    out = []
    for k in range(im.n_frames):
        im.seek(k)
        out.append(im.info["duration"])
    return out


class Figures:
    """The figures a drawing function closes (``plt.close`` patched): what it drew, to inspect."""

    def __init__(self, monkeypatch):
        self.figs = []
        self.real = real = plt.close

        def close(fig=None):
            if fig is not None and hasattr(fig, "canvas"):
                fig.canvas.draw()
                self.figs.append(fig)
            else:
                real(fig)
        monkeypatch.setattr(plt, "close", close)


@pytest.fixture
def drawn(monkeypatch):
    figs = Figures(monkeypatch)
    yield figs
    for f in figs.figs:
        figs.real(f)


def legend_texts(ax) -> list:
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg is not None else []


# ---------------------------------------------------------------------------------------- item 1
def test_navigate_animates_a_baseline_and_reports_the_primary_spl(cbf_run):
    """cbf --animate wrote no rollout.gif (it was made only from logged rings) and said it wrote
    figures; episode.json and the summary gave spl_straight but not the primary SPL."""
    out, r = cbf_run
    ep = json.loads((out / "episode.json").read_text())
    assert (out / "rollout.gif").is_file()
    assert "rollout.gif" in r.stdout.strip().splitlines()[-1]
    for k in ("spl", "detour", "ompl_smoothness", "reference_length", "paper_spl", "paper_success"):
        assert k in ep, k
    assert ep["reference_length"] > 0
    want = ep["reference_length"] / max(ep["path_length"], ep["reference_length"]) if ep["success"] else 0.0
    assert ep["spl"] == pytest.approx(want)
    summary = json.loads(r.stdout[: r.stdout.rindex("}") + 1])
    assert summary["spl"] == ep["spl"] and "spl_straight" in summary
    # real time by default: the frames last the episode's time
    total = sum(gif_durations(out / "rollout.gif")) / 1000
    frame = max(gif_durations(out / "rollout.gif")) / 1000
    assert abs(total - ep["time_s"]) <= 2 * frame, (total, ep["time_s"])


def test_navigate_refuses_speed_without_animate(tiny, tmp_path):
    r = run("navigate", "--scene", str(tiny), "--method", "cbf", "--speed", "2", "--quiet", "--out", str(tmp_path / "n"))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "--speed" in lines[0], r.stderr
    assert not (tmp_path / "n").exists()


# ---------------------------------------------------------------------------------------- item 2
def _circle_lines(ax, centre, radius, tol=1e-6):
    """Lines of ax that are a closed circle of ``radius`` round ``centre``."""
    hits = []
    for ln in ax.get_lines():
        xy = np.asarray(ln.get_xydata(), dtype=float)
        if len(xy) >= 8 and np.allclose(np.linalg.norm(xy - centre, axis=1), radius, atol=tol):
            hits.append(ln)
    return hits


@pytest.mark.parametrize("method, radius", [("cbf", 0.35), ("cbf-point", 0.105)])
def test_rollout_legend_lists_what_is_drawn_and_the_robot_disc(tiny, drawn, tmp_path, method, radius):
    """A baseline's rollout.png listed 'stage frames' (none drawn) and drew no robot, so one could
    not see why it stopped: now its disc (the point robot: its margin) is drawn along the path."""
    from grlsnam import methods
    from grlsnam.viz.render_nav import rollout_figure

    scene = load_scene(tiny)
    m = methods.get(method)
    ep = m.run_one(scene, 0, methods.EpisodeSettings(t_max=150))
    figs = drawn
    if method == "cbf":   # the disc: the default
        rollout_figure(scene, ep, tmp_path / "r.png")
    else:
        rollout_figure(scene, ep, tmp_path / "r.png", robot=m.robot)
    ax = figs.figs[-1].axes[0]
    labels = legend_texts(ax)
    assert not any("stage" in t for t in labels), labels             # no stage frames in a baseline record
    if all(ep["sensed_true_obstacles"]):
        assert "never sensed" not in labels
    end = np.asarray(ep["trajectory"][-1])
    assert _circle_lines(ax, end, radius), f"no disc of radius {radius} at the end of the path"
    assert any(("0.35" in t) if method == "cbf" else ("0.105" in t) for t in labels), labels


def test_gif_frames_show_the_belief_map_as_it_grew(tiny, cbf_episode):
    """The GIF drew the true map in every frame, no window, no time stamp, no legend. Each frame
    now fills exactly the circles some window up to then reached, draws that window, says the time."""
    from grlsnam.viz.episode_view import Timeline
    from grlsnam.viz.render_nav import EpisodeAnimation

    scene = load_scene(tiny)
    ep = cbf_episode
    r = scene.robot
    traj = np.asarray(ep["trajectory"])
    tl = Timeline(scene, ep)
    anim = EpisodeAnimation(scene, tl, "title")
    try:
        for t in (0, 35, 107, ep["steps"]):
            anim.draw(t)
            # the local loop senses every T_y = 10 steps (before each step) at the centre, half-size r_rest + d_hat
            q = min(t, ep["steps"] - 1) // 10 * 10
            half = r.rest_radius + r.dhat
            x, y = anim.window.get_xy()
            assert np.allclose([x + half, y + half, anim.window.get_width()], [*traj[q], 2 * half])
            reached = np.zeros(len(OBSTACLES), bool)
            for s in range(0, q + 1, 10):
                reached |= circle_overlaps_window(scene.obstacles[:, :2], scene.obstacles[:, 2], traj[s], half)
            filled = anim.circles.get_facecolor()[:, 3] > 0
            assert np.array_equal(filled, reached), (t, filled, reached)
            if t == 0:
                assert not filled[FAR]
            assert anim.clock.get_text() == f"t = {t * r.dt:.1f} s"
            anim.rgb()
        assert np.array_equal(filled, ep["sensed_true_obstacles"])   # the replay ends where the episode did
        labels = [t.get_text() for t in anim.legend.get_texts()]
        assert {"sensing window", "belief map (sensed by then)", "true map, not sensed yet", "path so far"} <= set(labels)
        assert not any("stage" in t for t in labels)
    finally:
        anim.close()
    assert anim.clock.get_text() == f"t = {ep['steps'] * r.dt:.1f} s"


def test_navigator_timeline_reads_its_log(tiny):
    """The navigator's windows and stages come from its log: the replayed belief ends as the
    episode's own map did, the window is the logged one, the stage exit the logged frame's."""
    from grlsnam import methods
    from grlsnam.viz.episode_view import Timeline

    scene = load_scene(tiny)
    ep = methods.get("grlsnam").run_one(scene, 0, methods.EpisodeSettings(t_max=150))
    mask = ep.pop("sensed_true_obstacles")
    tl = Timeline(scene, ep)   # without the record's mask: the replay alone
    assert tl.sources["windows"] == "the navigator's log" and tl.kind == "ring"
    assert np.array_equal(tl.sensed(tl.end), mask)
    log = ep["log"]
    for row in (0, 57, len(log["t"]) - 2):
        t = log["t"][row]
        # the window sensed at step t (before step t + 1) is logged with step t + 1
        assert np.allclose(tl.window(t), log["window"][row + 1])
        frame, _ = tl.stage(t)
        assert frame["index"] == log["stage"][row]
    ring = tl.outline(ep["rings"][-1]["t"])
    assert np.allclose(ring, ep["rings"][-1]["points"])


@pytest.mark.parametrize("method, speed", [("grlsnam", 1.0), ("cbf", 1.0), ("cbf", 3.0), ("cbf", 2.5)])
def test_gif_plays_in_real_time_or_the_stated_speed(tiny, cbf_episode, tmp_path, method, speed):
    """A 10.7 s episode played in 3 s (one frame per logged ring, 12 frames a second, whatever dt):
    now each frame lasts its steps' dt / speed (GIF delays are whole 10 ms; the speed-up the title
    states is the one the frames give)."""
    from grlsnam import methods
    from grlsnam.viz.render_nav import rollout_gif

    scene = load_scene(tiny)
    ep = cbf_episode if method == "cbf" else methods.get(method).run_one(scene, 0, methods.EpisodeSettings(t_max=150))
    if speed == 1.0:   # the default: real time
        rollout_gif(scene, ep, tmp_path / "a.gif")
    else:
        rollout_gif(scene, ep, tmp_path / "a.gif", speed=speed)
    d = gif_durations(tmp_path / "a.gif")
    assert min(d) >= 20                           # players stretch shorter delays
    if speed == 1.0:
        assert abs(sum(d) / 1000 - ep["time_s"]) <= 2 * max(d) / 1000, (sum(d), ep["time_s"])
    from grlsnam.viz.episode_view import Timeline

    _, ms, real = Timeline(scene, ep).plan(speed)   # the speed-up the frames really give (whole 10 ms)
    if speed in (1.0, 3.0):
        assert real == pytest.approx(speed, rel=1e-9)
    assert real == pytest.approx(speed, rel=0.05)
    assert abs(sum(d) / 1000 - ep["time_s"] / real) <= 2 * ms / 1000, (sum(d), ep["time_s"], real)


# ---------------------------------------------------------------------------------------- item 3
def _covered(ax) -> list:
    """The labels of lines with a data point under ax's legend."""
    leg = ax.get_legend()
    if leg is None:
        return []
    renderer = ax.figure.canvas.get_renderer()
    box = leg.get_window_extent(renderer)
    hit = []
    for ln in ax.get_lines():
        xy = np.asarray(ln.get_xydata(), dtype=float)
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if not len(xy):
            continue
        d = ax.transData.transform(xy)
        if np.any((d[:, 0] >= box.x0) & (d[:, 0] <= box.x1) & (d[:, 1] >= box.y0) & (d[:, 1] <= box.y1)):
            hit.append(ln.get_label())
    return hit


def test_trace_legends_cover_no_curve(drawn, tmp_path):
    """trace.png's legends sat in the panels' upper right, over the weights (beta runs along the top)."""
    from grlsnam.viz.render_nav import trace_figure

    n = 300
    t = list(range(1, n + 1))
    ramp = np.linspace(0, 1, n)
    log = {"t": t, "clearance_true": (0.2 + ramp).tolist(), "clearance_sensed": (0.25 + ramp).tolist(),
           "f_goal": [2.0] * n, "f_barrier": (2 * ramp).tolist(), "beta": [2.0] * n, "lam": [1.0] * n,
           "alpha_mean": [1.5] * n, "mu": [0.1] * n, "port": [0.0] * n, "scale": (1 - 0.5 * ramp).tolist(),
           "speed": (0.5 * ramp).tolist()}
    figs = drawn
    trace_figure({"scene": "s", "log": log}, tmp_path / "t.png")
    for ax in figs.figs[-1].axes:
        assert _covered(ax) == [], (ax.get_ylabel(), _covered(ax))


def _loss_log(path, rows: int):
    lines = ["step,loss,val_loss"]
    for i in range(rows):
        lines.append(f"{i + 1},{1.0 / (i + 1) + 0.05 * (i % 3)},{0.8 / (i + 1) if i % 5 == 4 else ''}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _check_loss_axes(ax):
    batch = [ln for ln in ax.get_lines() if ln.get_label() == "train (batch)"]
    assert batch, "no train (batch) line"
    b = batch[0]
    for ln in ax.get_lines():   # no line drawn over it with the very same data (its 1-step 'mean')
        if ln is not b and ln.get_zorder() >= b.get_zorder() and len(ln.get_xdata()) == len(b.get_xdata()):
            assert not np.allclose(ln.get_ydata(), b.get_ydata()), f"{ln.get_label()!r} hides the batch line"
    assert (b.get_alpha() or 1.0) >= 0.4 and b.get_linewidth() >= 0.8
    assert _covered(ax) == []


@pytest.mark.parametrize("rows", [20, 120])
def test_loss_curve_figure_shows_the_batch_line(drawn, tmp_path, rows):
    import csv

    from grlsnam.viz.render import loss_curve_figure

    with open(_loss_log(tmp_path / "log.csv", rows), newline="") as fh:
        r = list(csv.DictReader(fh))
    figs = drawn
    loss_curve_figure([int(x["step"]) for x in r], [float(x["loss"]) for x in r],
                      [(int(x["step"]), float(x["val_loss"])) for x in r if x["val_loss"]], tmp_path / "l.png")
    _check_loss_axes(figs.figs[-1].axes[0])


def test_training_loss_curve_png_shows_the_batch_line(drawn, tmp_path):
    """training/train.py's plot_loss_curve (loss_curve.png): with 20 steps its '1-step mean' was
    drawn over the batch line, which disappeared, and its legend covered the curves. Passes once
    plot_loss_curve draws through grlsnam.viz.render.loss_curve_figure."""
    from training.train import plot_loss_curve

    figs = drawn
    plot_loss_curve(_loss_log(tmp_path / "log.csv", 20), tmp_path / "loss_curve.png")
    _check_loss_axes(figs.figs[-1].axes[0])


# ---------------------------------------------------------------------------------------- item 4
@pytest.fixture(scope="module")
def results(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("eval") / "run"
    r = run("eval", "--scenes", str(tiny), "--methods", "grlsnam,cbf,rigid-astar,cbf-point", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    return out


def _episode(results, method):
    return next(json.loads(line) for line in (results / "episodes.jsonl").read_text().splitlines()
                if json.loads(line)["method"] == method)


@pytest.mark.parametrize("method", ["cbf", "grlsnam", "rigid-astar"])
def test_show_animates_any_episode_of_an_evaluation(results, tmp_path, method):
    rec = _episode(results, method)
    out = tmp_path / f"{method}.gif"
    r = run("show", str(results), "--scene", "tiny", "--method", method, "--out", str(out), "--speed", "2")
    assert r.returncode == 0, r.stderr
    d = gif_durations(out)
    assert abs(sum(d) / 1000 - rec["time_s"] / 2) <= 2 * max(d) / 1000, (sum(d), rec["time_s"])


def test_show_reads_the_navigators_trace_and_the_scene(results):
    from eval.html_report import RunFolder
    from grlsnam.viz.episode_view import Timeline

    run_ = RunFolder(results)
    rec = run_.find("tiny", "grlsnam")
    ep = run_.episode(rec)
    assert "log" in ep and "log" not in rec
    scene = run_.scene_of(rec)
    assert scene.name == "tiny" and np.allclose(scene.obstacles, OBSTACLES)
    tl = Timeline(scene, ep)
    assert tl.sources["windows"] == "the navigator's log"
    assert np.array_equal(tl.sensed(tl.end), rec["sensed_true_obstacles"])


def test_show_still_summary(results, tmp_path):
    out = tmp_path / "s.png"
    r = run("show", str(results), "--scene", "tiny", "--method", "cbf-point", "--out", str(out))
    assert r.returncode == 0, r.stderr
    im = Image.open(out)
    assert im.format == "PNG" and im.size[0] > 300


@pytest.mark.parametrize("args, field, listed", [
    (["--scene", "nope", "--method", "cbf"], "--scene", "['tiny']"),
    (["--scene", "tiny", "--method", "dwa"], "--method", "'grlsnam'"),
    (["--scene", "tiny", "--method", "cbf", "--trial", "3"], "--trial", "[0]"),
    (["--scene", "tiny", "--method", "cbf", "--out", "x.jpg"], "--out", ".gif"),
    (["--scene", "tiny", "--method", "cbf", "--speed", "0"], "--speed", ""),
])
def test_show_bad_input_is_one_line_listing_what_is_there(results, tmp_path, args, field, listed):
    out = tmp_path / "o" / "x.gif"
    argv = [*args] if "--out" in args else [*args, "--out", str(out)]
    r = run("show", str(results), *argv)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith(f"grlsnam: error: {field}") and listed in lines[0], lines[0]
    assert not out.parent.exists()


def test_show_uses_a_records_scene_ref_and_says_when_none_can_be_found(results, tiny, tmp_path):
    """A folder without the report's command line: the scene comes from a record's scene_ref; with
    neither, one line says the scene cannot be recovered."""
    bare = tmp_path / "bare"
    (bare / "traces").mkdir(parents=True)
    recs = [json.loads(x) for x in (results / "episodes.jsonl").read_text().splitlines()]
    assert all("scene_file" in r["scene_ref"] for r in recs)          # the runner writes each record's scene_ref
    recs = [{k: v for k, v in r.items() if k != "scene_ref"} for r in recs]   # records of an older run: none
    (bare / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    r = run("show", str(bare), "--scene", "tiny", "--method", "cbf", "--out", str(tmp_path / "a.gif"))
    assert r.returncode == 2 and "cannot be recovered" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "a.gif").exists()
    (bare / "episodes.jsonl").write_text("".join(json.dumps({**r, "scene_ref": {"scene_file": str(tiny)}}) + "\n"
                                                 for r in recs))
    for f in (results / "traces").glob("*.json"):
        shutil.copy(f, bare / "traces" / f.name)
    r = run("show", str(bare), "--scene", "tiny", "--method", "grlsnam", "--out", str(tmp_path / "b.gif"))
    assert r.returncode == 0, r.stderr
    assert Image.open(tmp_path / "b.gif").n_frames > 10
