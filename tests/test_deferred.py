"""mwr_opt.deferred: toppra imported without loading matplotlib.pyplot, which still works."""

from __future__ import annotations

import json
import subprocess
import sys
import types

import pytest

from mwr_opt.deferred import DeferredModule, pyplot_deferred

_FRESH = """
import json, sys
import mwr_opt.retime
loaded_at_import = "matplotlib.pyplot" in sys.modules or "matplotlib" in sys.modules
import toppra.algorithm.algorithm as algorithm
stand_in = type(algorithm.plt).__name__
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
print(json.dumps({
    "loaded_at_import": loaded_at_import,
    "stand_in": stand_in,
    "real_after": type(sys.modules["matplotlib.pyplot"]).__name__,
    "same_plot": algorithm.plt.plot is plt.plot,
}))
"""


def test_toppra_import_leaves_pyplot_unloaded_and_its_helpers_working():
    result = subprocess.run(
        [sys.executable, "-c", _FRESH], capture_output=True, text=True, check=True
    )
    answer = json.loads(result.stdout.splitlines()[-1])
    assert answer == {
        "loaded_at_import": False,
        "stand_in": "DeferredModule",
        "real_after": "module",
        "same_plot": True,
    }


def test_stand_ins_leave_sys_modules_after_the_block(monkeypatch):
    monkeypatch.delitem(sys.modules, "matplotlib.pyplot", raising=False)
    monkeypatch.delitem(sys.modules, "matplotlib", raising=False)
    with pyplot_deferred():
        import matplotlib.pyplot as plt

        assert isinstance(plt, DeferredModule)
        assert isinstance(sys.modules["matplotlib"], DeferredModule)
    assert "matplotlib.pyplot" not in sys.modules and "matplotlib" not in sys.modules


def test_a_loaded_pyplot_is_left_alone(monkeypatch):
    real = types.ModuleType("matplotlib.pyplot")
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", real)
    with pyplot_deferred():
        assert sys.modules["matplotlib.pyplot"] is real
    assert sys.modules["matplotlib.pyplot"] is real


def test_a_dunder_probe_does_not_import():
    stand_in = DeferredModule("mwr_opt_no_such_module")
    with pytest.raises(AttributeError):
        _ = stand_in.__wrapped__
    with pytest.raises(ModuleNotFoundError):
        _ = stand_in.anything
