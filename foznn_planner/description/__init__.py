# SPDX-License-Identifier: Apache-2.0
"""Robot description of the Flexiv Rizon 4 used by foznn_planner.

The URDF ``rizon4.urdf`` is written from the project's fact sheet (no vendor files).  It ships
twice: as package data next to this module, and, once the package is built with colcon, in the
ament share directory ``<prefix>/share/foznn_planner/urdf/rizon4.urdf``.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["PACKAGE_NAME", "URDF_FILENAME", "urdf_path", "urdf_text"]

PACKAGE_NAME = "foznn_planner"
URDF_FILENAME = "rizon4.urdf"


def _ament_share_urdf() -> Path | None:
    """The installed share copy of the URDF, if an ament prefix registers this package.

    Scans ``$AMENT_PREFIX_PATH`` (``os.pathsep``-separated prefixes, in order) for the marker
    ``share/ament_index/resource_index/packages/foznn_planner`` -- the same lookup
    ``ament_index_python`` performs, without depending on it.
    """
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if not prefix:
            continue
        share = Path(prefix) / "share"
        marker = share / "ament_index" / "resource_index" / "packages" / PACKAGE_NAME
        candidate = share / PACKAGE_NAME / "urdf" / URDF_FILENAME
        if marker.exists() and candidate.is_file():
            return candidate
    return None


def urdf_path() -> Path:
    """Absolute path of ``rizon4.urdf``.

    Returns the ament share copy when the ament index of a prefix in ``$AMENT_PREFIX_PATH`` knows
    ``foznn_planner`` (and the file is installed there); otherwise the package-data copy next to
    this module.  Raises ``FileNotFoundError`` if neither exists.
    """
    installed = _ament_share_urdf()
    if installed is not None:
        return installed.resolve()
    local = Path(__file__).resolve().with_name(URDF_FILENAME)
    if not local.is_file():
        raise FileNotFoundError(
            f"{URDF_FILENAME} not found in the ament index ($AMENT_PREFIX_PATH) nor at {local}"
        )
    return local


def urdf_text() -> str:
    """Contents of the URDF returned by :func:`urdf_path` (UTF-8 XML text)."""
    return urdf_path().read_text(encoding="utf-8")
