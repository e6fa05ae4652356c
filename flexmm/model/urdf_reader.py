"""Reading URDFs safely: `flexmm.model.urdf_check` first (no entity expansion, no
malformed trees, meshes inside the allowed folders), then yourdfpy, which would otherwise
expand XML entities itself. Every URDF flexmm parses with yourdfpy comes through here.

yourdfpy is imported where it is first used, not with this module: it imports trimesh (and
with it networkx, shapely, ...) at its top, ~40 MB that a run of a model without
URDF editing never needs. That first import goes through `load_yourdfpy`, which does not
let trimesh swallow a Ctrl-C."""

from __future__ import annotations

import io
import sys
from pathlib import Path
from typing import TYPE_CHECKING, cast

from lxml import etree

from flexmm.errors import ModelError
from flexmm.model.urdf_check import check_urdf

if TYPE_CHECKING:
    import yourdfpy

__all__ = ["load_yourdfpy", "read_urdf", "urdf_text"]


def load_yourdfpy() -> None:
    """Import yourdfpy (and the trimesh it imports) if it is not imported yet.

    trimesh imports its optional dependencies inside ``except BaseException`` and keeps what
    it caught for later: a Ctrl-C landing there is swallowed, and the import then fails with
    an unrelated error (a ``TypeError`` on the placeholder) or succeeds with a trimesh short
    of that dependency. Such an interrupt is raised here as the ``KeyboardInterrupt`` it was,
    and the half-imported modules are forgotten, so that the next import starts afresh.
    """
    if "yourdfpy" in sys.modules:
        return
    try:
        import yourdfpy  # noqa: F401  (the import is what is wanted)
    except Exception:
        if not _interrupt_swallowed_by_trimesh():
            raise
    else:
        if not _interrupt_swallowed_by_trimesh():
            return
    for name in _yourdfpy_and_trimesh_modules():
        del sys.modules[name]
    raise KeyboardInterrupt


def _yourdfpy_and_trimesh_modules() -> list[str]:
    return [name for name in sys.modules if name.split(".")[0] in ("trimesh", "yourdfpy")]


def _interrupt_swallowed_by_trimesh() -> bool:
    """Whether a trimesh module holds a KeyboardInterrupt in the placeholder
    (``trimesh.exceptions.ExceptionWrapper``) of an optional import."""
    wrapper = getattr(sys.modules.get("trimesh.exceptions"), "ExceptionWrapper", None)
    if wrapper is None:
        return False
    for name in _yourdfpy_and_trimesh_modules():
        for value in list(vars(sys.modules[name]).values()):
            # (the placeholder raises on any attribute: read its record past that)
            if type(value) is wrapper:
                kind = object.__getattribute__(value, "exception")[0]
                if isinstance(kind, type) and issubclass(kind, KeyboardInterrupt):
                    return True
    return False


def read_urdf(path: str | Path, text: str | None = None, *, warn: bool = True) -> yourdfpy.Robot:
    """The checked URDF at ``path`` (or ``text``, a URDF whose meshes are resolved from
    ``path``'s folder, e.g. an arm mounted in memory) as a yourdfpy robot, meshes not
    loaded; ``warn``: as `check_urdf`'s."""
    path = Path(path)
    check_urdf(path, text=text, warn=warn)
    load_yourdfpy()  # on first use (module docstring), and only for a URDF that passed
    import yourdfpy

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
    load_yourdfpy()  # on first use (module docstring)
    import yourdfpy

    urdf = yourdfpy.URDF(
        robot=robot,
        build_scene_graph=False,
        load_meshes=False,
        filename_handler=yourdfpy.filename_handler_null,
    )
    return cast(str, etree.tostring(urdf.write_xml(), pretty_print=True, encoding="unicode"))
