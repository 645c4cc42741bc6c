# SPDX-License-Identifier: Apache-2.0
"""The launch-free harness: environments, command lines, process teardown, message waits."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

import pytest
from std_msgs.msg import String

from foznn_planner.harness import (
    DOMAIN_SLICE_VARIABLE,
    MessageQueue,
    NodeProcess,
    RosClient,
    domain_slice,
    isolated_env,
    node_command,
    param_arg,
    python_json,
)

pytestmark = pytest.mark.ros


def test_isolated_env_picks_a_private_domain_and_localhost():
    env = isolated_env(base={"PATH": "/usr/bin"})
    assert 1 <= int(env["ROS_DOMAIN_ID"]) <= 100
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["AMENT_PREFIX_PATH"] == sys.prefix and env["PATH"] == "/usr/bin"
    kept = isolated_env(42, base={"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
    assert kept["ROS_DOMAIN_ID"] == "42" and kept["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"


def test_parallel_test_workers_draw_their_domains_from_disjoint_shares():
    """Two pytest-xdist workers (and the processes they start) never share a random domain:
    each draws all of its own share, and only that, before any id repeats."""
    code = (
        "import json; from foznn_planner.harness import random_domain_id as r; "
        "print(json.dumps([r() for _ in range(60)]))"
    )

    def draws_with(share: str) -> list[int]:
        return python_json(code, env={**os.environ, DOMAIN_SLICE_VARIABLE: share})

    draws = [draws_with(f"{i}/2") for i in range(2)]
    first = [set(d[:50]) for d in draws]
    assert first[0] == set(range(1, 101, 2)) and first[1] == set(range(2, 101, 2))
    assert set(draws[0][50:]) <= first[0] and set(draws[1][50:]) <= first[1]
    assert len(set(draws_with(""))) == 60 and max(draws_with("")) > 50  # from all 100 ids
    assert domain_slice("1/3") == (1, 3)
    worker = os.environ.get("PYTEST_XDIST_WORKER")  # this suite's own share (conftest)
    if worker:
        count = int(os.environ["PYTEST_XDIST_WORKER_COUNT"])
        assert domain_slice(os.environ[DOMAIN_SLICE_VARIABLE]) == (int(worker[2:]), count)
    for text in (None, "", "3/3", "x/2", "1", "0/0", "0/101"):
        assert domain_slice(text) == (0, 1), text


def test_param_overrides_keep_their_ros_types():
    assert param_arg("alpha", 1.0) == "alpha:=1.0"
    assert param_arg("eps_fb", 1e-6) == "eps_fb:=1.0e-06"
    assert param_arg("path_cycles", 3) == "path_cycles:=3"
    assert param_arg("use_sim_time", True) == "use_sim_time:=true"
    assert param_arg("noise", "sine:0.1") == "noise:='sine:0.1'"
    assert param_arg("start_pose", [0.0, 1]) == "start_pose:=[0.0,1]"
    cmd = node_command("foznn_planner.planner_node", {"alpha": 0.5}, "p.yaml", {"/a": "/b"})
    assert cmd[:3] == [sys.executable, "-m", "foznn_planner.planner_node"]
    assert cmd[3:] == ["--ros-args", "--params-file", "p.yaml", "-p", "alpha:=0.5", "-r", "/a:=/b"]


def test_stop_sends_sigint_then_kills(tmp_path):
    env = isolated_env()
    polite = NodeProcess(
        [
            sys.executable,
            "-c",
            # Python's own SIGINT handler even when the parent ignores SIGINT (an ignored
            # signal is inherited across exec, and Python then installs no handler)
            "import signal, time\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
            "try:\n    print('ready', flush=True)\n    time.sleep(60)\n"
            "except KeyboardInterrupt:\n    print('bye')\n",
        ],
        env,
        "polite",
        tmp_path / "polite.log",
    )
    stubborn = NodeProcess(
        [
            sys.executable,
            "-c",
            "import signal, time\n"
            "signal.signal(signal.SIGINT, signal.SIG_IGN)\nprint('ready', "
            "flush=True)\ntime.sleep(60)\n",
        ],
        env,
        "stubborn",
        tmp_path / "stubborn.log",
    )
    # both wait in their sleep (a SIGINT during the interpreter's start-up, which the ROS wheels
    # make slow, was not yet a KeyboardInterrupt: the polite one was killed, seen on a slow VM)
    assert polite.wait_for_output("ready", 20) and stubborn.wait_for_output("ready", 20)
    time.sleep(0.3)
    assert polite.stop(timeout=10) == 0 and "bye" in polite.output()
    t0 = time.monotonic()
    assert stubborn.stop(timeout=0.5) == -signal.SIGKILL
    assert time.monotonic() - t0 < 5.0
    assert not stubborn.running()


def test_message_queue_waits_for_a_matching_message():
    queue = MessageQueue(maxlen=3)
    for i in range(5):
        queue._push(i)
    assert queue.snapshot() == [2, 3, 4] and queue.count == 5
    assert queue.wait_for(lambda m: m >= 3, 0.1) == 3
    threading.Timer(0.2, queue._push, args=(42,)).start()
    assert queue.wait_for(lambda m: m == 42, 5.0) == 42
    with pytest.raises(TimeoutError):
        queue.wait_for(lambda m: m == 7, 0.2)


def test_ros_client_round_trip_on_its_own_domain():
    env = isolated_env()
    with RosClient(env) as a, RosClient(env) as b:
        got = b.subscribe("/harness_test", String)
        pub = a.publisher("/harness_test", String)
        assert b.wait_for_topic("/harness_test", 20)
        deadline = time.monotonic() + 20
        while not len(got) and time.monotonic() < deadline:
            pub.publish(String(data="hello"))
            time.sleep(0.05)
        assert got.wait_for(lambda m: m.data == "hello", 5).data == "hello"
        names = b.list_parameters(a.node.get_fully_qualified_name())
        assert "use_sim_time" in names
