# SPDX-License-Identifier: Apache-2.0
"""Package hygiene: the core stays pure, the code passes ruff, the ROS layout is right."""

import ast
import subprocess
import sys
import xml.etree.ElementTree as ET
from configparser import ConfigParser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "foznn_planner" / "core"
FORBIDDEN_IN_CORE = {"rclpy", "mujoco"}


def _imported_roots(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("path", sorted(CORE.glob("*.py")), ids=lambda p: p.name)
def test_core_module_imports_no_ros_or_simulator(path):
    assert not (_imported_roots(path) & FORBIDDEN_IN_CORE), f"{path.name} imports ROS/MuJoCo"


def test_importing_the_core_loads_neither_rclpy_nor_mujoco():
    modules = [
        f"foznn_planner.core.{p.stem}" for p in sorted(CORE.glob("*.py")) if p.stem != "__init__"
    ]
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'mujoco'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True
    )
    assert out.stdout.strip().splitlines()[-1:] in ([], [""]), out.stdout


def test_simulator_wrapper_imports_no_rclpy():
    for path in (ROOT / "sim_bridge").glob("mujoco*.py"):
        assert "rclpy" not in _imported_roots(path), path.name


def test_ruff_config_lives_in_pyproject():
    text = (ROOT / "pyproject.toml").read_text()
    assert "[tool.ruff]" in text and "line-length = 99" in text
    for rule in ('"B"', '"UP"', '"I"'):  # bugbear, pyupgrade, import sorting at least
        assert rule in text


@pytest.mark.parametrize(
    "args", [["check", "."], ["format", "--check", "."]], ids=["check", "format"]
)
def test_ruff_is_clean(args):
    """ruff with the project's own configuration (pyproject.toml), no flags of its own."""
    out = subprocess.run(
        [sys.executable, "-m", "ruff", *args], capture_output=True, text=True, cwd=ROOT
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_package_xml_is_format_3_and_ament_python():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "foznn_planner"
    assert root.find("export/build_type").text == "ament_python"
    assert (ROOT / "resource" / "foznn_planner").is_file()


def test_setup_cfg_installs_scripts_where_ros2_run_looks():
    cfg = ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    assert cfg["develop"]["script_dir"] == "$base/lib/foznn_planner"
    assert cfg["install"]["install_scripts"] == "$base/lib/foznn_planner"


def test_every_source_file_has_a_licence_header():
    for path in (
        list(ROOT.glob("foznn_planner/**/*.py"))
        + list(ROOT.glob("sim_bridge/**/*.py"))
        + list(ROOT.glob("test/*.py"))
        + list(ROOT.glob("bench/*.py"))
    ):
        first = path.read_text().splitlines()[:2]
        assert any("SPDX-License-Identifier: Apache-2.0" in line for line in first), path


def test_requirements_are_pinned():
    for name in ("requirements.txt", "requirements-test.txt"):
        for line in (ROOT / name).read_text().splitlines():
            line = line.split("#")[0].strip()
            if line:
                assert "==" in line, f"{name}: {line} is not pinned"


def test_ci_runs_the_readme_test_command_and_the_readme_names_the_demo():
    """The two quick-start commands: CI runs exactly the second; the first runs the demo."""
    readme = (ROOT / "README.md").read_text()
    block = readme.split("## Quick start", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    commands = [line for line in block.splitlines() if line and not line.startswith("#")]
    assert len(commands) == 2
    ci_last = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert ci_last == commands[1]
    assert "foznn-demo" in commands[0] and "pip install" in commands[0]
    assert "pytest" in commands[1] and "requirements-test.txt" in commands[1]


def test_console_scripts_exist_for_every_documented_executable():
    setup = (ROOT / "setup.py").read_text()
    for script in (
        "planner",
        "sim_bridge",
        "foznn-demo",
        "foznn-replay",
        "foznn-experiment",
        "foznn-target",
    ):
        assert f'"{script} = ' in setup, script


def test_foznn_planner_imports_nothing_of_sim_bridge():
    """The dependency between the two packages runs one way (docs/architecture.md)."""
    for path in sorted((ROOT / "foznn_planner").rglob("*.py")):
        assert "sim_bridge" not in _imported_roots(path), path.relative_to(ROOT)


def test_architecture_doc_names_calls_that_exist():
    """Every ``Class.method`` the per-tick path of docs/architecture.md names exists."""
    import importlib
    import re

    text = (ROOT / "docs" / "architecture.md").read_text()
    modules = [
        "foznn_planner.planner_node",
        "foznn_planner.core.planner",
        "foznn_planner.core.cyclic_motion",
        "foznn_planner.core.tasks",
        "foznn_planner.core.solver",
        "foznn_planner.core.schemes",
        "foznn_planner.core.kinematics",
        "foznn_planner.core.command_history",
        "foznn_planner.core.targets",
        "foznn_planner.core.follow",
        "foznn_planner.paramspec",
        "foznn_planner.parameters",
    ]
    namespace: dict[str, object] = {}
    for name in modules:
        module = importlib.import_module(name)
        namespace.update(vars(module))
    calls = set(re.findall(r"`([A-Z][A-Za-z]+)\.([a-z_]+)", text))
    assert len(calls) >= 10
    for cls, attr in calls:
        assert cls in namespace, cls
        assert hasattr(namespace[cls], attr), f"{cls}.{attr}"


#: imported Python modules that are not ROS packages: their rosdep key, or None when they come
#: from pip only (requirements.txt; package.xml must say so in a comment)
PYTHON_ROSDEP_KEYS = {
    "yaml": "python3-yaml",
    "numpy": "python3-numpy",
    "matplotlib": "python3-matplotlib",
    "pinocchio": "pinocchio",
    "numba": "python3-numba",
    "mujoco": None,
    "mcap": None,
    "daqp": None,
    "imageio_ffmpeg": None,
    "PIL": "python3-pil",
}


def test_package_xml_declares_every_imported_package():
    """Each third-party module that foznn_planner/, sim_bridge/ or launch/ imports is an
    exec_depend (ROS packages by their own name), or is named as pip-only in package.xml."""
    sources = [
        *ROOT.glob("foznn_planner/**/*.py"),
        *ROOT.glob("sim_bridge/**/*.py"),
        *ROOT.glob("launch/*.py"),
    ]
    imported = set().union(*(_imported_roots(p) for p in sources))
    imported -= set(sys.stdlib_module_names) | {"foznn_planner", "sim_bridge"}
    text = (ROOT / "package.xml").read_text()
    declared = {e.text for e in ET.fromstring(text).findall("exec_depend")}
    missing = []
    for module in sorted(imported):
        key = PYTHON_ROSDEP_KEYS.get(module, module)
        if key is None:
            if module not in text:  # the pip-only comment names it
                missing.append(f"{module} (pip only: name it in package.xml)")
        elif key not in declared:
            missing.append(key)
    assert not missing, missing
    assert {"rosidl_parser", "rclpy", "launch_ros"} <= declared
