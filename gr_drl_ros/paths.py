"""Where the package's data lives, from a source checkout, a venv install or a colcon install.

Lookup order for a shared resource (``models/gr_drl_td3.pt``, ``config/recognizer.yaml``):
1. ``$GR_DRL_ROS_SHARE/<rel>`` when that variable is set;
2. the source checkout (``<repo>/<rel>``, also what ``pip install -e .`` sees);
3. the ament index share directory (``colcon build``; ``ament_index_python`` when present);
4. ``<sys.prefix>/share/gr_drl_ros/<rel>`` (a non-editable ``pip install``).
No rclpy.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Optional

PACKAGE = "gr_drl_ros"
SOURCE_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MODEL = "models/gr_drl_td3.pt"


def share_dirs() -> list[Path]:
    """Candidate roots, in lookup order."""
    dirs: list[Path] = []
    if os.environ.get("GR_DRL_ROS_SHARE"):
        dirs.append(Path(os.environ["GR_DRL_ROS_SHARE"]))
    dirs.append(SOURCE_ROOT)
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            dirs.append(Path(get_package_share_directory(PACKAGE)))
        except (PackageNotFoundError, ValueError, LookupError, OSError):  # OSError: no AMENT_PREFIX_PATH
            pass
    except ImportError:
        pass
    dirs.append(Path(sys.prefix) / "share" / PACKAGE)
    return dirs


def find_resource(rel: str) -> Optional[Path]:
    """The first existing ``<root>/<rel>``, or None."""
    for d in share_dirs():
        p = d / rel
        if p.exists():
            return p
    return None


def resolve(path_or_rel: str) -> Path:
    """An existing path as given, else the packaged resource of that relative name.

    Raises:
        FileNotFoundError: naming the path and every place that was searched.
    """
    p = Path(path_or_rel).expanduser()
    if p.exists():
        return p
    found = find_resource(str(path_or_rel))
    if found is None:
        where = ", ".join(str(d) for d in share_dirs())
        raise FileNotFoundError(f"'{path_or_rel}' not found as a path nor under any of: {where}")
    return found


def default_model() -> str:
    """Path of the shipped model (or its relative name when not found, so errors name it)."""
    p = find_resource(DEFAULT_MODEL)
    return str(p) if p else DEFAULT_MODEL
