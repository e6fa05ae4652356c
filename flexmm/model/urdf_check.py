"""Safe pre-validation of a URDF before Pinocchio or yourdfpy ever read it.

Pinocchio's URDF parser accepts files that give silently wrong dynamics (a negative or NaN
mass, an inertia that no body can have, a zero joint axis, a planar joint) and refuses others
with a bare "does not contain a valid URDF model"; yourdfpy expands XML entities. `check_urdf`
reads the file once, with a parser that resolves no entity and loads nothing from the network
or the disk, refuses any DOCTYPE or ENTITY declaration outright, and checks what flexmm relies
on. Every failure is a `ModelError` whose message starts with the file and names the link,
joint or attribute at fault.

Checked: well-formed XML, a ``<robot name=...>`` root, unique non-empty link and joint names,
joint types (flexmm supports revolute, continuous, prismatic and fixed joints), parent and
child links that exist, a tree (one root, no loops, each link the child of at most one joint),
finite numbers in origins, axes, limits and inertials, non-zero axes, ``lower ≤ upper``,
non-negative masses, physically consistent inertia tensors (symmetric positive definite for a
body with mass, principal moments obeying the triangle inequality), a positive mass on every
body that can move (each link moved by a joint, with the links fixed to it, and the root),
and mesh files that exist inside the model's folder (``package://`` URIs inside the package
folder found among the URDF's parent folders).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from lxml import etree

from flexmm.errors import FlexmmWarning, ModelError
from flexmm.model.meshes import resolve_mesh

__all__ = [
    "MAX_URDF_BYTES",
    "SUPPORTED_JOINT_TYPES",
    "URDF_JOINT_TYPES",
    "UrdfJoint",
    "UrdfSummary",
    "check_urdf",
]

#: Largest URDF read, bytes. The paper's robot is 7 kB; a real arm with its visuals ~100 kB.
MAX_URDF_BYTES = 20 * 1024 * 1024

#: Joint types the URDF format defines.
URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")

#: Joint types flexmm can model (a floating or planar joint inside the arm has no actuator).
SUPPORTED_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")

_MOVING_TYPES = ("revolute", "continuous", "prismatic", "floating", "planar")
_LIMITED_TYPES = ("revolute", "prismatic")

#: Why a URDF joint type is refused, said in the message that refuses it.
_UNSUPPORTED_WHY = {
    "floating": (
        "a floating joint makes its child a second free body, and flexmm's only free body "
        "is the vehicle (the URDF's root link, on its own 6-DOF suspension); an arm has no "
        "actuator for it. Make the joint fixed, or for a robot whose URDF starts at a "
        "floating base, give the body the arm sits on as the vehicle (flexmm init "
        "--vehicle-link LINK)"
    ),
    "planar": (
        "a planar joint is an unactuated 3-DOF joint (x, y and yaw in a plane): flexmm's "
        "arm joints are 1-DOF actuated joints and its only free body is the vehicle on its "
        "suspension. Make the joint fixed (a mobile base: use it as the vehicle with flexmm "
        "init --vehicle-link LINK), or replace it by revolute/prismatic joints"
    ),
}
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_FORBIDDEN_MARKUP = (b"<!DOCTYPE", b"<!ENTITY")
_REL_TOL = 1e-9
_ABS_TOL = 1e-15  # kg·m², round-off of a zero tensor
_TRIANGLE_TOL = 1e-6


@dataclass(frozen=True)
class UrdfJoint:
    """One joint of a checked URDF.

    Attributes:
        name, type, parent, child: as in the URDF.
        lower, upper: position limits (rad or m), None when the URDF gives none.
        velocity: velocity limit (rad/s or m/s), None when not given.
        effort: effort limit (N·m or N), None when not given.
    """

    name: str
    type: str
    parent: str
    child: str
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None


@dataclass(frozen=True)
class UrdfSummary:
    """What `check_urdf` found in a valid URDF.

    Attributes:
        source: the file (or the label of an in-memory text).
        robot: the robot's name.
        links: link names, in file order.
        joints: the joints, in file order.
        root: the root link (the one that is no joint's child).
    """

    source: str
    robot: str
    links: tuple[str, ...]
    joints: tuple[UrdfJoint, ...]
    root: str

    @property
    def joint_types(self) -> dict[str, str]:
        """Joint type by joint name."""
        return {joint.name: joint.type for joint in self.joints}

    def joint(self, name: str) -> UrdfJoint:
        """The joint called ``name``; ModelError if there is none."""
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise ModelError(f"{self.source}: no joint named '{name}'")


def check_urdf(
    urdf: str | Path,
    *,
    text: str | bytes | None = None,
    extra_joint_types: Iterable[str] = (),
    check_meshes: bool = True,
    massless_bodies: Iterable[str] = (),
    warn: bool = True,
) -> UrdfSummary:
    """Validate the URDF file ``urdf`` (or ``text``, a URDF whose meshes and messages refer
    to ``urdf``) and return its summary; raise `ModelError` naming file and element at fault.

    Args:
        urdf: path of the URDF; relative mesh paths are taken from its folder.
        text: the URDF's content, when it is not (or not yet) the file's.
        extra_joint_types: URDF joint types accepted besides `SUPPORTED_JOINT_TYPES` (flexmm's
            own elastic joints are ``floating``).
        check_meshes: check that mesh files exist inside the model's folder.
        massless_bodies: joints whose moved body may have no mass or inertia (flexmm's elastic
            joints: their body is part of the flexible link's FE model).
        warn: issue the `FlexmmWarning`s (non-physical inertias); False for a re-check of a
            URDF whose warnings were given when it was first read, so that each is given
            once.
    """
    path = Path(urdf)
    source = str(urdf)
    data = _read(path, source) if text is None else _encoded(text, source)
    root = _parse(data, source)
    allowed = (*SUPPORTED_JOINT_TYPES, *extra_joint_types)

    name = root.get("name")
    if not name:
        raise ModelError(f"{source}: <robot> has no name attribute (URDF requires one)")
    links = _links(root, source)
    joints = tuple(_joint(element, source, set(links), allowed) for element in _joints(root))
    seen: set[str] = set()
    for joint in joints:
        if joint.name in seen:
            raise ModelError(f"{source}: two joints are named '{joint.name}'")
        seen.add(joint.name)
    tree_root = _tree(source, links, joints)
    inertials = {
        link_name: _inertial(element.find("inertial"), source, link_name, warn)
        for link_name, element in links.items()
    }
    origins = {
        joint.name: _pose(element.find("origin"), f"{source}: joint '{joint.name}'")
        for joint, element in zip(joints, _joints(root), strict=True)
    }
    _check_bodies(source, tree_root, links, joints, inertials, origins, set(massless_bodies))
    for link_name, element in links.items():
        for shape in (*element.findall("visual"), *element.findall("collision")):
            _shape(shape, f"{source}: link '{link_name}': <{shape.tag}>")
    for material in root.iter("material"):
        _material(material, f"{source}: <material name='{material.get('name', '')}'>")
    if check_meshes:
        for link_name, element in links.items():
            for mesh in element.iter("mesh"):
                _check_mesh(mesh.get("filename"), path, source, link_name)
    return UrdfSummary(source, name, tuple(links), joints, tree_root)


# -- reading and parsing ------------------------------------------------------------------------


def _read(path: Path, source: str) -> bytes:
    try:
        if not path.is_file():
            raise ModelError(f"{source}: URDF file does not exist (or is not a regular file)")
        size = path.stat().st_size
        if size > MAX_URDF_BYTES:
            raise ModelError(
                f"{source}: URDF is {size} bytes, more than the {MAX_URDF_BYTES} flexmm reads"
            )
        with path.open("rb") as stream:
            data = stream.read(MAX_URDF_BYTES + 1)
    except OSError as exc:
        raise ModelError(f"{source}: cannot read the URDF ({exc.strerror or exc})") from exc
    if len(data) > MAX_URDF_BYTES:
        raise ModelError(f"{source}: URDF is larger than the {MAX_URDF_BYTES} bytes flexmm reads")
    return data


def _encoded(text: str | bytes, source: str) -> bytes:
    data = text.encode("utf-8") if isinstance(text, str) else bytes(text)
    if len(data) > MAX_URDF_BYTES:
        raise ModelError(f"{source}: URDF is larger than the {MAX_URDF_BYTES} bytes flexmm reads")
    return data


def _parse(data: bytes, source: str) -> etree._Element:
    if not data.strip():
        raise ModelError(f"{source}: the URDF is empty")
    for marker in _FORBIDDEN_MARKUP:
        if any(marker in view for view in _views(data)):
            raise ModelError(
                f"{source}: the URDF contains a {marker.decode()[2:]} declaration; flexmm refuses "
                "DOCTYPE and ENTITY declarations in URDF files (entity expansion and external "
                "entities are a way to exhaust memory or read other files)"
            )
    parser = etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        dtd_validation=False,
        huge_tree=False,
        remove_comments=True,
        remove_pis=True,
    )
    try:
        root = etree.fromstring(data, parser=parser)
    except etree.XMLSyntaxError as exc:
        raise ModelError(f"{source}: not well-formed XML ({exc.msg})") from exc
    except ValueError as exc:  # e.g. an unknown encoding declaration
        raise ModelError(f"{source}: not readable XML ({exc})") from exc
    if root is None:
        raise ModelError(f"{source}: not well-formed XML (no root element)")
    docinfo = root.getroottree().docinfo
    if docinfo.doctype or docinfo.internalDTD is not None or docinfo.externalDTD is not None:
        raise ModelError(f"{source}: the URDF has a DOCTYPE declaration; flexmm refuses them")
    tag = root.tag if isinstance(root.tag, str) else ""
    if tag != "robot":
        raise ModelError(f"{source}: the root element is <{tag}>, expected <robot> (not a URDF)")
    for element in root:
        if isinstance(element.tag, str) and element.tag.startswith("{"):
            namespace = element.tag[1:].split("}", 1)[0]
            hint = " (xacro: run xacro to expand the macros first)" if "xacro" in namespace else ""
            raise ModelError(
                f"{source}: element <{etree.QName(element).localname}> (line "
                f"{element.sourceline}) of namespace {namespace} is not URDF{hint}"
            )
    return root


def _views(data: bytes) -> list[bytes]:
    """The document's bytes upper-cased, also as UTF-8 when it is UTF-16 or UTF-32 encoded, so
    that a declaration cannot hide behind an encoding."""
    views = [data.upper()]
    head = data[:4]
    if b"\x00" in head or head.startswith((b"\xff\xfe", b"\xfe\xff")):
        for codec in ("utf-32", "utf-16", "utf-32-le", "utf-32-be", "utf-16-le", "utf-16-be"):
            try:
                views.append(data.decode(codec).encode("utf-8").upper())
            except UnicodeError:
                continue
    return views


# -- links and joints ---------------------------------------------------------------------------


def _links(root: etree._Element, source: str) -> dict[str, etree._Element]:
    links: dict[str, etree._Element] = {}
    for index, element in enumerate(root.findall("link")):
        name = element.get("name")
        if not name:
            raise ModelError(
                f"{source}: link number {index + 1} (line {element.sourceline}) has no name"
            )
        if name in links:
            raise ModelError(f"{source}: two links are named '{name}'")
        links[name] = element
    if not links:
        raise ModelError(f"{source}: the URDF has no <link>")
    return links


def _joints(root: etree._Element) -> list[etree._Element]:
    return cast("list[Any]", root.findall("joint"))


def _joint(
    element: etree._Element, source: str, links: set[str], allowed: tuple[str, ...]
) -> UrdfJoint:
    name = element.get("name")
    if not name:
        raise ModelError(f"{source}: a joint (line {element.sourceline}) has no name")
    where = f"{source}: joint '{name}'"
    kind = element.get("type")
    if not kind:
        raise ModelError(f"{where} has no type (one of {', '.join(URDF_JOINT_TYPES)})")
    if kind not in URDF_JOINT_TYPES:
        raise ModelError(
            f"{where}: type '{kind}' is not a URDF joint type ({', '.join(URDF_JOINT_TYPES)})"
        )
    if kind not in allowed:
        raise ModelError(f"{where}: {_UNSUPPORTED_WHY.get(kind, 'flexmm does not support it')}")
    ends = {}
    for end in ("parent", "child"):
        item = element.find(end)
        link = None if item is None else item.get("link")
        if not link:
            raise ModelError(f"{where} has no <{end} link=...>")
        if link not in links:
            raise ModelError(f"{where}: its {end} link '{link}' is not a link of the URDF")
        ends[end] = link
    if ends["parent"] == ends["child"]:
        raise ModelError(f"{where} connects link '{ends['parent']}' to itself (a loop)")
    origin = element.find("origin")
    if origin is not None:
        for key in ("xyz", "rpy"):
            _vector(origin.get(key), f"{where}: <origin {key}>")
    if kind in _MOVING_TYPES and kind != "floating":
        axis_element = element.find("axis")
        if axis_element is not None:
            axis = _vector(axis_element.get("xyz"), f"{where}: <axis xyz>")
            if np.linalg.norm(axis) < 1e-12:
                raise ModelError(f"{where}: <axis xyz> is zero; a joint needs a direction")
    limit = element.find("limit")
    values: dict[str, float | None] = dict.fromkeys(("lower", "upper", "velocity", "effort"))
    if limit is not None:
        for key in values:
            values[key] = _scalar(limit.get(key), f"{where}: <limit {key}>")
        for key in ("velocity", "effort"):
            value = values[key]
            if value is not None and value < 0:
                raise ModelError(f"{where}: <limit {key}> is negative ({value:g})")
    elif kind in _LIMITED_TYPES:
        raise ModelError(
            f"{where}: a {kind} joint needs <limit lower upper effort velocity> "
            "(URDF requires it; use type continuous for an unlimited revolute joint)"
        )
    lower, upper = values["lower"], values["upper"]
    if kind in _LIMITED_TYPES:
        lower = 0.0 if lower is None else lower
        upper = 0.0 if upper is None else upper
        if lower > upper:
            raise ModelError(f"{where}: <limit> lower {lower:g} is above upper {upper:g}")
    return UrdfJoint(
        name,
        kind,
        ends["parent"],
        ends["child"],
        lower if kind in _LIMITED_TYPES else None,
        upper if kind in _LIMITED_TYPES else None,
        values["velocity"],
        values["effort"],
    )


def _tree(source: str, links: dict[str, etree._Element], joints: tuple[UrdfJoint, ...]) -> str:
    parent_joint: dict[str, UrdfJoint] = {}
    for joint in joints:
        if joint.child in parent_joint:
            raise ModelError(
                f"{source}: link '{joint.child}' is the child of two joints "
                f"('{parent_joint[joint.child].name}' and '{joint.name}'); a URDF is a tree"
            )
        parent_joint[joint.child] = joint
    roots = [name for name in links if name not in parent_joint]
    done: set[str] = set()  # links known to hang from a root: each link is walked once
    for start in links:
        chain: list[str] = []
        on_chain: set[str] = set()
        link = start
        while link not in done:
            if link in on_chain:
                loop = chain[chain.index(link) :]
                names = ", ".join(f"'{parent_joint[item].name}'" for item in loop)
                raise ModelError(
                    f"{source}: joints {names} form a loop through links "
                    + ", ".join(f"'{item}'" for item in loop)
                )
            chain.append(link)
            on_chain.add(link)
            if link not in parent_joint:
                break
            link = parent_joint[link].parent
        done.update(chain)
    if len(roots) != 1:
        raise ModelError(
            f"{source}: expected one root link (a link no joint moves), found {len(roots)}: "
            + ", ".join(f"'{name}'" for name in roots)
            + "; every other link must be attached by a joint"
        )
    return roots[0]


# -- inertials ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Inertial:
    """A link's mass (kg), centre of mass (m) and inertia about it (kg·m²), link frame."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


_NO_INERTIAL = _Inertial(0.0, np.zeros(3), np.zeros((3, 3)))


def _rotation(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed X, Y, Z axes): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _pose(element: etree._Element | None, where: str) -> tuple[np.ndarray, np.ndarray]:
    if element is None:
        return np.eye(3), np.zeros(3)
    xyz = _vector(element.get("xyz"), f"{where} <origin xyz>")
    rpy = _vector(element.get("rpy"), f"{where} <origin rpy>")
    return _rotation(rpy), xyz


def _inertial(
    element: etree._Element | None, source: str, link: str, warn: bool = True
) -> _Inertial:
    """A link's <inertial>, checked: finite, mass ≥ 0, inertia positive semi-definite."""
    if element is None:
        return _NO_INERTIAL
    where = f"{source}: link '{link}'"
    rotation, com = _pose(element.find("origin"), f"{where}: <inertial>")
    mass_element = element.find("mass")
    raw_mass = None if mass_element is None else mass_element.get("value")
    mass = _scalar(raw_mass, f"{where}: <mass value>")
    if mass is None:
        raise ModelError(f"{where}: <inertial> has no <mass value=...>")
    if mass < 0:
        raise ModelError(f"{where}: negative mass {mass:g} kg")
    inertia_element = element.find("inertia")
    if inertia_element is None:
        raise ModelError(f"{where}: <inertial> has no <inertia ixx ixy ixz iyy iyz izz>")
    values = {}
    for key in _INERTIA_KEYS:
        raw = inertia_element.get(key)
        if raw is None:
            raise ModelError(f"{where}: <inertia> lacks {key}")
        values[key] = _scalar(raw, f"{where}: <inertia {key}>")
    tensor = np.array(
        [
            [values["ixx"], values["ixy"], values["ixz"]],
            [values["ixy"], values["iyy"], values["iyz"]],
            [values["ixz"], values["iyz"], values["izz"]],
        ]
    )
    moments = np.linalg.eigvalsh(tensor)
    scale = float(np.abs(moments).max())
    if moments.min() < -(_REL_TOL * scale + _ABS_TOL):
        raise ModelError(
            f"{where}: inertia tensor is not positive semi-definite (principal moments "
            f"{_moments(moments)} kg·m²): no body has a negative moment of inertia"
        )
    smallest, middle, largest = np.sort(moments)
    if warn and smallest + middle < largest * (1 - _TRIANGLE_TOL):
        # Common in CAD-exported URDFs and harmless to Pinocchio, hence a warning.
        warnings.warn(
            f"{where}: inertia tensor is not physical: principal moments "
            f"{_moments(moments)} kg·m² break the triangle inequality (I1 + I2 ≥ I3)",
            FlexmmWarning,
            stacklevel=4,
        )
    return _Inertial(mass, com, rotation @ tensor @ rotation.T)


def _moments(moments: np.ndarray) -> str:
    return ", ".join(f"{m:.6g}" for m in moments)


def _check_bodies(
    source: str,
    root: str,
    links: dict[str, etree._Element],
    joints: tuple[UrdfJoint, ...],
    inertials: dict[str, _Inertial],
    origins: dict[str, tuple[np.ndarray, np.ndarray]],
    massless: set[str],
) -> None:
    """Every rigid body that moves — a link moved by a joint, or the root, together with the
    links fixed to it, as Pinocchio merges them — must have a positive mass and a positive
    definite inertia about its centre of mass, or its equations of motion are singular."""
    children: dict[str, list[UrdfJoint]] = {name: [] for name in links}
    for j in joints:
        children[j.parent].append(j)
    heads: list[tuple[str, UrdfJoint | None]] = [(root, None)] + [
        (j.child, j) for j in joints if j.type != "fixed" and j.name not in massless
    ]
    for head, joint in heads:
        moved = "the root link" if joint is None else f"moved by joint '{joint.name}'"
        parts = []  # (link, rotation and position of its frame in the head's frame)
        stack = [(head, np.eye(3), np.zeros(3))]
        while stack:  # iterative: a long chain of fixed links must not hit the recursion limit
            link, rotation, position = stack.pop()
            parts.append((link, rotation, position))
            for child in children[link]:
                if child.type == "fixed":
                    r_j, p_j = origins[child.name]
                    stack.append((child.child, rotation @ r_j, position + rotation @ p_j))
        mass = sum(inertials[link].mass for link, _, _ in parts)
        names = ", ".join(f"'{link}'" for link, _, _ in parts[1:])
        fixed = f" and the links fixed to it ({names})" if names else ""
        if mass <= 0:
            raise ModelError(
                f"{source}: link '{head}' ({moved}) has no mass: no <inertial> with a positive "
                f"mass on it{' or on the links fixed to it (' + names + ')' if names else ''}"
            )
        points = [
            (inertials[link], rotation, position + rotation @ inertials[link].com)
            for link, rotation, position in parts
        ]
        com = sum(item.mass * point for item, _, point in points) / mass
        inertia = np.zeros((3, 3))
        for item, rotation, point in points:
            d = point - com
            inertia += rotation @ item.inertia @ rotation.T
            inertia += item.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
        moments = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
        if moments.min() <= _REL_TOL * max(float(moments.max()), 0.0) or moments.max() <= 0:
            raise ModelError(
                f"{source}: link '{head}' ({moved}): its rigid body (the link{fixed}) has "
                f"principal moments of inertia {_moments(moments)} kg·m² about its centre of "
                "mass: zero about an axis (zero or point-mass inertias); give it a positive "
                "definite <inertia>"
            )


# -- visuals and collisions --------------------------------------------------------------------


def _shape(element: etree._Element, where: str) -> None:
    """Origin and geometry of a <visual> or <collision>, as urdfdom parses them."""
    _pose(element.find("origin"), where)
    geometry = element.find("geometry")
    shapes = [] if geometry is None else [g for g in geometry if isinstance(g.tag, str)]
    if len(shapes) != 1:
        raise ModelError(f"{where} needs a <geometry> with one box, cylinder, sphere or mesh")
    shape = shapes[0]
    sizes = {"box": ("size",), "cylinder": ("radius", "length"), "sphere": ("radius",)}
    if shape.tag == "mesh":
        if shape.get("scale") is not None:
            _vector(shape.get("scale"), f"{where}: <mesh scale>")
    elif shape.tag in sizes:
        for key in sizes[shape.tag]:
            raw = shape.get(key)
            if raw is None:
                raise ModelError(f"{where}: <{shape.tag}> lacks {key}")
            if shape.tag == "box":
                values = _vector(raw, f"{where}: <box size>")
            else:
                values = np.array([_scalar(raw, f"{where}: <{shape.tag} {key}>")])
            if np.any(values < 0):
                raise ModelError(f"{where}: <{shape.tag} {key}> is negative ({raw!r})")
    else:
        raise ModelError(f"{where}: <{shape.tag}> is not a URDF geometry")


def _material(element: etree._Element, where: str) -> None:
    color = element.find("color")
    if color is None or color.get("rgba") is None:
        return
    parts = color.get("rgba").split()
    if len(parts) != 4:
        raise ModelError(f"{where}: <color rgba> needs 4 numbers, got {color.get('rgba')!r}")
    for part in parts:
        _scalar(part, f"{where}: <color rgba>")


# -- numbers ------------------------------------------------------------------------------------


def _scalar(raw: str | None, where: str) -> float | None:
    if raw is None:
        return None
    try:
        value = float(raw)
    except ValueError:
        raise ModelError(f"{where}: expected a number, got {raw!r}") from None
    if not math.isfinite(value):
        raise ModelError(f"{where}: expected a finite number, got {raw!r}")
    return value


def _vector(raw: str | None, where: str) -> np.ndarray:
    if raw is None:
        return np.zeros(3)
    parts = raw.split()
    if len(parts) != 3:
        raise ModelError(f"{where}: expected 3 numbers, got {raw!r}")
    values = []
    for part in parts:
        try:
            value = float(part)
        except ValueError:
            raise ModelError(f"{where}: expected 3 numbers, got {raw!r}") from None
        if not math.isfinite(value):
            raise ModelError(f"{where}: expected 3 finite numbers, got {raw!r}")
        values.append(value)
    return np.array(values)


# -- meshes -------------------------------------------------------------------------------------


def _check_mesh(filename: str | None, urdf: Path, source: str, link: str) -> None:
    resolve_mesh(filename, urdf, where=f"{source}: link '{link}': mesh")
