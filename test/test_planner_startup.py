# SPDX-License-Identifier: Apache-2.0
"""The planner's start-up errors: one line naming the file, parameter or path, exit 2, nothing
started (measured before: a 13-line rcl traceback and exit 1 for a missing, invalid or
directory params file, a YAML syntax error, no ``ros__parameters``, a malformed ``-p``, a
read-only ROS_LOG_DIR / ROS_HOME)."""

from __future__ import annotations

from pathlib import Path

import pytest
from bad_start import (
    SHARED_CASES,
    BadStart,
    NodeStart,
    check_bad_start,
    run_bad_starts,
    selected_cases,
    shared_case,
)

#: the planner in the shared bad starts
PLANNER = NodeStart(
    "foznn_planner.planner_node", "planner", ("alpha", "0.5", "fast"), "alpha", "start_pose"
)


def _case(tmp_path: Path, case: str) -> BadStart:
    """(ros args, extra env, the name the error line must contain) of one bad start."""
    if case == "rule":
        return ["-p", "task_gain:=2500.0"], {}, "task_gain / rate"
    if case == "above_hardware_velocity":
        return ["-p", "velocity_upper:=[2.5,2.0,2.0,2.0,2.0,2.0,2.0]"], {}, "velocity_upper"
    start = shared_case(PLANNER, tmp_path, case)
    assert start is not None, case
    return start


CASES = [*SHARED_CASES, "rule", "above_hardware_velocity"]


@pytest.fixture(scope="module")
def planner_starts(request, tmp_path_factory) -> dict:
    """The selected bad starts of the planner, run up front two at a time (each one process
    in a directory of its own): case -> (its start, how it ended)."""
    starts = {}
    for case in selected_cases(request, "test_bad_planner_start_is_one_line_and_exit_2"):
        directory = tmp_path_factory.mktemp(case)
        starts[case] = (directory, _case(directory, case))
    ended = run_bad_starts(PLANNER, starts)
    return {case: (start, ended[case]) for case, (_, start) in starts.items()}


@pytest.mark.parametrize("case", CASES)
def test_bad_planner_start_is_one_line_and_exit_2(planner_starts, case):
    start, ended = planner_starts[case]
    line = check_bad_start(ended, start)
    assert line.startswith("planner: ")
    assert "planner up" not in line  # nothing started
