# SPDX-License-Identifier: Apache-2.0
"""Process settings for the real-time loop (foznn_planner.realtime), each in a child process so
that the test process keeps its own scheduler, CPU set and collector."""

from __future__ import annotations

import pytest

from foznn_planner.harness import python_json
from foznn_planner.realtime import SWITCH_INTERVAL_S, apply_realtime


def test_off_changes_nothing_and_bad_settings_are_rejected():
    assert apply_realtime("off") == []
    with pytest.raises(ValueError, match="not one of"):
        apply_realtime("always")
    with pytest.raises(ValueError, match=r"outside 1\.\.99"):
        apply_realtime("auto", priority=0)


def test_auto_pins_one_cpu_and_applies_or_reports_sched_fifo():
    r = python_json(
        "import json, os\n"
        "from foznn_planner.realtime import apply_realtime\n"
        "before = sorted(os.sched_getaffinity(0))\n"
        "import sys, threading\n"
        "switch = sys.getswitchinterval()\n"
        "stop = threading.Event()\n"
        "helper = threading.Thread(target=stop.wait, daemon=True)  # started before\n"
        "helper.start()\n"
        "results = apply_realtime('auto', priority=5)\n"
        "print(json.dumps({'before': before, 'after': sorted(os.sched_getaffinity(0)),\n"
        "  'helper': sorted(os.sched_getaffinity(helper.native_id)),\n"
        "  'policy': os.sched_getscheduler(0), 'fifo': os.SCHED_FIFO, 'results': results,\n"
        "  'switch': [switch, sys.getswitchinterval()]}))\n"
    )
    # the process's other threads on the same CPU (a helper started before included)
    assert r["helper"] == r["after"], r
    pinned = next(line for applied, line in r["results"] if "pinned to CPU" in line)
    assert "with the process's" in pinned and "other threads" in pinned, r
    # the interpreter hands the GIL on within 0.2 ms (from Python's 5 ms), and says so
    assert r["switch"] == [pytest.approx(5e-3), pytest.approx(SWITCH_INTERVAL_S)], r
    assert SWITCH_INTERVAL_S == 2e-4
    assert [True, "thread switch interval: 0.2 ms (was 5.0 ms)"] in r["results"], r  # (JSON)
    assert r["after"] == [r["before"][-1]], r  # the last allowed CPU
    assert any(applied and "pinned to CPU" in line for applied, line in r["results"]), r
    fifo = [(applied, line) for applied, line in r["results"] if line.startswith("SCHED_FIFO")]
    assert len(fifo) == 1, r
    if r["policy"] == r["fifo"]:
        assert fifo[0] == (True, "SCHED_FIFO: priority 5")
    else:  # refused (no CAP_SYS_NICE): said so, and the process still runs
        applied, line = fifo[0]
        assert not applied and "refused" in line and "default scheduler" in line


def test_a_cpu_outside_the_allowed_set_is_reported_not_fatal():
    r = python_json(
        "import json, os\n"
        "from foznn_planner.realtime import apply_realtime\n"
        "before = sorted(os.sched_getaffinity(0))\n"
        "results = apply_realtime('auto', priority=1, cpu=1023)\n"
        "print(json.dumps({'before': before, 'after': sorted(os.sched_getaffinity(0)),\n"
        "  'results': results}))\n"
    )
    assert r["after"] == r["before"]
    applied, line = r["results"][0]
    assert not applied and "no CPU number 1023 among the" in line


def test_the_quiet_collector_collects_only_when_asked():
    r = python_json(
        "import gc, json, weakref\n"
        "from foznn_planner.realtime import collect_garbage, quiet_garbage_collector\n"
        "quiet_garbage_collector()\n"
        "class Node: pass\n"
        "freed = []\n"
        "for _ in range(2000):  # cycles: only the collector frees them\n"
        "    a, b = Node(), Node(); a.b, b.a = b, a\n"
        "    weakref.finalize(a, freed.append, 1)\n"
        "    del a, b\n"
        "before = len(freed)\n"
        "took = collect_garbage()\n"
        "print(json.dumps({'enabled': gc.isenabled(), 'frozen': gc.get_freeze_count(),\n"
        "  'before': before, 'after': len(freed), 'took': took}))\n"
    )
    assert r["enabled"] is False and r["frozen"] > 1000  # start-up objects frozen
    assert r["before"] == 0  # 2000 cycles and no automatic collection
    assert r["after"] == 2000 and r["took"] >= 0.0


def test_auto_requests_the_idle_latency_while_the_process_runs_or_reports_why_not():
    """``realtime_idle_latency`` 0: the kernel's CPU latency target is 0 (idle CPUs poll) while
    the process runs.  Where the device is missing or not permitted, the refusal is one line
    and nothing else changes."""
    code = (
        "import json, struct, sys, os\n"
        "from foznn_planner.realtime import CPU_LATENCY_DEVICE, apply_realtime\n"
        "results = apply_realtime('auto', priority=5, idle_latency_us=int(sys.argv[1]))\n"
        "try:\n"
        "    with open(CPU_LATENCY_DEVICE, 'rb') as f:\n"
        "        now = struct.unpack('i', f.read(4))[0]\n"
        "except OSError:\n"
        "    now = None\n"
        "print(json.dumps({'results': results, 'now': now}))\n"
    )
    r = python_json(code, "0")
    lines = [(a, line) for a, line in r["results"] if line.startswith("CPU idle latency")]
    assert len(lines) == 1, r
    applied, line = lines[0]
    if applied:  # held while the child ran: the kernel's target was 0 then (the kernel drops
        # the request with the child's file; another worker's node may hold one meanwhile)
        assert r["now"] == 0 and "0 us requested" in line and "idle CPUs poll" in line, r
    else:
        assert "refused" in line and "left as they were" in line, r
    none = python_json(code, "-1")  # -1: no request, no line
    assert not any(line.startswith("CPU idle latency") for _, line in none["results"]), none
    assert apply_realtime("off", idle_latency_us=0) == []


def test_the_start_up_collection_runs_before_the_priority_is_raised():
    """``enter_realtime`` collects and freezes (about 60 ms in a node) before SCHED_FIFO: under
    the priority that collection starved the middleware threads pinned beside the executor,
    which then handed over those 60 ms of ``/clock`` one message at a time, each a late timer
    tick (a burst of 65 commands at the loop's start: 18 of a run's 21 commands later than
    1 ms)."""
    r = python_json(
        "import gc, json\n"
        "from foznn_planner import node_main\n"
        "seen = []\n"
        "def fake_apply(mode, priority, cpu, idle):\n"
        "    seen.append({'enabled': gc.isenabled(), 'frozen': gc.get_freeze_count()})\n"
        "    return [(True, 'SCHED_FIFO: priority 80')]\n"
        "node_main.apply_realtime = fake_apply\n"
        "class Logger:\n"
        "    def info(self, line): pass\n"
        "    warning = info\n"
        "class Node:\n"
        "    timers = []\n"
        "    def get_logger(self): return Logger()\n"
        "    def create_timer(self, period, callback, clock=None):\n"
        "        self.timers.append((period, callback.__name__))\n"
        "node = Node()\n"
        "values = {'realtime': 'auto', 'realtime_priority': 80, 'realtime_cpu': -1,\n"
        "          'realtime_idle_latency': 0, 'garbage_collection': 'scheduled'}\n"
        "node_main.enter_realtime(node, values)\n"
        "print(json.dumps({'seen': seen, 'timers': node.timers, 'enabled': gc.isenabled()}))\n"
    )
    assert len(r["seen"]) == 1, r
    assert r["seen"][0]["enabled"] is False and r["seen"][0]["frozen"] > 1000, r
    assert r["timers"] == [[1.0, "collect_garbage"]] and r["enabled"] is False, r


def test_auto_raises_the_middleware_threads_one_below_the_executor():
    """``realtime: auto`` gives the middleware's threads (Fast DDS names them ``dds.*``; a
    joint state reaches the executor through them) SCHED_FIFO one below the executor's
    priority; a Python helper thread keeps the default scheduler."""
    r = python_json(
        "import json, os, threading\n"
        "from foznn_planner.realtime import apply_realtime\n"
        "stop = threading.Event()\n"
        "def named(name):\n"
        "    t = threading.Thread(target=stop.wait, daemon=True); t.start()\n"
        "    with open(f'/proc/self/task/{t.native_id}/comm', 'w') as f: f.write(name)\n"
        "    return t\n"
        "dds, helper = named('dds.udp.7400'), named('py.helper')\n"
        "results = apply_realtime('auto', priority=5)\n"
        "def policy(t): return [os.sched_getscheduler(t.native_id),\n"
        "                       os.sched_getparam(t.native_id).sched_priority]\n"
        "print(json.dumps({'results': results, 'fifo': os.SCHED_FIFO,\n"
        "  'main': os.sched_getscheduler(0), 'dds': policy(dds), 'helper': policy(helper)}))\n"
    )
    assert r["helper"][0] != r["fifo"], r
    lines = [[a, line] for a, line in r["results"] if line.startswith("middleware threads")]
    if r["main"] == r["fifo"]:  # permitted: the dds thread one below the executor's 5
        assert r["dds"] == [r["fifo"], 4], r
        assert lines == [[True, "middleware threads: 1 at SCHED_FIFO priority 4"]], r
    else:  # SCHED_FIFO refused: the middleware is left alone too
        assert r["dds"][0] != r["fifo"] and lines == [], r
