"""Reading URDFs safely: `flexmm.model.urdf_check` first (no entity expansion, no
malformed trees, meshes inside the allowed folders), then yourdfpy, which would otherwise
expand XML entities itself. Every URDF flexmm parses with yourdfpy comes through here.

yourdfpy is imported where it is first used, not with this module: it imports trimesh (and
with it networkx, shapely, ...) at its top, ~40 MB that a run of a model without
URDF editing never needs."""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING, cast

from lxml import etree

from flexmm.errors import ModelError
from flexmm.model.urdf_check import check_urdf

if TYPE_CHECKING:
    import yourdfpy

__all__ = ["read_urdf", "urdf_text"]


def read_urdf(path: str | Path, text: str | None = None, *, warn: bool = True) -> yourdfpy.Robot:
    """The checked URDF at ``path`` (or ``text``, a URDF whose meshes are resolved from
    ``path``'s folder, e.g. an arm mounted in memory) as a yourdfpy robot, meshes not
    loaded; ``warn``: as `check_urdf`'s."""
    path = Path(path)
    check_urdf(path, text=text, warn=warn)
    import yourdfpy  # on first use (module docstring), and only for a URDF that passed

    source = str(path) if text is None else io.BytesIO(text.encode())
    try:
        model = yourdfpy.URDF.load(
            source,
            build_scene_graph=False,
            load_meshes=False,
            build_collision_scene_graph=False,
            filename_handler=yourdfpy.filename_handler_null,
        )
    except Exception as exc:  # yourdfpy raises many kinds
        raise ModelError(f"{path}: not a readable URDF ({exc})") from exc
    return model.robot


def urdf_text(robot: yourdfpy.Robot) -> str:
    """URDF text of a yourdfpy robot (meshes' file names written as they are)."""
    import yourdfpy  # on first use (module docstring)

    urdf = yourdfpy.URDF(
        robot=robot,
        build_scene_graph=False,
        load_meshes=False,
        filename_handler=yourdfpy.filename_handler_null,
    )
    return cast(str, etree.tostring(urdf.write_xml(), pretty_print=True, encoding="unicode"))
