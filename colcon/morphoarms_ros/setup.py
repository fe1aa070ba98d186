"""colcon (ament_python) description of morphoarms_ros, for a ROS 2 Jazzy install (the Pi).

The Python sources live at the repository root (morphoarms_ros/, firmware_bridge/,
config/, reached through symlinks here); the console scripts and version are read from
the root pyproject.toml, so `pip install -e .` and colcon install the same executables.
"""
import tomllib
from pathlib import Path

from setuptools import find_packages, setup

HERE = Path(__file__).resolve().parent
PROJECT = tomllib.loads((HERE.parent.parent / "pyproject.toml").read_text())["project"]
PACKAGE = "morphoarms_ros"

setup(
    name=PACKAGE,
    version=PROJECT["version"],
    description=PROJECT["description"],
    license="MIT",
    packages=find_packages(include=["morphoarms_ros", "morphoarms_ros.*",
                                    "firmware_bridge", "firmware_bridge.*"]),
    package_data={"firmware_bridge": ["*.yaml", "*.json"],
                  "morphoarms_ros": ["station/static/*", "study/data/*.yaml"],
                  "morphoarms_ros.description": ["*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(str(p.relative_to(HERE)) for p in (HERE / "config").glob("*.yaml"))),
        # The viewers' layouts: `rviz2 -d .../config/rviz/morphoarms.rviz`, Foxglove's import.
        (f"share/{PACKAGE}/config/rviz", sorted(str(p.relative_to(HERE)) for p in (HERE / "config/rviz").glob("*.rviz"))),
        (f"share/{PACKAGE}/config/foxglove", sorted(str(p.relative_to(HERE)) for p in (HERE / "config/foxglove").glob("*.json"))),
        # `ros2 launch morphoarms_ros morphoarms.launch.py`: built from bringup/table.py.
        (f"share/{PACKAGE}/launch", sorted(str(p.relative_to(HERE)) for p in (HERE / "launch").glob("*.launch.py"))),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    entry_points={"console_scripts": [f"{name} = {target}" for name, target in PROJECT["scripts"].items()]},
)
