# SPDX-License-Identifier: Apache-2.0
"""The hard guards of issue 13 against a running planner (a subprocess) driving the harness's
kinematic fake arm: an implausible joint reading, an extra gripper joint in /joint_states,
``use_sim_time`` flipped at runtime and a /clock that dies while joint states keep coming.

Measured before (main at 256cdca): +20 rad on joint 7 was ``ok`` and drove a joint at the
clamp; a gripper joint made the planner reject every joint state; use_sim_time set true at
runtime with no /clock stopped every tick and left the last non-zero command standing.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectoryPoint

from foznn_planner.core.robot import RIZON4
from foznn_planner.harness import (
    ENDLESS_CLOVER,
    RosClient,
    assert_fake_arm_tracks,
    isolated_env,
    joint_state,
    planner_on_fake_arm,
    start_planner,
    wait_until,
)
from foznn_planner.interfaces import (
    COMMAND_TOPIC,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    PLANNER_NODE,
    status_index,
)

pytestmark = pytest.mark.ros

NODE = f"/{PLANNER_NODE}"
T, CMD, ERR = status_index("t"), status_index("commanded"), status_index("tracking_error")
#: the planner's log line when /clock ticks again after the command watchdog fired
RELEASE = "command watchdog releases the arm"


def _reasons(diagnostics, since: float) -> list[str]:
    """The diagnostics reasons received after ``since`` (perf_counter)."""
    found = []
    for msg, t in diagnostics.received():
        if t > since:
            found += [kv.value for kv in msg.status[0].values if kv.key == "reason"]
    return found


def _moving(commands) -> bool:
    latest = commands.latest()
    return latest is not None and any(abs(v) > 1e-4 for v in latest.velocities)


def test_plus_20_rad_on_joint_7_gives_zero_within_50_ms(tmp_path):
    """The arm's joint 7 encoder reads +20 rad (limit 2.97 rad) from a moving arm: from within
    50 ms of the first such state on (publish and receive times on the test's clock, every
    trial) every command is zero, the reason is
    implausible_state (diagnostics and log), it latches over the true readings that follow,
    and ~/restart releases it.  The fake arm's own writer sends the bad reading in order with
    its true states (a second writer's in-flight true state could overtake it and be, rightly,
    a valid tick).  The planner runs with ``realtime: auto`` (SCHED_FIFO where permitted), as
    on a robot: a loaded machine then delays its tick by far less than the 50 ms."""
    params = {**ENDLESS_CLOVER, "realtime": "auto"}
    with planner_on_fake_arm(params, log_path=tmp_path / "planner.log") as g:
        commands = g.ros.subscribe(COMMAND_TOPIC, JointTrajectoryPoint)
        diagnostics = g.ros.subscribe(DIAGNOSTICS_TOPIC, DiagnosticArray)
        commands.wait_for(lambda m: any(abs(v) > 1e-4 for v in m.velocities), 10)
        delays = []
        for _ in range(3):  # three trials: each one from a moving arm
            commands.clear()  # wait for moving commands of this trial
            commands.wait_for(lambda m: any(abs(v) > 1e-3 for v in m.velocities), 10)
            # the newest command moves (a loaded fake arm can go stale for a tick: a hold)
            assert wait_until(lambda: _moving(commands), 10, interval=0.001)
            g.arm.readings = {6: 20.0}
            try:
                assert wait_until(lambda: g.arm.reading_since is not None, 5)
                t0 = g.arm.reading_since
                time.sleep(0.4)
                received = commands.received()
                after = [(any(m.velocities), t) for m, t in received if t > t0]
                # the fault's zero: the first of the zeros that last to the end of the window
                # (receive order is publish order).  A zero before it can be a hold of a
                # loaded arm's late true state, answered by a moving command in flight at t0;
                # the 50 ms bound below covers both (a planner that ignores the bad reading
                # moves on after it, and its zeros start late or never)
                last_moving = max((i for i, (moving, _) in enumerate(after) if moving), default=-1)
                latched = after[last_moving + 1 :]
                first = latched[0][1] if latched else math.inf
                assert len(latched) > 10, (delays, len(after), last_moving)  # zeros until now
            finally:
                g.arm.readings = {}
            delays.append(first - t0)
            assert g.planner.wait_for_output("planner state: implausible_state", 5)
            assert "joint 7 reads 20 rad" in g.planner.output()
            diagnostics.wait_for(
                lambda m: any(
                    kv.key == "reason" and kv.value == "implausible_state"
                    for kv in m.status[0].values
                ),
                5,
            )
            time.sleep(0.2)  # the arm's true states again: the latch holds
            assert not _moving(commands)
            reply = g.ros.call(Trigger, f"{NODE}/restart", Trigger.Request())
            assert reply.success and "implausible_state" in reply.message, reply
        shown = ", ".join(f"{d * 1e3:.1f} ms" for d in delays)
        print(f"\n+20 rad on joint 7 -> first zero command after {shown}")
        # at the planner's next tick, every trial (no zero at all: infinite)
        assert max(delays) < 0.050, delays


def test_an_extra_gripper_joint_keeps_the_arm_tracking(tmp_path):
    """The fake arm publishes joint1..7 (reversed) plus a gripper joint, as
    joint_state_broadcaster does: the planner takes its joints by name and tracks."""
    order = ["gripper_finger", *reversed(RIZON4.joint_names)]
    with planner_on_fake_arm(
        ENDLESS_CLOVER,
        log_path=tmp_path / "planner.log",
        order=order,
        extra_joints={"gripper_finger": 0.02},
    ) as g:
        first = g.status.latest().data[T]
        g.status.wait_for(lambda m: m.data[T] > first + 1.0, 20)
        status = np.array([m.data for m in g.status.snapshot()])
        running = status[(status[:, CMD] == 1.0) & (status[:, T] > 0.3)]
        assert len(running) > 300
        assert_fake_arm_tracks(running[:, ERR])
        out = g.planner.output()
        assert "joint state rejected" not in out
        assert "other joints ['gripper_finger']: ignored" in out, out[-2000:]
        assert g.arm.commands > 300


def _clock_thread(
    ros: RosClient, stop: threading.Event, pause: threading.Event
) -> threading.Thread:
    """Publish /clock = the wall time at about 250 Hz until ``stop``; nothing while ``pause``."""
    pub = ros.publisher("/clock", Clock, 10)

    def run() -> None:
        while not stop.is_set():
            if not pause.is_set():
                ns = time.time_ns()
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
                pub.publish(msg)
            time.sleep(0.004)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def _standing(commands, since: float, limit: float) -> list[tuple[float, list[float]]]:
    """Non-zero commands after ``since`` that stood longer than ``limit`` s: the next command,
    or now, came later than that on the test's clock.  A gap in which the planner ticked on
    (the next command moves too and its time_from_start, the planner's clock, is within
    10 ms of this one's) is the test process's own receive delay on a loaded machine, not a
    command that stood: it does not count.  The fault this guards against stops the ticks
    (no next command, or the command watchdog's zero next), which always counts."""

    def tau(m) -> float:
        return m.time_from_start.sec + 1e-9 * m.time_from_start.nanosec

    received = commands.received()
    msgs = [(t, m) for m, t in received if t > since]
    stood = []
    for k, (t, m) in enumerate(msgs):
        if not any(m.velocities):
            continue
        if k + 1 < len(msgs):
            t_next, m_next = msgs[k + 1]
            if any(m_next.velocities) and 0.0 < tau(m_next) - tau(m) < 0.01:
                continue  # the planner's next tick, received late
        else:
            t_next = time.perf_counter()
        if t_next - t > limit:
            stood.append((t_next - t, list(m.velocities)))
    return stood


def test_flipping_use_sim_time_without_clock_never_leaves_a_command_standing(tmp_path):
    """use_sim_time true at runtime, no /clock: rejected with the reason (read-only while
    running); the ticks go on, and no non-zero command stands longer than 0.3 s."""
    params = {**ENDLESS_CLOVER, "realtime": "auto"}  # as on a robot (SCHED_FIFO if permitted)
    with planner_on_fake_arm(params, log_path=tmp_path / "planner.log") as g:
        # a deep reader: a test process the load stalls still gets every command, late
        commands = g.ros.subscribe(COMMAND_TOPIC, JointTrajectoryPoint, qos=5000)
        commands.wait_for(lambda m: any(abs(v) > 1e-4 for v in m.velocities), 10)
        t0 = time.perf_counter()
        for value in (True, False, True):
            [(ok, reason)] = g.ros.set_parameters(NODE, {"use_sim_time": value})
            if value:
                assert not ok and "use_sim_time is read-only while the planner runs" in reason
            else:
                assert ok, reason  # its current value: no change, accepted
        assert g.ros.get_parameters(NODE, ["use_sim_time"]) == {"use_sim_time": False}
        time.sleep(1.0)
        # the reader caught up: a command received from now on (a loaded test process gets
        # them late; the last one received so far may be followed by others already sent).
        # If the ticks had stopped, none comes, and the last one counts as standing till now.
        t_check = time.perf_counter()
        wait_until(lambda: commands.times and commands.times[-1] > t_check, 10)

        def since_t0() -> int:
            return sum(1 for t in list(commands.times) if t > t0)

        # the ticks went on (a loaded test process receives them later: up to 10 s more)
        assert wait_until(lambda: since_t0() > 200, 10), since_t0()
        assert not _standing(commands, t0, 0.3)
        g.status.wait_for(lambda m: m.data[CMD] == 1.0, 5)


def test_a_dying_clock_with_joint_states_coming_gives_zero_from_the_watchdog(tmp_path):
    """Planner on use_sim_time with a /clock from the test: /clock stops while the fake arm's
    joint states keep coming (the measured case: ticks stop, the last command stood).  The
    command watchdog (steady clock, 50 periods = 50 ms) publishes zero, says why in the log and
    the diagnostics (reason command_watchdog), once; with /clock back the planner ticks again."""
    env = isolated_env()
    stop, pause = threading.Event(), threading.Event()
    with RosClient(env, name="clock") as clock_ros:
        thread = _clock_thread(clock_ros, stop, pause)
        try:
            params = {**ENDLESS_CLOVER, "use_sim_time": True}
            with planner_on_fake_arm(params, env=env, log_path=tmp_path / "planner.log") as g:
                commands = g.ros.subscribe(COMMAND_TOPIC, JointTrajectoryPoint)
                diagnostics = g.ros.subscribe(DIAGNOSTICS_TOPIC, DiagnosticArray)
                delays = []
                for _ in range(2):
                    commands.clear()
                    commands.wait_for(lambda m: any(abs(v) > 1e-3 for v in m.velocities), 20)
                    offset = len(g.planner.output())
                    pause.set()
                    t0 = time.perf_counter()
                    time.sleep(0.5)
                    zeros = [t for m, t in commands.received() if t > t0 and not any(m.velocities)]
                    assert zeros, "no zero command after /clock stopped"
                    delays.append(zeros[0] - t0)
                    assert not _moving(commands)  # the zero stands, nothing after it
                    assert g.arm.commands > 0
                    log = g.planner.output()[offset:]
                    # once per outage: a /clock message late on a loaded machine (published
                    # as the pause began) lets the planner tick once more, and only after
                    # that release the watchdog fires again
                    fired, released = log.count("of steady time"), log.count(RELEASE)
                    assert fired >= 1 and fired == released + 1, log
                    assert "command_watchdog" in _reasons(diagnostics, t0)
                    t1 = time.perf_counter()
                    resumed = len(g.planner.output())
                    pause.clear()
                    g.status.wait_for(lambda m: m.data[CMD] == 1.0, 10)
                    assert wait_until(lambda at=resumed: RELEASE in g.planner.output()[at:], 10), (
                        g.planner.output()[resumed:]
                    )
                    diagnostics.wait_for(lambda m: True, 5)
                    assert time.perf_counter() > t1
                shown = ", ".join(f"{d * 1e3:.0f} ms" for d in delays)
                print(f"\n/clock stopped -> first zero command after {shown}")
                # 50 ms + the check period (10 ms), the last tick up to one /clock step
                # earlier; generous for the load
                assert max(delays) < 0.3, delays
        finally:
            stop.set()
            thread.join(timeout=2.0)


def test_event_driven_ticks_answer_each_stamp_once(tmp_path):
    """``trigger: joint_state`` (lockstep simulators): a joint state re-sent with a stamp already
    answered (the bridge's ``lockstep_resend`` after a slow answer) gets no second command --
    a lockstep simulation steps once per command, and a second one left it a period behind for
    the rest of the run -- while a new stamp gets its command; the watchdogs stay quiet."""
    env = isolated_env()
    params = {**ENDLESS_CLOVER, "trigger": "joint_state", "state_timeout": 10.0}
    q = np.asarray(RIZON4.initial_pose)
    log = tmp_path / "planner.log"
    with start_planner(params, env=env, log_path=log) as planner, RosClient(env) as ros:
        commands = ros.subscribe(COMMAND_TOPIC, JointTrajectoryPoint)
        states = ros.publisher(JOINT_STATES_TOPIC, JointState, qos_profile_sensor_data)
        assert wait_until(lambda: states.get_subscription_count() > 0, 60), planner.output()

        def fresh() -> JointState:
            return joint_state(ros.node.get_clock().now(), q)

        # the graph connected both ways: states (best effort, new stamps) until a command came
        assert wait_until(lambda: states.publish(fresh()) or len(commands) > 0, 60, 0.2), (
            planner.output()
        )
        time.sleep(0.3)  # whatever was in flight has arrived
        before = len(commands)
        first = fresh()
        states.publish(first)
        assert wait_until(lambda: len(commands) == before + 1, 10), planner.output()
        answered = before + 1
        for _ in range(5):  # the resends: the same stamp
            states.publish(first)
            time.sleep(0.1)
        assert len(commands) == answered, planner.output()
        states.publish(fresh())  # a new stamp
        assert wait_until(lambda: len(commands) == answered + 1, 10), planner.output()
        time.sleep(0.3)
        assert len(commands) == answered + 1, planner.output()
    # neither watchdog fired (their lines: "no command for ... ms of steady time", "no joint
    # state for ... s of wall time"; "waiting (no joint state)" before the first is normal)
    output = planner.output()
    assert "of steady time" not in output and "s of wall time" not in output, output
