"""The exported playback page renders in a real browser: headless Chromium (software
WebGL) opens the HTML file of an S5 run, and its screenshot shows the robot.

The screenshot is kept as a test artefact, ``test-artifacts/playback.png`` under the
repository root, and copied to ``docs/playback.png`` (the README's picture).
"""

from __future__ import annotations

import os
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


def _screenshot(page: Path, png: Path, profile: Path) -> None:
    """Open ``page`` in headless Chromium and write its screenshot to ``png``."""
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
        "--virtual-time-budget=4000",  # ms of page time: the 3 s animation plays to its end
        f"--screenshot={png}",
        page.as_uri(),
    ]
    for _ in range(ATTEMPTS):
        png.unlink(missing_ok=True)
        process = subprocess.Popen(
            command,
            stdout=subprocess.DEVNULL,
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
        if png.exists() and png.stat().st_size > 0:
            return
    pytest.fail(f"headless Chromium wrote no screenshot of {page} in {ATTEMPTS} attempts")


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
