# SPDX-License-Identifier: Apache-2.0
"""The design-formula options both experiments share: one set of flags for ZNNSettings.

``--scheme --alpha --gamma --t-c --r --kappa --zeta --eps-fb --discretisation
--noise-observer`` (``--noise-observer-gain`` is the same flag), with the experiment's own
defaults, read back by :func:`znn_from_args` into one :class:`~..core.config.ZNNSettings`.
"""

from __future__ import annotations

import argparse

from ..core.config import ZNNSettings
from ..core.schemes import SCHEMES
from ..core.solver import DISCRETISATIONS

__all__ = ["add_znn_arguments", "znn_from_args"]


def _scheme_help() -> str:
    return "; ".join(f"{name}: {cls.summary}" for name, cls in SCHEMES.items())


def add_znn_arguments(parser: argparse.ArgumentParser, defaults: ZNNSettings) -> None:
    """Add the design-formula flags to ``parser`` with the given defaults."""
    d = defaults
    parser.add_argument(
        "--scheme",
        choices=list(SCHEMES),
        default=d.scheme,
        metavar="NAME",
        help=f"design formula ({_scheme_help()}); default {d.scheme}",
    )
    numbers = (  # flag, default, meaning
        ("--alpha", d.alpha, "PTC fractional order alpha in (0, 1]"),
        ("--gamma", d.gamma, "gain gamma of the comparison schemes (cancels out of ptc)"),
        ("--t-c", d.t_c, "predefined time t_c [s]"),
        ("--r", d.r, "power r in (0, 1)"),
        ("--kappa", d.kappa, "kappa in (0, 1)"),
        ("--eps-fb", d.eps_fb, "Fischer-Burmeister perturbation epsilon (eq. 4)"),
    )
    for flag, default, meaning in numbers:
        parser.add_argument(
            flag, type=float, default=default, help=f"{meaning}; default {default:g}"
        )
    parser.add_argument(
        "--zeta",
        type=float,
        default=d.zeta,
        help="noise-rejection gain zeta (default: 5 x the bound on ||delta||_2, 5 sqrt(N) c)",
    )
    parser.add_argument(
        "--discretisation",
        choices=DISCRETISATIONS,
        default=d.discretisation,
        help="exact: exact design-formula flow + predictor-corrector "
        "(default); euler: literal explicit Euler with a plain solve",
    )
    parser.add_argument(
        "--noise-observer",
        "--noise-observer-gain",
        dest="noise_observer_gain",
        type=float,
        default=d.noise_observer_gain,
        metavar="GAIN",
        help="not in the paper: estimate and cancel slowly varying noise, "
        "observer gain in [0, 1] (default 0 = the paper's model)",
    )


def znn_from_args(args: argparse.Namespace) -> ZNNSettings:
    """The settings the flags describe (ValueError naming a bad one)."""
    return ZNNSettings(
        scheme=args.scheme,
        alpha=args.alpha,
        gamma=args.gamma,
        t_c=args.t_c,
        r=args.r,
        kappa=args.kappa,
        zeta=args.zeta,
        eps_fb=args.eps_fb,
        discretisation=args.discretisation,
        noise_observer_gain=args.noise_observer_gain,
    )
