import os
import subprocess
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

DATA = Path(__file__).parent / "data"


def pytest_addoption(parser):
    parser.addoption(
        "--start-offset", default="0,0", metavar="DX,DY",
        help="move the start of every episode the tests run by (DX, DY) metres (default 0,0): an episode is "
             "chaotic, so e.g. 1e-6,1e-6 checks that no test holds for one trajectory only. It reaches scenes "
             "built in this process, process-pool and Ray workers and `python -m grlsnam` subprocesses; "
             "see tests/_start_offset.py for how, and for what it cannot reach.")


def pytest_configure(config):
    from tests import _start_offset as so

    try:
        dx, dy = so.parse(config.getoption("--start-offset"))
    except ValueError as exc:
        raise pytest.UsageError(str(exc)) from None
    if not (dx or dy):
        return   # the default: nothing is patched, every command runs as written
    # what the workers and subprocesses read: the offset, and where to import tests._start_offset from
    os.environ[so.ENV] = f"{dx!r},{dy!r}"
    os.environ["PYTHONPATH"] = os.pathsep.join([so.ROOT, *filter(None, [os.environ.get("PYTHONPATH")])])
    so.install(dx, dy)
    subprocess.Popen = _offset_popen(subprocess.Popen, so)


def pytest_report_header(config):
    from tests import _start_offset as so

    dx, dy = so.parse(config.getoption("--start-offset"))
    return f"start offset: ({dx!r}, {dy!r}) m (tests/_start_offset.py)" if (dx or dy) else None


def _offset_popen(popen, so):
    """``[sys.executable, "-m", "grlsnam", ...]`` runs as ``python -m tests._start_offset ...``: the
    same CLI, with the offset installed first (the environment carries the offset)."""

    class OffsetPopen(popen):
        def __init__(self, args, *a, **kw):
            if isinstance(args, (list, tuple)) and len(args) >= 3 and list(args[1:3]) == ["-m", "grlsnam"]:
                args = [args[0], "-m", "tests._start_offset", *args[3:]]
                if kw.get("env") is not None:
                    kw["env"] = {**kw["env"], so.ENV: os.environ[so.ENV], "PYTHONPATH": os.environ["PYTHONPATH"]}
            super().__init__(args, *a, **kw)

    return OffsetPopen


@pytest.fixture
def exact_starts():
    """For a test of how a start is made (not of an episode): scenes built during it keep the
    start they are given, whatever ``--start-offset`` says."""
    from tests import _start_offset as so

    saved = so._offset
    so._offset = None
    try:
        yield
    finally:
        so._offset = saved
