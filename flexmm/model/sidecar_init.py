"""A first sidecar for any URDF robot (``flexmm init``): it runs as written.

Given a robot (an example-robot-data name or a URDF file), `init_sidecar` writes a commented
sidecar TOML whose every value is chosen by one of the rules below, each stated in the file
next to the value it sets:

* **Arm joints**: the movable joints on the chain from the base (the URDF's root, or
  ``vehicle_link``) to the tip. Without ``tip_link`` the chain is the longest one: from the
  base, follow the child whose subtree holds the longest path of movable joints; a fork of
  equal one-joint branches (a two-finger gripper) ends it, and of equal longer branches (a
  dual-arm robot) the URDF's first is taken, with a note. Joints named like an end
  effector's (`END_EFFECTOR_WORDS`: gripper, finger, jaw, ...) are not arm joints.
* **Tip**: after the last arm joint, the links joined to it by fixed joints: the deepest
  one whose name says it is a tool point (`TIP_WORDS`, in that order of preference), else
  the end of the unbranched fixed chain.
* **Held joints**: every other movable joint (grippers, fingers, a head, wheels, other
  limbs) under ``model.held_joints`` at its neutral value (0, clipped into its limits).
* **Poses A and B**, away from the joint limits and singularities: 400 seeded random
  configurations in the joint ranges shrunk by 15 % at each end (continuous and wider than
  ±π joints: the range ±π, so ±0.7 π). A is the one with the largest smallest singular value
  of the tip Jacobian (rows [J_v / R; J_ω] for six or more joints, J_v / R for fewer; R the
  arm's reach, so both are per radian) among those with the tip above the arm's base. B is A
  plus one of 200 seeded steps of up to ±0.8 rad (or 40 % of a prismatic joint's range) per
  joint that moves the tip by at least R/4, keeps the tip above the base, and whose straight
  path A → B has the largest worst smallest singular value (9 points).
* **Motion**: the paper's quintic A → B in 2.5 s, longer if a joint would exceed half its
  URDF velocity limit (peak rate of a quintic: 1.875 Δθ / T), then 0.5 s of settling.
* **Vehicle**: the paper's (Table 1: 250 kg, a 1 x 2 x 0.5 m box) with its suspension
  targets (10 / 10 / 1.5 Hz, ζ = 0.65), the arm's root on the centre of its top deck; or
  ``fixed_base``: the URDF's root welded to the ground; or ``vehicle_link``: the robot's own
  mobile base with its own mass properties, on corner springs at its wheel, caster or foot
  contacts (`contact_corners`), else at the bottom corners of its box or cylinder geometry.
* **Flexible links** (``flexible``: link names or "all"): aluminium tubes (E = 69 GPa,
  ρ = 2700 kg/m³, the paper's material) from the link's joint to its distal interface (the
  next joint, or the tip), wall thickness D/10 (inner diameter 0.8 D: a thin-walled
  structural tube). Their outer diameter D gives the tube a fraction f of the link's mass
  (the rest is the nonstructural mass of motors and covers, added by the mass tuning):
  f = 0.5, lowered (× 0.8 a step, down to 0.05) until the mass tuning reaches the link's
  mass, centre of mass and inertia exactly with physical corrections (a tube heavier than
  the link's inertia allows about some axis has none) and the tube is at least 3
  diameters long. "all" takes every arm link that can carry a tube: one whose interface
  geometry `flexible_interface` accepts, whose tube is at least 5 cm long and 3 diameters
  long (shorter is not a beam), whose mass tuning is reached, and whose centre of mass
  lies beyond the first quarter of the span from its joint to its distal interface (else
  it is a housing at its joint, not a beam across the span: the Panda's link 2, whose span
  is its link 3's); the others are listed with the reason. Where the link's centre of
  mass lies off the straight line to the interface (a UR upper arm's elbow offset), a
  second tube is tried along the line from the joint through the centre of mass, up to the
  interface's projection on it (``tube_end``, the offset rigid), when the projection is at
  least half the span; the one whose tuning is reached with the larger mass share is
  written.
"""

from __future__ import annotations

import itertools
import math
import os
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from flexmm.errors import ModelError
from flexmm.model.flexible_urdf import flexible_interface
from flexmm.model.held_joints import HELD_JOINT_TYPES, held_urdf, neutral_value
from flexmm.model.mounting import arm_urdf_path
from flexmm.model.robot import is_prismatic, write_joints
from flexmm.model.urdf_reader import read_urdf

if TYPE_CHECKING:  # the robots come from `read_urdf`, which imports yourdfpy on first use
    import yourdfpy

__all__ = ["END_EFFECTOR_WORDS", "TIP_WORDS", "SidecarDraft", "contact_corners", "init_sidecar"]

#: Words in a movable joint's name that make it an end effector's joint, held, not an arm
#: joint (lower case).
END_EFFECTOR_WORDS = ("gripper", "finger", "jaw", "hand", "claw", "thumb", "knuckle")
#: Words in a link's name that make it a ground contact of a mobile base (lower case).
CONTACT_WORDS = ("wheel", "caster", "foot", "toe")
#: Smallest box or cylinder taken as a base's footprint, m (smaller: a marker or sensor).
MIN_FOOTPRINT = 0.05
#: Words in a link's name that make it the tip (tool point), in order of preference.
TIP_WORDS = ("tcp", "end_effector", "ee_link", "tool", "ee")

#: The paper's vehicle (Table 1) and suspension targets, the default vehicle.
PAPER_VEHICLE = {
    "mass": 250.0,
    "inertia": [88.5, 26.0, 104.0],
    "size": [1.0, 2.0, 0.5],
    "mount_xyz": [0.0, 0.0, 0.25],
}
PAPER_CORNERS = [[0.5, 1.0, -0.25], [-0.5, 1.0, -0.25], [-0.5, -1.0, -0.25], [0.5, -1.0, -0.25]]

#: Tube rules (see the module docstring).
TUBE_DENSITY = 2700.0
TUBE_MODULUS = 69e9
TUBE_INNER_RATIO = 0.8
TUBE_MASS_FRACTION = 0.5
TUBE_MIN_MASS_FRACTION = 0.05
TUBE_POISSON = 0.33
COM_LINE_MIN = 0.25
TUBE_ELEMENTS = 8
TUBE_NORMAL_MODES = 2
MIN_TUBE_LENGTH = 0.05
MIN_TUBE_SLENDERNESS = 3.0

POSE_SAMPLES = 400
STEP_SAMPLES = 200
LIMIT_MARGIN = 0.15
MAX_STEP_RAD = 0.8
DURATION = 2.5
SETTLE = 0.5


@dataclass(frozen=True)
class SidecarDraft:
    """A sidecar written by `init_sidecar`.

    Attributes:
        text: the TOML text, with a comment at every chosen value.
        arm_joints, held_joints, tip_link, flexible: what the rules chose.
        notes: one sentence per choice a user should know of (links left rigid, why).
    """

    text: str
    arm_joints: tuple[str, ...]
    held_joints: tuple[str, ...]
    tip_link: str
    flexible: tuple[str, ...]
    notes: tuple[str, ...]


class _Tree:
    """The URDF's kinematic tree: joints by child link, child joints by parent link."""

    def __init__(self, robot: yourdfpy.Robot, source: str):
        self.robot = robot
        self.source = source
        self.by_child = {joint.child: joint for joint in robot.joints}
        self.children: dict[str, list[yourdfpy.Joint]] = {link.name: [] for link in robot.links}
        for joint in robot.joints:
            self.children[joint.parent].append(joint)
        names = [link.name for link in robot.links]
        self.root = next(name for name in names if name not in self.by_child)
        self.links = {link.name: link for link in robot.links}
        self._depth: dict[str, int] = {}

    def path(self, start: str, end: str) -> list[yourdfpy.Joint]:
        """Joints from ``start`` down to ``end`` (ModelError if ``end`` is not below it)."""
        joints = []
        link = end
        while link != start:
            if link not in self.by_child:
                raise ModelError(f"{self.source}: link '{end}' is not below '{start}'")
            joints.append(self.by_child[link])
            link = joints[-1].parent
        return joints[::-1]

    def depth(self, link: str) -> int:
        """Longest path of arm-eligible movable joints in the subtree below ``link``."""
        if link not in self._depth:
            best = 0
            for joint in self.children[link]:
                best = max(best, _counts(joint) + self.depth(joint.child))
            self._depth[link] = best
        return self._depth[link]


def _counts(joint: yourdfpy.Joint) -> int:
    return int(joint.type in HELD_JOINT_TYPES and not _end_effector(joint))


def _end_effector(joint: yourdfpy.Joint) -> bool:
    name = joint.name.lower()
    return any(word in name for word in END_EFFECTOR_WORDS)


def _longest_chain(tree: _Tree, start: str, notes: list[str]) -> list[yourdfpy.Joint]:
    """The joints of the longest chain below ``start``, up to its last arm joint."""
    chain: list[yourdfpy.Joint] = []
    link = start
    while True:
        options = [(j, _counts(j) + tree.depth(j.child)) for j in tree.children[link]]
        options = [(j, d) for j, d in options if d > 0]
        if not options:
            break
        best = max(d for _, d in options)
        leaders = [j for j, d in options if d == best]
        if len(leaders) > 1 and best <= 1:  # equal one-joint branches: a gripper's fingers
            break
        if len(leaders) > 1:  # equal arms (a dual-arm robot): the URDF's first
            notes.append(
                f"the chain forks at '{link}' into equal branches "
                f"({', '.join(j.child for j in leaders)}): took the first; --tip-link picks "
                "another"
            )
        chain.append(leaders[0])
        link = leaders[0].child
    while chain and not _counts(chain[-1]):
        chain.pop()
    return chain


def _tip_after(tree: _Tree, link: str) -> str:
    """The tool point below ``link`` through fixed joints (see module docstring)."""
    fixed: list[tuple[str, int]] = []
    stack = [(link, 0)]
    while stack:
        name, depth = stack.pop()
        fixed.append((name, depth))
        stack.extend((j.child, depth + 1) for j in tree.children[name] if j.type == "fixed")
    for word in TIP_WORDS:
        named = [(d, n) for n, d in fixed if word in n.lower()]
        if named:
            return max(named)[1]
    while True:
        nexts = [j.child for j in tree.children[link] if j.type == "fixed"]
        if len(nexts) != 1:
            return link
        link = nexts[0]


def _chain_transforms(tree: _Tree, start: str) -> dict[str, np.ndarray]:
    """Placement of every link below ``start`` in ``start``'s frame at the zero
    configuration (joint origins composed)."""
    out = {start: np.eye(4)}
    stack = [start]
    while stack:
        link = stack.pop()
        for joint in tree.children[link]:
            origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, float)
            out[joint.child] = out[link] @ origin
            stack.append(joint.child)
    return out


def _radius(link: yourdfpy.Link) -> float | None:
    for item in [*link.collisions, *link.visuals]:
        geometry = item.geometry
        if geometry is None:
            continue
        if geometry.cylinder is not None:
            return float(geometry.cylinder.radius)
        if geometry.sphere is not None:
            return float(geometry.sphere.radius)
    return None


def contact_corners(tree: _Tree, vehicle: str, arm_links: set[str]) -> list[list[float]]:
    """Ground contacts of a mobile base, in the root link's frame, m: one per wheel, caster
    or foot (a subtree whose top link's name holds one of `CONTACT_WORDS`, not the arm's), at
    its lowest link's origin lowered by its cylinder or sphere radius; a contact of unknown
    radius is put at the ground height of the others (or of a root named "footprint",
    z = 0, by the ROS convention). Then the bottom corners of the
    vehicle link's box or cylinder (at least `MIN_FOOTPRINT` across) when there are fewer
    than 3. ModelError when neither
    gives 3 points not on one line."""
    placements = _chain_transforms(tree, tree.root)

    def rolling(name: str) -> bool:
        return any(word in name.lower() for word in CONTACT_WORDS)

    groups: list[list[str]] = []
    stack = [vehicle]
    while stack:  # the base's own subtree (not the arm's): its wheels and casters
        link = stack.pop()
        for joint in tree.children[link]:
            if joint.child in arm_links:
                continue
            if rolling(joint.child) and not rolling(link):
                members, inner = [], [joint.child]
                while inner:
                    member = inner.pop()
                    members.append(member)
                    inner.extend(j.child for j in tree.children[member])
                groups.append(members)
            elif not rolling(joint.child):
                stack.append(joint.child)
    points: list[tuple[np.ndarray, float | None]] = []
    for members in groups:
        lowest = min(members, key=lambda n: placements[n][2, 3])
        points.append((placements[lowest][:3, 3], _radius(tree.links[lowest])))
    known = [p[2] - r for p, r in points if r is not None]
    # a ROS base_footprint is the base's projection on the ground (REP 105): z = 0
    footprint = 0.0 if "footprint" in tree.root.lower() else None
    ground = min(known) if known else footprint
    corners = []
    for position, radius in points:
        z = position[2] - radius if radius is not None else ground
        corners.append(
            [float(position[0]), float(position[1]), float(position[2] if z is None else z)]
        )
    if len(corners) >= 3 and _spans_plane(corners):
        return corners
    body = tree.links[vehicle]
    for item in [*body.collisions, *body.visuals]:
        geometry = item.geometry
        origin = np.eye(4) if item.origin is None else np.asarray(item.origin, float)
        if geometry is not None and geometry.box is not None:
            half = np.asarray(geometry.box.size, float) / 2
        elif geometry is not None and geometry.cylinder is not None:
            r = float(geometry.cylinder.radius)
            half = np.array([r, r, float(geometry.cylinder.length) / 2])
        else:
            continue
        if 2 * min(half[:2]) < MIN_FOOTPRINT:  # a marker, not the base's footprint
            continue
        origin = placements[vehicle] @ origin
        box = [
            origin @ np.array([sx * half[0], sy * half[1], -half[2], 1.0])
            for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))
        ]
        return [[float(c) for c in point[:3]] for point in box]
    raise ModelError(
        f"{tree.source}: vehicle link '{vehicle}' has no wheel, caster or foot links (names "
        f"with {', '.join(repr(w) for w in CONTACT_WORDS)}) and no box or cylinder geometry "
        "to take a footprint from; "
        "write [vehicle.suspension] corners = [[x, y, z], ...] by hand (the ground contacts "
        "in the vehicle frame, m)"
    )


def _spans_plane(points: Sequence[Sequence[float]]) -> bool:
    xy = np.asarray(points, float)[:, :2]
    centred = xy - xy.mean(axis=0)
    return bool(np.linalg.matrix_rank(centred, tol=1e-3) == 2)


@dataclass(frozen=True)
class _Arm:
    model: pin.Model
    data: pin.Data
    tip: int
    q_index: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    prismatic: np.ndarray
    continuous: np.ndarray
    reach: float
    base_height: float


def _pinocchio_arm(urdf: Path, text: str, arm: Sequence[str], tip: str) -> _Arm:
    model = pin.buildModelFromXML(text)
    if model.nv != len(arm):
        raise ModelError(f"{urdf}: expected {len(arm)} joints after holding, got {model.nv}")
    lower, upper, prismatic, continuous, q_index = [], [], [], [], []
    for name in arm:
        joint = model.joints[model.getJointId(name)]
        prismatic_joint = is_prismatic(joint)
        is_continuous = joint.nq == 2
        lo = float(model.lowerPositionLimit[joint.idx_q])
        hi = float(model.upperPositionLimit[joint.idx_q])
        if is_continuous or not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo > 2 * np.pi:
            if not prismatic_joint:
                lo, hi = -np.pi, np.pi
        lower.append(lo)
        upper.append(hi)
        prismatic.append(prismatic_joint)
        q_index.append(joint.idx_q)
        continuous.append(is_continuous)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    frame = model.getFrameId(tip, pin.BODY)
    points = [data.oMi[j].translation for j in range(1, model.njoints)]
    points.append(data.oMf[frame].translation)
    reach = float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(points)))
    return _Arm(
        model,
        data,
        frame,
        np.array(q_index, dtype=int),
        np.array(lower),
        np.array(upper),
        np.array(prismatic),
        np.array(continuous),
        max(reach, 1e-3),
        float(points[0][2]),
    )


def _configuration(arm: _Arm, joints: np.ndarray) -> np.ndarray:
    q = pin.neutral(arm.model)
    write_joints(q, arm.q_index, arm.continuous, joints)
    return np.asarray(q)


def _score(arm: _Arm, joints: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(smallest singular value of the scaled tip Jacobian, tip height above the base, tip
    position)."""
    model, data = arm.model, arm.data
    q = _configuration(arm, joints)
    jacobian = np.reshape(  # a 6 x 1 Jacobian comes back as a vector
        pin.computeFrameJacobian(model, data, q, arm.tip, pin.LOCAL_WORLD_ALIGNED), (6, -1)
    )
    pin.updateFramePlacements(model, data)
    rows = jacobian[:3] / arm.reach
    if model.nv >= 6:
        rows = np.vstack([rows, jacobian[3:]])
    sigma = np.linalg.svd(rows, compute_uv=False)  # min(rows, nv) values, descending
    position = data.oMf[arm.tip].translation.copy()
    return float(sigma[-1]), float(position[2] - arm.base_height), position


def _poses(arm: _Arm) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    span = arm.upper - arm.lower
    low = arm.lower + LIMIT_MARGIN * span
    high = arm.upper - LIMIT_MARGIN * span
    samples = rng.uniform(low, high, size=(POSE_SAMPLES, len(low)))
    scored = [(_score(arm, q), q) for q in samples]
    above = [item for item in scored if item[0][1] > 0.0]
    keep_above = bool(above)  # no sample has the tip above the base: the rule is dropped
    (_, _, tip_a), pose_a = max(above or scored, key=lambda item: item[0][0])
    limit = np.where(arm.prismatic, 0.4 * span, MAX_STEP_RAD)
    best, pose_b = -1.0, None
    for step in rng.uniform(-1.0, 1.0, size=(STEP_SAMPLES, len(low))) * limit:
        target = np.clip(pose_a + step, low, high)
        worst = np.inf
        for s in np.linspace(0.0, 1.0, 9):
            sigma, height, tip = _score(arm, pose_a + s * (target - pose_a))
            if height <= 0.0 and keep_above:
                worst = -np.inf
                break
            worst = min(worst, sigma)
        if np.linalg.norm(tip - tip_a) < arm.reach / 4:
            continue
        if worst > best:
            best, pose_b = worst, target
    if pose_b is None:  # no step moves the tip a quarter of the reach: take the largest
        pose_b = np.clip(pose_a + limit, low, high)
    return pose_a, pose_b


def _duration(model: pin.Model, pose_a: np.ndarray, pose_b: np.ndarray) -> float:
    """The paper's 2.5 s, or longer so that no joint exceeds half its velocity limit."""
    limits = np.asarray(model.velocityLimit, dtype=float)
    duration = DURATION
    for i, delta in enumerate(np.abs(pose_b - pose_a)):
        limit = limits[i]
        if math.isfinite(limit) and limit > 0:
            duration = max(duration, 1.875 * delta / (0.5 * limit))
    return math.ceil(duration * 10) / 10


def _tube(
    tree: _Tree, link: str, length: float, direction: np.ndarray
) -> tuple[float, float, int, bool, bool] | None:
    """(outer diameter D, mass fraction f, normal modes, whether the tuning reaches the
    link, whether the tube is slender) of the link's tube by the module's rule; None when
    the link has no inertial. f = 0.5, then × 0.8 until the FE tube's mass tuning
    (`flexmm.fem.tune_mass_properties`) reaches the link's mass properties exactly and the
    tube is `MIN_TUBE_SLENDERNESS` diameters long; the normal modes: the first two, or the
    whole degenerate group the second belongs to (as `flexmm.fem.craig_bampton` keeps
    them)."""
    import warnings

    from flexmm.fem.body import straight_link
    from flexmm.fem.craig_bampton import craig_bampton
    from flexmm.fem.mass_properties import MassProperties
    from flexmm.fem.material import Material
    from flexmm.fem.section import circular_tube
    from flexmm.fem.tuning import tune_mass_properties

    inertial = tree.links[link].inertial
    if inertial is None or inertial.mass is None or inertial.mass <= 0:
        return None
    mass = float(inertial.mass)
    origin = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, float)
    rotation = origin[:3, :3]
    target = MassProperties(
        mass, origin[:3, 3], rotation @ np.asarray(inertial.inertia, float) @ rotation.T
    )
    material = Material.from_poisson_ratio(TUBE_MODULUS, TUBE_POISSON, TUBE_DENSITY)
    area_factor = math.pi / 4 * (1 - TUBE_INNER_RATIO**2)
    end = direction / np.linalg.norm(direction) * length

    def diameter_of(fraction: float) -> float:
        return math.sqrt(fraction * mass / (TUBE_DENSITY * length * area_factor))

    fraction = TUBE_MASS_FRACTION
    while True:
        diameter = diameter_of(fraction)
        section = circular_tube(diameter, TUBE_INNER_RATIO * diameter, TUBE_POISSON)
        body = straight_link(np.zeros(3), end, TUBE_ELEMENTS, section, material, name=link)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an unreached target: try a lighter tube
            tuned = tune_mass_properties(body, target, name=link)
        slender = length >= MIN_TUBE_SLENDERNESS * diameter
        if (tuned.report.reached and slender) or fraction * 0.8 < TUBE_MIN_MASS_FRACTION:
            break
        fraction *= 0.8
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the count kept is what is asked for: no warning
        reduced = craig_bampton(tuned.body, ("start", "end"), TUBE_NORMAL_MODES)
    return diameter, fraction, reduced.n_modes, tuned.report.reached, slender


def _fmt(values: Sequence[float] | np.ndarray, digits: int = 4) -> str:
    return "[" + ", ".join(f"{v:.{digits}g}" if v != 0 else "0.0" for v in values) + "]"


def _wrapped_list(key: str, items: Sequence[str]) -> list[str]:
    """``key = [items]`` on one line, or one item a line when that is over 95 characters."""
    line = f"{key} = [" + ", ".join(items) + "]"
    if len(line) <= 95:
        return [line]
    return [f"{key} = [", *(f"    {item}," for item in items), "]"]


def _toml_string(value: str) -> str:
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _key(name: str) -> str:
    bare = name.replace("_", "").replace("-", "").isalnum() and name.isascii()
    return name if bare else _toml_string(name)


def init_sidecar(
    robot: str,
    *,
    out: str | Path,
    fixed_base: bool = False,
    flexible: Sequence[str] | str = (),
    tip_link: str | None = None,
    vehicle_link: str | None = None,
) -> SidecarDraft:
    """A sidecar for ``robot`` (an example-robot-data name or a URDF path; the sidecar
    ``out`` names it relative to its own folder), by the module's rules. ``flexible``:
    "all" or link names. The text is checked by reading it back as the spec it is.

    Raises:
        ModelError: a URDF flexmm cannot model (the message says why), an unknown link.
        ValueError: contradicting options.
    """
    from flexmm.model.spec import load_spec_text  # spec reads URDFs through this module too

    out = Path(out)
    if fixed_base and vehicle_link is not None:
        raise ValueError("--fixed-base and --vehicle-link: give one of them")
    folder = out.resolve().parent
    if Path(robot).is_file():  # a URDF path given from here: written relative to the sidecar
        robot = os.path.relpath(Path(robot).resolve(), folder)
    urdf = arm_urdf_path(robot, folder)
    parsed = read_urdf(urdf)
    tree = _Tree(parsed, str(urdf))
    notes: list[str] = []
    start = tree.root
    if vehicle_link is not None:
        if vehicle_link not in tree.links:
            raise ModelError(
                f"{urdf}: --vehicle-link '{vehicle_link}' is not a link "
                f"({', '.join(sorted(tree.links))})"
            )
        for joint in tree.path(tree.root, vehicle_link):
            if joint.type != "fixed":
                raise ModelError(
                    f"{urdf}: the vehicle link '{vehicle_link}' is joined to the root "
                    f"'{tree.root}' by the {joint.type} joint '{joint.name}'; the vehicle "
                    "must be the root's rigid body (fixed joints only)"
                )
        start = vehicle_link
    if tip_link is not None:
        if tip_link not in tree.links:
            raise ModelError(
                f"{urdf}: --tip-link '{tip_link}' is not a link ({', '.join(sorted(tree.links))})"
            )
        chain = tree.path(start, tip_link)
        tip = tip_link
    else:
        chain = _longest_chain(tree, start, notes)
        if not chain:
            raise ModelError(f"{urdf}: no movable joint below '{start}': no arm to simulate")
        tip = _tip_after(tree, chain[-1].child)
    chain = [j for j in chain if j.type != "fixed"]
    arm = [j.name for j in chain]
    if not arm:
        raise ModelError(f"{urdf}: no movable joint between '{start}' and the tip '{tip}'")
    held = [j for j in parsed.joints if j.type in HELD_JOINT_TYPES and j.name not in set(arm)]
    held_values = {j.name: neutral_value(j) for j in held}
    text = held_urdf(urdf, None, held_values)
    pin_arm = _pinocchio_arm(urdf, text, arm, tip)
    pose_a, pose_b = _poses(pin_arm)
    duration = _duration(pin_arm.model, pose_a, pose_b)
    prismatic = bool(pin_arm.prismatic.any())

    arm_links = {j.child for j in chain}
    if flexible == "all" or tuple(flexible) == ("all",):
        candidates = [j.child for j in chain]
        explicit = False
    else:
        candidates = list(flexible)
        explicit = True
    held_robot = read_urdf(urdf, text, warn=False)
    tubes: list[tuple[str, float, float, float, int, np.ndarray | None]] = []
    for link in candidates:
        if link not in tree.links:
            raise ModelError(f"{urdf}: flexible link '{link}' is not a link of the URDF")
        try:
            interface = flexible_interface(held_robot, link, urdf, tip)
        except ModelError as exc:
            if explicit:
                raise
            notes.append(f"{link} is rigid: {str(exc).split(': ', 1)[-1]}")
            continue
        distal = np.asarray(interface.distal, dtype=float)
        options: list[tuple[np.ndarray, bool]] = [(distal, False)]
        inertial = tree.links[link].inertial
        if inertial is not None and inertial.origin is not None:
            com = np.asarray(inertial.origin, float)[:3, 3]
            reach = float(np.linalg.norm(distal))
            share = float(com @ distal) / reach**2
            if not explicit and share < COM_LINE_MIN:
                notes.append(
                    f"{link} is rigid: its centre of mass is {share:.0%} of the way from its "
                    "joint to its distal interface: a housing at the joint, not a beam "
                    "across the span"
                )
                continue
            if np.linalg.norm(com) >= COM_LINE_MIN * reach:
                axis = com / np.linalg.norm(com)
                along = float(distal @ axis)
                offset = float(np.linalg.norm(distal - along * axis))
                if along >= 0.5 * reach and offset > 1e-3 * reach:
                    options.append((along * axis, True))
        sized, end, along_com = None, distal, False
        for candidate, on_com_line in options:
            found = _tube(tree, link, float(np.linalg.norm(candidate)), candidate)
            if found is not None and (
                sized is None
                or (found[3] and found[4], found[3], found[1])
                > (sized[3] and sized[4], sized[3], sized[1])
            ):
                sized, end, along_com = found, candidate, on_com_line
        if sized is None:
            notes.append(f"{link} is rigid: it has no mass")
            continue
        length = float(np.linalg.norm(end))
        diameter, fraction, modes, reached, slender = sized
        if not explicit and not reached:
            notes.append(
                f"{link} is rigid: no tube from its joint to its distal interface, down to "
                f"{TUBE_MIN_MASS_FRACTION:.0%} of its mass, carries its mass properties with "
                "physical corrections (its centre of mass or inertia is too far from the "
                "tube's; tube_start/tube_end nearer its centre of mass may)"
            )
            continue
        if not explicit and (length < MIN_TUBE_LENGTH or not slender):
            notes.append(
                f"{link} is rigid: its tube would be {length * 1e3:.0f} mm long and "
                f"{diameter * 1e3:.0f} mm across, not a beam (a tube is at least "
                f"{MIN_TUBE_LENGTH * 1e3:.0f} mm and {MIN_TUBE_SLENDERNESS:g} diameters long)"
            )
            continue
        tubes.append((link, diameter, fraction, length, modes, end if along_com else None))

    lines = [
        f"# flexmm sidecar for {parsed.name} ({robot}), written by `flexmm init`.",
        "# Units SI; pose angles in degrees. Every value is chosen by a rule of",
        "# flexmm.model.sidecar_init (its docstring); edit any of them.",
        "",
        "[model]",
        f"arm = {_toml_string(robot)}",
    ]
    if vehicle_link is not None or fixed_base:
        lines.append(f"vehicle_link = {_toml_string(tree.root)}")
        if vehicle_link is not None and vehicle_link != tree.root:
            lines[-1] += f"  # the root; '{vehicle_link}' is fixed to it: one rigid body"
    else:
        lines.append('vehicle_link = "vehicle"     # the paper\'s vehicle, below')
    lines.append(f"tip_link = {_toml_string(tip)}")
    if tip_link is None:
        lines[-1] += "  # the tool point after the last arm joint"
    lines.append("# the movable joints from the base to the tip, base first")
    lines += _wrapped_list("arm_joints", [_toml_string(a) for a in arm])
    if held_values:
        lines.append("")
        lines.append("# movable joints not in the arm, held still at their neutral value (rad; m")
        lines.append("# for a prismatic joint)")
        lines.append("[model.held_joints]")
        lines += [f"{_key(name)} = {value:.6g}" for name, value in held_values.items()]
    lines.append("")
    lines.append("[vehicle]")
    if fixed_base:
        lines.append(f"locked = true                 # --fixed-base: '{tree.root}' on the ground")
    elif vehicle_link is not None:
        corners = contact_corners(tree, vehicle_link, arm_links)
        lines += [
            "locked = false",
            "",
            "# the robot's own base, its URDF mass properties; the paper's suspension targets",
            "[vehicle.suspension]",
            "frequency_x = 10.0            # Hz, the paper's",
            "frequency_y = 10.0            # Hz, the paper's",
            "frequency_z = 1.5             # Hz, the paper's",
            "damping_ratio = 0.65          # the paper's, every rigid-body mode",
            'design_pose = "A"',
            f"# the wheel, caster or foot contacts in the '{tree.root}' frame, m",
            *_wrapped_list("corners", [_fmt(c) for c in corners]),
        ]
    else:
        lines += [
            "locked = false",
            "",
            "[vehicle.body]                # the paper's vehicle (Table 1), a 1 x 2 x 0.5 m box",
            f"mass = {PAPER_VEHICLE['mass']}",
            f"inertia = {PAPER_VEHICLE['inertia']}",
            f"size = {PAPER_VEHICLE['size']}",
            f"mount_xyz = {PAPER_VEHICLE['mount_xyz']}    # the arm's root, top deck's centre",
            "",
            "[vehicle.suspension]          # the paper's targets",
            "frequency_x = 10.0            # Hz",
            "frequency_y = 10.0            # Hz",
            "frequency_z = 1.5             # Hz",
            "damping_ratio = 0.65          # every rigid-body mode",
            'design_pose = "A"',
            "# the box's bottom corners, m",
            "corners = [" + ", ".join(_fmt(c, 3) for c in PAPER_CORNERS) + "]",
        ]
    lines += [
        "",
        "[control]                     # the paper's PD with rigid-model gravity feed-forward",
        "bandwidth = 10.0              # Hz",
        "damping_ratio = 0.707",
        'feedforward = "gravity"',
        'design_pose = "B"',
        "",
        "[motion]",
        "# A: the least singular configuration of 400 seeded samples inside the limits' middle",
        "# 70 %, tip above the base; B: the seeded step from A whose path stays least singular",
    ]
    if prismatic:
        lines.append("# rad, and m for the prismatic joints")
        lines.append(f"pose_a = {_fmt(pose_a, 6)}")
        lines.append(f"pose_b = {_fmt(pose_b, 6)}")
    else:
        lines.append(f"pose_a_deg = {_fmt(np.degrees(pose_a), 5)}")
        lines.append(f"pose_b_deg = {_fmt(np.degrees(pose_b), 5)}")
    lines.append(f"duration = {duration:g}                # s: the paper's 2.5 s, or longer for")
    lines.append("                              # half the URDF's velocity limits")
    lines.append('profile = "quintic"')
    lines.append(f"settle = {SETTLE:g}")
    for link, diameter, fraction, length, modes, tube_end in tubes:
        where = (
            "the joint to the distal interface"
            if tube_end is None
            else "along the joint's line to the centre of mass, to the interface's height"
        )
        lines += [
            "",
            f"# an aluminium tube {length * 1e3:.0f} mm long, {where},",
            f"# carrying {fraction:.0%} of the link's mass (the rest: motors, covers)",
            f"[flexible.{_key(link)}]",
            f"elements = {TUBE_ELEMENTS}",
            f"normal_modes = {modes}              # the first two modes' whole group",
            f"outer_diameter = {diameter:.4g}",
            f"inner_diameter = {TUBE_INNER_RATIO * diameter:.4g}     # wall D/10",
            f"youngs_modulus = {TUBE_MODULUS:g}",
            f"density = {TUBE_DENSITY:g}",
            "damping_ratio = 0.02",
        ]
        if tube_end is not None:
            lines.append(f"tube_end = {_fmt(tube_end, 6)}   # the offset to the interface is rigid")
    if notes:
        lines.append("")
        for note in notes:
            lines += textwrap.wrap(note, 92, initial_indent="# ", subsequent_indent="#   ")
    text_out = "\n".join(lines) + "\n"
    load_spec_text(text_out, out.resolve())  # it runs as written: read back as a spec
    return SidecarDraft(
        text=text_out,
        arm_joints=tuple(arm),
        held_joints=tuple(held_values),
        tip_link=tip,
        flexible=tuple(t[0] for t in tubes),
        notes=tuple(notes),
    )
