"""docs/gradients.md's torch-bridge section cannot rot: its table of inputs and outputs is the
code's (names, order, shapes, and the tensors a rollout really returns), and its worked example
runs as it stands and prints what the doc shows."""

import contextlib
import io
import re
from pathlib import Path

import numpy as np
import pytest
import torch
import warp as wp

from grlsnam import physics as ph
from grlsnam.physics import bridge
from grlsnam.physics import gradcheck as gc

DOC = Path(__file__).resolve().parent.parent / "docs" / "gradients.md"


def _after(marker: str, fence: str) -> str:
    """The first fenced block (```<fence>) after the line that starts with ``marker``."""
    text = DOC.read_text()
    at = text.index(marker)
    m = re.compile(r"^```" + fence + r"\n(.*?)^```", re.S | re.M).search(text, at)
    assert m is not None, f"no ```{fence} block after {marker!r}"
    return m.group(1)


def _table_rows() -> list:
    text = DOC.read_text()
    at = text.index("<!-- bridge-io")
    rows = []
    for line in text[at:].splitlines()[1:]:
        if rows and not line.startswith("|"):
            break
        if line.startswith("|") and not line.startswith("|---") and not line.startswith("| name"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows.append((cells[0].strip("`"), cells[1], cells[2]))
    return rows


def test_the_docs_table_is_the_bridges_inputs_and_outputs():
    want = ([(n, "initial", bridge.format_shape(bridge.INPUT_SHAPES[n])) for n in bridge.STATE_INPUTS]
            + [(n, "controls", bridge.format_shape(bridge.INPUT_SHAPES[n])) for n in bridge.CONTROL_INPUTS]
            + [(n, "output", bridge.format_shape(bridge.OUTPUT_SHAPES[n])) for n in bridge.OUTPUTS]
            + [(n, "per step", bridge.format_shape(bridge.OUTPUT_SHAPES[n])) for n in bridge.STEP_OUTPUTS])
    assert _table_rows() == want


def test_the_shape_table_is_what_a_rollout_takes_and_returns():
    """INPUT_SHAPES / OUTPUT_SHAPES (the doc's table) against real tensors: initial_from_state
    makes the initial shapes, a rollout returns the output shapes, all float64."""
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = gc.check_scene(model, with_raster=False)
    engine = bridge.RolloutEngine(model, world, goal=gc.CHECK_GOALS, horizon=3)
    assert engine.dims == {"B": 2, "n_ctrl": 20, "n_max": 3, "T": 3, "T+1": 4}
    initial = bridge.initial_from_state(gc.check_state(model, world.batch, momenta=True))
    f = lambda name, value: torch.full(engine.shape(name), value, dtype=torch.float64)
    controls = {"beta": f("beta", 2.0), "lam": f("lam", 1.0), "alpha": f("alpha", 1.5), "mu": f("mu", 0.1),
                "port": f("port", 0.0), "goal": torch.tensor(gc.CHECK_GOALS)}
    for name in bridge.STATE_INPUTS:
        assert tuple(initial[name].shape) == engine.shape(name) and initial[name].dtype == torch.float64, name
    for name in bridge.CONTROL_INPUTS:
        assert tuple(controls[name].shape) == engine.shape(name), name
    out = bridge.warp_rollout(engine, initial, controls)
    assert list(out) == list(bridge.OUTPUTS + bridge.STEP_OUTPUTS)
    for name, value in out.items():
        assert tuple(value.shape) == engine.shape(name, output=True) and value.dtype == torch.float64, name


def test_the_worked_example_runs_and_agrees_with_its_finite_difference():
    code = _after("<!-- example:", "python")
    shown = _after("<!-- example-output", "").strip()
    printed = io.StringIO()
    namespace = {"__name__": "docs_example"}
    with contextlib.redirect_stdout(printed):
        exec(compile(code, str(DOC), "exec"), namespace)
    assert namespace["rel"] < 1e-6
    pattern = (r"\|c_T - x_g\| = ([-\d.]+) m; d/d beta: tape ([-\d.]+), finite difference ([-\d.]+), "
               r"rel. error ([\d.e+-]+)")
    got = re.fullmatch(pattern, printed.getvalue().strip())
    doc = re.fullmatch(pattern, shown)
    assert got and doc, (printed.getvalue(), shown)
    # the doc's numbers are this code's (to the digits shown; rounding of another build aside)
    for g, d in zip(got.groups()[:3], doc.groups()[:3]):
        assert float(g) == pytest.approx(float(d), rel=1e-6, abs=2e-8)
    assert float(got.group(2)) < 0 and float(doc.group(4)) < 1e-6
