# SPDX-License-Identifier: Apache-2.0
"""Time-variant quadratic programs (TVQP, paper eq. 2).

    min_y  y^T Omega(t) y / 2 + p(t)^T y
    s.t.   A(t) y = b(t),   C(t) y <= d(t)

A problem is anything that implements :class:`TVQP`: it reports its sizes ``n`` (variables),
``m`` (equalities), ``l`` (inequalities) and, at a time ``t``, the data and their time derivatives
as a :class:`QPData` pair.  The derivatives may depend on the current primal state ``y``; that is
how the cyclic-motion problem of eq. 21 states ``p_dot = mu * theta_dot = mu * y``.

:class:`FunctionTVQP` builds a problem from plain callables.  Where no analytic derivative is
given it falls back to a central finite difference in time with step ``fd_step`` (default
1e-6 s; error O(fd_step^2) for smooth data, about 1e-10 relative here).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def readonly(a: Array) -> Array:
    """``a`` marked read-only (a shared constant block, or rows the compiled kernels must
    see as one array type), returned."""
    a.flags.writeable = False
    return a


__all__ = [
    "STRUCTURES",
    "TVQP",
    "Array",
    "FunctionTVQP",
    "QPData",
    "check_shapes",
    "check_structure",
]


@dataclass
class QPData:
    """The six arrays of eq. 2 at one instant (or their time derivatives).

    Shapes: ``Omega`` (n, n), ``p`` (n,), ``A`` (m, n), ``b`` (m,), ``C`` (l, n), ``d`` (l,).
    """

    Omega: Array
    p: Array
    A: Array
    b: Array
    C: Array
    d: Array

    @property
    def sizes(self) -> tuple[int, int, int]:
        """``(n, m, l)``."""
        return self.p.shape[0], self.b.shape[0], self.d.shape[0]

    def is_finite(self) -> bool:
        """True when every entry of every array is finite."""
        return all(
            bool(np.isfinite(a).all())
            for a in (self.Omega, self.p, self.A, self.b, self.C, self.d)
        )


def check_shapes(data: QPData, n: int, m: int, l: int) -> None:
    """Raise ``ValueError`` naming the first array whose shape does not fit ``(n, m, l)``."""
    expected = {
        "Omega": (n, n),
        "p": (n,),
        "A": (m, n),
        "b": (m,),
        "C": (l, n),
        "d": (l,),
    }
    for name, shape in expected.items():
        got = getattr(data, name).shape
        if got != shape:
            raise ValueError(f"TVQP array {name} has shape {got}, expected {shape}")


#: The values of :attr:`TVQP.structure` (None is dense).
STRUCTURES: tuple[str, ...] = ("box",)


def check_structure(data: QPData, structure: str | None) -> None:
    """Raise ``ValueError`` when ``data`` breaks the promise of ``structure`` (see :class:`TVQP`).

    ``"box"``: Omega (n, n) has exact zeros off the diagonal and C (2n, n) is exactly [I; -I].
    """
    if structure is None:
        return
    if structure not in STRUCTURES:
        raise ValueError(f"unknown TVQP structure {structure!r}; known: None, {STRUCTURES}")
    n, _, l = data.sizes
    if l != 2 * n:
        raise ValueError(f"structure 'box' needs l = 2n inequalities, got n={n}, l={l}")
    eye = np.eye(n)
    off = data.Omega * (1.0 - eye)
    if np.any(off != 0.0):
        raise ValueError("structure 'box' needs a diagonal Omega")
    if not np.array_equal(data.C, np.vstack((eye, -eye))):
        raise ValueError("structure 'box' needs C = [I; -I]")


class TVQP(ABC):
    """A time-variant QP of the form of eq. 2.

    Subclasses set ``n``, ``m``, ``l`` and implement :meth:`data` and :meth:`rates`.

    ``structure`` declares a sparsity pattern the solver may exploit (a class attribute):

    * ``None`` (default): dense; nothing is assumed.
    * ``"box"``: at every t, Omega(t) is diagonal and C(t) = [I_n; -I_n] (so l = 2n: the
      inequalities are the bounds -d[n:] <= y <= d[:n]); hence C_dot = 0 and Omega_dot is
      diagonal.  The solver then reads only the diagonal of Omega and Omega_dot, never C or
      C_dot, and eliminates the 2n inequality multipliers from P dz = r (eq. 7), which leaves an
      m x m Schur complement A H^-1 A^T (H diagonal) instead of an (n+m+l)-square LU.
      :class:`~.solver.ZNNSolver` checks the promise on the data at every reset and raises
      ``ValueError`` when it does not hold.
    """

    n: int
    m: int
    l: int
    structure: str | None = None

    @abstractmethod
    def data(self, t: float) -> QPData:
        """Problem data (Omega, p, A, b, C, d) at time ``t`` [s]."""

    @abstractmethod
    def rates(self, t: float, y: Array) -> QPData:
        """Time derivatives of the data at time ``t`` [s], given the primal state ``y`` (n,)."""

    @property
    def dim(self) -> int:
        """Size of the neural state z = [y; lambda_1; lambda_2]: n + m + l."""
        return self.n + self.m + self.l


DataFn = Callable[[float], Array]


class FunctionTVQP(TVQP):
    """A TVQP built from callables of time, one per array of eq. 2.

    Each of ``Omega, p, A, b, C, d`` is a function ``t -> array``.  The optional ``*_dot``
    functions give analytic time derivatives; each one left out is replaced by a central finite
    difference with step ``fd_step`` [s].
    """

    def __init__(
        self,
        Omega: DataFn,
        p: DataFn,
        A: DataFn,
        b: DataFn,
        C: DataFn,
        d: DataFn,
        *,
        Omega_dot: DataFn | None = None,
        p_dot: DataFn | None = None,
        A_dot: DataFn | None = None,
        b_dot: DataFn | None = None,
        C_dot: DataFn | None = None,
        d_dot: DataFn | None = None,
        fd_step: float = 1e-6,
    ) -> None:
        if not fd_step > 0.0:
            raise ValueError(f"fd_step must be > 0, got {fd_step}")
        self._fns = (Omega, p, A, b, C, d)
        self._dots = (Omega_dot, p_dot, A_dot, b_dot, C_dot, d_dot)
        self.fd_step = float(fd_step)
        probe = self.data(0.0)
        self.n, self.m, self.l = probe.sizes
        check_shapes(probe, self.n, self.m, self.l)

    def data(self, t: float) -> QPData:
        return QPData(*(np.asarray(f(t), dtype=float) for f in self._fns))

    def rates(self, t: float, y: Array) -> QPData:
        h = self.fd_step
        out = []
        for f, fdot in zip(self._fns, self._dots, strict=True):
            if fdot is not None:
                out.append(np.asarray(fdot(t), dtype=float))
            else:  # central difference, O(h^2)
                out.append((np.asarray(f(t + h), float) - np.asarray(f(t - h), float)) / (2 * h))
        return QPData(*out)
