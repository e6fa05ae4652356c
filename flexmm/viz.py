"""3D playback of a simulation in meshcat: live, in a Jupyter cell, or as one HTML file.

A `Playback` turns a perturbation-method result of a `RobotSystem` into a meshcat scene
and animation (`meshcat.animation.Animation`: every object is set once, then moved by
per-frame transforms):

* the vehicle and every rigid link with its URDF visuals (box, cylinder, sphere, mesh; the
  URDF of ``system.spec.model``, read by the safe reader), the payload among them;
* every flexible link along its deformed centreline, as a chain of short cylinders
  (one per beam element, each moved by its own transform) through its FE nodes, instead of
  the link's rigid URDF visuals;
* the commanded ("ghost") arm, semi-transparent and thinner (each shape `GHOST_SCALE`
  times its size about its own centre, on the commanded link's full-size shape), so that
  it hides inside the actual arm where they coincide and shows where the arm strays: the
  rigid forward kinematics of the commanded angles, vehicle at its initial pose;
* the path of the drawn payload (red) and the commanded one (blue), as dense trails of
  points, and ground lines at the vehicle's foot;
* a caption with the case and the deformation magnification: a textured panel fixed to
  the camera (top left of the view, wherever the camera goes; `CAPTION_PATH`), also the
  page's title.

Only the elastic deformation is magnified: the elastic coordinates (the flexible links'
boundary and modal coordinates) are multiplied by ``magnification`` before the forward
kinematics, so the drawn arm stays connected (each flexible link's distal end carries the
links beyond it) and the vehicle's motion and the joints' errors are drawn at true scale.
When ``magnification`` is None it is chosen so that the largest elastic displacement of any
point of the arm (the world displacement the elastic coordinates cause, over the whole run,
m) is drawn about `TARGET_DRAWN_DISPLACEMENT` (5 cm), rounded to 1, 2 or 5 × 10^k and
never below 1; `Playback.magnification` and the caption report it.

meshcat is a dependency of flexmm, loaded only when this module is (``import flexmm`` does
not load it). Building the meshcat
scene for a Jupyter cell or an HTML file starts meshcat's local server (zmq + websocket on
127.0.0.1) for the time of the export and stops it afterwards.
"""

from __future__ import annotations

import base64
import contextlib
import dataclasses
import functools
import io
import json
import math
import numbers
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, cast

import numpy as np

try:
    import meshcat
    import meshcat.animation
    import meshcat.geometry as mg
    import meshcat.path
    import meshcat.visualizer
    import umsgpack
except ImportError as exc:  # pragma: no cover - exercised by a test that hides meshcat
    raise ImportError(
        "flexmm.viz needs meshcat for 3D playback, which is not installed: "
        "pip install 'flexmm[viz]' (or: pip install meshcat)"
    ) from exc

from flexmm.dynamics.motion_history import BodyMotion, body_motion
from flexmm.dynamics.system import RobotSystem
from flexmm.errors import FlexmmError
from flexmm.io import write_file_atomically
from flexmm.model.meshes import resolve_mesh
from flexmm.model.urdf_reader import read_urdf
from flexmm.results import SimulationResult

__all__ = [
    "CAPTION_PATH",
    "COMMANDED_PATH_COLOR",
    "DISPLAY_FACE_BUDGET",
    "GHOST_COLOR",
    "GHOST_OPACITY",
    "GHOST_SCALE",
    "TARGET_DRAWN_DISPLACEMENT",
    "TIP_PATH_COLOR",
    "Playback",
    "TubeSegments",
    "VisualShape",
    "default_magnification",
    "elastic_displacement",
    "read_urdf_visuals",
    "save_playback_html",
]

#: Largest elastic displacement drawn by the default magnification, m.
TARGET_DRAWN_DISPLACEMENT = 0.05
#: Colour (0xRRGGBB) and opacity of the commanded arm.
GHOST_COLOR = 0x3399FF
GHOST_OPACITY = 0.45
#: The commanded arm's shapes are drawn this much thinner, each scaled about its own centre
#: (a box's, cylinder's or sphere's origin; the centre of a mesh's bounding box, from the
#: vertices drawn), so each sits centred on its link's full-size shape: hidden inside the
#: actual arm where the two coincide, it shows where the arm strays.
GHOST_SCALE = 0.6
#: Colours of the drawn payload's path and of the commanded payload path.
TIP_PATH_COLOR = 0xE0201B
COMMANDED_PATH_COLOR = 0x1F5FBF
#: Most triangles a URDF mesh is drawn with: a larger mesh is decimated (vertex clustering)
#: for display only (the model, its inertias and its checks never see it). The UR meshes
#: of example-robot-data have 13 000 - 37 000 faces each, 1 - 2.4 MB of COLLADA text,
#: finer than a playback shows (a link spans a few hundred pixels); 5 000 faces keep each
#: part's outline within about 1 % of its size and cost about 150 KB of the page (float32
#: vertices and uint32 indices, base64), so a UR10's playback page stays near 1 MB.
DISPLAY_FACE_BUDGET = 5000

_Rgba = tuple[float, float, float, float]
_DEFAULT_RGBA: _Rgba = (0.6, 0.6, 0.65, 1.0)  # a URDF visual without a colour
_DEFAULT_TUBE_RADIUS = 0.02  # m, a flexible link without a known section
_ROOT = "flexmm"
_GRID_COLOR = 0x9DB4CF  # ground lines: a blue-grey, told apart from the grey links
#: meshcat path of the caption: a child of the default camera, so it stays in view.
CAPTION_PATH = "/Cameras/default/rotated/<object>/flexmm_caption"
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])  # Rx(+90°)


# -- URDF visuals --------------------------------------------------------------------------


@dataclass(frozen=True)
class VisualShape:
    """One URDF ``<visual>`` of a link.

    Attributes:
        link: URDF link name.
        name: the visual's name (or ``visual<i>``).
        kind: ``"box"``, ``"cylinder"``, ``"sphere"`` or ``"mesh"``.
        origin: (4, 4) placement of the shape in the link frame (m).
        size: box (x, y, z) edges, m; cylinder (radius, length), m, along the shape's z;
            sphere (radius,), m; mesh (sx, sy, sz) scale factors.
        rgba: colour, each in [0, 1].
        mesh_file: the mesh file (resolved path) for ``kind == "mesh"``.
    """

    link: str
    name: str
    kind: str
    origin: np.ndarray
    size: tuple[float, ...]
    rgba: tuple[float, float, float, float]
    mesh_file: Path | None = None


def read_urdf_visuals(
    urdf: str | os.PathLike[str], text: str | None = None
) -> dict[str, tuple[VisualShape, ...]]:
    """The visuals of every link of ``urdf`` (or of ``text``, a URDF whose meshes are
    resolved from ``urdf``'s folder): link name -> its shapes (links without visuals are left
    out). The URDF is read by the safe reader (`flexmm.model.urdf_reader.read_urdf`) and its
    meshes found by `flexmm.model.meshes.resolve_mesh`, the URDF checks' own rule.

    Raises:
        ModelError: the URDF, or one of its meshes, is not one flexmm reads.
    """
    path = Path(urdf)
    robot = read_urdf(path, text, warn=False)  # checked, with its warnings, when first read
    named_colors = {
        m.name: tuple(float(c) for c in m.color.rgba)
        for m in (robot.materials or [])
        if m.name and m.color is not None
    }
    shapes: dict[str, tuple[VisualShape, ...]] = {}
    for link in robot.links:
        found: list[VisualShape] = []
        for i, visual in enumerate(link.visuals or []):
            shape = _visual_shape(path, link.name, i, visual, named_colors)
            if shape is None:
                continue
            # the name becomes a meshcat path element: no "/", unique within the link
            name = shape.name.replace("/", "_")
            if name in {f.name for f in found}:
                name = f"{name}_{i}"
            found.append(dataclasses.replace(shape, name=name))
        if found:
            shapes[link.name] = tuple(found)
    return shapes


def _visual_shape(urdf: Path, link: str, index: int, visual, named_colors) -> VisualShape | None:
    origin = np.eye(4) if visual.origin is None else np.asarray(visual.origin, dtype=float)
    rgba = _DEFAULT_RGBA
    material = visual.material
    if material is not None:
        if material.color is not None:
            rgba = cast(_Rgba, tuple(float(c) for c in material.color.rgba))
        elif material.name in named_colors:
            rgba = named_colors[material.name]
    name = visual.name or f"visual{index}"
    geometry = visual.geometry
    if geometry.box is not None:
        size = tuple(float(s) for s in geometry.box.size)
        return VisualShape(link, name, "box", origin, size, rgba)
    if geometry.cylinder is not None:
        size = (float(geometry.cylinder.radius), float(geometry.cylinder.length))
        return VisualShape(link, name, "cylinder", origin, size, rgba)
    if geometry.sphere is not None:
        return VisualShape(link, name, "sphere", origin, (float(geometry.sphere.radius),), rgba)
    if geometry.mesh is not None:
        file = resolve_mesh(geometry.mesh.filename, urdf, where=f"{urdf}: link '{link}': mesh")
        scale = geometry.mesh.scale
        if scale is None:
            scale = (1.0, 1.0, 1.0)
        elif np.isscalar(scale):
            scale = (float(cast(float, scale)),) * 3
        return VisualShape(link, name, "mesh", origin, tuple(float(s) for s in scale), rgba, file)
    return None


# -- flexible links as tubes -----------------------------------------------------------------


@dataclass(frozen=True)
class TubeSegments:
    """A flexible link drawn as a chain of cylinders through its FE nodes.

    Attributes:
        link: the link's name.
        pairs: (S, 2) node indices of each segment's ends (segments of zero rest length,
            e.g. a joint spring between coincident nodes, are left out).
        rest_direction: (S, 3) unit vector from the first to the second end at rest, link
            frame.
        lengths: (S,) rest lengths, m.
        radius: drawn radius, m (the link's tube outer radius).
        rgba: colour (the link's URDF colour).
    """

    link: str
    pairs: np.ndarray
    rest_direction: np.ndarray
    lengths: np.ndarray
    radius: float
    rgba: tuple[float, float, float, float]

    @classmethod
    def from_nodes(
        cls,
        link: str,
        rest_nodes: np.ndarray,
        radius: float,
        rgba: tuple[float, float, float, float] = _DEFAULT_RGBA,
    ) -> TubeSegments:
        """Segments between consecutive nodes of ``rest_nodes`` ((n, 3), link frame, m)."""
        rest_nodes = np.asarray(rest_nodes, dtype=float)
        steps = np.diff(rest_nodes, axis=0)
        lengths = np.linalg.norm(steps, axis=1)
        keep = np.flatnonzero(lengths > 1e-9)
        pairs = np.stack([keep, keep + 1], axis=1)
        return cls(
            link, pairs, steps[keep] / lengths[keep, None], lengths[keep], float(radius), rgba
        )

    def transforms(self, nodes: np.ndarray, link_placements: np.ndarray) -> np.ndarray:
        """(N, S, 4, 4) world placements of the segments' cylinders.

        Each cylinder (meshcat's, along its own y axis, centred) is placed at the midpoint of
        its two nodes, its axis along the deformed chord: the link's rotation carries the rest
        direction to the world, then the smallest rotation turns it onto the chord.

        Args:
            nodes: (N, n, 3) world node positions, m.
            link_placements: (N, 4, 4) world placements of the link frame.
        """
        nodes = np.asarray(nodes, dtype=float)
        a = nodes[:, self.pairs[:, 0]]
        b = nodes[:, self.pairs[:, 1]]
        chord = b - a
        chord /= np.linalg.norm(chord, axis=2, keepdims=True)
        rest_local = np.stack(
            [_rotation_between(np.array([0.0, 1, 0]), d) for d in self.rest_direction]
        )  # (S, 3, 3): y -> rest direction
        rotation = link_placements[:, None, :3, :3] @ rest_local[None]  # (N, S, 3, 3)
        rest_world = rotation[..., :, 1]
        out = np.zeros((*chord.shape[:2], 4, 4))
        for k in range(chord.shape[0]):
            for s in range(chord.shape[1]):
                turn = _rotation_between(rest_world[k, s], chord[k, s])
                out[k, s, :3, :3] = turn @ rotation[k, s]
        out[..., :3, 3] = 0.5 * (a + b)
        out[..., 3, 3] = 1.0
        return out


def _rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector u onto unit vector v (a half turn about an
    axis normal to u when they are opposite)."""
    axis = np.cross(u, v)
    sine = np.linalg.norm(axis)
    cosine = float(np.dot(u, v))
    if sine < 1e-12:
        if cosine > 0:
            return np.eye(3)
        normal = np.cross(u, [1.0, 0, 0])
        if np.linalg.norm(normal) < 1e-6:
            normal = np.cross(u, [0, 1.0, 0])
        normal /= np.linalg.norm(normal)
        return 2 * np.outer(normal, normal) - np.eye(3)
    k = axis / sine
    skew = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + sine * skew + (1 - cosine) * skew @ skew


# -- magnification ---------------------------------------------------------------------------


def _scaled_elastic(system: RobotSystem, result: SimulationResult, factor: float):
    """``result`` with its elastic coordinates multiplied by ``factor``."""
    elastic = np.asarray(system.perturbation.layout.elastic, dtype=int)
    coordinates = np.array(result.extra["coordinates"], dtype=float)
    coordinates[:, elastic] *= factor
    return dataclasses.replace(result, extra={**result.extra, "coordinates": coordinates})


def elastic_displacement(system: RobotSystem, result: SimulationResult, *, every: int = 1) -> float:
    """Largest world displacement (m) that the elastic coordinates cause at any FE node of
    a flexible link or at the payload point over the run: the arm with them against the
    arm without them (0 for a rigid system)."""
    if not system.perturbation.flexible:
        return 0.0
    actual = body_motion(system, result, every=every)
    rigid = body_motion(system, _scaled_elastic(system, result, 0.0), every=every)
    largest = float(np.max(np.linalg.norm(actual.tip - rigid.tip, axis=1)))
    for name, nodes in actual.flexible_nodes.items():
        moved = np.linalg.norm(nodes - rigid.flexible_nodes[name], axis=2)
        largest = max(largest, float(moved.max()))
    return largest


def default_magnification(
    largest_displacement: float, target: float = TARGET_DRAWN_DISPLACEMENT
) -> float:
    """Magnification drawing ``largest_displacement`` (m) about ``target`` (m): the ratio
    rounded (in log scale) to 1, 2 or 5 × 10^k, at least 1; 1 for no displacement."""
    if not math.isfinite(largest_displacement) or largest_displacement <= 0:
        return 1.0
    ratio = target / largest_displacement
    if ratio <= 1:
        return 1.0
    decade = 10.0 ** math.floor(math.log10(ratio))
    nice = [decade * m for m in (1, 2, 5, 10)]
    best = min(nice, key=lambda m: abs(math.log(m / ratio)))
    return float(max(1.0, best))


# -- the playback ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _SceneObject:
    """What ``vis[path].set_object(geometry, material)`` draws (``material`` None: the
    geometry is a complete meshcat object, e.g. lines or points), placed by ``transform``
    ((4, 4), static, relative to the parent path)."""

    geometry: Any
    material: Any
    transform: np.ndarray


class Playback:
    """meshcat playback of ``result``, a perturbation-method run of ``system``.

    Args:
        system: the simulated system (e.g. ``flexmm.studies.cases.case_system("S5")``).
        result: ``flexmm.simulate(system)``.
        magnification: factor on the elastic deformation; None chooses it (module doc).
        fps: frames per second of the animation; the result is sampled every
            ``round(1 / (fps · step))`` steps and played in real time.

    Attributes:
        magnification: the factor applied to the elastic deformation.
        largest_elastic_displacement: the run's largest elastic displacement, m (true scale).
        motion: the drawn `BodyMotion` (elastic coordinates magnified).
        commanded_tip: (N, 3) commanded payload point, world, m.
        title: the caption's first line.
    """

    def __init__(
        self,
        system: RobotSystem,
        result: SimulationResult,
        *,
        magnification: float | None = None,
        fps: float = 30.0,
    ):
        if "coordinates" not in result.extra:
            raise FlexmmError(
                "playback needs a perturbation-method result (flexmm.simulate), "
                "this one has no 'coordinates'"
            )
        width = np.shape(result.extra["coordinates"])
        if len(width) != 2 or width[1] != system.perturbation.size:
            raise FlexmmError(
                f"playback: the result's coordinates {width} are not those of the system "
                f"({system.perturbation.size} perturbation coordinates): a run of another system?"
            )
        if not _positive(fps):
            raise FlexmmError(f"playback: fps must be a positive number, got {fps!r}")
        if magnification is not None and not _positive(magnification):
            raise FlexmmError(
                f"playback: magnification must be a positive number, got {magnification!r}"
            )
        self.system = system
        self.result = result
        self.fps = float(fps)
        step = float(np.median(np.diff(result.t))) if len(result.t) > 1 else 1.0
        self.every = max(1, round(1.0 / (self.fps * step)))
        self.largest_elastic_displacement = elastic_displacement(system, result, every=self.every)
        if magnification is None:
            magnification = default_magnification(self.largest_elastic_displacement)
        self.magnification = float(magnification)
        drawn = _scaled_elastic(system, result, self.magnification)
        self.motion: BodyMotion = body_motion(system, drawn, every=self.every)
        self.motion = dataclasses.replace(self.motion, magnification=self.magnification)
        spec = system.spec.model
        self.visuals = read_urdf_visuals(spec.urdf, spec.urdf_text)
        self.vehicle_link = spec.vehicle_link
        self.tip_link = spec.tip_link
        sections = {link.link: link for link in system.spec.flexible}
        self.tubes: dict[str, TubeSegments] = {}
        for item in system.perturbation.flexible:
            name = item.link.name
            section = sections.get(name)
            radius = (
                0.5 * float(section.outer_diameter) if section is not None else _DEFAULT_TUBE_RADIUS
            )
            rgba = self.visuals[name][0].rgba if name in self.visuals else _DEFAULT_RGBA
            self.tubes[name] = TubeSegments.from_nodes(
                name, item.link.body.node_positions, radius, rgba
            )
        frames = self.motion.frames
        if self.tip_link in frames:
            self.commanded_tip = self.motion.commanded[:, frames.index(self.tip_link), :3, 3]
        else:
            self.commanded_tip = self.motion.tip.copy()
        case = result.metadata.get("case") or "run"
        self.title = f"flexmm playback: {case}"

    # -- the scene as data (no server needed) --

    @property
    def caption(self) -> tuple[str, ...]:
        """The caption's lines: case, magnification, legend."""
        if self.tubes:
            scale = (
                f"elastic deformation × {self.magnification:g} "
                f"(largest {1e3 * self.largest_elastic_displacement:.1f} mm, drawn "
                f"{1e3 * self.magnification * self.largest_elastic_displacement:.0f} mm)"
            )
        else:
            scale = "rigid links: no elastic deformation"
        return (
            self.title,
            scale,
            "thin blue ghost: commanded arm; red: tip path (as drawn); blue: commanded tip path",
        )

    def frame_times(self) -> np.ndarray:
        """(N,) simulation time of each animation frame, s."""
        return np.asarray(self.motion.t, dtype=float)

    def rigid_links(self) -> tuple[str, ...]:
        """Links drawn with their URDF visuals (every link with visuals but the flexible)."""
        return tuple(
            name for name in self.motion.frames if name in self.visuals and name not in self.tubes
        )

    def ghost_links(self) -> tuple[str, ...]:
        """Links of the commanded arm (every link with visuals but the vehicle)."""
        return tuple(
            name
            for name in self.motion.frames
            if name in self.visuals and name != self.vehicle_link
        )

    def scene_objects(self) -> dict[str, _SceneObject]:
        """meshcat path (relative to the visualizer's root) -> object, set once."""
        objects: dict[str, _SceneObject] = {}
        for name in self.rigid_links():
            for shape in self.visuals[name]:
                objects[f"{_ROOT}/robot/{name}/{shape.name}"] = _shape_object(shape)
        for name in self.ghost_links():
            for shape in self.visuals[name]:
                objects[f"{_ROOT}/ghost/{name}/{shape.name}"] = _shape_object(
                    shape, color=GHOST_COLOR, opacity=GHOST_OPACITY, scale=GHOST_SCALE
                )
        for name, tube in self.tubes.items():
            material = _material(tube.rgba)
            for s, length in enumerate(tube.lengths):
                objects[f"{_ROOT}/tubes/{name}/segment{s:02d}"] = _SceneObject(
                    mg.Cylinder(float(length), tube.radius), material, np.eye(4)
                )
        objects[f"{_ROOT}/tip_path"] = _trail(self.motion.tip, TIP_PATH_COLOR)
        objects[f"{_ROOT}/tip_path_commanded"] = _trail(self.commanded_tip, COMMANDED_PATH_COLOR)
        centre, size = self.bounds()
        grid_centre = np.array([round(centre[0]), round(centre[1]), self._ground_height()])
        objects[f"{_ROOT}/ground"] = _ground_grid(grid_centre, half=max(2.0, math.ceil(size)))
        objects[CAPTION_PATH] = self._caption_object()
        return objects

    def animated_transforms(self) -> dict[str, np.ndarray]:
        """meshcat path -> (N, 4, 4) world placement at every frame."""
        frames = self.motion.frames
        moving: dict[str, np.ndarray] = {}
        for name in self.rigid_links():
            moving[f"{_ROOT}/robot/{name}"] = self.motion.placements[:, frames.index(name)]
        for name in self.ghost_links():
            moving[f"{_ROOT}/ghost/{name}"] = self.motion.commanded[:, frames.index(name)]
        for name, tube in self.tubes.items():
            placements = tube.transforms(
                self.motion.flexible_nodes[name], self.motion.placements[:, frames.index(name)]
            )
            for s in range(placements.shape[1]):
                moving[f"{_ROOT}/tubes/{name}/segment{s:02d}"] = placements[:, s]
        return moving

    def animation(self) -> meshcat.animation.Animation:
        """The meshcat animation: per-frame transforms, frame k at t_k · fps (real time)."""
        animation = meshcat.animation.Animation(default_framerate=self.fps)
        root = _AnimationRoot()
        frame_numbers = (self.frame_times() - self.frame_times()[0]) * self.fps
        moving = self.animated_transforms()
        for k, number in enumerate(frame_numbers):
            with animation.at_frame(root, float(number)) as frame:
                for path, placements in moving.items():
                    frame[path].set_transform(placements[k])
        return animation

    def _caption_object(self) -> _SceneObject:
        """The caption: a textured panel fixed to the camera (a heads-up display, top left)."""
        png, aspect = _caption_png(self.caption)
        height = 0.13  # in the camera frame, 1 m in front of it: about 1/12 of the view
        width = height * aspect
        texture = mg.ImageTexture(mg.PngImage(png))
        material = mg.MeshBasicMaterial(map=texture, color=0xFFFFFF)
        placement = np.eye(4)
        # camera frame: x right, y up, looking along -z; a 75° vertical field of view shows
        # |y| < 0.77 at 1 m, and |x| < 0.77 for any aspect ratio >= 1
        placement[:3, 3] = [-0.74 + 0.5 * width, 0.74 - 0.5 * height, -1.0]
        return _SceneObject(mg.Box([width, height, 0.001]), material, placement)

    def _ground_height(self) -> float:
        """World height of the vehicle's lowest visual point at the start, m (0 if none)."""
        shapes = self.visuals.get(self.vehicle_link, ())
        frames = self.motion.frames
        if not shapes or self.vehicle_link not in frames:
            return 0.0
        placement = self.motion.placements[0, frames.index(self.vehicle_link)]
        lowest = math.inf
        for shape in shapes:
            if shape.kind != "box":
                continue
            corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
            local = corners * 0.5 * np.array(shape.size)
            world = (placement @ shape.origin)[:3, :3] @ local.T
            world += (placement @ shape.origin)[:3, 3:4]
            lowest = min(lowest, float(world[2].min()))
        return 0.0 if lowest == math.inf else lowest

    # -- meshcat --

    def populate(self, vis: meshcat.Visualizer) -> None:
        """Draw the scene into ``vis``: the objects, the camera, then the animation.

        A moving path gets no transform of its own: the animation alone places it (meshcat
        applies its first frame as soon as it plays). meshcat's replays of a scene put the
        animation first (its server keeps it at the root of the scene tree: the static
        page, a browser that connects to a running server) and, in meshcat's own page or
        over its websocket, apply one command at a time while the animation plays: a
        first-frame transform applied after the animation's last frame would hold its
        object at frame 0 while the rest of the scene has moved on."""
        vis[_ROOT].delete()
        vis[CAPTION_PATH].delete()
        self._stage(vis)
        for path, item in self.scene_objects().items():
            if item.material is None:
                vis[path].set_object(item.geometry)
            else:
                vis[path].set_object(item.geometry, item.material)
            if not np.allclose(item.transform, np.eye(4)):
                vis[path].set_transform(item.transform)
        vis.set_animation(self.animation(), play=True, repetitions=1)

    def _stage(self, vis: meshcat.Visualizer) -> None:
        """Background, meshcat's own grid and axes hidden, camera on the robot.

        meshcat's orbiting camera looks at the world origin, so the scene (``flexmm/``) is
        shifted by ``-centre`` to bring the robot's working volume there."""
        vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
        vis["/Background"].set_property("bottom_color", [0.78, 0.8, 0.84])
        centre, size = self.bounds()
        shift = np.eye(4)
        shift[:3, 3] = -centre
        vis[_ROOT].set_transform(shift)
        vis["/Grid"].set_property("visible", False)  # flexmm/ground is at the vehicle's foot
        vis["/Axes"].set_property("visible", False)
        # the camera sits in a y-up frame: its (x, y, z) is the world's (x, z, -y); it looks
        # from the front right and above, far enough to hold the working volume
        distance = 1.25 * max(size, 1.0)
        direction = np.array([0.70, 0.42, 0.58])
        position = distance * direction / np.linalg.norm(direction)
        vis["/Cameras/default/rotated/<object>"].set_property("position", position.tolist())

    def bounds(self) -> tuple[np.ndarray, float]:
        """Centre (world, m) and diagonal (m) of the box holding every link origin and the
        tip, actual and commanded, over the run."""
        points = np.concatenate(
            [
                self.motion.placements[..., :3, 3].reshape(-1, 3),
                self.motion.commanded[..., :3, 3].reshape(-1, 3),
                self.motion.tip,
            ]
        )
        low, high = points.min(axis=0), points.max(axis=0)
        return 0.5 * (low + high), float(np.linalg.norm(high - low))

    def show(self, vis: meshcat.Visualizer | None = None) -> meshcat.Visualizer:
        """Play in a running meshcat server: ``vis`` or a new one (started here and left
        running; open ``vis.url()`` in a browser). Returns the visualizer."""
        if vis is None:
            vis = meshcat.Visualizer()
        self.populate(vis)
        return vis

    def static_html(self) -> str:
        """One self-contained HTML page (meshcat's static export, ``vis.static_html()``)
        with the scene and the animation; the server is started and stopped here.

        Each large buffer (a mesh's data), which meshcat's export repeats in every command
        that draws it (the arm and its ghost), is stored once in the page, and the animation
        is replayed last, once the whole scene is in place (`_rewrite_page`)."""
        with _temporary_visualizer() as vis:
            self.populate(vis)
            html = _rewrite_page(vis.static_html())
        title = " - ".join(self.caption[:2]).replace("<", "").replace("&", "and")
        return html.replace("<title>MeshCat</title>", f"<title>{title}</title>", 1)

    def jupyter(self, height: int = 480):
        """The playback for a Jupyter cell (``IPython.display.HTML``, the static page in an
        iframe, as meshcat's ``render_static``); needs no server once made."""
        from IPython.display import HTML

        srcdoc = meshcat.visualizer.srcdoc_escape(self.static_html())
        return HTML(
            f'<div style="height: {int(height)}px; width: 100%; overflow-x: auto; '
            f'overflow-y: hidden; resize: both"><iframe srcdoc="{srcdoc}" '
            'style="width: 100%; height: 100%; border: none"></iframe></div>'
        )

    def save_html(self, path: str | os.PathLike[str]) -> Path:
        """Write the static page to ``path`` (atomically); returns ``path``."""
        data = self.static_html().encode("utf-8")
        return write_file_atomically(path, lambda stream: stream.write(data))

    def __repr__(self) -> str:
        return (
            f"Playback({self.result.metadata.get('case', 'run')!r}, "
            f"frames={len(self.motion.t)}, magnification={self.magnification:g})"
        )


def save_playback_html(
    system: RobotSystem,
    result: SimulationResult,
    path: str | os.PathLike[str],
    magnification: float | None = None,
) -> Path:
    """Write the playback of ``result`` (a run of ``system``) as one HTML file; returns it."""
    return Playback(system, result, magnification=magnification).save_html(path)


# -- helpers ---------------------------------------------------------------------------------


def _positive(value: object) -> bool:
    return (
        isinstance(value, numbers.Real)
        and not isinstance(value, bool)
        and math.isfinite(value)
        and float(value) > 0
    )


class _AnimationRoot:
    """Stands in for a visualizer when building an animation (only its path is used)."""

    path = meshcat.path.Path(("meshcat",))


def _hex(rgba: tuple[float, ...]) -> int:
    r, g, b = (round(255 * min(max(float(c), 0.0), 1.0)) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _material(rgba, *, color: int | None = None, opacity: float | None = None):
    alpha = float(rgba[3]) if opacity is None else float(opacity)
    return mg.MeshPhongMaterial(color=_hex(rgba) if color is None else color, opacity=alpha)


def _shape_object(
    shape: VisualShape,
    *,
    color: int | None = None,
    opacity: float | None = None,
    scale: float = 1.0,
) -> _SceneObject:
    """The scene object of ``shape``, placed in its link frame and drawn ``scale`` times its
    size about its own centre: a box's, cylinder's or sphere's origin, a mesh's
    `_mesh_centre` (so that a scaled shape stays centred on the full-size one)."""
    material = _material(shape.rgba, color=color, opacity=opacity)
    transform = np.asarray(shape.origin, dtype=float)
    if shape.kind == "mesh":
        geometry = _mesh_geometry(shape.mesh_file)
        centre = _mesh_centre(shape.mesh_file)  # the mesh file's frame, before its scale
        transform = transform @ np.diag([*shape.size, 1.0]) @ _scaling_about(centre, scale)
        return _SceneObject(geometry, material, transform)
    transform = transform @ _scaling_about(np.zeros(3), scale)
    if shape.kind == "box":
        geometry = mg.Box(list(shape.size))
    elif shape.kind == "sphere":
        geometry = mg.Sphere(shape.size[0])
    else:
        geometry = mg.Cylinder(shape.size[1], shape.size[0])  # meshcat's axis is y, URDF's z
        transform = transform @ _Y_TO_Z
    return _SceneObject(geometry, material, transform)


def _scaling_about(centre: np.ndarray, scale: float) -> np.ndarray:
    """(4, 4) uniform scaling by ``scale`` that keeps the point ``centre`` (3,) fixed."""
    transform = np.diag([scale, scale, scale, 1.0])
    transform[:3, 3] = (1.0 - scale) * np.asarray(centre, dtype=float)
    return transform


def _mesh_centre(file: Path | None) -> np.ndarray:
    """(3,) centre of the bounding box of the vertices a mesh file is drawn with (the
    decimated ones, or the file's as trimesh reads it), in the file's frame (before the
    URDF's scale); the file's origin when trimesh cannot read it."""
    if file is None:
        raise FlexmmError("a mesh visual without a file")
    stat = file.stat()
    mesh = _display_mesh(str(file), stat.st_mtime_ns, stat.st_size, DISPLAY_FACE_BUDGET)
    return np.zeros(3) if mesh is None else mesh.centre.copy()


def _mesh_geometry(file: Path | None):
    """The meshcat geometry of a mesh file: the file itself, or, for a mesh of more than
    `DISPLAY_FACE_BUDGET` faces, its decimation (a buffer geometry of vertices and faces)."""
    if file is None:
        raise FlexmmError("a mesh visual without a file")
    stat = file.stat()
    decimated = _decimated_mesh(str(file), stat.st_mtime_ns, stat.st_size, DISPLAY_FACE_BUDGET)
    if decimated is not None:
        return mg.TriangularMeshGeometry(*decimated)
    suffix = file.suffix.lower()
    if suffix == ".stl":
        return mg.StlMeshGeometry.from_file(str(file))
    if suffix in (".obj", ".dae"):
        return mg.MeshGeometry(file.read_text(errors="replace"), suffix[1:])
    import trimesh

    mesh = trimesh.load(str(file), force="mesh")
    return mg.StlMeshGeometry.from_stream(io.BytesIO(mesh.export(file_obj=None, file_type="stl")))


def _decimated_mesh(
    file: str, mtime_ns: int, size: int, budget: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices (V, 3) float32, faces (F, 3) uint32) of ``file`` decimated to at most
    ``budget`` faces, or None when it has no more than ``budget`` faces or trimesh cannot
    read it (then the file is drawn as it is)."""
    mesh = _display_mesh(file, mtime_ns, size, budget)
    if mesh is None or mesh.vertices is None or mesh.faces is None:
        return None
    return mesh.vertices, mesh.faces


class _DisplayMesh(NamedTuple):
    """What a mesh file is drawn with: its decimation (``vertices`` (V, 3) float32, ``faces``
    (F, 3) uint32; both None when the file is drawn as it is) and ``centre`` (3,), the
    centre of the bounding box of the vertices drawn, in the file's frame."""

    vertices: np.ndarray | None
    faces: np.ndarray | None
    centre: np.ndarray


@functools.lru_cache(maxsize=64)
def _display_mesh(file: str, mtime_ns: int, size: int, budget: int) -> _DisplayMesh | None:
    """``file`` read by trimesh once and decimated to at most ``budget`` faces if it has
    more; None when trimesh cannot read it (or it has no vertices). Cached by file,
    modification time and size."""
    try:
        import trimesh

        mesh: Any = trimesh.load(file, force="mesh")
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
    except Exception:  # a format or a dependency trimesh lacks: meshcat reads the file
        return None
    if not len(vertices):
        return None
    if len(faces) <= budget:
        return _DisplayMesh(None, None, 0.5 * (vertices.min(axis=0) + vertices.max(axis=0)))
    vertices, faces = _cluster_vertices(vertices, faces, budget)
    drawn = vertices.astype(np.float32)  # the page's vertices
    centre = 0.5 * (drawn.min(axis=0).astype(float) + drawn.max(axis=0).astype(float))
    return _DisplayMesh(drawn, faces.astype(np.uint32), centre)


def _cluster_vertices(
    vertices: np.ndarray, faces: np.ndarray, budget: int
) -> tuple[np.ndarray, np.ndarray]:
    """Decimate a triangle mesh by vertex clustering to at most ``budget`` faces.

    The vertices are binned in a grid of cubic cells, each cell's vertices replaced by their
    mean; the faces whose corners fall in fewer than three cells (and repeats) are dropped.
    The finest grid (cells along the mesh's longest side, found by bisection) that leaves at
    most ``budget`` faces is used."""
    low = vertices.min(axis=0)
    extent = float(np.max(vertices.max(axis=0) - low)) or 1.0

    def collapse(cells: int) -> tuple[np.ndarray, np.ndarray]:
        cell = np.minimum(np.floor((vertices - low) * (cells / extent)), cells).astype(np.int64)
        key = (cell[:, 0] * (cells + 1) + cell[:, 1]) * (cells + 1) + cell[:, 2]
        _, cluster = np.unique(key, return_inverse=True)
        cluster = cluster.reshape(-1)
        count = np.bincount(cluster)
        merged = np.stack(
            [np.bincount(cluster, weights=vertices[:, i]) / count for i in range(3)], axis=1
        )
        corners = cluster[faces]
        keep = (
            (corners[:, 0] != corners[:, 1])
            & (corners[:, 1] != corners[:, 2])
            & (corners[:, 0] != corners[:, 2])
        )
        corners = corners[keep]
        ordered = np.sort(corners, axis=1)
        size = int(cluster.max()) + 1
        face_key = (ordered[:, 0] * size + ordered[:, 1]) * size + ordered[:, 2]
        _, first = np.unique(face_key, return_index=True)
        corners = corners[np.sort(first)]
        used, remapped = np.unique(corners, return_inverse=True)
        return merged[used], remapped.reshape(-1, 3)

    coarse, fine = 1, 1024
    best = collapse(coarse)
    while fine - coarse > 1:
        middle = (coarse + fine) // 2
        candidate = collapse(middle)
        if len(candidate[1]) <= budget:
            coarse, best = middle, candidate
        else:
            fine = middle
    return best


def _trail(points: np.ndarray, color: int, size: float = 0.012) -> _SceneObject:
    """A path (N, 3) drawn as a dense trail of round-ish points ``size`` m wide (WebGL
    draws lines one pixel wide whatever their width)."""
    points = np.asarray(points, dtype=float)
    if len(points) > 1:
        fine = np.linspace(0, len(points) - 1, 8 * (len(points) - 1) + 1)
        points = np.stack([np.interp(fine, np.arange(len(points)), p) for p in points.T], 1)
    rgb = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255]) / 255.0
    colors = np.tile(rgb, (len(points), 1))
    geometry = mg.PointsGeometry(points.T.astype(np.float32), colors.T.astype(np.float32))
    return _SceneObject(mg.Points(geometry, mg.PointsMaterial(size=size)), None, np.eye(4))


def _ground_grid(centre: np.ndarray, half: float, spacing: float = 0.5) -> _SceneObject:
    """Grid lines on the ground plane (z = centre[2]) over ±``half`` m round ``centre``."""
    ticks = np.arange(-half, half + 1e-9, spacing)
    ends = []
    for tick in ticks:
        ends += [[tick, -half, 0.0], [tick, half, 0.0], [-half, tick, 0.0], [half, tick, 0.0]]
    points = np.asarray(ends) + centre
    geometry = mg.PointsGeometry(points.T.astype(np.float32))
    material = mg.LineBasicMaterial(color=_GRID_COLOR)
    return _SceneObject(mg.LineSegments(geometry, material), None, np.eye(4))


def _caption_png(lines: tuple[str, ...]) -> tuple[bytes, float]:
    """A PNG of the caption (matplotlib) and its width / height."""
    from matplotlib.figure import Figure

    width, height = 6.4, 1.0
    fig = Figure(figsize=(width, height), dpi=160)
    fig.patch.set_facecolor("white")
    for i, line in enumerate(lines):
        fig.text(
            0.03,
            0.78 - 0.3 * i,
            line,
            fontsize=13 if i == 0 else 10,
            fontweight="bold" if i < 2 else "normal",
            color="black" if i < 2 else "#444444",
            va="center",
        )
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", facecolor="white")
    return buffer.getvalue(), width / height


#: A buffer of a meshcat command this large (bytes) or larger is stored once in the page.
_SHARED_BUFFER_BYTES = 4096
#: One command of meshcat's static page (``meshcat.servers.zmqserver.create_command``).
_PAGE_COMMAND = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)\s*'
    r"\.then\(res => res\.arrayBuffer\(\)\)\s*"
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)
#: The page's decoder: `_rewrite_page`'s table of buffers and its commands' pieces.
_PAGE_DECODER = """
var flexmm_buffers = %s;
var flexmm_decoded = {};
function flexmm_bytes(text) {
    var raw = atob(text);
    var bytes = new Uint8Array(raw.length);
    for (var i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
    return bytes;
}
function flexmm_command(pieces) {
    var parts = pieces.map(function (piece) {
        if (typeof piece !== "number") return flexmm_bytes(piece);
        if (!(piece in flexmm_decoded)) flexmm_decoded[piece] = flexmm_bytes(flexmm_buffers[piece]);
        return flexmm_decoded[piece];
    });
    var length = parts.reduce(function (total, part) { return total + part.length; }, 0);
    var bytes = new Uint8Array(length);
    var offset = 0;
    for (var part of parts) { bytes.set(part, offset); offset += part.length; }
    viewer.handle_command_bytearray(bytes);
}
"""


def _large_buffers(item: Any) -> Iterator[bytes]:
    """The large binary and text leaves of an unpacked meshcat command, in packing order."""
    if isinstance(item, dict):
        for key, value in item.items():
            yield from _large_buffers(key)
            yield from _large_buffers(value)
    elif isinstance(item, (list, tuple)):
        for value in item:
            yield from _large_buffers(value)
    elif isinstance(item, umsgpack.Ext):
        if len(item.data) >= _SHARED_BUFFER_BYTES:
            yield bytes(item.data)
    elif isinstance(item, (bytes, bytearray)):
        if len(item) >= _SHARED_BUFFER_BYTES:
            yield bytes(item)
    elif isinstance(item, str):
        encoded = item.encode("utf-8")
        if len(encoded) >= _SHARED_BUFFER_BYTES:
            yield encoded


def _rewrite_page(html: str) -> str:
    """meshcat's static page with every large buffer stored once and the animation last.

    meshcat's page replays each command from its own base64 msgpack blob, so a mesh drawn
    twice (an arm link and its ghost) is in the page twice. Here each command is cut into
    pieces: its large buffers (`_large_buffers`: a mesh file's bytes or text, a geometry's
    vertex and index arrays) become references into one table, each distinct buffer
    in it once, and the bytes between them stay literal; the page joins the pieces and
    hands the same bytes to the viewer (``viewer.handle_command_bytearray``), one command
    after the other in a single script.

    meshcat's export puts the animation first (its server keeps it at the root of the
    scene tree), so the animation's clock would start before any object is drawn and run
    while the meshes are decoded: a page slow to load would skip the start of the motion,
    and a command applied after the animation's last frame would leave its object behind.
    Here the animation is the last command: it starts with every object in place."""
    table: dict[bytes, int] = {}

    def command(blob_text: str) -> tuple[str, bool]:
        blob = base64.b64decode(blob_text)
        unpacked = umsgpack.unpackb(blob)
        pieces: list[str | int] = []
        start = 0
        for buffer in _large_buffers(unpacked):
            at = blob.find(buffer, start)
            if at < 0:  # not stored verbatim (never seen): left in the literal bytes
                continue
            if at > start:
                pieces.append(base64.b64encode(blob[start:at]).decode("ascii"))
            pieces.append(table.setdefault(buffer, len(table)))
            start = at + len(buffer)
        if start < len(blob) or not pieces:
            pieces.append(base64.b64encode(blob[start:]).decode("ascii"))
        animation = isinstance(unpacked, dict) and unpacked.get("type") == "set_animation"
        return f"flexmm_command({json.dumps(pieces)});", animation

    parts: list[str] = []
    animations: list[str] = []
    position = 0
    for match in _PAGE_COMMAND.finditer(html):
        parts.append(html[position : match.start()])
        statement, animation = command(match.group(1))
        (animations if animation else parts).append(statement)
        position = match.end()
    if not position:
        return html
    parts += animations
    parts.append(html[position:])
    body = "".join(parts)
    first = body.find("flexmm_command(")
    buffers = [base64.b64encode(buffer).decode("ascii") for buffer in table]
    decoder = _PAGE_DECODER % json.dumps(buffers)
    return body[:first] + decoder + body[first:]


def _page_commands(html: str) -> list[bytes]:
    """The msgpack bytes of every command a page replays: a `_rewrite_page` page or
    meshcat's own (for tests and inspection)."""
    found = re.search(r"var flexmm_buffers = (\[.*?\]);\n", html, re.DOTALL)
    if found is None:
        return [base64.b64decode(blob) for blob in _PAGE_COMMAND.findall(html)]
    buffers = [base64.b64decode(text) for text in json.loads(found.group(1))]
    commands = []
    for pieces in re.findall(r"flexmm_command\((\[.*?\])\);", html):
        commands.append(
            b"".join(
                buffers[piece] if isinstance(piece, int) else base64.b64decode(piece)
                for piece in json.loads(pieces)
            )
        )
    return commands


@contextlib.contextmanager
def _temporary_visualizer() -> Iterator[meshcat.Visualizer]:
    """A meshcat visualizer on its own local server, stopped on exit."""
    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL
        vis = meshcat.Visualizer()
    try:
        yield vis
    finally:
        _close_visualizer(vis)


def _close_visualizer(vis: meshcat.Visualizer) -> None:
    """Close the visualizer's zmq socket and stop the server it started."""
    window = vis.window
    socket = getattr(window, "zmq_socket", None)
    if socket is not None:
        socket.close(linger=0)
    process = getattr(window, "server_proc", None)
    if process is None:
        return
    if process.poll() is None:
        process.kill()
    process.wait(timeout=30)
    for stream in (process.stdout, process.stderr):
        if stream is not None:
            stream.close()
