"""The command line a run was started with: what records keep, and what a Ctrl-C prints to continue;
and the ``--help`` description of a ``python -m`` tool."""

from __future__ import annotations

import shlex
import sys


def invocation(args=None) -> str:
    """``grlsnam ...`` as given (``args.argv``: the list ``grlsnam.cli.main`` parsed, else
    ``sys.argv``), quoted so that it can be pasted back into a shell."""
    argv = getattr(args, "argv", None)
    return "grlsnam " + shlex.join(sys.argv[1:] if argv is None else argv)


def resume_command(command: str) -> str:
    """The command that continues an interrupted run: the same one with ``--resume``."""
    return command if "--resume" in shlex.split(command) else command + " --resume"


def doc_summary(doc: str) -> str:
    """The first paragraph of a module docstring as one line: a ``python -m`` tool's ``--help``
    description (its first line alone stops mid-sentence when the sentence wraps)."""
    return " ".join((doc or "").strip().split("\n\n")[0].split())
