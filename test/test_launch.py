# SPDX-License-Identifier: Apache-2.0
"""The launch files: always their source (arguments, executables, install) and what they start
(:mod:`foznn_planner.launch_support`); with ``launch_ros`` importable also
``generate_launch_description()`` itself."""

from __future__ import annotations

import ast
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from foznn_planner import interfaces
from foznn_planner.harness import isolated_env, python_json
from foznn_planner.launch_support import (
    namespace_remappings,
    node_parameters,
    normalize_namespace,
    parse_bool,
    planner_nodes,
    sim_nodes,
)

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "launch"
#: the documented arguments (README, docs/sim_bridge.md, docs/real_robot.md) and defaults
ARGUMENTS = {
    "sim.launch.py": {"namespace": "", "use_sim_time": "true", "pacing": "realtime"},
    "planner.launch.py": {"namespace": "", "params_file": None, "use_sim_time": "false"},
}


def _setup_distribution():
    """setup.py evaluated as colcon does (``run_setup(..., stop_after="config")``)."""
    code = (
        "import json\n"
        "import setuptools  # noqa: F401 (its distutils)\n"
        "from distutils.core import run_setup\n"
        "d = run_setup('setup.py', script_args=['--dry-run'], stop_after='config')\n"
        "print(json.dumps({'data_files': d.data_files, "
        "'scripts': d.entry_points['console_scripts']}))\n"
    )
    data = python_json(code, cwd=ROOT)
    scripts = {line.split("=")[0].strip() for line in data["scripts"]}
    return {dest: files for dest, files in data["data_files"]}, scripts


@pytest.fixture(scope="module")
def distribution():
    return _setup_distribution()


def _declared_arguments(tree: ast.Module) -> dict[str, object]:
    """Names (and literal defaults, else None) of the ``DeclareLaunchArgument`` calls, also when
    they are made from a module-level ``ARGUMENTS = {name: (default, description)}``."""
    found: dict[str, object] = {}
    table: dict[str, object] = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "ARGUMENTS" for t in node.targets
        ):
            table = {k: v[0] for k, v in ast.literal_eval(node.value).items()}
    for node in ast.walk(tree):
        if not (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id == "DeclareLaunchArgument"
        ):
            continue
        first = node.args[0] if node.args else None
        if isinstance(first, ast.Constant):
            default = next((k.value for k in node.keywords if k.arg == "default_value"), None)
            found[first.value] = default.value if isinstance(default, ast.Constant) else None
        else:  # built from the ARGUMENTS table
            found.update(table)
    return found


def _documented_arguments() -> dict[str, list[str]]:
    """file -> arguments of the launch-argument table in docs/sim_bridge.md."""
    section = (ROOT / "docs" / "sim_bridge.md").read_text().split("## Launch files", 1)[1]
    table: dict[str, list[str]] = {}
    current = ""
    for line in section.split("\n## ", 1)[0].splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) < 4 or not cells[1] or set(cells[1]) <= {"-"} or cells[1] == "argument":
            continue
        current = cells[0] or current
        table.setdefault(current, []).append(cells[1])
    return table


@pytest.mark.parametrize("name", sorted(ARGUMENTS))
def test_launch_file_parses_and_declares_the_documented_arguments(name):
    tree = ast.parse((LAUNCH / name).read_text(), filename=name)
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions
    assert _declared_arguments(tree) == ARGUMENTS[name]
    assert set(_documented_arguments()[name]) == set(ARGUMENTS[name])


def test_launch_files_are_installed_and_name_installed_executables(distribution):
    data_files, scripts = distribution
    installed = {Path(f).name for f in data_files.get("share/foznn_planner/launch", [])}
    assert installed == set(ARGUMENTS)
    assert {Path(f).name for f in data_files["share/foznn_planner/config"]} >= {
        "planner.yaml",
        "sim_bridge.yaml",
    }
    # every executable a launch file can start is a console script of setup.py
    started = {c.executable for c in sim_nodes(ROOT)} | {
        c.executable for c in planner_nodes(ROOT / "config" / "planner.yaml")
    }
    assert started == {"planner", "sim_bridge"} and started <= scripts
    for name in ARGUMENTS:  # and no launch file names another one literally
        for node in ast.walk(ast.parse((LAUNCH / name).read_text())):
            if isinstance(node, ast.keyword) and node.arg == "executable":
                assert isinstance(node.value, ast.Constant) and node.value.value in scripts


def _yaml_section(name: str) -> dict:
    return yaml.safe_load((ROOT / "config" / f"{name}.yaml").read_text())[name]["ros__parameters"]


@pytest.mark.parametrize("pacing", ["realtime", "lockstep"])
def test_sim_nodes_use_the_config_files_and_pacing(pacing):
    bridge, planner = sim_nodes(ROOT, pacing=pacing)
    assert (bridge.executable, bridge.name, bridge.namespace) == ("sim_bridge", "sim_bridge", "")
    assert (planner.executable, planner.name) == ("planner", "planner")
    expected_bridge = _yaml_section("sim_bridge") | {"pacing": pacing}
    assert bridge.merged_parameters() == expected_bridge
    lockstep = {"trigger": "joint_state", "state_timeout": 2.0, "command_watchdog_periods": 2000.0}
    expected_planner = (
        _yaml_section("planner")
        | {"use_sim_time": True}
        | (lockstep if pacing == "lockstep" else {"trigger": "timer"})
    )
    assert planner.merged_parameters() == expected_planner
    assert bridge.remappings == planner.remappings == []
    assert "use_sim_time" not in bridge.merged_parameters()  # the clock source itself
    kwargs = planner.as_kwargs()
    assert kwargs["package"] == "foznn_planner" and kwargs["executable"] == "planner"
    with pytest.raises(ValueError, match="pacing"):
        sim_nodes(ROOT, pacing="fast")


def test_namespace_moves_node_and_topics_and_keeps_the_file_parameters():
    bridge, planner = sim_nodes(ROOT, namespace="arm1/", use_sim_time=False)
    assert bridge.namespace == planner.namespace == "/arm1"
    # the nodes' own topics are relative: the namespace moves them, no remapping needed ...
    for topic in interfaces.TOPICS:
        if topic not in (interfaces.CLOCK_TOPIC, interfaces.DIAGNOSTICS_TOPIC):
            assert not topic.startswith("/"), topic
    assert interfaces.resolve(interfaces.JOINT_STATES_TOPIC, "/arm1") == "/arm1/joint_states"
    assert interfaces.resolve(interfaces.COMMAND_TOPIC, "/arm1") == (
        "/arm1/foznn_planner/joint_command"
    )
    # ... only the absolute /clock is remapped (both nodes: each simulation its own time)
    assert bridge.remappings == planner.remappings == [(interfaces.CLOCK_TOPIC, "/arm1/clock")]
    assert interfaces.DIAGNOSTICS_TOPIC.startswith("/")  # stays global
    assert planner.merged_parameters()["use_sim_time"] is False
    assert planner.merged_parameters()["alpha"] == _yaml_section("planner")["alpha"]
    assert normalize_namespace("/") == "" and namespace_remappings("") == []


def test_planner_launch_reads_a_users_params_file(tmp_path):
    params = tmp_path / "rizon4.yaml"
    params.write_text(
        "/**:\n  ros__parameters:\n    rate: 500.0\n"
        "planner:\n  ros__parameters:\n    alpha: 0.75\n    rate: 1000.0\n"
        "/arm1/planner:\n  ros__parameters:\n    rate: 250.0\n"
        "other_node:\n  ros__parameters:\n    alpha: 0.1\n"
    )
    (plain,) = planner_nodes(params)
    assert plain.merged_parameters() == {"rate": 1000.0, "alpha": 0.75, "use_sim_time": False}
    (namespaced,) = planner_nodes(params, namespace="arm1", use_sim_time=True)
    assert namespaced.merged_parameters() == {"rate": 250.0, "alpha": 0.75, "use_sim_time": True}
    typo = tmp_path / "typo.yaml"
    typo.write_text("planer:\n  ros__parameters:\n    alpha: 0.75\n")
    with pytest.raises(ValueError, match="no section for node '/planner'"):
        node_parameters(typo, "planner")


def test_parse_bool():
    assert parse_bool("True") and parse_bool("1") and not parse_bool("false")
    with pytest.raises(ValueError):
        parse_bool("maybe")


RCL_CHECK = """
import sys, rclpy
from rclpy.node import Node
rclpy.init(args=["x", "--ros-args", "--params-file", sys.argv[1]])
node = Node("planner", namespace="/arm1", automatically_declare_parameters_from_overrides=True)
print(node.get_fully_qualified_name(), node.has_parameter("alpha"))
"""


@pytest.mark.parametrize(("key", "applies"), [("planner", False), ("/**", True)])
def test_why_the_launch_files_pass_dictionaries(tmp_path, key, applies):
    """rcl applies a ``planner:`` section only to ``/planner``, not to ``/arm1/planner``; the
    ``/**`` section launch_ros writes for a parameter dictionary applies under a namespace."""
    params = tmp_path / "p.yaml"
    params.write_text(f"{key}:\n  ros__parameters:\n    alpha: 0.75\n")
    out = subprocess.run(
        [sys.executable, "-c", RCL_CHECK, str(params)],
        capture_output=True,
        text=True,
        timeout=60,
        env=isolated_env(),
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-2:] == ["/arm1/planner", str(applies)]


# ---------------------------------------------------------------------------- with launch_ros
def _launch_ros():
    try:
        import launch_ros.actions  # noqa: F401
        from launch import LaunchDescription  # noqa: F401 (not launch/ of this tree)
    except ImportError as exc:
        pytest.skip(f"launch_ros not importable: {exc}")


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name.replace(".", "_"), LAUNCH / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _nodes_of(description, configurations: dict[str, str]):
    from launch import LaunchContext
    from launch.actions import OpaqueFunction

    context = LaunchContext()
    context.launch_configurations.update(configurations)
    nodes = []
    for entity in description.entities:
        if isinstance(entity, OpaqueFunction):
            nodes += entity.execute(context) or []
    return nodes


@pytest.mark.parametrize("name", sorted(ARGUMENTS))
def test_generate_launch_description(name, distribution):
    _launch_ros()
    from launch_ros.actions import Node

    description = _load(name).generate_launch_description()
    declared = {a.name for a in description.get_launch_arguments()}
    assert declared == set(ARGUMENTS[name])
    configurations = {"namespace": "arm1", "use_sim_time": "false"}
    if name == "sim.launch.py":
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )

        try:
            get_package_share_directory("foznn_planner")
        except PackageNotFoundError as exc:
            pytest.skip(f"foznn_planner not in the ament index here: {exc}")
        configurations["pacing"] = "lockstep"
    else:
        configurations["params_file"] = str(ROOT / "config" / "planner.yaml")
    nodes = _nodes_of(description, configurations)
    assert nodes and all(isinstance(n, Node) for n in nodes)
    _, scripts = distribution
    assert {n.node_package for n in nodes} == {"foznn_planner"}
    assert {n.node_executable for n in nodes} <= scripts
    assert len(nodes) == (2 if name == "sim.launch.py" else 1)


# ---------------------------------------------------- started as launch_ros would start them
def _launch_ros_command(config, modules: dict[str, str], workdir: Path) -> list[str]:
    """The command line launch_ros builds for a ``Node``: the executable, ``-r __node:=``,
    ``-r __ns:=``, one ``--params-file`` per parameter dictionary (written with a ``/**`` key, as
    launch_ros does) and ``-r from:=to`` per remapping."""
    args = ["--ros-args", "-r", f"__node:={config.name}"]
    if config.namespace:
        args += ["-r", f"__ns:={config.namespace}"]
    for i, layer in enumerate(config.parameters):
        path = workdir / f"{config.name}_{i}.yaml"
        path.write_text(yaml.safe_dump({"/**": {"ros__parameters": layer}}))
        args += ["--params-file", str(path)]
    for old, new in config.remappings:
        args += ["-r", f"{old}:={new}"]
    return [sys.executable, "-m", modules[config.executable], *args]


def test_sim_launch_nodes_run_in_a_namespace_in_lockstep(distribution, tmp_path):
    """What sim.launch.py starts, started the way launch_ros starts it (launch_ros itself is not
    installed here): under namespace arm1, lockstep, the pair runs, with the file's parameters,
    on /arm1/* topics only."""
    import time

    from std_msgs.msg import Float64MultiArray

    from foznn_planner.harness import NodeProcess, RosClient

    _, scripts = distribution
    modules = {"planner": "foznn_planner.planner_node", "sim_bridge": "sim_bridge.node"}
    assert set(modules) <= scripts
    bridge, planner = sim_nodes(ROOT, namespace="arm1", use_sim_time=True, pacing="lockstep")
    env = isolated_env()
    processes = [
        NodeProcess(
            _launch_ros_command(c, modules, tmp_path),
            env,
            c.name,
            tmp_path / f"{c.name}.log",
            cwd=tmp_path,
        )
        for c in (bridge, planner)
    ]
    try:
        with RosClient(env) as ros:
            status = ros.subscribe("/arm1/foznn_planner/status", Float64MultiArray)
            plain = ros.subscribe("/foznn_planner/status", Float64MultiArray)
            deadline = time.monotonic() + 90.0
            while len(status) < 200 and time.monotonic() < deadline:
                time.sleep(0.1)
            ok = len(status) >= 200
            logs = "\n".join(p.output()[-2000:] for p in processes)
            assert ok, logs
            values = ros.get_parameters(
                "/arm1/planner", ["trigger", "use_sim_time", "alpha", "path_kind"], timeout=30.0
            )
            assert values == {
                "trigger": "joint_state",
                "use_sim_time": True,
                "alpha": _yaml_section("planner")["alpha"],
                "path_kind": _yaml_section("planner")["path_kind"],
            }
            pacing = ros.get_parameters("/arm1/sim_bridge", ["pacing"], timeout=30.0)
            assert pacing == {"pacing": "lockstep"}
            assert len(plain) == 0  # nothing on the un-namespaced topic
            assert ros.node.count_publishers("/joint_states") == 0
            assert ros.node.count_publishers("/arm1/joint_states") == 1
    finally:
        codes = [p.stop() for p in reversed(processes)]
    assert codes == [0, 0], "\n".join(p.output()[-2000:] for p in processes)
