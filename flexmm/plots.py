"""Figures of simulation results in the style of the paper's figures.

Only matplotlib's object-oriented API is used (``matplotlib.figure.Figure``, never pyplot), so
the functions work headless, in scripts and in Jupyter without touching the global backend. In
a notebook, a returned figure displays itself as a PNG when it is the cell's last value
(`NotebookFigure`: a Figure that pyplot does not manage has no display of its own).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from flexmm.errors import FlexmmError
from flexmm.io import write_file_atomically
from flexmm.results import SimulationResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = [
    "TIP_ERROR_UNITS",
    "NotebookFigure",
    "PlotError",
    "describe",
    "plot_joint_angles",
    "plot_joint_torques",
    "plot_tip_error",
    "plot_vehicle_motion",
    "save_figure",
]

#: Units accepted by :func:`plot_tip_error`: name -> (factor from metres, axis label).
TIP_ERROR_UNITS: Mapping[str, tuple[float, str]] = {
    "m": (1.0, "m"),
    "mm": (1e3, "mm"),
    "um": (1e6, "µm"),
    "µm": (1e6, "µm"),
}

_TIME_LABEL = "Time [s]"
_MAX_GRID_COLUMNS = 3
_PANEL_SIZE = (4.0, 2.6)  # inches per subplot of a joint grid


class NotebookFigure(Figure):
    """A matplotlib Figure that Jupyter shows as a PNG image (``_repr_png_``), without
    pyplot or an inline backend."""

    def _repr_png_(self) -> bytes:
        import io

        buffer = io.BytesIO()
        self.savefig(buffer, format="png", dpi=100)
        return buffer.getvalue()


class PlotError(FlexmmError, ValueError):
    """The results handed to a plot function cannot be drawn as asked."""


def plot_tip_error(
    results: Mapping[str, SimulationResult],
    *,
    unit: str = "mm",
    log: bool = False,
    ax: Axes | None = None,
    title: str | None = None,
) -> Figure:
    """Tip error vs time, one line per labelled result (e.g. rigid / flexible / suspension).

    Args:
        results: label -> result; labels become the legend.
        unit: ``"m"``, ``"mm"`` or ``"um"`` (µm) for the error axis.
        log: logarithmic error axis; zero errors (e.g. at t = 0) leave a gap.
        ax: axes to draw into; a new figure is made if omitted.
        title: the axes' title (default, on a new figure: the cases and the robot, from the
            results' metadata).
    """
    _check_results(results)
    if unit not in TIP_ERROR_UNITS:
        raise PlotError(
            f"plot_tip_error: unit must be one of {list(TIP_ERROR_UNITS)}, got {unit!r}"
        )
    factor, unit_label = TIP_ERROR_UNITS[unit]
    if ax is None:
        ax = NotebookFigure(figsize=(6.4, 3.6), layout="constrained").add_subplot()
        title = f"Tip error: {describe(results)}" if title is None else title
    if title:
        ax.set_title(title)
    for label, result in results.items():
        ax.plot(result.t, result.tip_error * factor, label=str(label))
    if log:
        ax.set_yscale("log", nonpositive="mask")
    ax.set_xlabel(_TIME_LABEL)
    ax.set_ylabel(f"Tip error [{unit_label}]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best")  # the corner the curves leave most free
    return _root_figure(ax)


def plot_joint_torques(
    results: Mapping[str, SimulationResult], *, fig: Figure | None = None
) -> Figure:
    """Actuator torque vs time, one subplot per joint, one line per labelled result.

    All results must have the same ``joint_names``; they title the subplots; the figure's
    title names the cases and the robot.
    """
    _check_results(results)
    joint_names = _common_joint_names(results)
    axes = _joint_grid(fig, joint_names)
    for i, ax in enumerate(axes):
        for label, result in results.items():
            ax.plot(result.t, result.joint_torque[:, i], label=str(label))
        ax.set_ylabel("Torque [N·m]")
    axes[0].legend(loc="best")  # the corner the curves leave most free
    root = _root_figure(axes[0])
    root.suptitle(f"Joint torques: {describe(results)}")
    return root


def plot_vehicle_motion(result: SimulationResult, *, fig: Figure | None = None) -> Figure:
    """Vehicle motion on its suspension: (a) translations x, y, z in mm, (b) rotations in deg."""
    fig = _empty_figure(fig, figsize=(6.4, 5.2))
    translation_ax = fig.add_subplot(2, 1, 1)
    rotation_ax = fig.add_subplot(2, 1, 2, sharex=translation_ax)
    for i, axis in enumerate("xyz"):
        translation_ax.plot(result.t, result.vehicle_pose[:, i] * 1e3, label=axis)
        rotation_ax.plot(result.t, np.degrees(result.vehicle_pose[:, 3 + i]), label=axis.upper())
    translation_ax.set_title("(a) Vehicle translation")
    translation_ax.set_ylabel("Translation [mm]")
    translation_ax.tick_params(labelbottom=False)
    rotation_ax.set_title("(b) Vehicle rotation")
    rotation_ax.set_ylabel("Rotation [deg]")
    rotation_ax.set_xlabel(_TIME_LABEL)
    for ax in (translation_ax, rotation_ax):
        ax.grid(True, alpha=0.3)
        ax.legend(title="about" if ax is rotation_ax else None, loc="best")
    fig.suptitle(f"Vehicle motion: {describe({'': result})}")
    return fig


def plot_joint_angles(result: SimulationResult, *, fig: Figure | None = None) -> Figure:
    """Commanded (dashed) vs actual (solid) joint angles in degrees, one subplot per joint."""
    axes = _joint_grid(fig, result.joint_names)
    for i, ax in enumerate(axes):
        (actual,) = ax.plot(result.t, np.degrees(result.q[:, i]), label="actual")
        # Same colour for both lines of a joint: only the line style separates them.
        ax.plot(
            result.t,
            np.degrees(result.q_cmd[:, i]),
            linestyle="--",
            color=actual.get_color(),
            label="commanded",
        )
        ax.set_ylabel("Angle [deg]")
    axes[0].legend(loc="best")
    root = _root_figure(axes[0])
    root.suptitle(f"Joint angles: {describe({'': result})}")
    return root


def describe(results: Mapping[str, SimulationResult]) -> str:
    """ "S4, S5 — paper_arm": the results' cases (their labels, or the metadata's case) and
    the robot (the mounted arm's name, else the URDF's file name), for a figure's title."""
    cases, robots = [], []
    for label, result in results.items():
        meta = result.metadata
        case = str(label) or str(meta.get("case", "run"))
        if case not in cases:
            cases.append(case)
        model = meta.get("spec", {}).get("model", {}) if hasattr(meta, "get") else {}
        robot = model.get("arm") or Path(str(model.get("urdf", ""))).stem
        if robot and robot not in robots:
            robots.append(robot)
    text = ", ".join(cases)
    return f"{text} — {', '.join(robots)}" if robots else text


def save_figure(fig: Figure, path: str | os.PathLike[str], *, dpi: int = 120) -> Path:
    """Write ``fig`` as a PNG at ``path`` (folders created), atomically; returns the path.

    The image is rendered to a temporary file in the same folder and then renamed, so a reader
    never sees a half-written PNG.
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise PlotError(f"save_figure writes PNG images; expected a .png path, got {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_file_atomically(path, lambda stream: fig.savefig(stream, format="png", dpi=dpi))


# -- helpers ------------------------------------------------------------------------------------


def _check_results(results: object) -> None:
    if isinstance(results, SimulationResult):
        raise PlotError("expected a mapping {label: SimulationResult}, got a single result")
    if not isinstance(results, Mapping) or not results:
        raise PlotError("expected a non-empty mapping {label: SimulationResult}")
    for label, result in results.items():
        if not isinstance(result, SimulationResult):
            raise PlotError(f"result {label!r}: expected a SimulationResult, got {type(result)}")


def _common_joint_names(results: Mapping[str, SimulationResult]) -> tuple[str, ...]:
    labels = list(results)
    joint_names = results[labels[0]].joint_names
    for label in labels[1:]:
        if results[label].joint_names != joint_names:
            raise PlotError(
                f"results {labels[0]!r} and {label!r} have different joints: "
                f"{joint_names} vs {results[label].joint_names}"
            )
    return joint_names


def _empty_figure(fig: Figure | None, figsize: tuple[float, float]) -> Figure:
    if fig is None:
        return NotebookFigure(figsize=figsize, layout="constrained")
    if fig.axes:
        raise PlotError("fig must be empty; the plot lays out its own subplots")
    return fig


def _joint_grid(fig: Figure | None, joint_names: tuple[str, ...]) -> list[Axes]:
    """One titled subplot per joint on a shared time axis, at most three columns wide."""
    columns = min(_MAX_GRID_COLUMNS, len(joint_names))
    rows = math.ceil(len(joint_names) / columns)
    width, height = _PANEL_SIZE
    fig = _empty_figure(fig, figsize=(width * columns, height * rows))
    axes: list[Axes] = []
    for i, name in enumerate(joint_names):
        ax = fig.add_subplot(rows, columns, i + 1, sharex=axes[0] if axes else None)
        ax.set_title(name)
        ax.grid(True, alpha=0.3)
        # Time is labelled only where no subplot sits below (the last row may be partial).
        if i + columns >= len(joint_names):
            ax.set_xlabel(_TIME_LABEL)
        else:
            ax.tick_params(labelbottom=False)
        axes.append(ax)
    return axes


def _root_figure(ax: Axes) -> Figure:
    # Axes inside a SubFigure report the SubFigure; callers want the Figure that saves.
    figure = ax.figure
    while not isinstance(figure, Figure):
        figure = figure.figure
    return figure
