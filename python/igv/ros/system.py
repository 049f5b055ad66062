"""Making Debian's ROS 1 Python packages importable from the project's virtualenv.

Debian bookworm ships ROS 1 (rospy, roslaunch, the message packages, tf2_ros) for the *system*
Python 3.11 under ``/usr/lib/python3/dist-packages``; the virtualenv does not see that directory.
``ensure_rospy()`` appends it (or the directories in ``IGV_ROS_PYTHONPATH``) at the END of
``sys.path`` so that the venv's own numpy, yaml, etc. keep priority and only the ROS packages the venv
lacks come from Debian. Every ``igv ros`` entry point and every ROS test calls it before importing rospy.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Iterable
from types import ModuleType

DEFAULT_ROS_PYTHONPATH = "/usr/lib/python3/dist-packages"
ROS_PYTHONPATH_ENV = "IGV_ROS_PYTHONPATH"

# The Debian packages that provide what `igv ros` imports (module -> package), also in the Makefile.
ROS_MODULE_PACKAGES: dict[str, str] = {
    "rospy": "python3-rospy",
    "roslaunch": "python3-roslaunch",
    "rosmaster": "ros-core",
    "sensor_msgs": "python3-sensor-msgs",
    "nav_msgs": "python3-nav-msgs",
    "geometry_msgs": "python3-geometry-msgs",
    "visualization_msgs": "python3-visualization-msgs",
    "std_msgs": "python3-std-msgs",
    "tf2_ros": "python3-tf2-ros",
    "rosbag": "python3-rosbag",
    "message_filters": "python3-message-filters",
}
ROS_APT_PACKAGES: tuple[str, ...] = tuple(dict.fromkeys(ROS_MODULE_PACKAGES.values()))


def ros_python_paths() -> list[str]:
    """Where the ROS Python packages are: ``IGV_ROS_PYTHONPATH`` (os.pathsep-separated) or Debian's."""
    configured = os.environ.get(ROS_PYTHONPATH_ENV)
    if configured is None:
        return [DEFAULT_ROS_PYTHONPATH]
    return [p for p in configured.split(os.pathsep) if p]


def _append_ros_paths() -> list[str]:
    """Appends the ROS directories to the end of sys.path (lowest priority); returns them."""
    paths = ros_python_paths()
    for path in paths:
        if path not in sys.path:
            sys.path.append(path)
    importlib.invalidate_caches()
    return paths


def _missing_message(module: str, paths: list[str], exc: ImportError) -> str:
    package = ROS_MODULE_PACKAGES.get(module, "the ROS package providing it")
    return (
        f"cannot import {module!r} ({exc}); searched sys.path plus {paths} "
        f"(set {ROS_PYTHONPATH_ENV} to override). Install ROS 1 for the system Python 3.11: "
        f"sudo apt-get install --no-install-recommends {package}  "
        f"(all that `igv ros` uses: {' '.join(ROS_APT_PACKAGES)})"
    )


def ensure_ros_modules(modules: Iterable[str]) -> list[ModuleType]:
    """Imports ``modules`` (e.g. ``["rospy", "tf2_ros"]``), making Debian's ROS importable first if needed.

    Raises RuntimeError naming the module, the directories searched and the apt packages to install."""
    loaded: list[ModuleType] = []
    paths: list[str] | None = None
    for module in modules:
        try:
            loaded.append(importlib.import_module(module))
            continue
        except ImportError as first:
            if paths is None:  # try once with the ROS directories appended
                paths = _append_ros_paths()
                try:
                    loaded.append(importlib.import_module(module))
                    continue
                except ImportError as exc:
                    raise RuntimeError(_missing_message(module, paths, exc)) from exc
            raise RuntimeError(_missing_message(module, paths, first)) from first
    return loaded


def ensure_rospy() -> ModuleType:
    """``import rospy``, appending Debian's ROS directory to sys.path when the venv cannot import it.

    Returns the rospy module; raises RuntimeError listing the apt packages when it is still missing."""
    (rospy,) = ensure_ros_modules(["rospy"])
    return rospy
