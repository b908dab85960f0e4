"""report.html (eval/html_report.py): one self-contained page per evaluation (the report's tables,
its figures, each trial-0 episode's replay), checked in a real headless browser: it loads without
a script error, the time slider (the URL's #t=...) moves the robot to where the episode had it,
and a screenshot shows the replay.

The browser is Debian's ``chromium`` (``apt-get install -y chromium``); without one the browser
tests are skipped, saying so."""

import json
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser

import numpy as np
import pytest
from PIL import Image

from .test_viewer import write_tiny

BROWSER = next((shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome") if shutil.which(b)), None)
needs_browser = pytest.mark.skipif(BROWSER is None, reason="no headless browser: apt-get install -y chromium")


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("html")
    scene = write_tiny(root / "tiny.json")
    out = root / "run"
    r = subprocess.run([sys.executable, "-m", "grlsnam", "eval", "--scenes", str(scene), "--methods",
                        "grlsnam,cbf,rigid-astar", "--out", str(out), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def page(results):
    from eval.html_report import write_html

    return write_html(results)


def records(results):
    return [json.loads(x) for x in (results / "episodes.jsonl").read_text().splitlines() if x.strip()]


class Elements(HTMLParser):
    """Every element's attributes by id, and the text of each id'd element."""

    def __init__(self):
        super().__init__()
        self.attrs, self.text, self._open = {}, {}, []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.attrs[a["id"]] = a
            self._open.append(a["id"])
        else:
            self._open.append(None)

    def handle_endtag(self, tag):
        if self._open:
            self._open.pop()

    def handle_data(self, data):
        for i in self._open:
            if i is not None:
                self.text[i] = self.text.get(i, "") + data


def dump(url: str, tmp_path, name="dom"):
    """The page's DOM after its scripts ran (headless chromium), parsed; and the browser's log."""
    r = subprocess.run([BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr", "--v=0",
                        "--virtual-time-budget=5000", f"--user-data-dir={tmp_path / (name + '-profile')}",
                        "--dump-dom", url], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    p = Elements()
    p.feed(r.stdout)
    return p, r.stdout, r.stderr


def test_the_page_holds_the_tables_figures_and_every_episode_offline(results, page):
    text = page.read_text()
    figures = sorted(results.glob("fig*.png"))
    assert figures and text.count("data:image/png;base64,") >= len(figures)
    assert "<table>" in text and "<td>grlsnam</td>" in text          # report.md's tables, as HTML tables
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text)   # nothing from a network
    assert "<link" not in text
    data = json.loads(re.search(r'<script type="application/json" id="replay-data">(.*?)</script>', text,
                                re.S).group(1).replace("<\\/", "</"))
    labels = [e["label"] for e in data["episodes"]]
    assert len(labels) == len([r for r in records(results) if r["trial"] == 0]) == 3, labels


def test_the_page_writes_nothing_half(results, tmp_path, monkeypatch):
    """A folder without episodes is refused before anything is written; a write that fails half way
    (the disk full at the rename) leaves neither a page nor its temporary file."""
    import os
    import shutil

    from eval import html_report
    from grlsnam.errors import GrlsnamInputError

    with pytest.raises(GrlsnamInputError, match="episodes.jsonl"):
        html_report.write_html(tmp_path)
    assert not (tmp_path / "report.html").exists()
    run = tmp_path / "run"
    shutil.copytree(results, run)
    (run / "report.html").unlink(missing_ok=True)

    def full(src, dst):
        raise OSError("no space left on device")

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(OSError, match="no space"):
        html_report.write_html(run)
    assert not (run / "report.html").exists() and not list(run.glob("*.tmp"))


def _index(results, page, method):
    data = json.loads(re.search(r'id="replay-data">(.*?)</script>', page.read_text(), re.S).group(1).replace("<\\/", "</"))
    return next(i for i, e in enumerate(data["episodes"]) if e["method"] == method), data


@needs_browser
def test_the_slider_moves_the_ring_in_a_browser(results, page, tmp_path):
    """#ep=K&t=... opens episode K at that time: no script error, the clock says the time, the robot
    sits where the episode had it then, and another time puts it elsewhere."""
    k, data = _index(results, page, "grlsnam")
    rec = next(r for r in records(results) if r["method"] == "grlsnam")
    ep = data["episodes"][k]
    seen = []
    for t in (0.0, 3.0):
        p, dom, log = dump(f"{page.as_uri()}#ep={k}&t={t}", tmp_path, f"t{t}")
        assert p.text.get("js-errors", "").strip() == "", p.text["js-errors"]
        assert "Uncaught" not in log, log[-2000:]
        assert p.text["clock"].strip() == f"t = {t:.1f} s"
        step = max(s for s in ep["t"] if s * ep["dt"] <= t + 1e-9)
        centre = [float(p.attrs["robot-centre"]["cx"]), float(p.attrs["robot-centre"]["cy"])]
        assert np.allclose(centre, rec["trajectory"][step], atol=2e-3), (t, centre, rec["trajectory"][step])
        ring = np.array([[float(v) for v in q.split(",")] for q in p.attrs["robot"]["points"].split()])
        assert len(ring) >= 16
        seen.append(ring)
    assert not np.allclose(seen[0].mean(axis=0), seen[1].mean(axis=0), atol=0.05)


@needs_browser
def test_a_script_error_would_show(results, page, tmp_path):
    """The error check itself: a page whose script throws shows the error in the DOM."""
    bad = tmp_path / "bad.html"
    bad.write_text(page.read_text().replace('"use strict";', '"use strict"; null.boom;', 1))
    p, _, _ = dump(bad.as_uri(), tmp_path, "bad")
    assert "error" in p.text.get("js-errors", ""), "the page's onerror did not report a thrown error"


@needs_browser
def test_a_screenshot_shows_the_replay(results, page, tmp_path):
    k, _ = _index(results, page, "cbf")
    shot = tmp_path / "replay.png"
    r = subprocess.run([BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                        "--virtual-time-budget=5000", f"--user-data-dir={tmp_path / 'shot-profile'}",
                        "--window-size=1200,900", f"--screenshot={shot}", f"{page.as_uri()}#ep={k}&t=2&view=replay"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and shot.is_file(), r.stderr[-2000:]
    im = np.asarray(Image.open(shot).convert("RGB"), dtype=np.int32)
    assert im.shape[:2] == (900, 1200)
    dark = np.mean(im.sum(axis=2) < 3 * 200)
    green = np.mean((im[..., 1] > 120) & (im[..., 0] < 100) & (im[..., 2] < 100))   # the robot's outline
    assert dark > 0.01 and green > 1e-4, (dark, green)
