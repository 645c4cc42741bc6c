# SPDX-License-Identifier: Apache-2.0
"""Test problems: the paper's illustrative TVQP (section 4.1) and random TVQPs for fuzzing."""

from __future__ import annotations

import math

import numpy as np

from .problem import TVQP, Array, QPData

__all__ = ["PaperExample", "RandomTVQP"]


class PaperExample(TVQP):
    """Section 4.1: n = 2, m = 1, l = 4 (a box |y_i| <= 1 crossed by a rotating line).

    Omega = [[cos t / 4 + 1, sin t / 4], [sin t / 4, sin t / 4 + 1]], p = [cos 2t, sin 2t],
    A = [sin 2t, cos 2t], b = sin 3t, C = [I, -I]^T, d = [1, 1, 1, 1].  All derivatives are
    analytic.
    """

    n, m, l = 2, 1, 4

    def __init__(self) -> None:
        self._C = np.vstack([np.eye(2), -np.eye(2)])
        self._d = np.ones(4)
        self._zero_C = np.zeros((4, 2))
        self._zero_d = np.zeros(4)

    def data(self, t: float) -> QPData:
        s, c = math.sin(t), math.cos(t)
        s2, c2 = math.sin(2 * t), math.cos(2 * t)
        return QPData(
            Omega=np.array([[c / 4 + 1, s / 4], [s / 4, s / 4 + 1]]),
            p=np.array([c2, s2]),
            A=np.array([[s2, c2]]),
            b=np.array([math.sin(3 * t)]),
            C=self._C,
            d=self._d,
        )

    def rates(self, t: float, y: Array) -> QPData:
        s, c = math.sin(t), math.cos(t)
        s2, c2 = math.sin(2 * t), math.cos(2 * t)
        return QPData(
            Omega=np.array([[-s / 4, c / 4], [c / 4, c / 4]]),
            p=np.array([-2 * s2, 2 * c2]),
            A=np.array([[2 * c2, -2 * s2]]),
            b=np.array([3 * math.cos(3 * t)]),
            C=self._zero_C,
            d=self._zero_d,
        )


class RandomTVQP(TVQP):
    """A random, always-feasible TVQP with smooth sinusoidal time variation.

    Omega(t) = R R^T + w I (positive definite), A(t) (m, n) full row rank with probability one,
    C(t) (l, n), and b, d chosen so that y_f(t), a known smooth point, satisfies A y_f = b and
    C y_f <= d with margins in [0, slack]; ``degenerate`` puts part of the inequalities exactly
    through y_f (weakly active, LICQ-violating vertices) and repeats rows of C.
    """

    def __init__(
        self,
        n: int,
        m: int,
        l: int,
        seed: int = 0,
        degenerate: bool = False,
        slack: float = 0.5,
        omega: float = 1.0,
    ) -> None:
        if m > n:
            raise ValueError("need m <= n for a full-row-rank A")
        self.n, self.m, self.l = n, m, l
        rng = np.random.default_rng(seed)
        self._freq = rng.uniform(0.2, 2.0, size=6)
        self._R0, self._R1 = rng.normal(size=(2, n, n)) / math.sqrt(n)
        self._A0, self._A1 = rng.normal(size=(2, m, n))
        self._C0, self._C1 = rng.normal(size=(2, l, n))
        self._p0, self._p1 = rng.normal(size=(2, n))
        self._y0, self._y1 = rng.normal(size=(2, n)) * 0.5
        self._margin = rng.uniform(0.0, slack, size=l)
        if degenerate and l > 0:
            self._margin[: max(1, l // 3)] = 0.0
            if l > 1:
                self._C0[-1], self._C1[-1] = self._C0[0], self._C1[0]
                self._margin[-1] = self._margin[0]
        self._w = omega

    def _parts(self, t: float) -> tuple[Array, ...]:
        f = self._freq
        R = self._R0 + self._R1 * math.sin(f[0] * t)
        A = self._A0 + self._A1 * math.sin(f[1] * t)
        C = self._C0 + self._C1 * math.cos(f[2] * t)
        p = self._p0 + self._p1 * math.sin(f[3] * t)
        yf = self._y0 + self._y1 * math.sin(f[4] * t)
        return R, A, C, p, yf

    def data(self, t: float) -> QPData:
        R, A, C, p, yf = self._parts(t)
        return QPData(R @ R.T + self._w * np.eye(self.n), p, A, A @ yf, C, C @ yf + self._margin)

    def rates(self, t: float, y: Array) -> QPData:
        f = self._freq
        R, A, C, _p, yf = self._parts(t)
        dR = self._R1 * f[0] * math.cos(f[0] * t)
        dA = self._A1 * f[1] * math.cos(f[1] * t)
        dC = -self._C1 * f[2] * math.sin(f[2] * t)
        dp = self._p1 * f[3] * math.cos(f[3] * t)
        dy = self._y1 * f[4] * math.cos(f[4] * t)
        return QPData(dR @ R.T + R @ dR.T, dp, dA, dA @ yf + A @ dy, dC, dC @ yf + C @ dy)
