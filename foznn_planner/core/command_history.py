# SPDX-License-Identifier: Apache-2.0
"""The commands the planner published, kept for its latency compensation (pure, preallocated).

A ring buffer of (clock time [s], joint-velocity command [rad/s] (n,)); :meth:`integral` is how
far an arm that applies each command until the next one moved over a time interval -- the
Smith-predictor term that brings a joint state of age a forward to now.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from . import _planner_kernels as _pk
from ._kernels import bind_overload
from .problem import Array

__all__ = ["CommandHistory"]


class CommandHistory:
    """The last ``size`` commands of n joints (no allocation after construction)."""

    def __init__(self, n: int, size: int = 512) -> None:
        self._t = np.full(size, -math.inf)
        self._v = np.zeros((size, n))
        # the newest entry's ring index, in an array the record (here or in a compiled
        # caller, :func:`._planner_kernels.record_command`) advances; read through a memoryview
        self._newest = np.zeros(1, dtype=np.int64)
        self._index = memoryview(self._newest)
        self._out = np.zeros(n)
        # the loops bound to these buffers' types (without numba, the same loops in Python)
        self._integral = bind_overload(
            _pk.history_integral, self._t, self._v, 0, 0.0, 0.0, self._out
        )
        self._record = bind_overload(
            _pk.record_command, self._t, self._v, self._newest, 0.0, self._out
        )

    @property
    def newest(self) -> int:
        """The ring index of the newest command (what :func:`._planner_kernels.history_integral`
        starts from)."""
        return self._index[0]

    def compiled_operands(self) -> tuple[Array, Array, Array, Array]:
        """The ring's arrays for a compiled caller of :func:`._planner_kernels.history_integral`
        and :func:`._planner_kernels.record_command`: the times [s] (size,), the commands
        [rad/s] (size, n), the integral's output (n,) and the newest entry's index (1,)
        int64 (allocated once; a caller writes the output, and records with
        :func:`._planner_kernels.record_command`, as :meth:`record` does)."""
        return self._t, self._v, self._out, self._newest

    def clear(self) -> None:
        """Forget every command."""
        self._t[:] = -math.inf
        self._v[:] = 0.0

    def record(self, t: float, velocities: ArrayLike) -> None:
        """Remember the command published at clock time t [s] (ignored for non-finite t)."""
        if not math.isfinite(t):
            return
        v = np.ascontiguousarray(velocities, dtype=float)
        if v.shape != self._out.shape:  # (the loop writes v.shape[0] entries of a row)
            raise ValueError(f"a command has {self._out.shape[0]} entries, got shape {v.shape}")
        self._record(self._t, self._v, self._newest, float(t), v)

    def integral(self, t0: float, t1: float) -> Array:
        """Integral of the published command over [t0, t1] [rad] (n,), each command holding
        until the next one; a view refilled by the next call (one loop,
        :func:`._planner_kernels.history_integral`)."""
        self._integral(self._t, self._v, self._index[0], float(t0), float(t1), self._out)
        return self._out
