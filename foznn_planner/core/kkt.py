# SPDX-License-Identifier: Apache-2.0
"""The perturbed Fischer-Burmeister KKT residual of a TVQP and its linearisation.

With the neural state z = [y; lambda_1; lambda_2] (n + m + l), the residual (eqs. 3-5) is

    epsilon(z, t) = [ Omega y + p + A^T lambda_1 + C^T lambda_2 ]
                    [ A y - b                                   ]
                    [ phi_FB(d - C y, lambda_2)                 ]

    phi_FB(a, b) = a + b - sqrt(a o a + b o b + eps_FB)                      (eq. 4)

and along any trajectory  d epsilon / dt = P z_dot + Q z + rho  (eq. 7) with

    P = [ Omega             A^T  C^T          ]   Lambda_1 = diag(n / m)
        [ A                 0    0            ]   Lambda_2 = diag(lambda_2 / m)
        [ (Lambda_1 - I) C  0    I - Lambda_2 ]   n = d - C y
                                                  m = sqrt(n o n + lambda_2 o lambda_2 + eps_FB)
    Q z + rho = [ Omega_dot y + A_dot^T lambda_1 + C_dot^T lambda_2 + p_dot ]
                [ A_dot y - b_dot                                        ]
                [ (I - Lambda_1)(d_dot - C_dot y)                        ]

:class:`KKTWorkspace` holds preallocated ``epsilon``, ``P`` and ``Q z + rho`` so that the
real-time loop refills the same arrays every tick.
"""

from __future__ import annotations

import numpy as np

from .problem import Array, QPData

__all__ = ["KKTWorkspace", "fischer_burmeister", "kkt_residual"]


def fischer_burmeister(a: Array, b: Array, eps_fb: float) -> Array:
    """Perturbed Fischer-Burmeister function of eq. 4, element-wise; shapes (l,) -> (l,)."""
    return a + b - np.sqrt(a * a + b * b + eps_fb)


def kkt_residual(z: Array, data: QPData, eps_fb: float) -> Array:
    """epsilon(z, t) of eq. 5 for the data at one instant; z (n+m+l,) -> (n+m+l,)."""
    ws = KKTWorkspace(*data.sizes)
    ws.evaluate(z, data, eps_fb)
    return ws.eps.copy()


class KKTWorkspace:
    """Preallocated epsilon, P and Q z + rho for a problem of sizes (n, m, l).

    The constant blocks of P (the zeros) are written once; :meth:`evaluate` refills the rest.
    """

    def __init__(self, n: int, m: int, l: int) -> None:
        if n < 1 or m < 0 or l < 0:
            raise ValueError(f"invalid TVQP sizes n={n}, m={m}, l={l}")
        self.n, self.m, self.l = n, m, l
        size = n + m + l
        self.dim = size
        self.eps = np.zeros(size)
        self.P = np.zeros((size, size))
        self.qz_rho = np.zeros(size)
        # slices of z and epsilon
        self.sy = slice(0, n)
        self.s1 = slice(n, n + m)
        self.s2 = slice(n + m, size)
        self._diag3 = (np.arange(n + m, size), np.arange(n + m, size))
        self.lambda1 = np.zeros(l)  # diagonal of Lambda_1 = n / m at the last evaluation
        self.lambda2 = np.zeros(l)  # diagonal of Lambda_2 = lambda_2 / m

    def evaluate(
        self,
        z: Array,
        data: QPData,
        eps_fb: float,
        rates: QPData | None = None,
        jacobian: bool = True,
    ) -> Array:
        """Fill ``eps`` (and ``P`` if ``jacobian``, ``qz_rho`` if ``rates`` given) at z.

        z: (n+m+l,) neural state; data: the problem at time t; rates: its time derivatives.
        Returns ``self.eps`` (a view that the next call overwrites).
        """
        n, m = self.n, self.m
        y, lam2 = z[self.sy], z[self.s2]
        P, eps = self.P, self.eps
        # the first n + m rows of P are [Omega A^T C^T; A 0 0]: fill them, then one product
        P[:n, :n] = data.Omega
        P[:n, n : n + m] = data.A.T
        P[:n, n + m :] = data.C.T
        P[n : n + m, :n] = data.A
        np.dot(P[: n + m], z, out=eps[: n + m])
        eps[self.sy] += data.p
        eps[self.s1] -= data.b
        slack = data.d - data.C @ y  # n(t) of eq. 5
        root = np.sqrt(slack * slack + lam2 * lam2 + eps_fb)  # m(t) of eq. 5
        np.subtract(slack + lam2, root, out=eps[self.s2])
        np.divide(slack, root, out=self.lambda1)
        np.divide(lam2, root, out=self.lambda2)
        if jacobian:  # last block row of P (eq. 7)
            np.multiply((self.lambda1 - 1.0)[:, None], data.C, out=P[n + m :, :n])
            P[self._diag3] = 1.0 - self.lambda2
        if rates is not None:
            self.evaluate_rates(z, rates)
        return eps

    def evaluate_rates(self, z: Array, rates: QPData) -> Array:
        """Fill ``qz_rho`` = Q z + rho (eq. 7) at the z of the last :meth:`evaluate` call."""
        y, lam1, lam2 = z[self.sy], z[self.s1], z[self.s2]
        qzr = self.qz_rho
        qzr[self.sy] = rates.Omega @ y + rates.A.T @ lam1 + rates.C.T @ lam2 + rates.p
        qzr[self.s1] = rates.A @ y - rates.b
        qzr[self.s2] = (1.0 - self.lambda1) * (rates.d - rates.C @ y)
        return qzr
