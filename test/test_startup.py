# SPDX-License-Identifier: Apache-2.0
"""Start-up errors: one line naming the file / parameter / path, exit 2, nothing started."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from foznn_planner.description import urdf_path
from foznn_planner.harness import isolated_env
from foznn_planner.startup import (
    StartupError,
    check_parameter_override,
    check_params_file,
    check_ros_args,
    check_ros_log_dir,
    check_writable_dir,
    ros_arguments,
)

ROOT = Path(__file__).resolve().parents[1]
#: a directory in which nobody, not even root, can create a file (sysfs)
READ_ONLY = Path("/sys")
needs_sysfs = pytest.mark.skipif(not READ_ONLY.is_dir(), reason="needs Linux sysfs")


# ---------------------------------------------------------------------------- pure checks
def test_ros_arguments_are_the_ros_args_blocks():
    argv = ["prog", "--x", "--ros-args", "-p", "a:=1", "--", "-p", "--ros-args", "-r", "b:=c"]
    assert ros_arguments(argv) == ["-p", "a:=1", "-r", "b:=c"]


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("sim_bridge:\n  pacing: lockstep\n", "no 'ros__parameters'"),
        ("sim_bridge:\n  ros__parameters: [1, 2]\n", "not a mapping"),
        ("", "empty"),
        ("- a\n- b\n", "mapping of node sections"),
        ("a: [1\n", "YAML syntax error at line 2"),
        ("sim_bridge: 3\n", "no 'ros__parameters'"),
    ],
)
def test_bad_params_files_name_the_file(tmp_path, text, needle):
    path = tmp_path / "p.yaml"
    path.write_text(text)
    with pytest.raises(StartupError) as err:
        check_params_file(path)
    assert str(path) in str(err.value) and needle in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "text",
    [
        "sim_bridge:\n  ros__parameters:\n    pacing: lockstep\n",
        "/**:\n  ros__parameters:\n    use_sim_time: true\n",
        "/ns:\n  sim_bridge:\n    ros__parameters:\n      duration: 1.0\n",
        "planner:\n  ros__parameters: {}\nsim_bridge:\n  ros__parameters:\n",
    ],
)
def test_good_params_files_pass(tmp_path, text):
    path = tmp_path / "p.yaml"
    path.write_text(text)
    check_params_file(path)


@pytest.mark.parametrize(
    ("rule", "ok"),
    [
        ("a:=1", True),
        ("sim_bridge:a:=[1, 2]", True),
        ("log_dir:=/tmp/x", True),
        ("a", False),
        (":=1", False),
        ("a b:=1", False),
        ("a:=[1,2", False),
        ("a:={x", False),
    ],
)
def test_parameter_override_rules(rule, ok):
    if ok:
        check_parameter_override(rule)
    else:
        with pytest.raises(StartupError, match=re.escape(rule)):
            check_parameter_override(rule)


@needs_sysfs
def test_ros_log_dir_names_the_variable(tmp_path):
    check_ros_log_dir({"ROS_LOG_DIR": str(tmp_path / "new" / "log")})  # creatable: fine
    check_ros_log_dir({"ROS_LOG_DIR": "", "ROS_HOME": str(tmp_path)})  # empty = unset
    for env, variable in (
        ({"ROS_LOG_DIR": str(READ_ONLY / "foznn")}, "ROS_LOG_DIR"),
        ({"ROS_HOME": str(READ_ONLY)}, "ROS_HOME"),
        ({"HOME": str(READ_ONLY)}, "HOME"),
    ):
        with pytest.raises(StartupError, match=f"\\${variable}"):
            check_ros_log_dir(env)
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(StartupError, match="not a directory"):
        check_ros_log_dir({"ROS_LOG_DIR": str(blocker / "log")})


def test_writable_dir(tmp_path):
    check_writable_dir(tmp_path / "a" / "b", "parameter 'log_dir'")
    assert not (tmp_path / "a").exists()  # the probe creates nothing
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(StartupError, match="parameter 'log_dir'"):
        check_writable_dir(blocker / "sub", "parameter 'log_dir'")


def test_check_ros_args_missing_values():
    for argv in (["x", "--ros-args", "--params-file"], ["x", "--ros-args", "-p"]):
        with pytest.raises(StartupError):
            check_ros_args(argv, "sim_bridge", env={"ROS_LOG_DIR": "/tmp"})


# ---------------------------------------------------------------------------- the bridge
def _prefix_without_joint7(tmp_path: Path) -> str:
    share = tmp_path / "prefix" / "share"
    (share / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (share / "ament_index" / "resource_index" / "packages" / "foznn_planner").touch()
    (share / "foznn_planner" / "urdf").mkdir(parents=True)
    text = urdf_path().read_text().replace('name="joint7"', 'name="wrist_joint"')
    (share / "foznn_planner" / "urdf" / "rizon4.urdf").write_text(text)
    return f"{tmp_path / 'prefix'}{os.pathsep}{sys.prefix}"


def _case(tmp_path: Path, case: str) -> tuple[list[str], dict[str, str], str]:
    """(ros args, extra env, the name the error line must contain) of one bad start."""
    (tmp_path / "afile").write_text("")
    params = tmp_path / "bridge.yaml"
    log_dir = ["-p", f"log_dir:={tmp_path / 'runs'}"]
    if case == "missing_file":
        return ["--params-file", str(tmp_path / "nope.yaml")], {}, "nope.yaml"
    if case == "yaml_syntax":
        params.write_text("sim_bridge:\n  ros__parameters:\n    pacing: [lockstep\n")
        return ["--params-file", str(params)], {}, str(params)
    if case == "no_ros_parameters":
        params.write_text("sim_bridge:\n  pacing: lockstep\n")
        return ["--params-file", str(params)], {}, str(params)
    if case == "directory_as_file":
        return ["--params-file", str(tmp_path)], {}, str(tmp_path)
    if case == "invalid_value_in_file":
        params.write_text("sim_bridge:\n  ros__parameters:\n    pacing: sideways\n")
        return ["--params-file", str(params), *log_dir], {}, "pacing"
    if case == "malformed_p":
        return ["-p", "duration"], {}, "duration"
    if case == "malformed_p_value":
        return ["-p", "initial_pose:=[0.1, 0.2"], {}, "initial_pose"
    if case == "read_only_ros_log_dir":
        return log_dir, {"ROS_LOG_DIR": str(READ_ONLY / "foznn")}, "ROS_LOG_DIR"
    if case == "read_only_ros_home":
        return log_dir, {"ROS_HOME": str(READ_ONLY), "ROS_LOG_DIR": ""}, "ROS_HOME"
    if case == "read_only_log_dir":
        return ["-p", f"log_dir:={READ_ONLY / 'foznn'}"], {}, str(READ_ONLY / "foznn")
    if case == "uncreatable_log_dir":
        return ["-p", f"log_dir:={tmp_path / 'afile' / 'runs'}"], {}, "log_dir"
    if case == "urdf_without_joint7":
        env = {"AMENT_PREFIX_PATH": _prefix_without_joint7(tmp_path)}
        return log_dir, env, "joint7"
    raise AssertionError(case)


CASES = [
    "missing_file",
    "yaml_syntax",
    "no_ros_parameters",
    "directory_as_file",
    "invalid_value_in_file",
    "malformed_p",
    "malformed_p_value",
    pytest.param("read_only_ros_log_dir", marks=needs_sysfs),
    pytest.param("read_only_ros_home", marks=needs_sysfs),
    pytest.param("read_only_log_dir", marks=needs_sysfs),
    "uncreatable_log_dir",
    "urdf_without_joint7",
]


@pytest.mark.parametrize("case", CASES)
def test_bad_bridge_start_is_one_line_and_exit_2(tmp_path, case):
    ros_args, extra, name = _case(tmp_path, case)
    env = isolated_env(ROS_LOG_DIR=str(tmp_path / "ros_log"))
    env.update(extra)
    out = subprocess.run(
        [sys.executable, "-m", "sim_bridge.node", "--ros-args", *ros_args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=90,
    )
    lines = [line for line in (out.stdout + out.stderr).splitlines() if line.strip()]
    assert out.returncode == 2, out.stdout + out.stderr
    assert len(lines) == 1, lines
    assert name in lines[0], lines
    assert "Traceback" not in lines[0]
    assert not list(tmp_path.rglob("*.mcap"))  # no run log left behind
