# SPDX-License-Identifier: Apache-2.0
"""Test-session defaults and shared fixtures.

DDS discovery stays on loopback (LOCALHOST also when the variable is set but empty), a
per-run ROS domain, and the ament index pointed at this environment (the ROS wheels install
their share/ tree into sys.prefix).  Fixtures shared by the modules: ``kinematics`` (the Rizon 4
Pinocchio model, one per session), ``simulator`` (a factory of MuJoCo Rizons), ``plant`` (a
factory of the ideal kinematic plant every closed-loop test uses),
``assert_rates_match_differences`` (a TVQP's data rates against central differences) and
``realtime_bridge_on_fake_planner`` (a real-time sim_bridge commanded by a fake planner).
Markers: ``ros`` (starts ROS nodes, subprocesses or an rclpy context) and ``slow``;
``pytest -m "not ros"`` runs the pure tests alone.  Plots and MuJoCo render headless (Agg, EGL).
"""

import contextlib
import math
import os
import sys

import pytest

from foznn_planner.harness import DOMAIN_SLICE_VARIABLE
from foznn_planner.ros_env import localhost_discovery_default

localhost_discovery_default(os.environ)  # unset or empty (empty means SUBNET to rmw)
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
# pytest-xdist (on request: -n 2 or -n auto): worker i of n runs its tests beside the
# others', so each gets its own session domain and its own share of the harness's random
# domain ids (inherited by every process it starts); the controller's session domain (set
# above, inherited) is the base.
_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")
if _WORKER.startswith("gw") and _WORKER[2:].isdigit():
    _index, _count = int(_WORKER[2:]), int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    with contextlib.suppress(ValueError):
        _base = int(os.environ["ROS_DOMAIN_ID"])
        os.environ["ROS_DOMAIN_ID"] = str(100 + (_base - 100 + _index) % 100)
    os.environ[DOMAIN_SLICE_VARIABLE] = f"{_index}/{max(_count, _index + 1)}"
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("MPLBACKEND", "Agg")
# offscreen MuJoCo rendering (the run video): EGL, chosen before any test imports mujoco
os.environ.setdefault("MUJOCO_GL", "egl")
# every process a test starts inherits this mark; one still running after its test is a leak
_SESSION_MARK = f"FOZNN_TEST_SESSION={os.getpid()}".encode()
os.environ["FOZNN_TEST_SESSION"] = str(os.getpid())
_LEAKS: list[str] = []


def _marked_processes() -> dict[int, str]:
    """Live processes (not zombies) other than this one that carry this session's mark:
    pid -> command line."""
    found = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            with open(f"/proc/{entry.name}/environ", "rb") as f:
                if _SESSION_MARK not in f.read().split(b"\0"):
                    continue
            with open(f"/proc/{entry.name}/stat", "rb") as f:
                if f.read().rsplit(b")", 1)[1].split()[0] == b"Z":
                    continue
            with open(f"/proc/{entry.name}/cmdline", "rb") as f:
                found[int(entry.name)] = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:  # gone meanwhile, or not ours to read
            continue
    return found


@pytest.fixture(autouse=True)
def _no_process_outlives_its_test(request):
    """After each test: a process it started that still runs 10 s later is killed and listed
    at the end of the session (it would share the next tests' machine, and maybe a graph).
    Processes of wider-scoped fixtures (a module's planner) started before the test: left."""
    if not os.path.isdir("/proc"):
        yield
        return
    before = set(_marked_processes())
    yield
    import signal

    from foznn_planner.harness import wait_until

    def started() -> dict[int, str]:
        return {pid: c for pid, c in _marked_processes().items() if pid not in before}

    wait_until(lambda: not started(), 10.0, interval=0.1)
    for pid, command in started().items():
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
        _LEAKS.append(f"{request.node.nodeid}: pid {pid}: {command[:200]}")


@pytest.hookimpl(optionalhook=True)  # (an xdist hook: unknown without it)
def pytest_xdist_auto_num_workers(config):
    """``-n auto``: two workers, or one per CPU where there are fewer.  Most of a test's time is
    ROS nodes starting and talking, not computing: two at once fill two cores; more would
    crowd the real-time tests' processes."""
    return max(1, min(2, os.cpu_count() or 1))


def pytest_terminal_summary(terminalreporter):
    if _LEAKS:
        terminalreporter.section("processes that outlived their test (killed)")
        for line in _LEAKS:
            terminalreporter.write_line(line)


@pytest.fixture(scope="session")
def kinematics():
    """The package's Rizon 4 kinematics (Pinocchio), shared by the session: read-only use."""
    from foznn_planner.core.kinematics import ArmKinematics

    return ArmKinematics()


@pytest.fixture(scope="session")
def plant():
    """Factory of :class:`~foznn_planner.core.plant.KinematicPlant` (theta0, period[, t0])."""
    from foznn_planner.core.plant import KinematicPlant

    return KinematicPlant


@pytest.fixture(scope="session")
def simulator():
    """Factory of MuJoCo Rizons: ``simulator(**SimConfig fields)``."""
    from sim_bridge.simulator import SimConfig, Simulator

    return lambda **config: Simulator(SimConfig(**config))


def _assert_rates_match_differences(problem, t0: float, y, dt: float = 1e-6):
    """Assert that ``problem.rates(t0, y)`` (Omega_dot, p_dot, A_dot, b_dot, C_dot, d_dot along
    the command y) equals the central differences (data(t0 + dt) - data(t0 - dt)) / (2 dt) of
    the problem's data (t0, dt [s]; rtol 1e-5, atol 1e-6); returns the rates."""
    import numpy as np

    rates = problem.rates(t0, y)
    plus, minus = problem.data(t0 + dt), problem.data(t0 - dt)
    for name in ("Omega", "p", "A", "b", "C", "d"):
        fd = (getattr(plus, name) - getattr(minus, name)) / (2 * dt)
        np.testing.assert_allclose(getattr(rates, name), fd, rtol=1e-5, atol=1e-6, err_msg=name)
    return rates


def _faulty_reading(planner, plant, k: int, first: int, q, t: float, age: float):
    """The reading (q, t, age) of tick k of a run through the planner's faults, one every
    100 ticks from tick ``first``: a NaN joint angle, an implausible jump (0.2 rad), a
    non-finite solver state (z[0] = NaN: a re-initialisation), a stale state (10 s old), a
    clock that goes back a period, and a late tick (the plant ran on with the last command
    for 11 periods); the reading as given on every other tick."""
    i = k - first
    if i < 0 or i % 100 or i > 500:
        return q, t, age
    event = i // 100
    if event == 0:
        q[3] = math.nan
    elif event == 1:
        q[2] += 0.2
    elif event == 2:
        planner.solver.z[0] = math.nan
    elif event == 3:
        age = 10.0
    elif event == 4:
        t = plant.t - plant.h
    else:
        for _ in range(11):
            plant.step(planner.out.velocities)
        q, t = plant.theta.copy(), plant.t
    return q, t, age


@pytest.fixture(scope="session")
def faulty_reading():
    """``read(planner, plant, k, first, q, t, age) -> (q, t, age)``: tick k's reading in a
    run through the planner's faults from tick ``first`` on (:func:`_faulty_reading`)."""
    return _faulty_reading


@pytest.fixture(scope="session")
def assert_rates_match_differences():
    """``check(problem, t0, y[, dt])``: a TVQP's rates along y against central differences of
    its data in time (the measurement and phase set by the test); returns the rates."""
    return _assert_rates_match_differences


@pytest.fixture
def realtime_bridge_on_fake_planner(tmp_path):
    """``with realtime_bridge_on_fake_planner(command[, command_timeout]) as (bridge,
    planner):`` a real-time sim_bridge subprocess (no run log, ``command_timeout`` [s], in
    ``tmp_path``) and an in-process :class:`sim_bridge.testing.FakePlanner` (no planner
    topics, not lockstep) sending ``command(joint_state)`` (7 velocities [rad/s], or None for
    none) on one isolated graph, entered once the planner received a joint state (within
    60 s, else the test fails with the bridge's output)."""
    from foznn_planner.harness import isolated_env, random_domain_id, start_sim_bridge
    from sim_bridge.testing import FakePlanner

    @contextlib.contextmanager
    def start(command, command_timeout: float = 0.1):
        domain = random_domain_id()
        params = {"pacing": "realtime", "command_timeout": command_timeout, "log_enabled": False}
        with (
            start_sim_bridge(params, env=isolated_env(domain), cwd=tmp_path) as bridge,
            FakePlanner(domain, command, lockstep=False, publish_planner_topics=False) as planner,
        ):
            assert planner.wait_for_bridge(60.0), bridge.output()[-3000:]
            yield bridge, planner

    return start
