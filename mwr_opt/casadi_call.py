"""A CasADi function called on numpy arrays through its buffers, without DM conversions.

``Function.__call__`` on numpy arrays builds a DM per input and output and converts
each output back (for a sparse one, ``DM.sparse()`` rebuilds its pattern every call:
3 ms for the weld NLP's row Jacobian at 500 segments). :class:`NumericFunction`
binds numpy arrays to the function's own buffers once, copies the inputs in, runs the
function and returns its outputs: dense ones as arrays of their shape, sparse ones as
scipy CSC matrices on the function's fixed pattern (the pattern's indices built once).
"""

from __future__ import annotations

import threading
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp

__all__ = ["NumericFunction"]


class NumericFunction:
    """``function`` called on float64 arrays (see the module); one call at a time (one set
    of buffers per instance, behind a lock)."""

    def __init__(self, function: ca.Function) -> None:
        self.function = function
        self._buffer, self._run = function.buffer()
        self._inputs = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self._outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self._dense = []
        for i, array in enumerate(self._inputs):
            if not function.sparsity_in(i).is_dense():
                raise ValueError(f"input {i} of {function.name()} is not dense")
            self._buffer.set_arg(i, memoryview(array))  # type: ignore[call-arg, arg-type]
        for i, array in enumerate(self._outputs):
            self._buffer.set_res(i, memoryview(array))  # type: ignore[call-arg, arg-type]
            self._dense.append(function.sparsity_out(i).is_dense())
        self._lock = threading.Lock()
        self._patterns = []
        for i in range(function.n_out()):
            sparsity = function.sparsity_out(i)
            columns, rows = sparsity.get_ccs()
            self._patterns.append(
                (np.asarray(rows, dtype=np.int32), np.asarray(columns, dtype=np.int32))
            )

    def __call__(self, *arguments: Any) -> list[Any]:
        """The outputs at ``arguments`` (each broadcast to its input's size, column by
        column): dense outputs as (rows, cols) arrays, sparse ones as CSC matrices (new
        objects each call)."""
        with self._lock:
            for array, value in zip(self._inputs, arguments, strict=True):
                array[:] = np.ravel(np.asarray(value, dtype=float), order="F")
            self._run()
            return self._results()

    def _results(self) -> list[Any]:
        results = []
        for i, array in enumerate(self._outputs):
            shape = (self.function.size1_out(i), self.function.size2_out(i))
            if self._dense[i]:
                results.append(array.reshape(shape, order="F").copy())
            else:
                rows, columns = self._patterns[i]
                results.append(sp.csc_matrix((array.copy(), rows, columns), shape=shape))
        return results
