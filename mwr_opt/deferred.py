"""Importing a library whose plotting helpers import ``matplotlib.pyplot`` without paying for it.

toppra imports ``matplotlib.pyplot`` at its own import, for helpers that plot
(``inspect``, ``plot_parametrization``) and that mwr-opt never calls; pyplot and
matplotlib take 0.3–0.6 s to import, more than the rest of a first plan. Inside
:func:`pyplot_deferred` an ``import matplotlib.pyplot`` that would load them gets a
stand-in module instead, which imports the real one at its first attribute read (so
the helpers still plot when called). The stand-ins leave ``sys.modules`` when the
block ends: any later import gets the real modules. Where pyplot is loaded already,
the block changes nothing.
"""

from __future__ import annotations

import contextlib
import importlib
import sys
import types
from collections.abc import Iterator
from typing import Any

__all__ = ["DeferredModule", "pyplot_deferred"]


class DeferredModule(types.ModuleType):
    """Stands for the module of its name: the first attribute read imports the real one."""

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):  # the import machinery's probes: no import for them
            raise AttributeError(name)
        return getattr(importlib.import_module(self.__name__), name)


@contextlib.contextmanager
def pyplot_deferred() -> Iterator[None]:
    """Within the block, ``import matplotlib.pyplot`` gives a :class:`DeferredModule`."""
    if "matplotlib.pyplot" in sys.modules:
        yield
        return
    stand_ins: dict[str, types.ModuleType] = {
        "matplotlib.pyplot": DeferredModule("matplotlib.pyplot")
    }
    if "matplotlib" not in sys.modules:
        parent = DeferredModule("matplotlib")
        parent.pyplot = stand_ins["matplotlib.pyplot"]  # type: ignore[attr-defined]
        stand_ins["matplotlib"] = parent
    sys.modules.update(stand_ins)
    try:
        yield
    finally:
        for name, module in stand_ins.items():
            if sys.modules.get(name) is module:
                del sys.modules[name]
