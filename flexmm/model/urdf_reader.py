"""Reading URDF files safely: `flexmm.model.urdf_check` first (no entity expansion, no
malformed trees), then yourdfpy, which would otherwise expand XML entities itself."""

from __future__ import annotations

import tempfile
from pathlib import Path

import yourdfpy

from flexmm.errors import ModelError
from flexmm.model.urdf_check import check_urdf

__all__ = ["MOUNTED_FOLDER", "is_mounted_urdf", "read_urdf"]

# Combined URDFs of mounted arms are written here (`flexmm.model.mounting`); their meshes
# are the arm's, checked in the arm's own file, since they lie outside this folder.
MOUNTED_FOLDER = Path(tempfile.gettempdir()) / "flexmm-models"


def is_mounted_urdf(path: str | Path) -> bool:
    """True for a URDF that `flexmm.model.mounting.write_mounted_urdf` wrote."""
    return Path(path).resolve().parent == MOUNTED_FOLDER.resolve()


def read_urdf(path: str | Path) -> yourdfpy.Robot:
    """The checked URDF at ``path`` as a yourdfpy robot (meshes not loaded)."""
    path = Path(path)
    check_urdf(path, check_meshes=not is_mounted_urdf(path))
    try:
        model = yourdfpy.URDF.load(
            str(path),
            build_scene_graph=False,
            load_meshes=False,
            build_collision_scene_graph=False,
            filename_handler=yourdfpy.filename_handler_null,
        )
    except Exception as exc:  # yourdfpy raises many kinds
        raise ModelError(f"{path}: not a readable URDF ({exc})") from exc
    return model.robot
