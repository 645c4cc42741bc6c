# SPDX-License-Identifier: Apache-2.0
"""The bad starts both nodes share (test_planner_startup, test_startup): a node started from the
command line with a broken params file, a malformed ``-p`` or a read-only ROS log directory must
print one line naming the file, parameter or variable and exit 2.

:class:`NodeStart` holds what differs between the nodes (their module, params-file section and
example parameters); :func:`shared_case` builds the arguments of a shared case and
:func:`run_bad_start` starts the node and checks the one-line error.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from foznn_planner.harness import isolated_env

#: a directory in which nobody, not even root, can create a file (sysfs)
READ_ONLY = Path("/sys")
needs_sysfs = pytest.mark.skipif(not READ_ONLY.is_dir(), reason="needs Linux sysfs")

#: (ros args, extra environment, the name the error line must contain) of one bad start
BadStart = tuple[list[str], dict[str, str], str]

#: the cases :func:`shared_case` knows, in test order (the read-only ones need sysfs)
SHARED_CASES = [
    "missing_file",
    "yaml_syntax",
    "no_ros_parameters",
    "directory_as_file",
    "invalid_value_in_file",
    "malformed_p",
    "malformed_p_value",
    pytest.param("read_only_ros_log_dir", marks=needs_sysfs),
    pytest.param("read_only_ros_home", marks=needs_sysfs),
]


@dataclass(frozen=True)
class NodeStart:
    """One node's command line and the example parameters of its shared bad starts.

    ``module``: ``python -m MODULE`` starts it; ``section``: its params-file section (the file
    is ``SECTION.yaml``); ``scalar``: (name, a valid and an invalid YAML value) of a parameter;
    ``flag_only``: a parameter given to ``-p`` without ``:=``; ``array``: a double_array
    parameter given an unclosed list (on ``-p`` and in the file); ``log_dir``: a directory
    parameter every bad start sets to ``runs`` in the test's directory (a run log of a node
    that started anyway stays there).
    """

    module: str
    section: str
    scalar: tuple[str, str, str]
    flag_only: str
    array: str
    log_dir: str | None = None

    def base_args(self, tmp_path: Path) -> list[str]:
        """The ros args every bad start of this node in ``tmp_path`` has."""
        return [] if self.log_dir is None else ["-p", f"{self.log_dir}:={tmp_path / 'runs'}"]

    def params_file(self, tmp_path: Path, body: str) -> Path:
        """A params file in ``tmp_path`` of this node's section with ``body`` below it."""
        params = tmp_path / f"{self.section}.yaml"
        params.write_text(f"{self.section}:\n{body}\n")
        return params


def shared_case(node: NodeStart, tmp_path: Path, case: str) -> BadStart | None:
    """The bad start ``case`` of :data:`SHARED_CASES` for ``node``; None for another case."""
    base = node.base_args(tmp_path)
    name, valid, invalid = node.scalar
    unclosed = "[0.1, 0.2"
    if case == "missing_file":
        return [*base, "--params-file", str(tmp_path / "nope.yaml")], {}, "nope.yaml"
    if case == "yaml_syntax":
        body = f"  ros__parameters:\n    {node.array}: {unclosed}"
        params = node.params_file(tmp_path, body)
        return [*base, "--params-file", str(params)], {}, str(params)
    if case == "no_ros_parameters":
        params = node.params_file(tmp_path, f"  {name}: {valid}")
        return [*base, "--params-file", str(params)], {}, str(params)
    if case == "directory_as_file":
        return [*base, "--params-file", str(tmp_path)], {}, str(tmp_path)
    if case == "invalid_value_in_file":
        params = node.params_file(tmp_path, f"  ros__parameters:\n    {name}: {invalid}")
        return [*base, "--params-file", str(params)], {}, name
    if case == "malformed_p":
        return [*base, "-p", node.flag_only], {}, node.flag_only
    if case == "malformed_p_value":
        return [*base, "-p", f"{node.array}:={unclosed}"], {}, node.array
    if case == "read_only_ros_log_dir":
        return base, {"ROS_LOG_DIR": str(READ_ONLY / "foznn")}, "ROS_LOG_DIR"
    if case == "read_only_ros_home":
        return base, {"ROS_HOME": str(READ_ONLY), "ROS_LOG_DIR": ""}, "ROS_HOME"
    return None


def _run(node: NodeStart, tmp_path: Path, start: BadStart) -> subprocess.CompletedProcess:
    """Start ``node`` (cwd and ROS_LOG_DIR in ``tmp_path``) the bad way ``start`` describes,
    until it exits."""
    ros_args, extra_env, _ = start
    env = isolated_env(ROS_LOG_DIR=str(tmp_path / "ros_log"))
    env.update(extra_env)
    return subprocess.run(
        [sys.executable, "-m", node.module, "--ros-args", *ros_args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def check_bad_start(out: subprocess.CompletedProcess | Exception, start: BadStart) -> str:
    """Assert that the bad start ``start`` ended as :func:`run_bad_start` says (``out``: how it
    ended, or what its run raised: raised here); returns the line."""
    if isinstance(out, Exception):
        raise out
    name = start[2]
    lines = [line for line in (out.stdout + out.stderr).splitlines() if line.strip()]
    assert out.returncode == 2, out.stdout + out.stderr
    assert len(lines) == 1, lines
    assert name in lines[0], lines
    assert "Traceback" not in lines[0]
    return lines[0]


def run_bad_start(node: NodeStart, tmp_path: Path, start: BadStart) -> str:
    """Start ``node`` (cwd and ROS_LOG_DIR in ``tmp_path``) the bad way ``start`` describes and
    assert exit 2 with one line, no traceback, naming the name; returns that line."""
    return check_bad_start(_run(node, tmp_path, start), start)


def run_bad_starts(
    node: NodeStart, starts: dict[str, tuple[Path, BadStart]], workers: int = 2
) -> dict[str, subprocess.CompletedProcess | Exception]:
    """Each bad start of ``starts`` (case -> (its directory, its start)), ``workers`` at a time
    (each is a process that exits during its start-up, most of its time the interpreter
    importing: one core each); case -> how it ended or what its run raised (a timeout), for
    :func:`check_bad_start` in that case's test."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {case: pool.submit(_run, node, d, start) for case, (d, start) in starts.items()}
        return {case: future.exception() or future.result() for case, future in futures.items()}


def selected_cases(request: pytest.FixtureRequest, test_name: str) -> list[str]:
    """The ``case`` parameters of the collected (selected) items of ``test_name`` in the
    requesting module, in their order."""
    return [
        item.callspec.params["case"]
        for item in request.session.items
        if getattr(item, "module", None) is request.module
        and getattr(item, "originalname", None) == test_name
    ]
