"""Helpers shared by the launch files in ``launch/``. No rclpy.

The launch files run both from a colcon install (the package is in the ament index, executables
under ``lib/gr_drl_ros``) and straight from a checkout with the venv's ``pip install -e .``
(executables on PATH in ``.venv/bin``).
"""

from __future__ import annotations

PACKAGE = "gr_drl_ros"


def node_executable(name: str) -> dict:
    """``launch_ros.actions.Node`` keyword arguments for one of this package's executables."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        get_package_prefix(PACKAGE)
        return {"package": PACKAGE, "executable": name}
    except PackageNotFoundError:  # venv with `pip install -e .`: executables are in .venv/bin
        return {"executable": name}
