# SPDX-License-Identifier: Apache-2.0
"""Start-up errors: one line naming the file / parameter / path, exit 2, nothing started."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest
from bad_start import (
    READ_ONLY,
    SHARED_CASES,
    BadStart,
    NodeStart,
    check_bad_start,
    needs_sysfs,
    run_bad_starts,
    selected_cases,
    shared_case,
)

from foznn_planner.description import urdf_path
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


#: the bridge in the shared bad starts (one that starts anyway logs to the test's directory)
BRIDGE = NodeStart(
    "sim_bridge.node",
    "sim_bridge",
    ("pacing", "lockstep", "sideways"),
    "duration",
    "initial_pose",
    log_dir="log_dir",
)


def _case(tmp_path: Path, case: str) -> BadStart:
    """(ros args, extra env, the name the error line must contain) of one bad start."""
    (tmp_path / "afile").write_text("")
    if case == "read_only_log_dir":
        return ["-p", f"log_dir:={READ_ONLY / 'foznn'}"], {}, str(READ_ONLY / "foznn")
    if case == "uncreatable_log_dir":
        return ["-p", f"log_dir:={tmp_path / 'afile' / 'runs'}"], {}, "log_dir"
    if case == "urdf_without_joint7":
        env = {"AMENT_PREFIX_PATH": _prefix_without_joint7(tmp_path)}
        return BRIDGE.base_args(tmp_path), env, "joint7"
    start = shared_case(BRIDGE, tmp_path, case)
    assert start is not None, case
    return start


CASES = [
    *SHARED_CASES,
    pytest.param("read_only_log_dir", marks=needs_sysfs),
    "uncreatable_log_dir",
    "urdf_without_joint7",
]


@pytest.fixture(scope="module")
def bridge_starts(request, tmp_path_factory) -> dict:
    """The selected bad starts of the bridge, run up front two at a time (each one process
    in a directory of its own): case -> (its directory, its start, how it ended)."""
    starts = {}
    for case in selected_cases(request, "test_bad_bridge_start_is_one_line_and_exit_2"):
        directory = tmp_path_factory.mktemp(case)
        starts[case] = (directory, _case(directory, case))
    ended = run_bad_starts(BRIDGE, starts)
    return {case: (d, start, ended[case]) for case, (d, start) in starts.items()}


@pytest.mark.parametrize("case", CASES)
def test_bad_bridge_start_is_one_line_and_exit_2(bridge_starts, case):
    tmp_path, start, ended = bridge_starts[case]
    check_bad_start(ended, start)
    assert not list(tmp_path.rglob("*.mcap"))  # no run log left behind


def test_a_slow_start_up_step_reports_progress_and_a_fast_one_stays_quiet():
    """The planner's first start after an install compiles for about a minute: the
    user sees what it is doing, how long it took, also when it fails; a cached start logs
    nothing extra."""
    import threading
    import time

    from foznn_planner.startup import reported_while_slow

    lines: list[str] = []
    lock = threading.Lock()

    def log(text: str) -> None:
        with lock:
            lines.append(text)

    with reported_while_slow(log, "preparing", "why", first_after=5.0):
        pass
    assert lines == []
    with reported_while_slow(log, "preparing", "why", first_after=0.05, every=0.1):
        time.sleep(0.6)
    assert lines[0] == "preparing (why)..."
    assert lines[-1].startswith("preparing: done in ")
    assert float(lines[-1].split()[-2]) >= 0.6
    assert all(line.startswith("still preparing: ") for line in lines[1:-1])
    lines.clear()
    try:
        with reported_while_slow(log, "failing", first_after=0.05):
            time.sleep(0.3)
            raise RuntimeError("boom")
    except RuntimeError:
        pass
    assert lines[0] == "failing..." and lines[-1].startswith("failing: done in ")
