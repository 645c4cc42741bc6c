# SPDX-License-Identifier: Apache-2.0
"""The planner's start-up errors: one line naming the file, parameter or path, exit 2, nothing
started (measured before: a 13-line rcl traceback and exit 1 for a missing, invalid or
directory params file, a YAML syntax error, no ``ros__parameters``, a malformed ``-p``, a
read-only ROS_LOG_DIR / ROS_HOME)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from foznn_planner.harness import isolated_env

#: a directory in which nobody, not even root, can create a file (sysfs)
READ_ONLY = Path("/sys")
needs_sysfs = pytest.mark.skipif(not READ_ONLY.is_dir(), reason="needs Linux sysfs")


def _case(tmp_path: Path, case: str) -> tuple[list[str], dict[str, str], str]:
    """(ros args, extra env, the name the error line must contain) of one bad start."""
    params = tmp_path / "planner.yaml"
    if case == "missing_file":
        return ["--params-file", str(tmp_path / "nope.yaml")], {}, "nope.yaml"
    if case == "yaml_syntax":
        params.write_text("planner:\n  ros__parameters:\n    start_pose: [0.1, 0.2\n")
        return ["--params-file", str(params)], {}, str(params)
    if case == "no_ros_parameters":
        params.write_text("planner:\n  alpha: 0.5\n")
        return ["--params-file", str(params)], {}, str(params)
    if case == "directory_as_file":
        return ["--params-file", str(tmp_path)], {}, str(tmp_path)
    if case == "invalid_value_in_file":
        params.write_text("planner:\n  ros__parameters:\n    alpha: fast\n")
        return ["--params-file", str(params)], {}, "alpha"
    if case == "malformed_p":
        return ["-p", "alpha"], {}, "alpha"
    if case == "malformed_p_value":
        return ["-p", "start_pose:=[0.1, 0.2"], {}, "start_pose"
    if case == "rule":
        return ["-p", "task_gain:=2500.0"], {}, "task_gain / rate"
    if case == "above_hardware_velocity":
        return ["-p", "velocity_upper:=[2.5,2.0,2.0,2.0,2.0,2.0,2.0]"], {}, "velocity_upper"
    if case == "read_only_ros_log_dir":
        return [], {"ROS_LOG_DIR": str(READ_ONLY / "foznn")}, "ROS_LOG_DIR"
    if case == "read_only_ros_home":
        return [], {"ROS_HOME": str(READ_ONLY), "ROS_LOG_DIR": ""}, "ROS_HOME"
    raise AssertionError(case)


CASES = [
    "missing_file",
    "yaml_syntax",
    "no_ros_parameters",
    "directory_as_file",
    "invalid_value_in_file",
    "malformed_p",
    "malformed_p_value",
    "rule",
    "above_hardware_velocity",
    pytest.param("read_only_ros_log_dir", marks=needs_sysfs),
    pytest.param("read_only_ros_home", marks=needs_sysfs),
]


@pytest.mark.parametrize("case", CASES)
def test_bad_planner_start_is_one_line_and_exit_2(tmp_path, case):
    ros_args, extra, name = _case(tmp_path, case)
    env = isolated_env()
    env["ROS_LOG_DIR"] = str(tmp_path / "ros_log")
    env.update(extra)
    out = subprocess.run(
        [sys.executable, "-m", "foznn_planner.planner_node", "--ros-args", *ros_args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    lines = [line for line in (out.stdout + out.stderr).splitlines() if line.strip()]
    assert out.returncode == 2, out.stdout + out.stderr
    assert len(lines) == 1, lines
    assert lines[0].startswith("planner: ") and name in lines[0], lines
    assert "Traceback" not in lines[0]
    assert "planner up" not in out.stderr  # nothing started
