"""The control study's report: its table, figures and Markdown section (no computation).

`control_table` and `control_report` turn a `ControlStudy` into Markdown lines;
`control_figure` and `lift_off_figure` draw its runs (matplotlib, imported when drawing).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from flexmm.studies.control import ControlStudy, LiftOffComparison, StabilityLimit
from flexmm.studies.control_variants import (
    END_POINT_SENSOR,
    TIP_STIFFNESS,
)

__all__ = ["control_figure", "control_report", "control_table", "lift_off_figure", "lift_off_lines"]


def control_table(study: ControlStudy) -> list[str]:
    """The rows as Markdown lines."""
    names = study.rows[0].actuators.joints
    lines = [
        "| controller | max tip error [mm] | peak torques [N·m] | over limit | "
        "Re λ max, path / at rest [1/s] | gain margin | growth bound | out of range [s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in study.rows:
        over = ", ".join(r.actuators.exceeded) or "none"
        lines.append(
            f"| {r.name} | {1e3 * r.max_tip_error:.2f} | "
            + " / ".join(f"{p:.0f}" for p in r.actuators.peak)
            + f" | {over} | {r.path_max_real:+.2f} / {r.rest_max_real:+.2f} | "
            + _margin_text(r.gain_margin)
            + f" | {r.growth_bound:.3g} | "
            + ("—" if r.out_of_range is None else f"{r.out_of_range:.2f}")
            + " |"
        )
    limits = study.rows[0].actuators
    lines += [
        "",
        "Actuator limits ("
        + limits.source
        + "): "
        + ", ".join(f"{j} {v:g} N·m" for j, v in zip(names, limits.limit, strict=True))
        + ".",
    ]
    for lim in study.limits:
        scale = 1e3 if lim.unit == "s" else 1.0
        unit = "ms" if lim.unit == "s" else lim.unit
        runs = "; ".join(
            f"× {f:g}: predicted {p:+.3f}/s, simulated {s:+.3f}/s"
            for f, p, s in zip(lim.factors, lim.predicted, lim.simulated, strict=True)
        )
        lines.append("")
        lines.append(
            f"End-point loop, critical {lim.parameter}: {scale * lim.critical:.4g} {unit} "
            f"(linearised, at rest at pose B); {runs}."
        )
    return lines


def _margin_text(margin: float | None) -> str:
    if margin is None:
        return "—"
    return "> 64" if math.isinf(margin) else f"{margin:.3g}"


def control_figure(study: ControlStudy, out: Path) -> Path:
    """Tip error vs time of S5: the paper's PD against the compensated controllers."""
    from flexmm.plots import plot_tip_error, save_figure

    shown = [n for n in study.names if n in _FIGURE_ROWS] or list(study.names)
    fig = plot_tip_error({n: study.results[n] for n in shown}, log=True)
    ax = fig.axes[0]
    ax.set_title(f"S5 [{study.calibration}]: uncompensated vs compensated")
    fig.set_size_inches(10.0, 4.0)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
    return save_figure(fig, Path(out) / f"control_S5_{study.calibration}.png")


def lift_off_figure(lift: LiftOffComparison, out: Path) -> Path:
    """S5L: tip error, and each corner's vertical ground force, nonlinear (solid) vs linear
    springs (dashed)."""
    from matplotlib.figure import Figure

    from flexmm.plots import save_figure

    fig = Figure(figsize=(11, 3.8), layout="constrained")
    tip_ax, force_ax = fig.subplots(1, 2)
    for run, style, label in ((lift.nonlinear, "-", "lift-off"), (lift.linear, "--", "linear")):
        tip_ax.plot(run.t, 1e3 * run.tip_error, style, label=label)
    tip_ax.set_ylabel("Tip error [mm]")
    normal = lift.nonlinear.extra["corner_normal_force"]
    linear = lift.linear_normal_force
    for c, name in enumerate(lift.corner_names):
        (line,) = force_ax.plot(lift.nonlinear.t, normal[:, c], "-", label=name)
        force_ax.plot(lift.linear.t, linear[:, c], "--", color=line.get_color())
    force_ax.axhline(0.0, color="k", linewidth=0.8)
    force_ax.set_ylabel("Ground force [N] (dashed: linear springs)")
    for ax in (tip_ax, force_ax):
        ax.set_xlabel("Time [s]")
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.suptitle("S5L: a wheel lifts")
    return save_figure(fig, Path(out) / "lift_off_S5L.png")


_FIGURE_ROWS = (
    "PD",
    "corrected command",
    "vehicle feedback",
    "corrected + vehicle feedback",
    "end-point, sensor",
    "corrected + vehicle + end-point, sensor",
)


def control_report(study: ControlStudy, figure: Path) -> list[str]:
    """The reproduction report's section on the controllers (Markdown lines)."""
    rows = {r.name: r for r in study.rows}

    def mm(name: str) -> str:
        return f"{1e3 * rows[name].max_tip_error:.3g} mm" if name in rows else "—"

    pd = rows.get("PD")
    best = study.best
    factor = pd.max_tip_error / best.max_tip_error if pd is not None else math.nan
    delay = next((lim for lim in study.limits if lim.parameter == "delay"), None)
    stiffness = next((lim for lim in study.limits if lim.parameter == "tip stiffness"), None)
    lines = [
        f"## Beyond the paper: controlling S5 [{study.calibration}]",
        "",
        "The paper stops at the vehicle's rocking, which end-point sensing might correct "
        '"provided that the errors are not excessive and that stability problems are '
        "avoided\". Regenerated with `flexmm paper --extended` (or this report). The sensors' "
        "parameters are chosen (`flexmm/studies/control_variants.py` says why); torques are "
        "checked against the actuators' limits (`control.effort_limits` in the sidecar); "
        "stability "
        "is the largest real part of the frozen-time closed-loop eigenvalues along the "
        "motion and at rest at pose B (exact there), and the growth a disturbance could "
        "have while the frozen-time loop is unstable, exp(∫ max(0, Re λ) dt).",
        "",
        *control_table(study),
        "",
        f"* **Best** (stable at rest): *{best.name}*, {1e3 * best.max_tip_error:.3g} mm, "
        f"{factor:.0f}× below the paper's PD ({mm('PD')}), peak torques "
        + " / ".join(f"{p:.0f}" for p in best.actuators.peak)
        + " N·m"
        + (
            f" — over the limit on {', '.join(best.actuators.exceeded)}."
            if best.actuators.exceeded
            else ", within the actuators' limits."
        )
        + (
            f" Its gain margin is {_margin_text(best.gain_margin)}: the feedback cancels "
            "the rocking, so its gain must be ≈ 1, and over-cancelling feeds the arm's "
            "reaction back into the rocking; the IMU's low-pass raises the margin to "
            f"{_margin_text(rows['corrected + vehicle feedback, IMU'].gain_margin)} for "
            f"{mm('corrected + vehicle feedback, IMU')}, the design to build."
            if "corrected + vehicle feedback, IMU" in rows and best.gain_margin is not None
            else ""
        ),
        f"* **Corrected command** ({mm('corrected command')}): most of S5's error is the "
        "quasi-static tilt of the vehicle as the arm's centre of mass moves and the links' "
        "sag, both predictable; what is left is the vehicle's dynamic rocking (its 1.5 Hz "
        "bounce and pitch), which only feedback removes.",
        f"* **Vehicle feedback alone** ({mm('vehicle feedback')}) corrects only the rocking "
        "beyond the quasi-static path, a small part of the uncorrected error; with the "
        f"corrected command it takes S5 to {mm('corrected + vehicle feedback')}. The "
        f"IMU's 20 Hz, 10 ms and noise cost little ({mm('corrected + vehicle feedback, IMU')})"
        " but the noise raises the torques.",
        "* **The straight arm is singular**: the inverse kinematics' gains grow as 1/(2λ) "
        "there. With λ² = 1e-3 m² the error is smaller "
        f"({mm('corrected + vehicle feedback, λ² = 1e-3')}) but the loop is unstable at "
        "rest at pose B (Re λ > 0 in the table): it would drift away if held. 5e-3 m² keeps "
        "it stable everywhere.",
    ]
    if stiffness is not None and delay is not None:
        lines.append(
            f"* **End-point feedback** ({mm('end-point')} with an ideal sensor) is held back "
            "by stability, the paper's caveat made a number: the tip spring acts on the arm "
            "through the flexible links and the suspension (non-collocated), so it turns "
            f"unstable beyond {stiffness.critical:.3g} N/m; at "
            f"{TIP_STIFFNESS:.0e} N/m a delay beyond {1e3 * delay.critical:.3g} ms destabilises "
            "it. Both limits are predicted by the linearised closed loop and confirmed by "
            "simulation on both sides (the simulated growth rate of the least stable mode "
            f"equals Re λ to {100 * _worst_agreement(study.limits):.2g} %)."
        )
    if "end-point, sensor" in rows and "end-point" in rows:
        limited = rows["end-point, sensor"]
        assert END_POINT_SENSOR.range is not None  # a sensor with a finite range
        lines.append(
            f"* **The end-point sensor's range** ({1e3 * END_POINT_SENSOR.range:g} mm): with "
            f"an ideal sensor the loop leaves {mm('end-point')}, beyond the range, so the real "
            f"sensor reports its edge for {limited.out_of_range:.2f} s and corrects less "
            f"({mm('end-point, sensor')}); on the corrected command the target leaves the "
            f"range only briefly ({mm('corrected + end-point, sensor')})."
        )
    if "corrected + vehicle + end-point, sensor" in rows:
        row = rows["corrected + vehicle + end-point, sensor"]
        if row.rest_max_real > 0:
            saturation = (
                ", and the actuators saturate (" + ", ".join(row.actuators.exceeded) + ")"
                if row.actuators.exceeded
                else (
                    "; a smaller error than the best stable loop's, but the loop is "
                    f"unstable at rest (frozen-time growth bound {row.growth_bound:.3g}×): "
                    "held at B it would drift away"
                )
            )
            lines.append(
                "* **Loops that are stable alone can be unstable together**: the tip spring "
                "on top of the vehicle feedback destabilises the arm's lowest flexible mode "
                f"({row.rest_frequency:.1f} Hz in the closed loop; Re λ = "
                f"{row.rest_max_real:+.2f}/s at rest, gain margin "
                f"{_margin_text(row.gain_margin)}): "
                f"{mm('corrected + vehicle + end-point, sensor')}{saturation}. What is left "
                "after the vehicle feedback is the links' dynamic flexing (S3's), which a "
                "non-collocated tip loop cannot take out without exciting it."
            )
        else:
            lines.append(
                "* **All three loops together** are stable at rest "
                f"({mm('corrected + vehicle + end-point, sensor')})."
            )
    lines += ["", f"![{figure.stem}]({figure.name})", ""]
    if study.lift_off is not None:
        picture = lift_off_figure(study.lift_off, figure.parent)
        lines += [*lift_off_lines(study.lift_off), "", f"![{picture.stem}]({picture.name})", ""]
    return lines


def _worst_agreement(limits: tuple[StabilityLimit, ...]) -> float:
    """Largest |simulated − predicted| / |predicted| of the stability limits' runs."""
    return max(
        abs(s - p) / abs(p)
        for lim in limits
        for p, s in zip(lim.predicted, lim.simulated, strict=True)
    )


def lift_off_lines(lift: LiftOffComparison) -> list[str]:
    """The lift-off case in Markdown lines."""
    events = "; ".join(
        f"{e.name} (corner {e.corner}) lifts at {e.lift_off_s:.3f} s, "
        + ("stays lifted" if e.touch_down_s is None else f"touches down at {e.touch_down_s:.3f} s")
        for e in lift.events
    )
    worst = int(np.argmin(lift.linear_min_normal_force))
    nl, lin = lift.nonlinear, lift.linear
    return [
        "### A wheel lifts (case S5L)",
        "",
        "S5 with a 100 kg payload and a 1.0 s manoeuvre on the nonlinear suspension (tyre "
        "lift-off: no tension, no lateral force off the ground), solved by Newton's method "
        "inside the Newmark step (`flexmm.model.corner_law`; `flexmm run S5L`).",
        "",
        f"* {events or 'no wheel lifts'}.",
        f"* Max tip error {1e3 * nl.max_tip_error:.1f} mm against "
        f"{1e3 * lin.max_tip_error:.1f} mm on the linear springs, which let the "
        f"{lift.corner_names[worst]} spring pull the ground (down to "
        f"{lift.linear_min_normal_force[worst]:.0f} N, for {lift.linear_tension_s[worst]:.3f} s).",
        "* Peak torques "
        + " / ".join(f"{p:.0f}" for p in nl.peak_joint_torque)
        + " N·m (linear springs "
        + " / ".join(f"{p:.0f}" for p in lin.peak_joint_torque)
        + " N·m): the heavier payload takes the arm far beyond the paper's actuators.",
    ]
