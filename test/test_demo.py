# SPDX-License-Identifier: Apache-2.0
"""End to end in lockstep: one full clover cycle through ROS topics with the MuJoCo bridge.

``foznn-demo`` starts the sim_bridge and the planner as two processes; the assertions read the
summary the demo derives from the bridge's MCAP log.
"""

from __future__ import annotations

import json
import os
import signal
import time

import numpy as np
import pytest

from sim_bridge.demo import main, run_demo

pytestmark = [pytest.mark.ros, pytest.mark.slow]

pytest.importorskip("mujoco")
pytest.importorskip("sim_bridge.node")


def test_one_lockstep_clover_cycle_tracks_within_limits_and_closes(tmp_path):
    out = tmp_path / "demo"
    # lockstep has no timing jitter: the kinematic experiment's gain k = 200 1/s
    code, s = run_demo(
        1,
        out,
        pacing="lockstep",
        period=3.0,
        size=0.03,
        extra={"task_gain": 200.0},
        log=lambda _m: None,
    )
    assert code == 0, s.get("reason")
    assert s["finished"]
    # the log starts at the planner's first tick (its status topic is transient local: the
    # bridge subscribes once it discovered the topic, after the first ticks were published)
    assert s["planner_time_start_s"] <= 2e-3
    assert s["planner_time_end_s"] == pytest.approx(3.0, abs=0.01)
    assert s["commanded_ticks"] >= 2990
    # the physics (MuJoCo servos, gravity) against the kinematic planner: below a millimetre
    err = s["tracking_error_after_tc_m"]
    assert err["max"] < 1.5e-3 and err["rms"] < 0.6e-3
    assert s["min_joint_angle_margin_rad"] > 0.1
    assert s["min_velocity_margin_rad_s"] > 0.0 and s["min_command_margin_rad_s"] >= 0.0
    assert s["cycle_closure_rad"] < 5e-3  # back at the start pose
    assert s["final_joint_speed_rad_s"] < 1e-2  # clean stop
    files = {p.name for p in out.iterdir()}
    assert {"summary.json", "summary.md", "planner.log", "sim_bridge.log"} <= files
    assert any(name.endswith(".mcap") for name in files)
    assert json.loads((out / "summary.json").read_text())["finished"] is True
    assert (out / "report" / "tracking_error.png").is_file()


def test_two_arms_in_namespaces_each_draw_their_own_clover(tmp_path):
    """``foznn-demo --arms 2``: two pairs under /arm1 and /arm2 in one graph, different sizes;
    each bridge's log (read back by the replay) follows its own planner."""
    out = tmp_path / "two"
    code, s = run_demo(
        1,
        out,
        pacing="lockstep",
        period=3.0,
        size=[0.02, 0.035],
        extra={"task_gain": 200.0},  # lockstep: the kinematic experiment's gain, as above
        log=lambda _m: None,
        arms=2,
        video=False,  # (the single-arm run above renders it)
    )
    assert code == 0, s.get("reason")
    assert set(s["arms"]) == {"arm1", "arm2"}
    graph = s["graph"]
    assert graph["outside_namespaces"] == ["/diagnostics"]  # global by convention
    assert graph["joint_state_publishers"] == {"/arm1/joint_states": 1, "/arm2/joint_states": 1}
    for name, size in (("arm1", 0.02), ("arm2", 0.035)):
        arm = s["arms"][name]
        assert arm["finished"] and arm["namespace"] == f"/{name}"
        assert arm["size_m"] == size
        assert all(t.startswith(f"/{name}/") or t == "/diagnostics" for t in arm["logged_topics"])
        assert arm["planner_time_end_s"] == pytest.approx(3.0, abs=0.01)
        # its flange followed its own path (the other arm's path is a different size)
        assert arm["tracking_error_after_tc_m"]["max"] < 3e-3
        assert arm["cycle_closure_rad"] < 1e-2
        assert (out / name / "summary.json").is_file()
        assert (out / name / "report" / "tracking_error.png").is_file()
        assert not list((out / name / "report").glob("run.*"))  # no video asked
    assert json.loads((out / "summary.json").read_text())["arms"]["arm2"]["size_m"] == 0.035


def test_bad_arguments_exit_with_status_2(tmp_path, capsys):
    assert main(["--cycles", "1", "--out", str(tmp_path), "--param", "alpha:=3.0"]) == 2
    assert "alpha" in capsys.readouterr().err
    assert main(["--arms", "2", "--size", "0.1", "0.1", "0.1", "--out", str(tmp_path)]) == 2
    assert "--size" in capsys.readouterr().err


def _lockstep_pair(out, stalls: bool):
    """One 3 s lockstep clover of a bridge and a planner (the demo's lockstep settings); with
    ``stalls`` the planner, then the bridge, stopped for 0.3 s in mid-run.  Returns the run
    (:func:`sim_bridge.replay.load_run`), its demo summary and the planner's output."""
    from std_msgs.msg import Float64MultiArray

    from foznn_planner import parameters as P
    from foznn_planner.harness import RosClient, isolated_env, start_planner, start_sim_bridge
    from foznn_planner.interfaces import STATUS_TOPIC, status_index
    from foznn_planner.launch_support import PACINGS
    from sim_bridge.demo import demo_summary
    from sim_bridge.replay import load_run

    T, CMD = status_index("t"), status_index("commanded")
    out.mkdir()
    env = isolated_env()
    params = {
        "use_sim_time": True,
        **PACINGS["lockstep"],
        "path_period": 3.0,
        "path_size": 0.03,
        "path_cycles": 1,
        "task_gain": 200.0,
    }
    bridge = start_sim_bridge(
        {"pacing": "lockstep", "log_dir": str(out)}, env=env, log_path=out / "bridge.log"
    )
    planner = None
    try:
        with RosClient(env) as ros:
            status = ros.subscribe(STATUS_TOPIC, Float64MultiArray)
            planner = start_planner(params, env=env, log_path=out / "planner.log")
            for process, at in ((planner, 0.8), (bridge, 1.6)) if stalls else ():
                status.wait_for(lambda m, at=at: m.data[T] >= at, 120)
                os.kill(process.pid, signal.SIGSTOP)
                time.sleep(0.3)
                os.kill(process.pid, signal.SIGCONT)
            status.wait_for(lambda m: m.data[CMD] == 0.0 and m.data[T] >= 3.0 - 1e-3, 120)
            time.sleep(0.5)  # the final states into the log
    finally:
        if planner is not None:
            planner.stop()
        bridge.stop(timeout=20.0)
    (log,) = sorted(out.glob("*.mcap"))
    run = load_run(log)
    return run, demo_summary(run, P.build_config(params)), planner.output()


def test_lockstep_rides_out_stalled_processes(tmp_path):
    """Lockstep is deterministic however the processes are scheduled: with the planner, then the
    bridge, stopped for 0.3 s in mid-run (SIGSTOP / SIGCONT: longer than the bridge's
    ``lockstep_resend``, 0.2 s, and than the real-time watchdogs, 50 ms and 0.2 s) the run is
    the run without stalls, tick for tick.  (Before: the resent state got a second command and
    a watchdog zero stepped the simulation: 3002 commanded ticks, the arm a period behind the
    planner from there on; a loaded two-arm demo ended 4.2 mm off.)"""
    calm, calm_summary, _ = _lockstep_pair(tmp_path / "calm", stalls=False)
    run, s, output = _lockstep_pair(tmp_path / "stalled", stalls=True)
    err = s["tracking_error_after_tc_m"]
    print(
        f"\nstalled lockstep run: {s['commanded_ticks']} commanded ticks, tracking after t_c "
        f"max {err['max'] * 1e3:.3f} mm (without stalls "
        f"{calm_summary['tracking_error_after_tc_m']['max'] * 1e3:.3f} mm)"
    )
    assert "of steady time" not in output, output  # no command watchdog
    assert "s of wall time" not in output, output  # no stale-state watchdog
    assert s["commanded_ticks"] == calm_summary["commanded_ticks"] == 3000, s  # one per state
    commanded = run.status_column("commanded") == 1.0
    calm_commanded = calm.status_column("commanded") == 1.0
    # tick for tick: the planner's time and tracking error of every commanded tick
    np.testing.assert_allclose(
        run.status_column("t")[commanded], calm.status_column("t")[calm_commanded], atol=1e-12
    )
    np.testing.assert_allclose(
        run.status_column("tracking_error")[commanded],
        calm.status_column("tracking_error")[calm_commanded],
        rtol=0.0,
        atol=1e-9,
    )
    assert err["max"] < 1.5e-3 and err["rms"] < 0.6e-3, err


def test_the_demo_relays_the_planners_last_line_while_it_waits():
    """While the planner prepares (its first start compiles for up to a minute) the demo
    prints its last log line, without rcl's prefix."""
    from sim_bridge.demo import _last_line

    text = (
        "[INFO] [1798131093.91] [planner]: preparing the compiled solver step (...)...\n"
        "[INFO] [1798131103.91] [planner]: still preparing the compiled solver step: 12 s\n\n"
    )
    assert _last_line(text) == "still preparing the compiled solver step: 12 s"
    assert _last_line("") == "starting"
    assert _last_line("plain line") == "plain line"
