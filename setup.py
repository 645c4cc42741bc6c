# SPDX-License-Identifier: Apache-2.0
"""ament_python package definition (also installable with pip in a plain venv)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "foznn_planner"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(
        include=[package_name, f"{package_name}.*", "sim_bridge", "sim_bridge.*"]
    ),
    package_data={f"{package_name}.description": ["rizon4.urdf"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
        (f"share/{package_name}/launch", sorted(glob("launch/*.launch.py"))),
        (f"share/{package_name}/urdf", [f"{package_name}/description/rizon4.urdf"]),
    ],
    python_requires=">=3.10",
    install_requires=["setuptools", "numpy>=1.26", "pin>=3.0", "daqp>=0.6", "matplotlib>=3.8"],
    extras_require={
        "test": ["pytest>=8", "ruff>=0.6"],
        "sim": ["mujoco>=3.2", "mcap>=1.2", "imageio-ffmpeg>=0.5"],
        "fast": ["numba>=0.60"],
    },
    zip_safe=True,
    maintainer="foznn_planner developers",
    maintainer_email="foznn-planner@users.noreply.invalid",
    description="Real-time ZNN (PTC-NT-FOZNN) motion planning for ROS 2 Jazzy",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "foznn-experiment = foznn_planner.cli:main",
            "planner = foznn_planner.planner_node:main",
            "sim_bridge = sim_bridge.node:main",
            "foznn-demo = sim_bridge.demo:main",
            "foznn-replay = sim_bridge.replay:main",
            "foznn-target = foznn_planner.target_publisher:main",
        ],
    },
)
