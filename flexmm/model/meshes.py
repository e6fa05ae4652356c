"""Where a URDF's mesh files are: one resolver for the URDF checks and the 3D playback.

`resolve_mesh(filename, urdf)` maps a ``<mesh filename>`` to a file, or raises `ModelError`
saying why not:

* a relative path or ``file://``: inside the URDF's own folder;
* ``package://NAME/rest``: inside the folder of package NAME, found (in this order) as the
  URDF's folder or one of its parents named NAME, a ``ROS_PACKAGE_PATH`` entry that is or
  holds NAME, or example-robot-data's share folder (its robots are
  ``package://example-robot-data/robots/...``), so that a URDF copied anywhere still finds
  example-robot-data's meshes.

The safety rule: nothing outside the URDF's folder and those package folders is ever read,
whatever ``..`` or symbolic links the name holds.
"""

from __future__ import annotations

import contextlib
import functools
import os
from pathlib import Path
from urllib.parse import unquote, urlparse

from flexmm.errors import ModelError

__all__ = ["package_roots", "resolve_mesh"]


@functools.cache
def _example_robot_data_roots() -> tuple[Path, ...]:
    with contextlib.suppress(ImportError, OSError):
        from example_robot_data.robots_loader import getModelPath

        # <share>/example-robot-data/robots: the package is its parent, and other packages
        # sit beside it in <share>
        robots = Path(getModelPath("")).resolve()
        return (robots.parent, robots.parent.parent)
    return ()


def package_roots(urdf: Path) -> tuple[Path, ...]:
    """Folders that are, or hold, ROS packages for ``urdf``: its own folder and parents,
    ``ROS_PACKAGE_PATH``, example-robot-data's share folder."""
    folder = urdf.resolve().parent
    ros = [Path(p).resolve() for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    return (folder, *folder.parents, *ros, *_example_robot_data_roots())


def _package_folder(package: str, urdf: Path) -> Path | None:
    folder = urdf.resolve().parent
    for candidate in (folder, *folder.parents):
        if candidate.name == package:
            return candidate
    for root in package_roots(urdf)[len(folder.parents) + 1 :]:
        if root.name == package and root.is_dir():
            return root
        if (root / package).is_dir():
            return (root / package).resolve()
    return None


def resolve_mesh(filename: str | None, urdf: str | Path, *, where: str = "mesh") -> Path:
    """The mesh file ``filename`` of the URDF at ``urdf`` names (module docstring).

    Raises:
        ModelError: no filename, an unreadable scheme, a package that is not found, a path
            outside the allowed folders, or a file that does not exist; ``where`` starts the
            message (e.g. ``"robot.urdf: link 'forearm': mesh"``).
    """
    if not filename:
        raise ModelError(f"{where} has no filename")
    urdf = Path(urdf)
    folder = urdf.resolve().parent
    parsed = urlparse(filename)
    if parsed.scheme == "package":
        package, rest = parsed.netloc, unquote(parsed.path).lstrip("/")
        if not package:  # package:///name/rest
            package, _, rest = rest.partition("/")
        base = _package_folder(package, urdf) if package else None
        if base is None:
            raise ModelError(
                f"{where} '{filename}' does not resolve: package '{package}' is neither a "
                f"folder holding the URDF ({folder}), nor on ROS_PACKAGE_PATH, nor "
                "example-robot-data's (set ROS_PACKAGE_PATH to the folder that holds it)"
            )
        target = (base / rest).resolve()
    elif parsed.scheme == "file":
        base = folder
        target = Path(unquote(parsed.path)).resolve()
    elif parsed.scheme and len(parsed.scheme) > 1:  # one letter is a Windows drive
        raise ModelError(
            f"{where} '{filename}': scheme '{parsed.scheme}' is not read (only files inside the "
            "model's folder, or package:// inside its package)"
        )
    else:
        base = folder
        target = (folder / filename).resolve()
    if not target.is_relative_to(base):
        raise ModelError(
            f"{where} '{filename}' points outside the model's folder {base} (to {target})"
        )
    if not target.is_file():
        raise ModelError(f"{where} '{filename}' does not exist ({target})")
    return target
