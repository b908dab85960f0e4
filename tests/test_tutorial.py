"""docs/tutorial.md's commands, every one, in order, in a fresh folder: the first hour works."""

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TUTORIAL = ROOT / "docs" / "tutorial.md"


def tutorial_commands() -> list[str]:
    """The lines of the tutorial's ``sh`` blocks, in order."""
    blocks = re.findall(r"```sh\n(.*?)```", TUTORIAL.read_text(), flags=re.S)
    return [line.strip() for b in blocks for line in b.splitlines() if line.strip()]


def test_the_tutorial_names_each_step_once():
    cmds = tutorial_commands()
    assert [c.split()[1] for c in cmds] == ["scene", "scene", "navigate", "navigate", "gradcheck", "eval", "show", "train"]
    assert all(c.startswith("grlsnam ") for c in cmds)


def test_every_tutorial_command_runs_and_writes_what_the_text_says(tmp_path):
    for cmd in tutorial_commands():
        # from the repository root, as the tutorial says; its my/ folder here in a fresh one
        args = [str(ROOT / a) if a.startswith("training/configs/") else a for a in shlex.split(cmd)[1:]]
        r = subprocess.run([sys.executable, "-m", "grlsnam", *args], cwd=tmp_path, capture_output=True,
                           text=True, timeout=600)
        assert r.returncode == 0, f"{cmd}\n{r.stderr[-2000:]}"
        if cmd.startswith("grlsnam gradcheck"):
            assert "checks passed" in r.stdout
    my = tmp_path / "my"
    assert (my / "gates-3.png").is_file()
    for d in ("nav", "cbf"):
        ep = json.loads((my / d / "episode.json").read_text())
        assert ep["spl"] is not None or not ep["success"]
        assert (my / d / "rollout.gif").stat().st_size > 0 and (my / d / "rollout.png").is_file()
    assert (my / "nav" / "trace.png").is_file()
    assert json.loads((my / "cbf" / "episode.json").read_text())["method"] == "cbf"
    recs = [json.loads(line) for line in (my / "eval" / "episodes.jsonl").read_text().splitlines()]
    assert sorted(r["method"] for r in recs) == ["cbf", "grlsnam"]
    assert all((my / "eval" / f).is_file() for f in ("summary.csv", "report.md", "report.html"))
    assert (my / "eval-cbf.gif").stat().st_size > 0
    assert (my / "train" / "meta_policy.pt").is_file()
