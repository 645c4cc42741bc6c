# SPDX-License-Identifier: Apache-2.0
"""Robot description of the Flexiv Rizon 4 used by foznn_planner.

The URDF ``rizon4.urdf`` is written from the project's fact sheet (no vendor files).  It ships
twice: as package data next to this module, and, once the package is built with colcon, in the
ament share directory ``<prefix>/share/foznn_planner/urdf/rizon4.urdf``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["PACKAGE_NAME", "URDF_FILENAME", "urdf_path", "urdf_text"]

PACKAGE_NAME = "foznn_planner"
URDF_FILENAME = "rizon4.urdf"


def _ament_share_urdf() -> Path | None:
    """The installed share copy of the URDF, if the ament index knows this package.

    ``ament_index_python.get_package_share_directory`` (the prefixes of
    ``$AMENT_PREFIX_PATH``, in order); None when the package is not in the index, the file is
    not installed there, or ament_index_python is not importable (a plain venv).
    """
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError:
        return None
    try:
        share = Path(get_package_share_directory(PACKAGE_NAME))
    except (PackageNotFoundError, ValueError, OSError):  # OSError: no AMENT_PREFIX_PATH
        return None
    candidate = share / "urdf" / URDF_FILENAME
    return candidate if candidate.is_file() else None


def urdf_path() -> Path:
    """Absolute path of ``rizon4.urdf``.

    Returns the ament share copy when the ament index (``ament_index_python``) knows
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
