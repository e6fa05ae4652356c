"""Tests of flexmm.viz (meshcat playback) without a browser: the scene and animation as
data, the magnification, the exported HTML's commands, and the optional import."""

from __future__ import annotations

import base64
import dataclasses
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("meshcat")
import umsgpack

import flexmm
import flexmm.viz as viz
from flexmm.dynamics.motion_history import body_motion
from flexmm.errors import FlexmmError
from flexmm.studies.cases import case_system


@pytest.fixture(scope="module")
def s5():
    system = case_system("S5")
    return system, flexmm.simulate(system, name="S5 [reported_errors]")


@pytest.fixture(scope="module")
def s5_playback(s5):
    return viz.Playback(*s5)


@pytest.fixture(scope="module")
def s1():
    system = case_system("S1")
    return system, flexmm.simulate(system, name="S1")


def _commands(html: str) -> list[dict]:
    """The meshcat commands a static page replays (msgpack blobs: in data: URLs, meshcat's
    page, or pieces of a table of shared buffers, flexmm's)."""
    return [umsgpack.unpackb(blob) for blob in viz._page_commands(html)]


def _meshcat_servers() -> list[int]:
    """Child processes of this one running meshcat's server."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            status = (entry / "status").read_text()
            cmdline = (entry / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        parent = re.search(r"^PPid:\s+(\d+)", status, re.MULTILINE)
        if parent and int(parent.group(1)) == os.getpid() and "meshcat.servers" in cmdline:
            found.append(int(entry.name))
    return found


# -- import ------------------------------------------------------------------------------------


def test_viz_without_meshcat_raises_a_clear_import_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "meshcat", None)  # "import meshcat" now fails
    monkeypatch.delitem(sys.modules, "flexmm.viz")
    with pytest.raises(ImportError, match=r"flexmm\.viz needs meshcat.*pip install"):
        import flexmm.viz  # noqa: F401


def test_the_core_package_imports_without_meshcat():
    code = textwrap.dedent(
        """
        import sys
        sys.modules["meshcat"] = None
        import flexmm, flexmm.studies.cases, flexmm.studies.sweep, flexmm.dynamics.motion_history
        assert "flexmm.viz" not in sys.modules
        """
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


# -- magnification ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("displacement", "expected"),
    [
        (0.0, 1.0),
        (float("nan"), 1.0),
        (0.2, 1.0),  # already larger than the target: true scale
        (0.05, 1.0),
        (0.012, 5.0),  # S5: 4.2 -> 5
        (0.0025, 20.0),
        (0.001, 50.0),
        (0.0004, 100.0),  # 125 -> 100
        (1e-6, 50000.0),
    ],
)
def test_default_magnification_is_a_round_number_near_the_target(displacement, expected):
    assert viz.default_magnification(displacement) == expected


def test_default_magnification_draws_the_largest_elastic_displacement_about_5_cm(s5_playback):
    playback = s5_playback
    assert 5e-3 < playback.largest_elastic_displacement < 0.05  # S5: 12 mm, true scale
    assert playback.magnification == viz.default_magnification(
        playback.largest_elastic_displacement
    )
    drawn = playback.magnification * playback.largest_elastic_displacement
    assert 0.02 < drawn < 0.125
    assert f"× {playback.magnification:g}" in playback.caption[1]


def test_magnification_one_draws_the_body_motion(s5):
    system, result = s5
    playback = viz.Playback(system, result, magnification=1.0)
    plain = body_motion(system, result, magnification=1.0, every=playback.every)
    assert playback.motion.frames == plain.frames
    np.testing.assert_allclose(playback.motion.placements, plain.placements, atol=1e-12)
    for name, nodes in plain.flexible_nodes.items():
        np.testing.assert_allclose(playback.motion.flexible_nodes[name], nodes, atol=1e-12)
    np.testing.assert_allclose(playback.motion.tip, plain.tip, atol=1e-12)


def test_magnification_scales_only_the_elastic_displacement(s5):
    system, result = s5
    rigid = viz.Playback(system, result, magnification=1e-9)  # elastic part removed
    one = viz.Playback(system, result, magnification=1.0)
    ten = viz.Playback(system, result, magnification=10.0)
    assert ten.magnification == 10.0 and ten.motion.magnification == 10.0
    for name in one.motion.flexible_nodes:
        u1 = one.motion.flexible_nodes[name] - rigid.motion.flexible_nodes[name]
        u10 = ten.motion.flexible_nodes[name] - rigid.motion.flexible_nodes[name]
        # linear to first order in the (small) deformation
        assert np.max(np.abs(u10 - 10 * u1)) < 0.05 * 10 * np.max(np.abs(u1))
    # the vehicle moves at true scale whatever the magnification
    vehicle = one.motion.frames.index("vehicle")
    np.testing.assert_allclose(
        ten.motion.placements[:, vehicle], one.motion.placements[:, vehicle], atol=1e-12
    )


def test_bad_arguments_are_named_errors(s5, s1):
    system, result = s5
    with pytest.raises(FlexmmError, match="fps"):
        viz.Playback(system, result, fps=0)
    with pytest.raises(FlexmmError, match="magnification"):
        viz.Playback(system, result, magnification=-2.0)
    with pytest.raises(FlexmmError, match="another system"):
        viz.Playback(s1[0], result)
    no_coordinates = dataclasses.replace(result, extra={})
    with pytest.raises(FlexmmError, match="coordinates"):
        viz.Playback(system, no_coordinates)


# -- the scene ---------------------------------------------------------------------------------


def test_flexible_links_are_tubes_and_the_rest_urdf_visuals(s5_playback):
    playback = s5_playback
    flexible = {"link1", "link2", "link3"}
    assert set(playback.tubes) == flexible
    assert set(playback.rigid_links()) == {
        "vehicle",
        "actuator_1",
        "actuator_2",
        "actuator_3",
        "payload",
    }
    assert "vehicle" not in playback.ghost_links()
    assert flexible <= set(playback.ghost_links())  # the commanded arm is rigid
    objects = playback.scene_objects()
    assert not any(path.startswith("flexmm/robot/link") for path in objects)
    for name, tube in playback.tubes.items():
        assert len(tube.lengths) == 10  # one per beam element
        segments = [p for p in objects if p.startswith(f"flexmm/tubes/{name}/")]
        assert len(segments) == 10
        assert tube.radius == pytest.approx(0.1)  # the tube's 0.2 m outer diameter
    assert {"flexmm/tip_path", "flexmm/tip_path_commanded", viz.CAPTION_PATH} <= set(objects)
    payload = objects["flexmm/robot/payload/payload_shape"]
    assert payload.geometry.radius == pytest.approx(0.1)
    assert payload.material.color == 0xF28C1A  # the URDF's orange
    ghost = objects["flexmm/ghost/payload/payload_shape"]
    assert ghost.material.opacity == viz.GHOST_OPACITY < 1


def test_tube_segments_follow_the_nodes(s5):
    system, result = s5
    playback = viz.Playback(system, result, magnification=20.0)
    moving = playback.animated_transforms()
    for name, tube in playback.tubes.items():
        nodes = playback.motion.flexible_nodes[name]
        for s, (i, j) in enumerate(tube.pairs):
            placement = moving[f"flexmm/tubes/{name}/segment{s:02d}"]  # (N, 4, 4), every frame
            half = np.array([0.0, 0.5 * tube.lengths[s], 0.0, 1.0])
            start = placement @ (half * [1, -1, 1, 1])
            end = placement @ half
            chord = np.linalg.norm(nodes[:, j] - nodes[:, i], axis=1)
            slack = np.abs(chord - tube.lengths[s])[:, None] + 1e-9  # axial stretch
            assert np.all(np.linalg.norm(start[:, :3] - nodes[:, i], axis=1) <= slack[:, 0])
            assert np.all(np.linalg.norm(end[:, :3] - nodes[:, j], axis=1) <= slack[:, 0])
            rotation = placement[:, :3, :3]
            np.testing.assert_allclose(
                rotation @ rotation.transpose(0, 2, 1),
                np.broadcast_to(np.eye(3), rotation.shape),
                atol=1e-12,
            )
    # the deformation shows: link 2's segments are not all parallel at the largest error
    k = int(np.argmax(np.linalg.norm(playback.motion.tip - playback.commanded_tip, axis=1)))
    axes = [moving[f"flexmm/tubes/link2/segment{s:02d}"][k, :3, 1] for s in range(10)]
    assert max(np.degrees(np.arccos(np.clip(axes[0] @ a, -1, 1))) for a in axes) > 0.1


def test_animation_moves_every_object_at_every_frame_in_real_time(s5_playback):
    playback = s5_playback
    clips = playback.animation().lower()
    moving = playback.animated_transforms()
    assert {clip["path"] for clip in clips} == {f"/meshcat/{p}" for p in moving}
    frames = len(playback.frame_times())
    assert frames == len(range(0, len(playback.result.t), playback.every))
    assert 80 <= frames <= 100  # 3 s at 30 fps
    for clip in clips:
        assert clip["clip"]["fps"] == 30.0
        tracks = {track["name"]: track for track in clip["clip"]["tracks"]}
        assert set(tracks) == {".position", ".quaternion"}
        times = [key["time"] for key in tracks[".position"]["keys"]]
        np.testing.assert_allclose(times, playback.frame_times() * 30.0, atol=1e-9)


def test_a_rigid_system_is_drawn_from_its_urdf_at_true_scale(s1):
    playback = viz.Playback(*s1)
    assert playback.magnification == 1.0 and playback.largest_elastic_displacement == 0.0
    assert not playback.tubes
    assert {"link1", "link2", "link3", "payload"} <= set(playback.rigid_links())
    cylinder = playback.scene_objects()["flexmm/robot/link2/link2_tube"]
    assert cylinder.geometry.height == pytest.approx(0.75)
    # URDF cylinders run along z, meshcat's along y: link 2's runs along its x axis
    np.testing.assert_allclose(cylinder.transform[:3, 1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(cylinder.transform[:3, 3], [0.375, 0, 0], atol=1e-12)
    assert "rigid links" in playback.caption[1]


# -- URDF reading ------------------------------------------------------------------------------


def test_urdf_visuals_with_meshes(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.box(extents=(0.1, 0.2, 0.3)).export(tmp_path / "part.stl")
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(
        textwrap.dedent(
            """\
            <robot name="r">
              <material name="red"><color rgba="1 0 0 1"/></material>
              <link name="a">
                <inertial><mass value="1"/>
                  <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
                <visual><geometry><mesh filename="part.stl" scale="2 2 2"/></geometry>
                  <material name="red"/></visual>
                <visual><geometry>
                  <mesh filename="package://example-robot-data/robots/ur_description/meshes/ur5/visual/base.dae"/>
                </geometry></visual>
              </link>
              <link name="b"/>
              <joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>
            </robot>
            """
        )
    )
    visuals = viz.read_urdf_visuals(urdf)  # example-robot-data's package from anywhere
    assert set(visuals) == {"a"}
    stl, dae = visuals["a"]
    assert stl.kind == "mesh" and stl.mesh_file == tmp_path / "part.stl"
    assert stl.size == (2.0, 2.0, 2.0) and stl.rgba == (1.0, 0.0, 0.0, 1.0)
    assert dae.mesh_file.name == "base.dae" and dae.mesh_file.is_file()
    scaled = viz._shape_object(stl)
    np.testing.assert_allclose(np.diag(scaled.transform)[:3], [2, 2, 2])
    assert scaled.geometry.lower({})["format"] == "stl"
    assert viz._shape_object(dae).geometry.lower({})["format"] == "dae"


# -- meshcat -----------------------------------------------------------------------------------


def test_exported_html_holds_the_scene_and_the_animation(s5_playback, tmp_path):
    before = _meshcat_servers()
    path = viz.save_playback_html(
        s5_playback.system, s5_playback.result, tmp_path / "s5.html", magnification=None
    )
    assert path == tmp_path / "s5.html"
    assert _meshcat_servers() == before  # the export's server is stopped
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically, nothing left over
    html = path.read_text()
    assert html.lstrip().startswith("<!DOCTYPE html>")
    assert "MeshCat.Viewer" in html and "<script src" not in html  # self-contained
    assert "elastic deformation × 5" in html  # the <title>
    commands = _commands(html)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    expected = {p if p.startswith("/") else f"/meshcat/{p}" for p in s5_playback.scene_objects()}
    assert expected <= objects
    assert "/Cameras/default/rotated/<object>/flexmm_caption" in objects
    animations = [c for c in commands if c["type"] == "set_animation"]
    assert len(animations) == 1
    animated = {a["path"] for a in animations[0]["animations"]}
    assert "/meshcat/flexmm/tubes/link2/segment05" in animated
    assert "/meshcat/flexmm/robot/payload" in animated
    assert "/meshcat/flexmm/ghost/link3" in animated


def test_the_page_places_moving_objects_by_its_animation_alone(s5_playback):
    # the animation is the page's last command, and no other command places a moving path:
    # the scene does not depend on the order meshcat replays it in (the browser test shows
    # the page's placements)
    commands = _commands(s5_playback.static_html())
    assert [c["type"] for c in commands].index("set_animation") == len(commands) - 1
    moving = {f"/meshcat/{path}" for path in s5_playback.animated_transforms()}
    placed = {c["path"] for c in commands if c["type"] == "set_transform"}
    assert placed and not placed & moving


def test_jupyter_returns_a_static_cell(s5_playback):
    before = _meshcat_servers()
    cell = s5_playback.jupyter(height=300)
    assert _meshcat_servers() == before
    html = cell._repr_html_() if hasattr(cell, "_repr_html_") else cell.data
    assert "<iframe srcdoc=" in html and "height: 300px" in html
    assert "MeshCat.Viewer" in html


def test_show_draws_into_a_given_visualizer(s5_playback):
    with viz._temporary_visualizer() as vis:
        assert s5_playback.show(vis) is vis
        commands = _commands(vis.static_html())
    assert any(c["type"] == "set_animation" for c in commands)


#: Bound on the UR5-on-vehicle playback page, bytes: meshcat's viewer (0.85 MB of script),
#: the animation (0.45 MB) and the seven UR5 meshes once each, five decimated to
#: `viz.DISPLAY_FACE_BUDGET` faces (1 MB); it was 14.6 MB with every mesh in full, twice.
UR5_PAGE_BOUND = 3_000_000


@pytest.fixture(scope="module")
def ur5_playback():
    spec = flexmm.load_spec(flexmm.paper_spec_path().parent / "ur5_on_vehicle.toml")
    system = flexmm.build_system(spec, flexmm.SystemOptions(locked=False, flexible=True))
    return viz.Playback(system, flexmm.simulate(system, name="UR5"))


def test_the_ur5_page_holds_each_mesh_once_and_is_small(ur5_playback, tmp_path):
    html = ur5_playback.save_html(tmp_path / "ur5.html").read_text()
    assert len(html.encode("utf-8")) < UR5_PAGE_BOUND
    files = {
        shape.mesh_file
        for shapes in ur5_playback.visuals.values()
        for shape in shapes
        if shape.kind == "mesh"
    }
    assert len(files) == 7  # base, shoulder, upper arm, forearm, three wrists
    for file in files:
        geometry = viz._mesh_geometry(file).lower({})
        buffers = list(viz._large_buffers(geometry))
        assert buffers, file
        for buffer in buffers:
            assert html.count(base64.b64encode(buffer).decode()) == 1, file
    # the upper arm is a tube in the robot, a mesh in the ghost: drawn decimated
    upper_arm = next(s for s in ur5_playback.visuals["upper_arm_link"] if s.kind == "mesh")
    lowered = viz._mesh_geometry(upper_arm.mesh_file).lower({})
    assert lowered["type"] == "BufferGeometry"
    faces = len(lowered["data"]["index"]["array"].data) // 12
    assert 0.8 * viz.DISPLAY_FACE_BUDGET < faces <= viz.DISPLAY_FACE_BUDGET
    # every mesh is still drawn, by the robot and by the ghost, and every link moves
    commands = _commands(html)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    expected = {f"/meshcat/{p}" for p in ur5_playback.scene_objects() if not p.startswith("/")}
    assert expected <= objects
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    animated = {a["path"] for a in animation["animations"]}
    assert {f"/meshcat/{p}" for p in ur5_playback.animated_transforms()} == animated


def _drawn_centre(shape: viz.VisualShape, geometry) -> np.ndarray:
    """Centre of the bounding box of what the page draws for ``shape``, in the geometry's
    own frame: a decimated mesh's vertices, a mesh file's as trimesh reads them; a box's,
    cylinder's or sphere's origin."""
    if shape.kind != "mesh":
        return np.zeros(3)
    if isinstance(geometry, viz.mg.TriangularMeshGeometry):
        vertices = np.asarray(geometry.vertices, dtype=float)
    else:
        trimesh = pytest.importorskip("trimesh")
        vertices = np.asarray(trimesh.load(str(shape.mesh_file), force="mesh").vertices)
    return 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))


#: The shapes of each test playback's ghost, by kind.
SHAPES_OF_THE_GHOST = {"ur5": {"mesh": 7}, "s5": {"cylinder": 3, "sphere": 4}}


@pytest.mark.parametrize("which", ["ur5", "s5"])
def test_each_ghost_shape_is_scaled_about_its_own_centre(which, request):
    # the UR5's meshes (the upper arm's, its wrist discs) are off their link frames' origins:
    # a ghost part scaled about the frame's origin sits away from its link (up to 8.5 cm);
    # about its own centre, it sits centred on the commanded link's full-size shape
    playback = request.getfixturevalue(f"{which}_playback")
    objects = playback.scene_objects()
    moving = playback.animated_transforms()
    frames = playback.motion.frames
    checked: dict[str, int] = {}
    for name in playback.ghost_links():
        commanded = playback.motion.commanded[:, frames.index(name)]  # (N, 4, 4), every frame
        for shape in playback.visuals[name]:
            ghost = objects[f"flexmm/ghost/{name}/{shape.name}"]
            centre = np.append(_drawn_centre(shape, ghost.geometry), 1.0)
            full_size = np.asarray(shape.origin, dtype=float)
            if shape.kind == "mesh":
                full_size = full_size @ np.diag([*shape.size, 1.0])
            expected = (commanded @ full_size @ centre)[:, :3]  # the link's shape's centre
            drawn = (moving[f"flexmm/ghost/{name}"] @ ghost.transform @ centre)[:, :3]
            error = np.abs(drawn - expected).max()
            assert error < 1e-6, f"ghost {name}/{shape.name}: its centre is {error:.3g} m off"
            # the same shape, drawn smaller: GHOST_SCALE times the full-size shape's axes
            reference = viz._shape_object(shape)
            np.testing.assert_allclose(
                ghost.transform[:3, :3], viz.GHOST_SCALE * reference.transform[:3, :3], atol=1e-12
            )
            checked[shape.kind] = checked.get(shape.kind, 0) + 1
    assert checked == SHAPES_OF_THE_GHOST[which]


def test_decimation_keeps_the_outline_within_the_budget():
    trimesh = pytest.importorskip("trimesh")
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.1)  # 20 480 faces
    vertices, faces = viz._cluster_vertices(
        np.asarray(sphere.vertices), np.asarray(sphere.faces), 2000
    )
    assert 1000 < len(faces) <= 2000
    assert faces.max() == len(vertices) - 1
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), 0.1, rtol=0.02)
