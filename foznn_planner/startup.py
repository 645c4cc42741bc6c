# SPDX-License-Identifier: Apache-2.0
"""Start-up checks of a node's command line and environment (pure Python + PyYAML).

rcl rejects a bad ``--params-file``, a malformed ``-p`` or an unwritable log directory from
inside ``rclpy.init`` with a 13-line traceback and exit status 1.  Both nodes call
:func:`check_ros_args` *before* ``rclpy.init`` instead: the first problem found is raised as a
:class:`StartupError` whose message is one line naming the file, the parameter or the path
(and the environment variable), and ``main`` prints it and returns :data:`EXIT_BAD_START`
(2) without starting anything.

Checked:

* every ``--params-file FILE``: exists, is a regular file, is readable, is valid YAML, is a
  mapping of node sections, and every section has a ``ros__parameters`` mapping (directly or
  under namespace keys, as rcl requires for the whole file); a section for ``node_name`` (its
  name, ``/name``, ``/ns/name`` or a wildcard ``/**``) is *not* required: sections for other
  nodes are left to :func:`foznn_planner.params_file.unmatched_params_file_sections` (a
  warning);
* every ``-p`` / ``--param`` ``name:=value``: present, a ``:=``, a non-empty name of
  ``[A-Za-z0-9_./~]`` (an optional ``node:`` prefix), a value PyYAML parses;
* the rcl log directory (``$ROS_LOG_DIR``, else ``$ROS_HOME/log``, else ``~/.ros/log``), unless
  ``--disable-external-lib-logs`` is given: it, or the nearest existing parent from which rcl
  would create it, must be a directory in which a file can be created (probed by creating and
  removing a temporary file: permission bits alone do not tell for root or read-only mounts).

:func:`check_writable_dir` is the same probe for a node's own output directory (the bridge's
``log_dir``).

:func:`reported_while_slow` logs progress while a slow start-up step runs (the planner's first
start after an install compiles its numba kernels for about a minute).
"""

from __future__ import annotations

import os
import re
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = [
    "EXIT_BAD_START",
    "StartupError",
    "check_parameter_override",
    "check_params_file",
    "check_ros_args",
    "check_ros_log_dir",
    "check_writable_dir",
    "reported_while_slow",
    "ros_arguments",
]

#: Exit status of a node that did not start because of its arguments or environment.
EXIT_BAD_START = 2
_NAME = re.compile(r"^(?:[A-Za-z0-9_./~]+:)?[A-Za-z_~][A-Za-z0-9_./]*$")
_PARAMS = "ros__parameters"


class StartupError(Exception):
    """A start-up problem; ``str(error)`` is one line naming the file, parameter or path."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))  # one line, whatever the cause


def _first_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def ros_arguments(argv: Sequence[str]) -> list[str]:
    """The arguments inside the ``--ros-args`` blocks of ``argv`` (each block ends at ``--``
    or at the next ``--ros-args``), in order, without the markers."""
    out: list[str] = []
    inside = False
    for arg in argv:
        if arg == "--ros-args":
            inside = True
        elif arg == "--":
            inside = False
        elif inside:
            out.append(arg)
    return out


def _sections(data: Mapping[Any, Any], path: str, where: str) -> int:
    """Count the ``ros__parameters`` sections under ``data`` (a node or namespace key);
    StartupError if a branch ends without one."""
    if _PARAMS in data:
        if not isinstance(data[_PARAMS], Mapping) and data[_PARAMS] is not None:
            raise StartupError(
                f"params file {path}: '{_PARAMS}' of section '{where}' is not a mapping"
            )
        return 1
    count = 0
    for key, value in data.items():
        name = f"{where}/{key}".lstrip("/") if where else str(key)
        if not isinstance(value, Mapping):
            raise StartupError(
                f"params file {path}: section '{where or key}' has no '{_PARAMS}' "
                f"(found key '{key}')"
            )
        count += _sections(value, path, name)
    return count


def check_params_file(path: str | Path) -> None:
    """One ``--params-file``: exists, a regular file, readable, YAML, node sections each with
    ``ros__parameters``.  Raises :class:`StartupError` naming the file."""
    import yaml

    file = Path(path)
    if not file.exists():
        raise StartupError(f"params file {file}: no such file")
    if not file.is_file():
        raise StartupError(f"params file {file}: not a regular file (a directory?)")
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise StartupError(f"params file {file}: cannot be read: {_first_line(exc)}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or _first_line(exc)
        raise StartupError(f"params file {file}: YAML syntax error{at}: {problem}") from None
    if data is None:
        raise StartupError(f"params file {file}: empty (no node section with '{_PARAMS}')")
    if not isinstance(data, Mapping):
        raise StartupError(
            f"params file {file}: expected a mapping of node sections, got {type(data).__name__}"
        )
    if _sections(data, str(file), "") == 0:
        raise StartupError(f"params file {file}: no node section with '{_PARAMS}'")


def check_parameter_override(rule: str) -> None:
    """One ``-p`` rule ``name:=value`` (or ``node:name:=value``); StartupError naming it."""
    import yaml

    if ":=" not in rule:
        raise StartupError(f"parameter override '-p {rule}': expected name:=value")
    name, value = rule.split(":=", 1)
    if not _NAME.match(name):
        raise StartupError(f"parameter override '-p {rule}': bad parameter name '{name}'")
    try:
        yaml.safe_load(value)
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or _first_line(exc)
        raise StartupError(
            f"parameter '{name.split(':')[-1]}' (-p {rule}): value is not valid YAML: {problem}"
        ) from None


def _probe_dir(directory: Path) -> str | None:
    """None if a file can be created in ``directory`` (or in the nearest existing parent when
    it does not exist yet); else the reason."""
    probe = directory
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        return f"{probe} is not a directory"
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        return f"cannot create files in {probe}: {exc.strerror or _first_line(exc)}"
    return None


def check_writable_dir(path: str | Path, what: str) -> None:
    """``path`` is, or can be created as, a directory in which files can be written.

    Args:
        path: the directory (``~`` is expanded).
        what: what names it in the message, e.g. ``"parameter 'log_dir'"``.
    """
    directory = Path(path).expanduser()
    reason = _probe_dir(directory.absolute())
    if reason is not None:
        raise StartupError(f"{what} = {directory}: not writable ({reason})")


def check_ros_log_dir(env: Mapping[str, str] = os.environ) -> None:
    """The directory rcl logs to: ``$ROS_LOG_DIR``, else ``$ROS_HOME/log``, else
    ``$HOME/.ros/log`` (empty values count as unset, as in rcl_logging); StartupError naming
    the variable and the path when no file can be created there."""
    if env.get("ROS_LOG_DIR"):
        variable, directory = "ROS_LOG_DIR", Path(env["ROS_LOG_DIR"]).expanduser()
    elif env.get("ROS_HOME"):
        variable, directory = "ROS_HOME", Path(env["ROS_HOME"]).expanduser() / "log"
    else:
        home = env.get("HOME") or os.path.expanduser("~")
        variable, directory = "HOME", Path(home) / ".ros" / "log"
    reason = _probe_dir(directory)
    if reason is not None:
        raise StartupError(
            f"ROS log directory {directory} (from ${variable}) is not writable: {reason}; "
            "set ROS_LOG_DIR to a writable directory"
        )


def check_ros_args(
    argv: Sequence[str], node_name: str, env: Mapping[str, str] = os.environ
) -> None:
    """Check the ``--ros-args`` of ``argv`` and the ROS log directory before ``rclpy.init``.

    Args:
        argv: the full command line (``sys.argv``).
        node_name: the node's name (for messages).
        env: the environment rcl will see.

    Raises:
        StartupError: the first problem, one line naming the file, parameter or path.
    """
    args = ros_arguments(argv)
    i = 0
    while i < len(args):
        arg = args[i]
        if arg == "--params-file":
            if i + 1 >= len(args):
                raise StartupError(f"{node_name}: --params-file without a file name")
            check_params_file(args[i + 1])
            i += 2
            continue
        if arg in ("-p", "--param"):
            if i + 1 >= len(args):
                raise StartupError(f"{node_name}: {arg} without name:=value")
            check_parameter_override(args[i + 1])
            i += 2
            continue
        i += 1
    if "--disable-external-lib-logs" not in args:
        check_ros_log_dir(env)


@contextmanager
def reported_while_slow(
    log: Callable[[str], None],
    what: str,
    why: str = "",
    first_after: float = 2.0,
    every: float = 10.0,
) -> Iterator[None]:
    """Progress of a start-up step that may be slow: nothing when the ``with`` block ends
    within ``first_after`` [s]; else ``log(f"{what} ({why})...")`` at ``first_after``, the
    elapsed time every ``every`` [s] after that, and the total when the block ends (also when
    it raises).  ``log`` is called from a watcher thread (rclpy's loggers are thread-safe).
    """
    done = threading.Event()
    start = time.monotonic()

    def watch() -> None:
        if done.wait(first_after):
            return
        log(f"{what} ({why})..." if why else f"{what}...")
        while not done.wait(every):
            log(f"still {what}: {time.monotonic() - start:.0f} s")

    watcher = threading.Thread(target=watch, name="start_up_progress", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        done.set()
        watcher.join()
        elapsed = time.monotonic() - start
        if elapsed >= first_after:
            log(f"{what}: done in {elapsed:.1f} s")
