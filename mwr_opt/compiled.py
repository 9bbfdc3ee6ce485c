"""A CasADi step function compiled to C as a whole step loop, cached on disk.

:func:`compiled_loop` turns a step ``function(x, u_1 … u_m) -> (x', info)`` into a
shared library whose ``mwr_loop`` runs n steps in C (``x_{k+1} = f(x_k, u_k)``,
exactly what ``function.mapaccum(n)`` computes, without CasADi's per-step virtual
machine). The library is built once with the system's C compiler and kept in the
user's cache directory (``$XDG_CACHE_HOME/mwr-opt``, by default ``~/.cache/mwr-opt``),
under a name keyed by the SHA-256 of its C source, the package version, the CasADi
version, the compiler and its flags: the source holds the geometry's numbers, so a
different geometry, orientation or formula never reuses a library.

The cache, the build and the checks are :func:`cached_library`'s, which the servo
kernel (:mod:`mwr_opt.servo_kernel`) shares. Every library is checked against
``function`` itself at a fixed input before it is used; a cached library that does
not load or does not agree is rebuilt. Where no compiler is present, compiling
fails, or the cache directory cannot be written, :func:`compiled_loop` returns None
and the caller keeps CasADi's own evaluation (logged at debug level only: the
results are the same either way).
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import casadi as ca
import numpy as np
import platformdirs

__all__ = ["CompiledLoop", "cache_directory", "cached_library", "compiled_loop", "compiler"]

logger = logging.getLogger(__name__)

FLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")
"""C compiler flags: IEEE arithmetic as CasADi's own evaluation does it (no fused
multiply-add, no fast-math), so the compiled loop gives the same numbers."""

COMPILE_TIMEOUT_S = 120.0
"""Longest a compilation may take before the compiled path is given up [s]."""

TOLERANCE = 1e-12
"""Largest difference (absolute and relative) the check allows between the library and
the CasADi function at the check input."""

_DRIVER = """
#include <stddef.h>
int mwr_loop(long long n, const double *x0, const double *const *inputs,
             const long long *widths, double *states, double *info) {{
  const casadi_real *arg[{sz_arg}];
  casadi_real *res[{sz_res}];
  casadi_int iw[{sz_iw} + 1];
  casadi_real w[{sz_w} + 1];
  long long k, i;
  for (i = 0; i < {sz_arg}; ++i) arg[i] = 0;
  for (i = 0; i < {sz_res}; ++i) res[i] = 0;
  for (k = 0; k < n; ++k) {{
    arg[0] = k == 0 ? x0 : states + (k - 1) * {n_state};
    for (i = 0; i < {n_inputs}; ++i) arg[i + 1] = inputs[i] + k * widths[i];
    res[0] = states + k * {n_state};
    res[1] = info + k * {n_info};
    if ({name}(arg, res, iw, w, 0)) return 1;
  }}
  return 0;
}}
"""


def cache_directory() -> Path:
    """The folder of the compiled libraries: ``mwr-opt`` in the user's cache directory."""
    return Path(platformdirs.user_cache_dir("mwr-opt", appauthor=False))


def compiler() -> str | None:
    """The C compiler (``$CC``, else ``cc``, else ``gcc``), or None where there is none."""
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name:
            found = shutil.which(name)
            if found:
                return found
    return None


@dataclass(frozen=True, eq=False)
class CompiledLoop:
    """``run(n, x0, inputs, states, info)``: n steps of the compiled step function.

    x0: (n_state,) the state before the first step; inputs: one C-contiguous float64
    array per step input, (n, width) or (n,); states: (n, n_state) and info:
    (n, n_info), filled with each step's outputs. path: the library.
    """

    path: Path
    widths: tuple[int, ...]
    state_size: int
    info_size: int
    _function: object  # the ctypes function mwr_loop (the library stays loaded with it)

    def run(
        self, n: int, x0: np.ndarray, inputs: list[np.ndarray], states: np.ndarray, info: np.ndarray
    ) -> None:
        """Run n steps (the arrays are written in place; see the class)."""
        self.bind(n, x0, inputs, states, info)()

    def bind(
        self, n: int, x0: np.ndarray, inputs: list[np.ndarray], states: np.ndarray, info: np.ndarray
    ) -> Callable[[], None]:
        """``run`` with these arrays as a call without arguments (the arrays must stay alive,
        at the same place: the call reads and writes their memory)."""
        for array in (x0, *inputs, states, info):
            if array.dtype != np.float64 or not array.flags.c_contiguous:
                raise ValueError("the compiled loop takes C-contiguous float64 arrays")
        if len(inputs) != len(self.widths) or any(
            array.size < n * width for array, width in zip(inputs, self.widths, strict=True)
        ):
            raise ValueError(f"the compiled loop takes {len(self.widths)} inputs of n rows")
        if x0.size != self.state_size or states.size < n * self.state_size:
            raise ValueError(f"the compiled loop's states have {self.state_size} values a step")
        if info.size < n * self.info_size:
            raise ValueError(f"the compiled loop's info has {self.info_size} values a step")
        arguments = (
            ctypes.c_longlong(n),
            ctypes.c_void_p(x0.ctypes.data),
            (ctypes.c_void_p * len(inputs))(*(array.ctypes.data for array in inputs)),
            (ctypes.c_longlong * len(self.widths))(*self.widths),
            ctypes.c_void_p(states.ctypes.data),
            ctypes.c_void_p(info.ctypes.data),
        )
        function, path = self._function, self.path

        def call() -> None:
            if function(*arguments):  # type: ignore[operator]
                raise RuntimeError(f"the compiled step loop {path} failed")  # pragma: no cover

        return call


def _source(function: ca.Function) -> str:
    """The C source of ``function`` and of the loop driver around it."""
    generator = ca.CodeGenerator(f"{function.name()}.c", {"with_header": False})
    generator.add(function)
    return generator.dump() + _DRIVER.format(
        name=function.name(),
        sz_arg=function.sz_arg(),
        sz_res=function.sz_res(),
        sz_iw=function.sz_iw(),
        sz_w=function.sz_w(),
        n_state=function.nnz_out(0),
        n_info=function.nnz_out(1),
        n_inputs=function.n_in() - 1,
    )


def _key(source: str, cc: str) -> str:
    from mwr_opt import __version__

    text = "\n".join([__version__, ca.CasadiMeta.version(), cc, *FLAGS, source])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _load(path: Path, function: ca.Function) -> CompiledLoop:
    """The library of ``function`` at ``path`` (OSError or AttributeError when it does not
    load)."""
    library = ctypes.CDLL(str(path))
    loop = library.mwr_loop
    loop.restype = ctypes.c_int
    widths = tuple(function.nnz_in(i) for i in range(1, function.n_in()))
    return CompiledLoop(path, widths, function.nnz_in(0), function.nnz_out(1), loop)


def _agrees(loop: CompiledLoop, function: ca.Function) -> bool:
    """Whether the library gives ``function``'s outputs at a fixed input (two steps)."""
    rng = np.random.default_rng(20240607)
    x0 = rng.uniform(-1.0, 1.0, function.nnz_in(0))
    inputs = [rng.uniform(-1.0, 1.0, (2, width)) for width in loop.widths]
    states = np.zeros((2, function.nnz_out(0)))
    info = np.zeros((2, function.nnz_out(1)))
    loop.run(2, x0, inputs, states, info)
    x = x0
    for k in range(2):
        x_next, row = function(x, *(u[k] for u in inputs))
        expected = [np.asarray(x_next).ravel(), np.asarray(row).ravel()]
        for got, want in zip((states[k], info[k]), expected, strict=True):
            if not np.allclose(got, want, rtol=TOLERANCE, atol=TOLERANCE, equal_nan=True):
                return False
        x = expected[0]
    return True


def _build(source: str, cc: str, directory: Path, target: Path) -> Path:
    """Compile ``source`` into a new file beside ``target``; the new file's path."""
    handle, built = tempfile.mkstemp(prefix=f".{target.stem}-", suffix=".so", dir=directory)
    os.close(handle)
    try:
        with tempfile.TemporaryDirectory(prefix="mwr-opt-cc-") as work:
            c_file = Path(work) / "loop.c"
            c_file.write_text(source)
            subprocess.run(
                [cc, *FLAGS, str(c_file), "-o", built, "-lm"],
                check=True,
                capture_output=True,
                timeout=COMPILE_TIMEOUT_S,
            )
    except BaseException:
        Path(built).unlink(missing_ok=True)
        raise
    return Path(built)


_Library = TypeVar("_Library")


def cached_library(
    name: str,
    source: str,
    load: Callable[[Path], _Library],
    agrees: Callable[[_Library], bool],
) -> _Library | None:
    """The library of C ``source`` from the cache directory, else built there; or None.

    name: the file name's stem; load: the library at a path as the caller's object
    (a dataclass with a ``path`` field; OSError or AttributeError where it does not
    load); agrees: whether a loaded library gives the numbers it should. A cached
    library with the same key that loads and agrees is used; otherwise the source is
    compiled beside its final name, loaded under that new name (never a stale handle),
    checked, then renamed into place. None where there is no compiler, compiling
    fails, the cache directory cannot be written or the new library disagrees
    (logged at debug level: the caller keeps its own evaluation).
    """
    cc = compiler()
    if cc is None:
        logger.debug("no C compiler: %s is not compiled", name)
        return None
    directory = cache_directory()
    target = directory / f"{name}-{_key(source, cc)}.so"
    if target.is_file():
        try:
            library = load(target)
            if agrees(library):
                return library
        except (OSError, AttributeError):
            pass
        logger.debug("cached library %s is unusable: rebuilding it", target)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        built = _build(source, cc, directory, target)
    except (OSError, subprocess.SubprocessError) as error:
        logger.debug("%s not compiled (%s)", name, error)
        return None
    try:
        library = load(built)
        agreed = agrees(library)
    except (OSError, AttributeError) as error:
        logger.debug("compiled %s does not load (%s)", name, error)
        agreed = False
    if not agreed:
        built.unlink(missing_ok=True)
        logger.debug("compiled %s disagrees with its reference: not used", name)
        return None
    try:
        os.replace(built, target)
    except OSError:
        built.unlink(missing_ok=True)
        return library  # usable now (the file stays open), not cached
    return dataclasses.replace(library, path=target)  # type: ignore[type-var]


@functools.lru_cache(maxsize=64)
def compiled_loop(function: ca.Function) -> CompiledLoop | None:
    """``function``'s step loop compiled and checked (see the module), or None.

    function: ``f(x, u_1 … u_m) -> (x', info)`` with dense inputs and outputs; x and x'
    of the same size. The library comes from :func:`cached_library`, checked against
    ``function`` at a fixed input; None means CasADi's own evaluation.
    """
    return cached_library(
        function.name(),
        _source(function),
        lambda path: _load(path, function),
        lambda loop: _agrees(loop, function),
    )
