"""The public API: every exported name resolves, and the package imports cheaply."""

from __future__ import annotations

import subprocess
import sys

import pytest

import mwr_opt


@pytest.mark.parametrize("name", mwr_opt.__all__)
def test_every_exported_name_resolves(name):
    assert getattr(mwr_opt, name) is not None


def test_all_is_sorted():
    assert mwr_opt.__all__ == sorted(mwr_opt.__all__)


def test_unknown_attribute_raises_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = mwr_opt.nope


def test_import_does_not_load_casadi_or_pinocchio():
    code = "import sys, mwr_opt; print('casadi' in sys.modules, 'pinocchio' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
