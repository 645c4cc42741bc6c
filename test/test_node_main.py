# SPDX-License-Identifier: Apache-2.0
"""node_main.check_start_arguments: a bad start is one line ``<node>: ...`` and False, before
rclpy starts (the console scripts then exit 2; test_reliability_nodes runs them)."""

from __future__ import annotations

from foznn_planner.node_main import check_start_arguments


def test_good_arguments_pass_silently(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path))
    params = tmp_path / "ok.yaml"
    params.write_text("planner:\n  ros__parameters:\n    control_rate: 500.0\n")
    args = ["planner", "--ros-args", "--params-file", str(params), "-p", "kp:=[1.0]"]
    assert check_start_arguments(args, "planner")
    assert capsys.readouterr().err == ""


def test_a_missing_params_file_is_one_line_naming_the_node_and_the_file(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path))
    missing = tmp_path / "missing.yaml"
    assert not check_start_arguments(("x", "--ros-args", "--params-file", str(missing)), "bridge")
    err = capsys.readouterr().err
    assert err.startswith("bridge: ") and str(missing) in err
    assert err.count("\n") == 1


def test_a_malformed_override_is_rejected(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path))
    assert not check_start_arguments(["x", "--ros-args", "-p", "no_separator"], "planner")
    assert capsys.readouterr().err.startswith("planner: ")
