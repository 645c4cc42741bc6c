# SPDX-License-Identifier: Apache-2.0
"""The default noise-rejection gain zeta = 5 x the bound on ||delta||_2 (5 sqrt(N) c).

PTC's noise term zeta epsilon / ||epsilon|| (eq. 12) is norm-based: it rejects delta only when
zeta > ||delta||_2.  Rejected, every step realises only its own noise: ||epsilon|| = h ||delta||
(the exact flow of the step before has removed the rest).  Below the threshold the residual
settles higher, where the scheme's other terms make up the difference.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from foznn_planner.core.config import PlannerConfig, ZNNSettings
from foznn_planner.core.noise import parse_noise
from foznn_planner.experiments.rizon import RizonSpec, run_rizon
from foznn_planner.experiments.tvqp import RunSpec, run_tvqp


def test_norm_bound_and_the_default_zeta() -> None:
    noise = parse_noise("paper-robot")
    assert noise.norm_bound(24) == pytest.approx(math.sqrt(24) * (math.sqrt(2.0) + 2.0))
    cfg = PlannerConfig(znn=ZNNSettings(zeta=None), noise="paper-robot")
    assert cfg.network_dim == 27  # time scaling: n = 8, m = 3, l = 16
    assert cfg.solver_config().params.zeta == pytest.approx(5.0 * noise.norm_bound(27))
    spec = RizonSpec()  # eq. 21: N = 24, zeta = 5 sqrt(24) 3.41 = 83.6
    assert spec.solver_config().params.zeta == pytest.approx(83.64, abs=0.01)
    # the paper's noise stays well below it: max ||delta(t)||_2 over 10 s
    peak = max(np.linalg.norm(noise.sample(k * 1e-3, 24)) for k in range(10000))
    assert spec.solver_config().params.zeta > 4.0 * peak


def test_section_41_zeta_just_below_the_norm_fails_the_default_holds() -> None:
    h, c, n = 1e-3, 0.5, 7
    norm = math.sqrt(n) * c  # 1.32: the threshold (the per-component bound 0.5 is not)
    medians = {}
    for label, zeta in (("below", 0.9 * norm), ("default", None)):
        spec = RunSpec(znn=ZNNSettings(t_c=1.0, zeta=zeta), noise=f"constant:{c}", duration=3.0)
        run = run_tvqp(spec)
        medians[label] = float(np.median(run.residual[run.t >= 1.0]))
    assert RunSpec(noise=f"constant:{c}").solver_config().params.zeta == pytest.approx(5 * norm)
    assert medians["default"] == pytest.approx(h * norm, rel=1e-6)  # rejected: sliding
    assert medians["below"] > 2.0 * h * norm  # not rejected


def test_robot_zeta_just_below_the_norm_fails_the_default_holds() -> None:
    h, c, n = 1e-3, 1.0, 24
    norm = math.sqrt(n) * c
    medians = {}
    for label, zeta in (("below", 0.9 * norm), ("default", None)):
        spec = RizonSpec(znn=ZNNSettings(zeta=zeta), noise=f"constant:{c}", duration=1.0)
        medians[label] = run_rizon(spec).summary["median_residual_after_tc"]
    assert medians["default"] == pytest.approx(h * norm, rel=1e-6)
    assert medians["below"] > 1.1 * h * norm
