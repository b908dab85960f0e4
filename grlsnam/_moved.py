"""The module paths of releases before the package layout (``grlsnam.navigator``,
``grlsnam.scene``, ...) keep working: each old name is an alias of the module's new home
(the very same module object), so user code and saved references need no change."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

# old name (under grlsnam) -> new home (under grlsnam); docs/architecture.md lists them
MOVED = {
    "scene": "world.scene", "generators": "world.generators", "families": "world.families",
    "dungeon": "world.dungeon", "grid_path": "world.grid_path",
    "bridge": "physics.bridge", "gradcheck": "physics.gradcheck", "recorded_tape": "physics.recorded_tape",
    "sensing": "navigation.sensing", "stages": "navigation.stages", "policies": "navigation.policies",
    "adaptation": "navigation.adaptation", "meta_policy": "navigation.meta_policy",
    "navigator": "navigation.navigator", "episode": "navigation.episode", "metrics": "navigation.metrics",
    "meta_policy_net": "learning.meta_policy_net",
    "render": "viz.render", "render_nav": "viz.render_nav", "field": "viz.field",
}


class _AliasFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Resolves ``grlsnam.<old>`` to the module at its new path (importlib records the module
    under the old name too; its own ``__spec__`` is put back)."""

    def find_spec(self, fullname, path=None, target=None):
        head, _, old = fullname.partition(".")
        if head == "grlsnam" and old in MOVED:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        module = importlib.import_module("grlsnam." + MOVED[spec.name.partition(".")[2]])
        spec.loader_state = module.__spec__   # per import (two threads may import aliases at once)
        return module

    def exec_module(self, module):
        module.__spec__ = module.__spec__.loader_state   # importlib set the alias's spec on it


def install():
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _AliasFinder())   # before any finder that knows the old files
