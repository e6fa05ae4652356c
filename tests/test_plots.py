"""Tests of flexmm.plots on small synthetic results."""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

import flexmm.plots
from flexmm.errors import FlexmmError
from flexmm.plots import (
    PlotError,
    plot_joint_angles,
    plot_joint_torques,
    plot_tip_error,
    plot_vehicle_motion,
    save_figure,
)
from flexmm.results import SimulationResult

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
JOINTS = ("base", "shoulder", "elbow", "wrist")


def make_result(
    seed: int = 0, n: int = 30, joint_names: tuple[str, ...] = JOINTS
) -> SimulationResult:
    rng = np.random.default_rng(seed)
    nj = len(joint_names)
    t = np.linspace(0.0, 3.0, n)
    q_cmd = 0.5 * np.sin(np.outer(t, np.arange(1, nj + 1)))
    tip_position_cmd = np.column_stack([np.cos(t), np.sin(t), np.full(n, 0.8)])
    tip_position = tip_position_cmd + 1e-3 * rng.standard_normal((n, 3))
    tip_position[0] = tip_position_cmd[0]  # zero error at t = 0, as in a real run
    return SimulationResult(
        t=t,
        q_cmd=q_cmd,
        q=q_cmd + 1e-2 * rng.standard_normal((n, nj)),
        tip_position=tip_position,
        tip_position_cmd=tip_position_cmd,
        tip_error=np.linalg.norm(tip_position - tip_position_cmd, axis=1),
        joint_torque=20.0 * rng.standard_normal((n, nj)),
        vehicle_pose=1e-3 * rng.standard_normal((n, 6)),
        joint_names=joint_names,
    )


@pytest.fixture
def cases() -> dict[str, SimulationResult]:
    return {"rigid": make_result(0), "flexible": make_result(1), "suspension": make_result(2)}


def legend_texts(ax) -> list[str]:
    return [text.get_text() for text in ax.get_legend().get_texts()]


# -- tip error ----------------------------------------------------------------------------------


def test_a_figure_shows_itself_in_a_notebook_as_a_png(cases):
    """Jupyter displays an object through its ``_repr_png_``: the figure is drawn, not its
    ``<Figure size ...>`` text."""
    from PIL import Image

    png = plot_tip_error(cases)._repr_png_()
    assert png.startswith(b"\x89PNG")
    import io

    image = Image.open(io.BytesIO(png))
    assert image.size == (640, 360)  # 6.4 x 3.6 in at 100 dpi
    pixels = np.asarray(image.convert("L"))
    assert (pixels < 128).mean() > 0.005  # lines and labels drawn


def test_tip_error_one_line_per_case(cases):
    fig = plot_tip_error(cases)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    assert len(ax.get_lines()) == 3
    assert legend_texts(ax) == list(cases)
    assert "[s]" in ax.get_xlabel()
    assert "[mm]" in ax.get_ylabel()
    np.testing.assert_allclose(ax.get_lines()[1].get_ydata(), cases["flexible"].tip_error * 1e3)


@pytest.mark.parametrize(("unit", "label", "factor"), [("m", "[m]", 1.0), ("um", "[µm]", 1e6)])
def test_tip_error_units(cases, unit, label, factor):
    ax = plot_tip_error(cases, unit=unit).axes[0]
    assert label in ax.get_ylabel()
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), cases["rigid"].tip_error * factor)


def test_tip_error_log_scale(cases):
    ax = plot_tip_error(cases, log=True).axes[0]
    assert ax.get_yscale() == "log"


def test_tip_error_draws_into_given_axes(cases):
    fig = Figure()
    ax = fig.add_subplot()
    assert plot_tip_error(cases, ax=ax) is fig
    assert len(ax.get_lines()) == 3


def test_tip_error_in_a_subfigure_returns_root_figure(cases):
    fig = Figure()
    ax = fig.subfigures(1, 2)[1].add_subplot()
    assert plot_tip_error(cases, ax=ax) is fig


@pytest.mark.parametrize("bad", [{}, "not a mapping", {"x": 3}])
def test_tip_error_rejects_bad_input(bad):
    with pytest.raises(PlotError):
        plot_tip_error(bad)


def test_tip_error_rejects_a_bare_result():
    with pytest.raises(PlotError, match="single result"):
        plot_tip_error(make_result())


def test_tip_error_rejects_unknown_unit(cases):
    with pytest.raises(PlotError, match="unit"):
        plot_tip_error(cases, unit="inch")


def test_plot_errors_are_flexmm_errors():
    with pytest.raises(FlexmmError):
        plot_tip_error({})


# -- joint torques ------------------------------------------------------------------------------


def test_joint_torques_one_subplot_per_joint(cases):
    fig = plot_joint_torques(cases)
    assert len(fig.axes) == len(JOINTS)
    assert [ax.get_title() for ax in fig.axes] == list(JOINTS)
    for i, ax in enumerate(fig.axes):
        assert len(ax.get_lines()) == len(cases)
        assert "[N·m]" in ax.get_ylabel()
        np.testing.assert_array_equal(
            ax.get_lines()[2].get_ydata(), cases["suspension"].joint_torque[:, i]
        )
    assert legend_texts(fig.axes[0]) == list(cases)


def test_joint_grid_labels_time_on_the_bottom_of_each_column(cases):
    # 4 joints on a 3-column grid: only 'base' has a subplot ('wrist') below it.
    axes = plot_joint_torques(cases).axes
    assert [("[s]" in ax.get_xlabel()) for ax in axes] == [False, True, True, True]


def test_joint_torques_single_joint():
    fig = plot_joint_torques({"only": make_result(joint_names=("j1",))})
    assert len(fig.axes) == 1
    assert "[s]" in fig.axes[0].get_xlabel()


def test_joint_torques_need_matching_joints(cases):
    cases["other_arm"] = make_result(joint_names=("a", "b"))
    with pytest.raises(PlotError, match="different joints"):
        plot_joint_torques(cases)


def test_joint_torques_into_given_figure(cases):
    fig = Figure()
    assert plot_joint_torques(cases, fig=fig) is fig
    assert len(fig.axes) == len(JOINTS)


def test_non_empty_figure_is_rejected(cases):
    fig = Figure()
    fig.add_subplot()
    with pytest.raises(PlotError, match="empty"):
        plot_joint_torques(cases, fig=fig)


# -- vehicle motion -----------------------------------------------------------------------------


def test_vehicle_motion_translations_in_mm_rotations_in_degrees():
    result = make_result()
    fig = plot_vehicle_motion(result)
    translation_ax, rotation_ax = fig.axes
    assert len(translation_ax.get_lines()) == 3
    assert len(rotation_ax.get_lines()) == 3
    assert "[mm]" in translation_ax.get_ylabel()
    assert "[deg]" in rotation_ax.get_ylabel()
    assert "[s]" in rotation_ax.get_xlabel()
    assert translation_ax.get_title().startswith("(a)")
    assert rotation_ax.get_title().startswith("(b)")
    assert legend_texts(translation_ax) == ["x", "y", "z"]
    assert legend_texts(rotation_ax) == ["X", "Y", "Z"]
    np.testing.assert_allclose(
        translation_ax.get_lines()[2].get_ydata(), result.vehicle_pose[:, 2] * 1e3
    )
    np.testing.assert_allclose(
        rotation_ax.get_lines()[1].get_ydata(), np.degrees(result.vehicle_pose[:, 4])
    )


# -- joint angles -------------------------------------------------------------------------------


def test_joint_angles_commanded_vs_actual_in_degrees():
    result = make_result()
    fig = plot_joint_angles(result)
    assert len(fig.axes) == len(JOINTS)
    for i, ax in enumerate(fig.axes):
        actual, commanded = ax.get_lines()
        assert ax.get_title() == JOINTS[i]
        assert "[deg]" in ax.get_ylabel()
        assert commanded.get_linestyle() == "--"
        assert actual.get_color() == commanded.get_color()
        np.testing.assert_allclose(actual.get_ydata(), np.degrees(result.q[:, i]))
        np.testing.assert_allclose(commanded.get_ydata(), np.degrees(result.q_cmd[:, i]))
    assert legend_texts(fig.axes[0]) == ["actual", "commanded"]


# -- saving -------------------------------------------------------------------------------------


def test_save_figure_writes_png_atomically(tmp_path, cases):
    fig = plot_tip_error(cases)
    path = save_figure(fig, tmp_path / "figures" / "tip_error.png")
    assert path == tmp_path / "figures" / "tip_error.png"
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    assert len(data) > 1000
    # IHDR holds the pixel size: figure inches x 120 dpi.
    width, height = struct.unpack(">II", data[16:24])
    fig_width, fig_height = fig.get_size_inches()
    assert (width, height) == (round(fig_width * 120), round(fig_height * 120))
    assert [p.name for p in path.parent.iterdir()] == ["tip_error.png"]


def test_save_figure_overwrites(tmp_path, cases):
    path = tmp_path / "fig.png"
    save_figure(plot_tip_error(cases), path)
    save_figure(plot_vehicle_motion(cases["rigid"]), path, dpi=50)
    assert path.read_bytes().startswith(PNG_SIGNATURE)
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]


def test_save_figure_failure_leaves_no_temp_file(tmp_path, cases, monkeypatch):
    fig = plot_tip_error(cases)

    def broken_savefig(*args, **kwargs):
        raise RuntimeError("renderer crashed")

    monkeypatch.setattr(fig, "savefig", broken_savefig)
    with pytest.raises(RuntimeError, match="renderer crashed"):
        save_figure(fig, tmp_path / "fig.png")
    assert list(tmp_path.iterdir()) == []


def test_save_figure_needs_png_suffix(tmp_path, cases):
    with pytest.raises(PlotError, match=r"\.png"):
        save_figure(plot_tip_error(cases), tmp_path / "fig.pdf")


def test_plots_never_import_pyplot():
    # pyplot owns global state (backend, current figure); the module must work without it.
    code = "import sys, flexmm.plots; sys.exit('matplotlib.pyplot' in sys.modules)"
    package_root = Path(flexmm.plots.__file__).parents[1]
    run = subprocess.run([sys.executable, "-c", code], cwd=package_root, check=False)
    assert run.returncode == 0


def test_figures_are_titled_with_the_case_and_the_robot(tmp_path):
    """Run figures name what they show: the case (its label) and the robot."""
    import flexmm
    from flexmm.plots import describe, plot_joint_torques, plot_vehicle_motion
    from flexmm.studies.cases import case_system

    s5 = flexmm.simulate(case_system("S5R"), name="S5R")
    assert describe({"S5R": s5}) == "S5R — paper_arm"
    fig = plot_tip_error({"S5R": s5})
    assert fig.axes[0].get_title() == "Tip error: S5R — paper_arm"
    assert plot_joint_torques({"S5R": s5})._suptitle.get_text() == "Joint torques: S5R — paper_arm"
    assert "S5R — paper_arm" in plot_vehicle_motion(s5)._suptitle.get_text()
    assert fig.axes[0].get_legend()._loc == 0  # "best": the corner the curves leave free
