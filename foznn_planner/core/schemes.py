# SPDX-License-Identifier: Apache-2.0
"""The seven ZNN design formulas of the paper's Table 2.

Every scheme prescribes how the KKT residual must decay,

    d epsilon / dt = -g(t) Pi(epsilon, t) + delta(t)                        (eqs. 6, 8, 11)

with a gain g(t) (constant gamma, or t^(alpha-1) for the PTC-NT-FOZNN, where gamma cancels)
and an activation Pi.  Each scheme offers two views of that right-hand side:

* :meth:`Scheme.rate` returns g(t) Pi(epsilon, t) at one instant (what explicit Euler uses);
* :meth:`Scheme.flow` returns the *exact* solution epsilon(t1) of d epsilon/dt = -g Pi(epsilon)
  started from epsilon(t0).  Every activation of Table 2 is a sum of terms whose scalar flows
  have closed forms (powers |e|^q sign e, exp(|e|^r)|e|^(1-r) sign e / r, the (t_c - t)^-1
  terms, and the norm-based PTC stabiliser whose power terms integrate through arctan(V^kappa));
  sums are combined by Lie splitting of these exact monotone flows, so a flow step never
  overshoots zero, never divides by t_c - t or by ||epsilon||, and integrates the
  t^(alpha-1) gain (infinite at t = 0 for alpha < 1) exactly.

Scheme names: ``ptc`` (PTC-NT-FOZNN, eq. 12) and ``ref11``, ``ref18``, ``ref19``, ``ref20``,
``ref38``, ``ref39`` for the comparison schemes of references [11], [18], [19], [20], [38], [39].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import _kernels
from .problem import Array

__all__ = ["SCHEMES", "Scheme", "SchemeParameters", "make_scheme", "scheme_names"]


@dataclass(frozen=True)
class SchemeParameters:
    """Design parameters shared by the schemes (paper section 4.1 defaults).

    gamma: gain factor gamma > 0 [1/s]; t_c: predefined time [s]; r: power in (0, 1);
    kappa: PTC exponent in (0, 1); alpha: fractional order in (0, 1] (PTC only);
    zeta: noise-rejection gain >= 0 (the paper sets it to 5 x the noise bound); xi = zeta/gamma
    is used by scheme [39].
    """

    gamma: float = 2.0
    t_c: float = 1.0
    r: float = 0.5
    kappa: float = 0.5
    alpha: float = 1.0
    zeta: float = 0.0

    def validated(self) -> SchemeParameters:
        """Return self after checking every range; raises ValueError naming the parameter."""
        checks = {
            "gamma": self.gamma > 0.0,
            "t_c": self.t_c > 0.0,
            "r": 0.0 < self.r < 1.0,
            "kappa": 0.0 < self.kappa < 1.0,
            "alpha": 0.0 < self.alpha <= 1.0,
            "zeta": self.zeta >= 0.0,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not (ok and math.isfinite(value)):
                raise ValueError(f"scheme parameter {name}={value} is out of range")
        return self

    @property
    def xi(self) -> float:
        """xi = zeta / gamma (scheme [39])."""
        return self.zeta / self.gamma


# ---------------------------------------------------------------- exact scalar flows of |e|
# Each takes magnitudes x >= 0 and an integrated gain a = int g dt >= 0 and returns x(t1).


def _linear(x: Array, a: float) -> Array:
    """x_dot = -g x."""
    return x * math.exp(-a)


def _sign(x: Array, a: float) -> Array:
    """x_dot = -g (sign term): x decreases at rate g and stops at 0."""
    return np.maximum(x - a, 0.0)


def _power_below_one(x: Array, a: float, q: float) -> Array:
    """x_dot = -g x^q with 0 < q < 1: x^(1-q) decreases linearly and reaches 0 in finite time."""
    w = np.maximum(x ** (1.0 - q) - a * (1.0 - q), 0.0)
    return w ** (1.0 / (1.0 - q))


def _power_above_one(x: Array, a: float, q: float) -> Array:
    """x_dot = -g x^q with q > 1: x^(1-q) grows linearly (written without dividing by x)."""
    return x / (1.0 + a * (q - 1.0) * x ** (q - 1.0)) ** (1.0 / (q - 1.0))


def _exp_power(x: Array, a: float, r: float) -> Array:
    """x_dot = -g exp(x^r) x^(1-r) / r: exp(-x^r) grows linearly (refs [11], [20])."""
    grown = np.minimum(np.exp(-(x**r)) + a, 1.0)
    return (-np.log(grown)) ** (1.0 / r)


def _linear_plus_power(x: Array, a: float, r: float) -> Array:
    """x_dot = -g (x + x^r), 0 < r < 1: w = x^(1-r) obeys w_dot = -g (1-r)(w + 1) (ref [38])."""
    w = np.maximum((x ** (1.0 - r) + 1.0) * math.exp(-a * (1.0 - r)) - 1.0, 0.0)
    return w ** (1.0 / (1.0 - r))


def _by_magnitude(eps: Array, x_new: Array) -> Array:
    """Element-wise: keep the sign of eps, take the new magnitude."""
    return np.copysign(x_new, eps)


class Scheme:
    """Base class: a named design formula with its parameters."""

    name: str = ""
    reference: str = ""
    summary: str = ""
    rejects_noise: bool = False

    def __init__(self, params: SchemeParameters) -> None:
        self.params = params.validated()

    def with_params(self, **changes: float) -> Scheme:
        """A copy of this scheme with some parameters changed."""
        return type(self)(replace(self.params, **changes))

    def rate(self, eps: Array, t: float) -> Array:
        """g(t) Pi(epsilon, t) at one instant; eps (N,) -> (N,).  May be infinite at t = 0."""
        raise NotImplementedError

    def flow(self, eps: Array, t0: float, t1: float) -> Array:
        """Exact epsilon(t1) of d epsilon/dt = -g(t) Pi(epsilon, t) from epsilon(t0) = eps."""
        raise NotImplementedError

    def flow_into(self, eps: Array, t0: float, t1: float, out: Array) -> Array:
        """:meth:`flow` of eps (N,) from t0 to t1 [s], written into ``out`` (N,) (float64, not
        aliasing eps) where the scheme has a compiled flow (then ``out`` is returned);
        otherwise the array :meth:`flow` returns, which may be eps itself."""
        return self.flow(eps, t0, t1)

    def compiled_flow(self) -> tuple[float, float, float, float] | None:
        """(zeta, kappa, alpha, t_c) when the scheme's flow is the compiled PTC flow
        (``_kernels.ptc_flow``, which a compiled solver step may run in its own call), else
        None."""
        return None

    def settling_time_bound(self) -> float:
        """Upper bound on the noise-free settling time from any epsilon(0) [s] (inf if none)."""
        return math.inf


def _norm(e: Array) -> float:
    """||e||_2 without overflow for huge components."""
    v = math.sqrt(float(e @ e))
    if 1e-150 < v < 1e150:  # the common case: no overflow, no underflow
        return v
    m = float(np.max(np.abs(e))) if e.size else 0.0
    if m == 0.0 or not math.isfinite(m):
        return m
    if m < 1e150:
        return float(np.sqrt(e @ e))
    u = e / m
    return m * float(np.sqrt(u @ u))


def _signed_power(e: Array, q: float) -> Array:
    return np.copysign(np.abs(e) ** q, e)


class PTC(Scheme):
    """PTC-NT-FOZNN: gain t^(alpha-1), norm-based predefined-time stabiliser (eq. 12).

    g Pi = pi t^(alpha-1) / (2 kappa t_c^alpha) (V^(1-kappa) + V^(1+kappa)) e/V + zeta e/V,
    which holds no gamma: the gain factor of the comparison schemes cancels out of eq. 12 by
    construction (the predefined time t_c takes its role), so gamma has no effect on ``ptc``.
    V = ||e||.  The power terms integrate exactly through arctan(V^kappa), which decreases by
    (pi / (2 t_c^alpha)) (t1^alpha - t0^alpha) / alpha; the zeta term moves V by zeta (t1 - t0).
    """

    name = "ptc"
    reference = "PTC-NT-FOZNN (this paper, eq. 12)"
    summary = "gain t^(alpha-1) (no gamma); norm-based predefined-time, noise-tolerant"
    rejects_noise = True

    def rate(self, eps: Array, t: float) -> Array:
        p = self.params
        v = _norm(eps)
        if v == 0.0:
            return np.zeros_like(eps)
        with np.errstate(divide="ignore"):
            time_gain = t ** (p.alpha - 1.0) if t > 0.0 or p.alpha == 1.0 else math.inf
        c = math.pi * time_gain / (2.0 * p.kappa * p.t_c**p.alpha)
        return (c * (v ** (1 - p.kappa) + v ** (1 + p.kappa)) + p.zeta) * (eps / v)

    def flow(self, eps: Array, t0: float, t1: float) -> Array:
        p = self.params
        v = _norm(eps)
        if v == 0.0:
            return np.zeros_like(eps)
        v1 = max(v - p.zeta * (t1 - t0), 0.0)
        if v1 > 0.0:
            drop = (
                (math.pi / (2.0 * p.t_c**p.alpha))
                * (max(t1, 0.0) ** p.alpha - max(t0, 0.0) ** p.alpha)
                / p.alpha
            )
            angle = math.atan(v1**p.kappa) - drop
            v1 = math.tan(angle) ** (1.0 / p.kappa) if angle > 0.0 else 0.0
        return eps * (v1 / v)

    def flow_into(self, eps: Array, t0: float, t1: float, out: Array) -> Array:
        p = self.params
        if _kernels.AVAILABLE and _kernels.ptc_flow(
            eps, t0, t1, p.zeta, p.kappa, p.alpha, p.t_c, out
        ):  # one compiled call; the same operations (the norm's sum may differ in the last bit)
            return out
        return self.flow(eps, t0, t1)

    def compiled_flow(self) -> tuple[float, float, float, float] | None:
        p = self.params
        return (p.zeta, p.kappa, p.alpha, p.t_c) if _kernels.AVAILABLE else None

    def settling_time_bound(self) -> float:
        # arctan(V^kappa) < pi/2 is used up once (t/t_c)^alpha / alpha >= 1
        p = self.params
        return p.t_c * p.alpha ** (1.0 / p.alpha)


class Ref11(Scheme):
    """[11]: constant gamma, Pi = exp(|e|^r) |e|^(1-r) sign(e) / r (predefined time 1/gamma)."""

    name = "ref11"
    reference = "scheme of ref. [11]"
    summary = "exp(|e|^r)|e|^(1-r)sign(e)/r; predefined-time, no noise rejection"

    def rate(self, eps: Array, t: float) -> Array:
        p, x = self.params, np.abs(eps)
        return p.gamma * np.exp(x**p.r) * _signed_power(eps, 1.0 - p.r) / p.r

    def flow(self, eps: Array, t0: float, t1: float) -> Array:
        p = self.params
        return _by_magnitude(eps, _exp_power(np.abs(eps), p.gamma * (t1 - t0), p.r))

    def settling_time_bound(self) -> float:
        return 1.0 / self.params.gamma


class Ref20(Ref11):
    """[20]: [11] plus zeta sign(e) (noise-tolerant); the gain gamma multiplies both terms."""

    name = "ref20"
    reference = "scheme of ref. [20]"
    summary = "exp(|e|^r)|e|^(1-r)sign(e)/r + zeta sign(e); predefined-time, noise-tolerant"
    rejects_noise = True

    def rate(self, eps: Array, t: float) -> Array:
        p = self.params
        return super().rate(eps, t) + p.gamma * p.zeta * np.sign(eps)

    def flow(self, eps: Array, t0: float, t1: float) -> Array:
        p = self.params
        a = p.gamma * (t1 - t0)
        x = _sign(np.abs(eps), a * p.zeta)
        return _by_magnitude(eps, _exp_power(x, a, p.r))


class Ref18(Scheme):
    """[18]: gamma (exp(e) - 1) / ((t_c - t) exp(e)) before t_c, gamma e after.

    With u = exp(e), u - 1 scales exactly as ((t_c - t1) / (t_c - t0))^gamma, so e reaches 0 at
    t_c without ever dividing by t_c - t.
    """

    name = "ref18"
    reference = "scheme of ref. [18]"
    summary = "(exp(e)-1)/((t_c-t)exp(e)) then e; predefined-time, no noise rejection"

    def rate(self, eps: Array, t: float) -> Array:
        p = self.params
        if t >= p.t_c:
            return p.gamma * eps
        with np.errstate(over="ignore"):
            return p.gamma * -np.expm1(-eps) / (p.t_c - t)

    def flow(self, eps: Array, t0: float, t1: float) -> Array:
        p = self.params
        out = eps
        if t0 < p.t_c:
            t_mid = min(t1, p.t_c)
            s = (p.t_c - t_mid) / (p.t_c - t0)
            if s <= 0.0:
                out = np.zeros_like(eps)
            else:  # e1 = log(1 + (e^eps - 1) s^gamma): log1p/expm1 (exact sign, 0 -> 0);
                # for large eps the same with logaddexp (no overflow)
                sg = s**p.gamma
                with np.errstate(divide="ignore", over="ignore"):
                    small = np.log1p(np.expm1(np.minimum(eps, 30.0)) * sg)
                    large = np.logaddexp(
                        math.log1p(-sg) if sg < 1.0 else -math.inf, eps + p.gamma * math.log(s)
                    )
                out = np.where(eps > 30.0, large, small)
            t0 = t_mid
        if t1 > t0:
            out = out * math.exp(-p.gamma * (t1 - t0))
        return out

    def settling_time_bound(self) -> float:
        return self.params.t_c


class Ref38(Scheme):
    """[38]: gamma (e + |e|^r sign e) (finite time).

    Base of :class:`Ref19`, which adds the |e|^(1/r) term (``fixed_time``); the rate and the
    flow are written once for both, term by term in the same order.
    """

    name = "ref38"
    reference = "scheme of ref. [38]"
    summary = "e + |e|^r sign(e); finite-time, no noise rejection"
    #: with the |e|^(1/r) sign(e) term (ref. [19]): fixed-time instead of finite-time
    fixed_time = False

    def rate(self, eps: Array, t: float) -> Array:
        p = self.params
        out = eps + _signed_power(eps, p.r)
        if self.fixed_time:
            out = out + _signed_power(eps, 1.0 / p.r)
        return p.gamma * out

    def flow(self, eps: Array, t0: float, t1: float) -> Array:
        p = self.params
        a = p.gamma * (t1 - t0)
        x = np.abs(eps)
        if self.fixed_time:  # splitting: the |e|^(1/r) part first, then e + |e|^r
            x = _power_above_one(x, a, 1.0 / p.r)
        return _by_magnitude(eps, _linear_plus_power(x, a, p.r))


class Ref19(Ref38):
    """[19]: gamma (e + |e|^r sign e + |e|^(1/r) sign e) (fixed time)."""

    name = "ref19"
    reference = "scheme of ref. [19]"
    summary = "e + |e|^r sign(e) + |e|^(1/r) sign(e); fixed-time, no noise rejection"
    fixed_time = True

    def settling_time_bound(self) -> float:
        p = self.params  # fixed-time bound of the x^r and x^(1/r) terms alone
        return (1.0 / (1.0 - p.r) + 1.0 / (1.0 / p.r - 1.0)) / p.gamma


class Ref39(Scheme):
    """[39]: gamma e / (t_c - t) before t_c; gamma (e + |e|^r sign e + xi sign e) after.

    Before t_c the flow is exact, e(t1) = e(t0) ((t_c - t1) / (t_c - t0))^gamma.
    """

    name = "ref39"
    reference = "scheme of ref. [39]"
    summary = "e/(t_c-t), then e + |e|^r sign(e) + xi sign(e); predefined-time, noise-tolerant"
    rejects_noise = True

    def rate(self, eps: Array, t: float) -> Array:
        p = self.params
        if t < p.t_c:
            return p.gamma * eps / (p.t_c - t)
        return p.gamma * (eps + _signed_power(eps, p.r) + p.xi * np.sign(eps))

    def flow(self, eps: Array, t0: float, t1: float) -> Array:
        p = self.params
        out = eps
        if t0 < p.t_c:
            t_mid = min(t1, p.t_c)
            out = eps * ((p.t_c - t_mid) / (p.t_c - t0)) ** p.gamma
            t0 = t_mid
        if t1 > t0:
            a = p.gamma * (t1 - t0)
            x = _sign(np.abs(out), a * p.xi)
            out = _by_magnitude(out, _linear_plus_power(x, a, p.r))
        return out

    def settling_time_bound(self) -> float:
        return self.params.t_c


SCHEMES: dict[str, type[Scheme]] = {
    cls.name: cls for cls in (PTC, Ref11, Ref18, Ref19, Ref20, Ref38, Ref39)
}


def scheme_names() -> list[str]:
    """The selectable scheme names, PTC-NT-FOZNN first."""
    return list(SCHEMES)


def make_scheme(name: str, params: SchemeParameters | None = None) -> Scheme:
    """Instantiate a scheme by name; raises ValueError listing the valid names."""
    try:
        cls = SCHEMES[name]
    except KeyError:
        raise ValueError(f"unknown scheme {name!r}; choose one of {', '.join(SCHEMES)}") from None
    return cls(params or SchemeParameters())
