# SPDX-License-Identifier: Apache-2.0
"""The package builds with colcon (from PyPI) and runs from the install tree, as ``ros2 run``
would start it; the ament index resolves its share directory in both install modes (colcon
workspace, plain ``pip install`` prefix)."""

from __future__ import annotations

import shlex
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from foznn_planner.harness import NodeProcess, RosClient, isolated_env

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
SOURCES = (
    "package.xml",
    "setup.py",
    "setup.cfg",
    "resource",
    "foznn_planner",
    "sim_bridge",
    "config",
    "launch",
)
COLCON = Path(sys.prefix) / "bin" / "colcon"
SHARE_CHECK = (
    "from ament_index_python.packages import get_package_share_directory as g; "
    "import foznn_planner; print(g('foznn_planner')); print(foznn_planner.__file__)"
)


def readme_colcon_command() -> list[str]:
    """The ``colcon build ...`` command of the README's ROS section, as argv (up to ``&&``)."""
    section = (ROOT / "README.md").read_text().split("## On ROS 2", 1)[1].split("\n## ", 1)[0]
    line = next(x for x in section.splitlines() if x.startswith("colcon build"))
    return shlex.split(line.split("&&", 1)[0])


def test_readme_builds_only_this_package():
    assert readme_colcon_command() == ["colcon", "build", "--packages-select", "foznn_planner"]


def _copy_source(dest: Path) -> Path:
    dest.mkdir(parents=True)
    for name in SOURCES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(src, dest / name)
    return dest


def _broken_neighbour(dest: Path) -> None:
    """An ament_python package whose build fails: the workspace builds only if it is skipped."""
    (dest / "resource").mkdir(parents=True)
    (dest / "resource" / "broken_neighbour").write_text("")
    (dest / "package.xml").write_text(
        '<?xml version="1.0"?>\n<package format="3"><name>broken_neighbour</name>'
        "<version>0.0.0</version><description>fails</description>"
        '<maintainer email="a@b.invalid">x</maintainer><license>Apache-2.0</license>'
        "<export><build_type>ament_python</build_type></export></package>\n"
    )
    (dest / "setup.py").write_text('raise SystemExit("broken_neighbour must not be built")\n')


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    if not COLCON.exists():
        pytest.skip("colcon is not installed in this environment")
    ws = tmp_path_factory.mktemp("colcon_ws")
    _copy_source(ws / "src" / "foznn_planner")
    _broken_neighbour(ws / "src" / "broken_neighbour")  # --packages-select must skip it
    command = readme_colcon_command()
    out = subprocess.run(
        [str(COLCON), *command[1:]],
        cwd=ws,
        capture_output=True,
        text=True,
        timeout=300,
        env=isolated_env(),
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert "Finished <<< foznn_planner" in out.stdout + out.stderr
    return ws


def _sourced(ws: Path, command: str) -> list[str]:
    return ["bash", "-c", f"source '{ws}/install/setup.sh' && {command}"]


def test_install_tree_has_the_executables_and_share_files(workspace):
    prefix = workspace / "install" / "foznn_planner"
    for exe in ("planner", "sim_bridge", "foznn-demo", "foznn-replay"):
        assert (prefix / "lib" / "foznn_planner" / exe).is_file(), exe
    share = prefix / "share" / "foznn_planner"
    assert (share / "package.xml").is_file()
    assert (share / "config" / "planner.yaml").read_text() == (
        ROOT / "config" / "planner.yaml"
    ).read_text()
    assert (
        prefix / "share" / "ament_index" / "resource_index" / "packages" / "foznn_planner"
    ).is_file()
    for name in ("sim.launch.py", "planner.launch.py"):
        assert (share / "launch" / name).read_text() == (ROOT / "launch" / name).read_text()
    assert (share / "config" / "sim_bridge.yaml").is_file()


def test_sourced_workspace_resolves_the_package_from_the_install(workspace):
    out = subprocess.run(
        _sourced(workspace, f"'{sys.executable}' -c \"{SHARE_CHECK}\""),
        capture_output=True,
        text=True,
        timeout=60,
        env=isolated_env(),
        cwd=workspace,
    )
    assert out.returncode == 0, out.stderr
    share, module = out.stdout.split()[-2:]
    install = workspace / "install" / "foznn_planner"
    assert Path(share) == install / "share" / "foznn_planner"
    assert Path(module).is_relative_to(install)  # the installed copy, not the source tree


def test_installed_planner_executable_serves_its_parameters(workspace, tmp_path):
    env = isolated_env()
    # the install tree's copy of the kernels has no numba cache (numba keys it by the source
    # file's path): compiling them before the node spins took 37-42 s of this test; what it
    # checks is the installed executable and its parameters, so it runs the numpy path (the
    # compiled kernels are tested on the source tree, against that same numpy path)
    env["FOZNN_PURE_NUMPY"] = "1"
    install = workspace / "install" / "foznn_planner"
    exe = install / "lib" / "foznn_planner" / "planner"
    yaml_file = install / "share" / "foznn_planner" / "config" / "planner.yaml"
    cmd = _sourced(
        workspace, f"exec '{exe}' --ros-args --params-file '{yaml_file}' -p alpha:=0.75"
    )
    node = NodeProcess(cmd, env, "planner", tmp_path / "planner.log")
    try:
        with RosClient(env) as ros:
            assert ros.wait_for_service("/planner/get_parameters", 60), node.output()
            values = ros.get_parameters("/planner", ["alpha", "rate", "path_kind"], timeout=60.0)
            assert values == {"alpha": 0.75, "rate": 1000.0, "path_kind": "clover"}
    finally:
        code = node.stop()
    assert code == 0, node.output()
    assert str(install) in node.output() or "planner up" in node.output()


def _unpack_wheel(wheel: Path, prefix: Path) -> Path:
    """Install a pure wheel by hand into ``prefix`` (site-packages + its data/ tree), so the
    shared environment's own installation is never touched (pip would replace it)."""
    site = (
        prefix
        / "lib"
        / f"python{sys.version_info.major}.{sys.version_info.minor}"
        / "site-packages"
    )
    with zipfile.ZipFile(wheel) as zf:
        for name in zf.namelist():
            parts = Path(name).parts
            if len(parts) > 2 and parts[0].endswith(".data") and parts[1] == "data":
                target = prefix.joinpath(*parts[2:])
            else:
                target = site / name
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(zf.read(name))
    return site


def test_wheel_install_resolves_the_share_directory(tmp_path):
    """The plain-venv mode: the wheel's data_files land in <prefix>/share, where the ament
    index of AMENT_PREFIX_PATH=<prefix> finds them."""
    src = _copy_source(tmp_path / "src")
    wheels = tmp_path / "wheels"
    # build isolation fetches setuptools and wheel from the package index (PyPI)
    out = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(src)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    prefix = tmp_path / "prefix"
    site = _unpack_wheel(next(wheels.glob("foznn_planner-*.whl")), prefix)
    env = isolated_env()
    env["AMENT_PREFIX_PATH"] = f"{prefix}:{sys.prefix}"
    env["PYTHONPATH"] = str(site)
    out = subprocess.run(
        [sys.executable, "-c", SHARE_CHECK],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    share, module = out.stdout.split()[-2:]
    assert Path(share) == prefix / "share" / "foznn_planner"
    assert (Path(share) / "config" / "planner.yaml").is_file()
    assert Path(module).is_relative_to(site)
    entry_points = next(site.glob("foznn_planner-*.dist-info")) / "entry_points.txt"
    assert "planner = foznn_planner.planner_node:main" in entry_points.read_text()
