# SPDX-License-Identifier: Apache-2.0
"""``foznn-experiment``: reproduce the paper's experiments from the command line.

    foznn-experiment tvqp --scheme ptc --alpha 0.5 --noise sine:0.1 --rate 1000 \\
        --duration 10 --out DIR
    foznn-experiment tvqp --all --out DIR
    foznn-experiment rizon --scheme ptc --alpha 0.5 --noise paper-robot --rate 1000 \\
        --cycles 1 --out DIR
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

from .core.noise import NOISE_SPECS, parse_noise
from .experiments.options import add_znn_arguments, znn_from_args
from .experiments.tvqp import RunSpec


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _noise(text: str) -> str:
    try:
        parse_noise(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text


def _add_tvqp(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tvqp",
        help="the illustrative TVQP of section 4.1 (Figs. 1-2)",
        description="Solve the paper's section 4.1 TVQP with a ZNN scheme and compare with the "
        "DAQP reference. One run writes DIR/trajectory.csv, DIR/summary.json and "
        "DIR/run.png; --all runs the Figs. 1-2 comparison grid.",
    )
    add_znn_arguments(p, RunSpec().znn)
    p.add_argument(
        "--noise",
        type=_noise,
        default="none",
        help=f"additive noise delta(t): {', '.join(NOISE_SPECS)}; default none",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--rate",
        type=_positive,
        default=1000.0,
        help="fixed-step mode at this rate [Hz] (default 1000)",
    )
    mode.add_argument(
        "--offline",
        action="store_true",
        help="accurate continuous-time mode (epsilon-space flow + Newton), sampled at 1 kHz",
    )
    p.add_argument("--duration", type=_positive, default=10.0, help="[s], default 10")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument(
        "--all",
        action="store_true",
        help="run the full comparison: six schemes + PTC at alpha 1, 0.75, 0.5, "
        "0.25 under none, sine:0.1, constant:0.5, sine:1",
    )
    p.add_argument(
        "--observer-rows",
        type=float,
        default=1.0,
        metavar="GAIN",
        help="with --all: also run PTC alpha=0.5 with the noise observer at this "
        "gain per noise (0 disables); default 1",
    )
    p.add_argument("--jobs", type=int, default=None, help="processes for --all (default: cores)")
    p.set_defaults(func=_run_tvqp)


def _run_tvqp(args: argparse.Namespace) -> int:
    from .experiments import tvqp, tvqp_plots

    try:
        znn = znn_from_args(args)
        base = tvqp.RunSpec(
            znn=znn,
            noise=args.noise,
            rate=args.rate,
            offline=args.offline,
            duration=args.duration,
        )
    except ValueError as err:
        print(f"foznn-experiment: error: {err}", file=sys.stderr)
        return 2
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    if not args.all:
        result = tvqp.run_tvqp(base, progress=tvqp.stderr_progress(base.label))
        tvqp.write_trajectory_csv(result, out / "trajectory.csv")
        (out / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")
        tvqp_plots.plot_single(result, out / "run.png")
        _print_summary(result.summary)
        print(f"wrote {out / 'trajectory.csv'}, {out / 'summary.json'}, {out / 'run.png'}")
        return 0
    start = time.perf_counter()
    specs = tvqp.comparison_grid(base)
    if args.observer_rows > 0:
        specs += [
            replace(
                base,
                znn=replace(
                    base.znn, scheme="ptc", alpha=0.5, noise_observer_gain=args.observer_rows
                ),
                noise=noise,
            )
            for noise in tvqp.PAPER_NOISES
        ]
    mode = "offline" if base.offline else f"fixed step at {base.rate:g} Hz"
    print(
        f"running {len(specs)} runs of {base.duration:g} s ({mode}) on "
        f"{args.jobs or 'all'} cores ..."
    )
    results = tvqp.run_comparison(specs, out, jobs=args.jobs)
    paper = [r for r in results if r.spec.znn.noise_observer_gain == 0.0]
    by_noise = [
        (noise, [r for r in results if r.spec.noise == noise]) for noise in tvqp.PAPER_NOISES
    ]
    figures = [
        tvqp_plots.plot_states(
            [r for r in paper if r.spec.noise == "sine:0.1"],
            out / "fig1_states_sine0.1.png",
            f"Fig. 1: states and errors, δ = 0.1 sin t ({mode})",
        ),
        tvqp_plots.plot_residuals(
            by_noise, out / "fig2_residuals.png", f"Fig. 2: residual ‖ε‖ ({mode})"
        ),
    ]
    json_path, md_path = tvqp.write_summary(results, out)
    print(md_path.read_text())
    print(
        f"wrote {len(results)} CSVs under {out / 'runs'}, figures "
        f"{', '.join(str(f) for f in figures)}, {md_path}, {json_path}"
    )
    print(f"total wall time {time.perf_counter() - start:.1f} s")
    return 0


def _print_summary(summary: dict) -> None:
    for key, value in summary.items():
        text = f"{value:.3e}" if isinstance(value, float) else str(value)
        print(f"  {key:32s} {text}")


def _add_rizon(sub: argparse._SubParsersAction) -> None:
    try:
        from .experiments import rizon
    except ImportError as err:  # pinocchio missing: say so instead of hiding the command
        reason = str(err)
        p = sub.add_parser("rizon", help="cyclic motion planning of the Rizon 4 (unavailable)")
        p.set_defaults(func=lambda _args: _unavailable(reason))
        return
    p = sub.add_parser(
        "rizon",
        help="cyclic motion planning of the 7-joint Rizon 4 (section 4.2, Fig. 3)",
        description="Closed-loop clover tracking with a kinematic plant; writes CSV, JSON and "
        "the Fig. 3(d)-(g) figures.",
    )
    rizon.add_arguments(p)
    p.set_defaults(func=rizon.run_from_args)


def _unavailable(reason: str) -> int:
    print(f"foznn-experiment: the rizon experiment is unavailable: {reason}", file=sys.stderr)
    return 2


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``foznn-experiment``."""
    parser = argparse.ArgumentParser(
        prog="foznn-experiment", description="Reproduce the PTC-NT-FOZNN paper's experiments."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    _add_tvqp(sub)
    _add_rizon(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
