"""The exported playback page works in a real browser, headless Chromium (software WebGL):

* the page of an S5 run (the paper's arm: boxes and cylinders) renders, and its screenshot
  shows the robot; the screenshot is kept as a test artefact,
  ``test-artifacts/playback.png`` under the repository root, and copied to
  ``docs/playback.png`` (the README's picture);
* in the page of a mesh robot (the UR5 on the vehicle, both flexible links), every object
  the playback moves is placed by the page where Python placed it: the world placement of
  each three.js object (its matrixWorld) as the autoplay leaves it, after a late replay of
  the scene, and at two animation times, against flexmm's placements; and each ghost mesh,
  drawn smaller, is centred on its commanded link's full-size mesh (the centre of the
  page's own geometry, as three.js holds it).
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("meshcat")
from PIL import Image

import flexmm
from flexmm.studies.cases import case_system
from flexmm.viz import save_playback_html

CHROMIUM = Path("/usr/bin/chromium")
REPO = Path(__file__).resolve().parents[1]
ARTIFACT = REPO / "test-artifacts" / "playback.png"
DOCS_COPY = REPO / "docs" / "playback.png"
WIDTH, HEIGHT = 1024, 768
ATTEMPTS = 3
TIMEOUT = 60.0  # s per attempt; headless Chromium now and then never takes the screenshot

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(), reason=f"{CHROMIUM} is not installed (apt-get install chromium)"
)


def _chromium(
    arguments: list[str], profile: Path, output: Path, *, stdout: bool = False, marker: bytes = b""
) -> None:
    """Run headless Chromium with ``arguments`` until it has written ``output`` (its standard
    output, when ``stdout``) holding ``marker``, in up to `ATTEMPTS` attempts of `TIMEOUT` s."""
    command = [
        str(CHROMIUM),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",  # WebGL in software (SwiftShader), no GPU needed
        "--use-angle=swiftshader",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        f"--window-size={WIDTH},{HEIGHT}",
        *arguments,
    ]
    for _ in range(ATTEMPTS):
        output.unlink(missing_ok=True)
        with open(output, "wb") if stdout else open(os.devnull, "wb") as sink:
            process = subprocess.Popen(
                command,
                stdout=sink,
                stderr=subprocess.DEVNULL,
                start_new_session=True,  # its own process group: stopped as a whole below
            )
            try:
                process.wait(timeout=TIMEOUT)
            except subprocess.TimeoutExpired:
                pass
            finally:
                if process.poll() is None:
                    os.killpg(process.pid, signal.SIGKILL)
                    process.wait()
        if output.exists() and output.stat().st_size > 0 and marker in output.read_bytes():
            return
    pytest.fail(f"headless Chromium wrote no {output.name} in {ATTEMPTS} attempts")


def _screenshot(page: Path, png: Path, profile: Path) -> None:
    """Open ``page`` in headless Chromium and write its screenshot to ``png``."""
    arguments = [
        "--virtual-time-budget=4000",  # ms of page time: the 3 s animation plays to its end
        f"--screenshot={png}",
        page.as_uri(),
    ]
    _chromium(arguments, profile, png)


@pytest.fixture(scope="module")
def screenshot(tmp_path_factory) -> np.ndarray:
    folder = tmp_path_factory.mktemp("playback")
    system = case_system("S5")
    result = flexmm.simulate(system, name="S5 [reported_errors]")
    page = save_playback_html(system, result, folder / "s5.html")
    png = folder / "playback.png"
    _screenshot(page, png, folder / "chromium-profile")
    ARTIFACT.parent.mkdir(exist_ok=True)
    shutil.copyfile(png, ARTIFACT)
    shutil.copyfile(png, DOCS_COPY)
    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def _masks(image: np.ndarray) -> dict[str, np.ndarray]:
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return {
        # the actuators and the payload (URDF orange 0.95 0.55 0.1), shaded
        "orange": (r > 150) & (r - b > 100) & (g > 0.35 * r) & (g < 0.8 * r),
        # the links (URDF grey 0.6 0.6 0.65), shaded; darker than the light background,
        # more neutral than the blue-grey ground lines
        "grey": (r >= 60) & (r <= 185) & (abs(g - r) <= 8) & (b - r >= -5) & (b - r <= 22),
        # the vehicle (URDF blue 0.2 0.4 0.8)
        "blue": (b > r + 80) & (b > g + 50),
    }


def test_the_page_renders_a_scene(screenshot):
    assert screenshot.shape == (HEIGHT, WIDTH, 3)
    assert screenshot.std() > 20  # not a blank page
    # the background is a light gradient: most of the picture is bright, not all of it
    bright = screenshot.min(axis=2) > 190
    assert 0.3 < bright.mean() < 0.97


def test_the_robot_is_in_the_middle_of_the_view(screenshot):
    masks = _masks(screenshot)
    middle = (
        slice(int(0.15 * HEIGHT), int(0.9 * HEIGHT)),
        slice(int(0.1 * WIDTH), int(0.9 * WIDTH)),
    )
    assert masks["blue"][middle].sum() > 0.02 * WIDTH * HEIGHT  # the vehicle
    assert masks["grey"][middle].sum() > 800  # the links
    assert masks["orange"][middle].sum() > 30  # actuators / payload


def test_the_caption_shows_in_the_top_left(screenshot):
    corner = screenshot[: int(0.12 * HEIGHT), : int(0.6 * WIDTH)]
    dark = corner.max(axis=2) < 90  # black caption text on its white panel
    assert dark.sum() > 300


# -- a mesh robot: every moving object where Python puts it ------------------------------------

PROBE = Path(__file__).with_name("viz_page_probe.js")
#: Largest difference allowed between a placement in the page and flexmm's, in every entry
#: of the 4 x 4 matrix (m for the translation): three.js keeps the animation's keys in
#: float32 (about 1e-7 here); an object left behind is off by centimetres to metres.
PLACEMENT_TOLERANCE = 1e-5
#: ms of page time: the page loads, its 3 s animation plays to its end (in 0.3 s: the probe
#: plays it ten times faster), the probe reports.
PROBE_BUDGET = 8000
_VIEWER = re.compile(r"var viewer = new MeshCat\.Viewer\([^;]*\);")


def _probed_page(page: Path, out: Path, seek_times: list[float]) -> Path:
    """A copy of ``page`` with `PROBE` in it: its hook after the viewer is made, its report
    after the page's commands."""
    hook, report = PROBE.read_text().split("//! HOOK")[1].split("//! REPORT")
    report = report.replace("FLEXMM_SEEK_TIMES", json.dumps(seek_times))
    text = page.read_text()
    viewer = _VIEWER.search(text)
    assert viewer is not None, "the page makes no meshcat viewer"
    body = text.rindex("</body>")
    text = (
        text[: viewer.end()]
        + "\n"
        + hook
        + text[viewer.end() : body]
        + f"<script>{report}</script>"
        + text[body:]
    )
    out.write_text(text)
    return out


def _probe(system, folder: Path, name: str):
    """``system``'s playback, and what its page shows at the frames a third and two thirds
    through (mid-motion: pose A to pose B), read by the probe in headless Chromium."""
    playback = flexmm.viz.Playback(system, flexmm.simulate(system, name=name))
    page = playback.save_html(folder / f"{name}.html")
    times = playback.frame_times() - playback.frame_times()[0]
    frames = [len(times) // 3, (2 * len(times)) // 3]
    probed = _probed_page(page, folder / f"{name}-probed.html", [float(times[k]) for k in frames])
    dom = folder / f"{name}-dom.html"
    arguments = [f"--virtual-time-budget={PROBE_BUDGET}", "--dump-dom", probed.as_uri()]
    marker = '<pre id="flexmm-probe">{'
    _chromium(arguments, folder / "chromium-profile", dom, stdout=True, marker=marker.encode())
    found = re.search(r'<pre id="flexmm-probe">(\{.*?)</pre>', dom.read_text(), re.DOTALL)
    assert found is not None
    return playback, frames, json.loads(html.unescape(found.group(1)))


@pytest.fixture(scope="module")
def ur5_page(tmp_path_factory):
    """The UR5 playback and what its page shows (the probe's report)."""
    spec = flexmm.load_spec(flexmm.paper_spec_path().parent / "ur5_on_vehicle.toml")
    system = flexmm.build_system(spec, flexmm.SystemOptions(locked=False, flexible=True))
    return _probe(system, tmp_path_factory.mktemp("ur5-playback"), "UR5")


def _python_placements(playback, frame: int) -> dict[str, np.ndarray]:
    """World placement flexmm computed for every drawn object that moves, at ``frame``: the
    scene's shift (the working volume's centre to the origin, `Playback.bounds`), the
    moving path's placement (the object's own, or its link's), the object's own transform.
    Keyed as the page's scene tree (``/meshcat/<path>/<object>``)."""
    moving = playback.animated_transforms()
    shift = np.eye(4)
    shift[:3, 3] = -playback.bounds()[0]
    placements = {}
    for path, item in playback.scene_objects().items():
        node = path if path in moving else path.rpartition("/")[0]
        if node in moving:
            placements[f"/meshcat/{path}/<object>"] = shift @ moving[node][frame] @ item.transform
    return placements


def _assert_placed_as_in_python(page: dict, python: dict[str, np.ndarray], what: str) -> None:
    drawn = {path: np.array(matrix).reshape(4, 4).T for path, matrix in page.items()}
    missing = sorted(set(python) - set(drawn))
    assert not missing, f"{what}: not drawn in the page: {missing}"
    errors = {path: float(np.abs(drawn[path] - python[path]).max()) for path in python}
    wrong = {path: error for path, error in errors.items() if error > PLACEMENT_TOLERANCE}
    assert not wrong, f"{what}: placed away from flexmm's placement (largest |difference|): {wrong}"


def test_every_moving_object_is_animated_in_the_page(ur5_page):
    playback, _, report = ur5_page
    moving = {f"/meshcat/{path}" for path in playback.animated_transforms()}
    # one animation per moving path of the scene, none missing, none twice
    assert len(report["targets"]) == len(moving) == 34  # 6 links, 7 ghost links, 21 segments
    assert set(report["targets"]) == moving
    # every object drawn on a moving path is in the page: 34 meshes and tube segments
    drawn = _python_placements(playback, 0)
    assert len(drawn) == 34
    assert set(drawn) <= set(report["after_autoplay"])


def test_the_scene_is_in_place_before_its_animation_starts(ur5_page):
    # the animation is the last command the page applies: it starts (its clock, the first
    # frame drawn) with every object drawn, and no command places an object after it
    log = report = ur5_page[2]["log"]
    animations = [i for i, (kind, _, _) in enumerate(log) if kind == "set_animation"]
    assert animations == [len(log) - 1], [kind for kind, _, _ in report]
    assert not any(loaded for _, path, loaded in log if path.startswith("/meshcat/flexmm"))


def test_the_autoplay_leaves_every_object_at_the_last_frame(ur5_page):
    playback, _, report = ur5_page
    last = len(playback.frame_times()) - 1
    python = _python_placements(playback, last)
    _assert_placed_as_in_python(report["after_autoplay"], python, "after the autoplay")
    # a browser given the scene while (or after) the animation plays, as meshcat's server
    # does for one that connects to `Playback.show`'s visualizer: nothing moves back
    _assert_placed_as_in_python(report["after_replay"], python, "after a late replay")


def test_every_moving_object_follows_the_animation(ur5_page):
    playback, frames, report = ur5_page
    for frame, page in zip(frames, report["seek"], strict=True):
        python = _python_placements(playback, frame)
        # not a vacuous check: nearly every object has moved since the first frame (the
        # ghost's base stays, at the vehicle's initial pose)
        first = _python_placements(playback, 0)
        moved = [path for path in python if np.abs(python[path] - first[path]).max() > 1e-3]
        assert len(moved) >= 30
        _assert_placed_as_in_python(page, python, f"at frame {frame}")


def test_every_ghost_part_sits_centred_on_its_commanded_link(ur5_page):
    # each ghost mesh, drawn `GHOST_SCALE` times its size, is centred where the commanded
    # link's full-size mesh is centred: the page's own geometry (a decimated mesh's
    # vertices, or a mesh file as three.js reads it) has the centre flexmm scales it about
    playback, frames, report = ur5_page
    shift = np.eye(4)
    shift[:3, 3] = -playback.bounds()[0]
    index = playback.motion.frames.index
    checked = 0
    for name in playback.ghost_links():
        for shape in playback.visuals[name]:
            path = f"/meshcat/flexmm/ghost/{name}/{shape.name}/<object>"
            centre = np.array(report["centres"][path])
            np.testing.assert_allclose(centre, flexmm.viz._mesh_centre(shape.mesh_file), atol=1e-6)
            full_size = shape.origin @ np.diag([*shape.size, 1.0])
            for frame, page in zip(frames, report["seek"], strict=True):
                drawn = np.array(page[path]).reshape(4, 4).T @ np.append(centre, 1.0)
                commanded = playback.motion.commanded[frame, index(name)]
                expected = shift @ commanded @ full_size @ np.append(centre, 1.0)
                error = float(np.abs(drawn - expected).max())
                assert error < PLACEMENT_TOLERANCE, f"{path} at frame {frame}: {error:.3g} m off"
            checked += 1
    assert checked == 7  # the UR5's seven meshes


@pytest.fixture(scope="module")
def panda_page(tmp_path_factory):
    """A robot from `flexmm init` (the Panda: its fingers held, a link flexible, its
    meshes from example-robot-data) on the vehicle, and what its page shows."""
    folder = tmp_path_factory.mktemp("panda-playback")
    draft = flexmm.init_sidecar("panda", out=folder / "panda.toml", flexible="all")
    (folder / "panda.toml").write_text(draft.text)
    spec = flexmm.load_spec(folder / "panda.toml")
    system = flexmm.build_system(spec, flexmm.SystemOptions(locked=False, flexible=True))
    return _probe(system, folder, "panda")


def test_an_init_robot_with_held_fingers_plays_as_python_places_it(panda_page):
    playback, frames, report = panda_page
    moving = {f"/meshcat/{path}" for path in playback.animated_transforms()}
    assert set(report["targets"]) == moving
    drawn = _python_placements(playback, 0)
    names = " ".join(drawn)
    assert "finger" in names  # the held fingers are drawn, and move with the hand
    for frame, page in zip(frames, report["seek"], strict=True):
        _assert_placed_as_in_python(page, _python_placements(playback, frame), f"frame {frame}")
    last = len(playback.frame_times()) - 1
    _assert_placed_as_in_python(
        report["after_autoplay"], _python_placements(playback, last), "after the autoplay"
    )
