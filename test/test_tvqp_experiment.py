# SPDX-License-Identifier: Apache-2.0
"""The `foznn-experiment tvqp` command: documented outputs, both modes, argument errors."""

from __future__ import annotations

import csv
import json

import pytest

from foznn_planner.cli import main as cli_main


def read_csv(path) -> tuple[list[str], list[list[float]]]:
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], [[float(v) for v in row] for row in rows[1:]]


def test_single_run_writes_trajectory_summary_and_figure(tmp_path) -> None:
    out = tmp_path / "ptc"
    assert (
        cli_main(
            [
                "tvqp",
                "--scheme",
                "ptc",
                "--alpha",
                "0.5",
                "--noise",
                "sine:0.1",
                "--rate",
                "1000",
                "--duration",
                "1.5",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    header, rows = read_csv(out / "trajectory.csv")
    for col in ("t", "y_1", "y_2", "ystar_1", "ystar_2", "abs_error", "residual_norm"):
        assert col in header
    assert len(rows) == 1501
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "residual_at_tc",
        "median_residual_after_tc",
        "max_residual_after_tc",
        "max_abs_error_after_tc",
        "fraction_error_above_1e-3",
        "wall_time_s",
    ):
        assert key in summary
    # the paper's claim at t_c under 0.1 sin t: ||eps|| ~ 1e-4
    assert summary["residual_at_tc"] < 5e-4
    assert summary["median_abs_error_after_tc"] < 3e-4  # 7.5e-5 over the full 10 s
    assert summary["all_finite"] is True
    assert (out / "run.png").stat().st_size > 10_000
    # residual_norm column agrees with the summary
    res_col = header.index("residual_norm")
    t_col = header.index("t")
    at_tc = [r[res_col] for r in rows if abs(r[t_col] - 1.0) < 1e-9]
    assert at_tc and at_tc[0] == pytest.approx(summary["residual_at_tc"], rel=1e-5)


def test_offline_mode_slides_on_zero(tmp_path) -> None:
    out = tmp_path / "offline"
    assert (
        cli_main(
            [
                "tvqp",
                "--scheme",
                "ptc",
                "--noise",
                "sine:0.1",
                "--offline",
                "--duration",
                "1.2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["residual_at_tc"] < 1e-9
    assert "offline" in summary["mode"]


@pytest.mark.parametrize(
    "args",
    [
        ["--scheme", "ref99"],
        ["--alpha", "0"],
        ["--alpha", "1.5"],
        ["--noise", "eval(1)"],
        ["--rate", "-5"],
        ["--duration", "nan"],
    ],
)
def test_bad_arguments_exit_2_with_a_message(tmp_path, capsys, args) -> None:
    with pytest.raises(SystemExit) as exc:
        code = cli_main(["tvqp", *args, "--out", str(tmp_path / "x")])
        raise SystemExit(code)
    assert exc.value.code == 2
    assert "error" in capsys.readouterr().err.lower()
