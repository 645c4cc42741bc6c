# SPDX-License-Identifier: Apache-2.0
"""Additive noise models delta(t) for the noise-polluted ZNN (eqs. 8, 11).

Each model gives the same value to every component of the (n+m+l)-vector, as in the paper's
experiments, except the white part of ``paper-robot``, which is drawn independently per
component.  ``bound`` is the least upper bound of |delta_i(t)| per component c;
:meth:`NoiseModel.norm_bound` the bound sqrt(N) c on ||delta(t)||_2 in dimension N, which is what
the default zeta is set from (:meth:`~.config.ZNNSettings.solver_config`).

Models are parsed from short specs, never evaluated as code:
``none``, ``constant:C``, ``sine:A`` (A sin t), ``paper-robot`` (sin t + cos t + white noise,
uniform in [-2, 2], held for 1 ms; ``paper-robot:SEED`` picks the seed).
"""

from __future__ import annotations

import math

import numpy as np

from .problem import Array

__all__ = [
    "NOISE_SPECS",
    "ConstantNoise",
    "NoNoise",
    "NoiseModel",
    "PaperRobotNoise",
    "SineNoise",
    "parse_noise",
]

NOISE_SPECS = ("none", "constant:C", "sine:A", "paper-robot[:SEED]")


class NoiseModel:
    """delta(t): ``sample(t, dim)`` -> (dim,); ``bound`` per component; ``spec`` round-trips."""

    spec: str = "none"
    bound: float = 0.0

    def sample(self, t: float, dim: int) -> Array:
        """The noise vector at time t [s], shape (dim,)."""
        raise NotImplementedError

    def norm_bound(self, dim: int) -> float:
        """A bound on ||delta(t)||_2 for a (dim,)-vector: sqrt(dim) x the per-component bound
        (attained by the models that give every component the same value)."""
        if dim < 1:
            raise ValueError(f"dim must be >= 1, got {dim}")
        return math.sqrt(dim) * self.bound

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.spec!r})"


class NoNoise(NoiseModel):
    """delta = 0."""

    def sample(self, t: float, dim: int) -> Array:
        return np.zeros(dim)


class _WaveformNoise(NoiseModel):
    """delta_i = A w(t) in every component: amplitude A, a fixed waveform w with max |w| = 1,
    so ``bound`` = |A|; ``spec`` is ``{kind}:{A}``."""

    kind: str

    def __init__(self, amplitude: float) -> None:
        self.amplitude = float(amplitude)
        self.bound = abs(self.amplitude)
        self.spec = f"{self.kind}:{self.amplitude:g}"

    def waveform(self, t: float) -> float:
        """w(t) at time t [s], |w| <= 1."""
        raise NotImplementedError

    def sample(self, t: float, dim: int) -> Array:
        return np.full(dim, self.amplitude * self.waveform(t))


class ConstantNoise(_WaveformNoise):
    """delta_i = c (w = 1)."""

    kind = "constant"

    @property
    def c(self) -> float:
        """The constant c (the amplitude)."""
        return self.amplitude

    def waveform(self, t: float) -> float:
        return 1.0


class SineNoise(_WaveformNoise):
    """delta_i = A sin t."""

    kind = "sine"

    def waveform(self, t: float) -> float:
        return math.sin(t)


class PaperRobotNoise(NoiseModel):
    """delta_i = sin t + cos t + nbar_i(t), nbar uniform in [-white, white] (section 4.2).

    The white part is held constant over ``hold`` seconds and drawn from a seeded generator in
    blocks, so a sample depends only on (seed, t): runs at different rates see the same noise.
    """

    _BLOCK = 1024

    def __init__(self, seed: int = 0, white: float = 2.0, hold: float = 1e-3) -> None:
        if white < 0 or not hold > 0:
            raise ValueError("white must be >= 0 and hold > 0")
        self.seed, self.white, self.hold = int(seed), float(white), float(hold)
        self.bound = math.sqrt(2.0) + self.white
        self.spec = "paper-robot" if self.seed == 0 else f"paper-robot:{self.seed}"
        self._blocks: dict[tuple[int, int], Array] = {}

    def _white(self, index: int, dim: int) -> Array:
        block, row = divmod(index, self._BLOCK)
        key = (block, dim)
        values = self._blocks.get(key)
        if values is None:
            if len(self._blocks) > 64:
                self._blocks.clear()
            rng = np.random.default_rng([self.seed, dim, block])
            values = rng.uniform(-self.white, self.white, size=(self._BLOCK, dim))
            self._blocks[key] = values
        return values[row]

    def sample(self, t: float, dim: int) -> Array:
        index = max(int(math.floor(t / self.hold + 1e-9)), 0)
        return (math.sin(t) + math.cos(t)) + self._white(index, dim)


_WAVEFORMS: dict[str, type[_WaveformNoise]] = {cls.kind: cls for cls in (ConstantNoise, SineNoise)}


def parse_noise(spec: str) -> NoiseModel:
    """Build a noise model from a spec string; raises ValueError with the accepted forms."""
    kind, _, arg = spec.strip().partition(":")
    try:
        if kind == "none" and not arg:
            return NoNoise()
        if kind in _WAVEFORMS and arg:
            return _WAVEFORMS[kind](_finite(arg))
        if kind == "paper-robot":
            return PaperRobotNoise(seed=int(arg) if arg else 0)
    except ValueError as err:
        raise ValueError(f"bad noise spec {spec!r}: {err}") from None
    raise ValueError(f"bad noise spec {spec!r}; use one of: {', '.join(NOISE_SPECS)}")


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError("value must be finite")
    return value
