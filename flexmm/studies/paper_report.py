"""The reproduction report of the paper's study: its figures (PNG) and the Markdown report
(``flexmm report --out DIR``: DIR/README.md and its PNGs). The computation is
`flexmm.studies.paper`.

For the paper's robot the report compares every case with the paper's numbers. For another
robot (``flexmm report --spec FILE``) it names the robot and compares it with itself: each
flexible case with its rigid case, the locked vehicle with the suspension
(`self_comparison_table`); no paper values.

Use::

    figures = paper_figures(study, out)
    report = write_report(study, folder, control=control_study)
"""

from __future__ import annotations

import math
from pathlib import Path

from flexmm.io import write_file_atomically
from flexmm.model.spec import RobotSpec
from flexmm.studies.cases import CALIBRATIONS, calibrated_spec, case_quantities, run_case
from flexmm.studies.paper import (
    CORNER_CALIBRATION,
    FLEXIBLE_CASES,
    OWN_CALIBRATION,
    RIGID_CASES,
    PaperStudy,
    SelfComparisonRow,
    convergence_study,
    label,
    robot_name,
)

__all__ = ["cases_table", "paper_figures", "self_comparison_table", "write_report"]


def paper_figures(study: PaperStudy, out: Path) -> list[Path]:
    """The paper's kinds of figures as PNG: tip errors of the cases together (its Figs. 6
    and 9), joint torques rigid vs flexible vs suspension (Figs. 7, 8, 11), vehicle motion
    (Fig. 10), one set per calibration."""
    from flexmm.plots import (
        plot_joint_torques,
        plot_tip_error,
        plot_vehicle_motion,
        save_figure,
    )

    out = Path(out)
    res = study.results
    paths = [
        save_figure(plot_tip_error({k: res[k] for k in RIGID_CASES}), out / "tip_error_rigid.png")
    ]
    for cal in study.lowest_frequency_hz:
        locked = {k: res[k] for k in ("S1", label("S3", cal), label("S4", cal))}
        paths.append(
            save_figure(plot_tip_error(locked, log=True), out / f"tip_error_locked_{cal}.png")
        )
        rocking = {k: res[k] for k in (label("S4", cal), label("S5", cal), "S5R")}
        paths.append(save_figure(plot_tip_error(rocking), out / f"tip_error_suspension_{cal}.png"))
        torques = {k: res[k] for k in ("S1", label("S4", cal), label("S5", cal))}
        paths.append(save_figure(plot_joint_torques(torques), out / f"joint_torques_{cal}.png"))
        paths.append(
            save_figure(plot_vehicle_motion(res[label("S5", cal)]), out / f"vehicle_S5_{cal}.png")
        )
    return paths


def _value(rows, case, quantity):
    for row in rows:
        if row.case == case and row.quantity == quantity:
            return row.flexmm
    return math.nan


def _table(rows) -> list[str]:
    lines = ["| case | quantity | unit | paper | flexmm |", "|---|---|---|---|---|"]
    for r in rows:
        paper = "—" if r.paper is None else f"{r.paper:g}"
        lines.append(f"| {r.case} | {r.quantity} | {r.unit} | {paper} | {r.flexmm:.4g} |")
    return lines


def cases_table(rows) -> list[str]:
    """Markdown lines: every row's case, quantity, unit and value, no paper column (the
    table of a robot other than the paper's)."""
    lines = ["| case | quantity | unit | value |", "|---|---|---|---|"]
    lines += [f"| {r.case} | {r.quantity} | {r.unit} | {r.flexmm:.4g} |" for r in rows]
    return lines


#: Column headings of a `SelfComparisonRow`'s two cases, their difference and ratio, by
#: what the pair varies.
_PAIR_COLUMNS = {
    "links": ("rigid", "flexible", "flexible − rigid", "flexible / rigid"),
    "vehicle": (
        "locked vehicle",
        "on the suspension",
        "suspension − locked",
        "suspension / locked",
    ),
}


def _ratio(row: SelfComparisonRow) -> str:
    return "—" if math.isnan(row.ratio) else f"{row.ratio:.4g}"


def self_comparison_table(rows: list[SelfComparisonRow], varied: str) -> list[str]:
    """Markdown lines of the ``varied`` ("links" or "vehicle") rows of
    `PaperStudy.self_comparison`: the two cases' values, their difference and ratio
    (columns "rigid", "flexible", "flexible − rigid", ... or "locked vehicle", "on the
    suspension", "suspension − locked", ...)."""
    held = "vehicle" if varied == "links" else "links"
    lines = [
        f"| {held} | cases | quantity | unit | " + " | ".join(_PAIR_COLUMNS[varied]) + " |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r.varied == varied:
            lines.append(
                f"| {r.held} | {r.reference_case} → {r.case} | {r.quantity} | {r.unit} | "
                f"{r.reference:.4g} | {r.value:.4g} | {r.difference:+.4g} | {_ratio(r)} |"
            )
    return lines


def _coordinates(spec: RobotSpec, locked: bool) -> int:
    """Perturbation coordinates of the flexible model of ``spec``."""
    from flexmm.dynamics.system import SystemOptions, build_plant

    return build_plant(spec, SystemOptions(locked=locked, flexible=True)).perturbation.size


def _interface_section(study: PaperStudy) -> list[str]:
    """The report's section on the links' interface DOFs: the participation check of S3 and
    S4 (reported_errors) and the cases with the twist and stretch held rigid."""
    import warnings

    from flexmm.dynamics.interface_participation import (
        bending_only_dofs,
        interface_participation,
        with_boundary_dofs,
    )
    from flexmm.errors import FlexmmWarning
    from flexmm.fem import DOF_NAMES
    from flexmm.studies.cases import case_system

    spec = study.spec
    paper = study.paper_robot
    checked = "reported_errors" if paper else OWN_CALIBRATION
    kept = ", ".join(f"{f.link} {' '.join(f.boundary_dofs)}" for f in spec.flexible)
    text = [
        "## Interface DOFs of the flexible links",
        "",
        f"Craig-Bampton boundary DOFs kept at each link's distal interface: {kept}. The "
        "participation check (`flexmm.dynamics.interface_participation`) loads each link "
        "quasi-statically with the nominal motion's loads and gives each interface DOF's "
        "share of the tip deflection; a DOF may be dropped only below 1 % (a dropped DOF "
        "above it is named in a warning).",
        "",
        "| case | link | " + " | ".join(DOF_NAMES) + " |",
        "|---|---|" + "---|" * len(DOF_NAMES),
    ]
    for case in ("S3", "S4"):
        check = interface_participation(case_system(case, spec, checked))
        for i, link in enumerate(check.links):
            cells = " | ".join(f"{100 * x:.2f} %" for x in check.share[i])
            text.append(f"| {label(case, checked)} | {link} | {cells} |")
    bending = with_boundary_dofs(spec, bending_only_dofs(spec))
    rows = []
    for cal in study.lowest_frequency_hz:
        for case in FLEXIBLE_CASES:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FlexmmWarning)  # dropped on purpose here
                held = run_case(case, bending, calibration=cal).max_tip_error
            full = study.results[label(case, cal)].max_tip_error
            change = 100 * (full / held - 1)
            rows.append(
                f"| {label(case, cal)} | {1e3 * held:.4g} | {1e3 * full:.4g} | "
                + (f"{change:+.1f} % |" if paper else f"{change:+.2g} % |")
            )
    if not paper:
        return [
            *text,
            "",
            "Holding each link's stretch and twist rigid (the four bending DOFs only), same links:",
            "",
            "| case | max tip error, bending only [mm] | all six [mm] | change |",
            "|---|---|---|---|",
            *rows,
            "",
        ]
    text += [
        "",
        "Holding each link's stretch and twist rigid (the four bending DOFs only, which the "
        "paper's count of 23 DOF and this model before issue 18 kept), same calibrations:",
        "",
        "| case | max tip error, bending only [mm] | all six [mm] | change |",
        "|---|---|---|---|",
        *rows,
        "",
        "The twist of link 1 about its own axis, in series with joint 1's spring about the "
        "same axis, carries joint 1's acceleration torque; held rigid it takes that "
        "compliance away, most of all in S3 (no gravity: the acceleration loads are all "
        "there is). The calibrations were refitted on the full interface (before: "
        "design_rule 5.28e11 Pa, reported_errors 2.39e5 N·m/rad on the bending-only model, "
        "S3 0.580 and 1.93 mm). The model has more coordinates than the paper's 23: six "
        "per interface instead of four.",
        "",
    ]
    return text


def _convergence_rows(study: PaperStudy) -> list[str]:
    return [
        f"| {cal} | {p.elements} | {p.modes} | {p.coordinates} | "
        f"{1e3 * p.max_tip_error:.4f} | {p.lowest_frequency_hz:.4f} |"
        for cal in study.lowest_frequency_hz
        for p in convergence_study(study.spec, cal)
    ]


def _link_text(link) -> str:
    joint = (
        "rigid joint"
        if link.joint_stiffness is None
        else f"joint stiffness {max(link.joint_stiffness[3:]):.3g} N·m/rad"
    )
    return (
        f"`{link.link}` (tube {1e3 * link.outer_diameter:g} / {1e3 * link.inner_diameter:g} mm, "
        f"E = {link.youngs_modulus:.3g} Pa, {link.elements} elements, {link.normal_modes} "
        f"modes, {joint})"
    )


def _own_report(study: PaperStudy, rows, figures: list[Path], extended: list[str]) -> list[str]:
    """The report of a robot other than the paper's: the robot against itself."""
    spec = study.spec
    name = robot_name(spec)
    pairs = study.self_comparison()
    res = study.results

    def q(case: str, quantity: str = "max_tip_error") -> float:
        return case_quantities(res[case])[quantity][1]

    def versus(case: str, reference: str, quantity: str = "max_tip_error") -> str:
        a, b = q(case, quantity), q(reference, quantity)
        ratio = f", {a / b:.3g} ×" if b != 0 else ""
        return f"{a:.4g} mm against {b:.4g} mm ({a - b:+.4g} mm{ratio})"

    motion = spec.motion
    control = spec.control
    bullets = []
    for cal, freq in study.lowest_frequency_hz.items():
        s3, s4, s5 = (label(case, cal) for case in FLEXIBLE_CASES)
        bullets += [
            f"* **Flexible links on the locked vehicle** ({s4} against S1): "
            f"{versus(s4, 'S1')}; without gravity ({s3}) {versus(s3, 'S1')}, the links' "
            "flexing under the motion's own loads. Lowest natural frequency of the flexible "
            f"arm {freq:.2f} Hz (joints clamped, base locked, pose B).",
            f"* **Flexible links on the suspension** ({s5} against S5R): {versus(s5, 'S5R')}; "
            "in the vehicle frame (the arm's own error) "
            f"{versus(s5, 'S5R', 'max_tip_error_vehicle_frame')}.",
            f"* **The suspension, flexible links** ({s5} against {s4}): {versus(s5, s4)}.",
        ]
    bullets += [
        f"* **The suspension, rigid links** (S5R against S1): {versus('S5R', 'S1')}; in the "
        f"vehicle frame {q('S5R', 'max_tip_error_vehicle_frame'):.4g} mm: the rest is the "
        f"vehicle's motion (swing {q('S5R', 'vehicle_translation_swing'):.3g} mm, tilt "
        f"{q('S5R', 'vehicle_rotation_swing'):.3g}°, yaw {q('S5R', 'vehicle_yaw_swing'):.3g}°).",
        f"* **Feed-forward** (S2, none, against S1, {control.feedforward}; rigid, locked): "
        f"{versus('S2', 'S1')}.",
    ]
    links = "; ".join(_link_text(link) for link in spec.flexible) or "none"
    return [
        f"# {name} compared with itself: flexible vs rigid links, locked vehicle vs suspension",
        "",
        f"Regenerate with `flexmm report --spec {spec.file} --out DIR`. The cases S1–S5 and "
        f"S5R (`flexmm cases`) run on {name}, which is not the paper's robot: it is "
        "compared with itself, each flexible case with the rigid case on the same vehicle "
        "and the locked vehicle with the vehicle on its suspension. Its flexible links are "
        f"as its sidecar gives them (calibration `{OWN_CALIBRATION}`; the paper's "
        "calibrations are fitted to the paper's robot). Tip error: distance of the tip "
        f"(`{spec.model.tip_link}`) from the rigid forward kinematics of the commanded joint "
        "angles with the vehicle at its initial static equilibrium; "
        "`max_tip_error_vehicle_frame` uses the vehicle's actual pose instead (the arm's own "
        "error).",
        "",
        "## The robot",
        "",
        f"* Arm joints {', '.join(f'`{j}`' for j in spec.model.arm_joints)}; manoeuvre A → B "
        f"in {motion.duration:g} s ({motion.profile}), then {motion.settle:g} s at rest.",
        f"* Flexible links: {links}.",
        f"* Controller: joint PD of {control.bandwidth:g} Hz bandwidth, damping ratio "
        f"{control.damping_ratio:g}, {control.feedforward} feed-forward (S2: none).",
        "",
        "## Flexible vs rigid links",
        "",
        *self_comparison_table(pairs, "links"),
        "",
        "S3 (no gravity) is compared with S1 in its tip error only: S1's feed-forward cancels "
        "the rigid arm's weight, so its error is the motion's, which S3 adds the flexing to; "
        "S1's torques carry the weight, S3's do not.",
        "",
        "## Locked vehicle vs on its suspension",
        "",
        *self_comparison_table(pairs, "vehicle"),
        "",
        "## What the comparison shows",
        "",
        *bullets,
        "",
        "## Every case's quantities",
        "",
        *cases_table(rows),
        "",
        *_interface_section(study),
        "## Convergence in elements and modes (S4)",
        "",
        "Elements per link and fixed-interface modes of the links that keep modes, asked in "
        "whole bending pairs (the coordinates column counts what is kept); the sidecar's own "
        f"mesh has {_coordinates(spec, False)} coordinates on the suspension, "
        f"{_coordinates(spec, True)} locked.",
        "",
        "| calibration | elements | modes | coordinates | S4 max tip error [mm] | "
        "lowest frequency [Hz] |",
        "|---|---|---|---|---|---|",
        *_convergence_rows(study),
        "",
        *(
            extended
            or [
                "The control study (`flexmm paper --extended`) is not run for this robot: its "
                "controllers' sensors and gains, and its lift-off case S5L, are chosen for the "
                "paper's robot.",
                "",
            ]
        ),
        "## Figures",
        "",
        *[f"![{p.stem}]({p.name})" for p in figures],
        "",
    ]


def write_report(study: PaperStudy, folder: Path, control=None) -> Path:
    """Write ``folder/README.md`` (table, figures, explanation of each difference, and with
    ``control`` — a `flexmm.studies.control.ControlStudy` — the controllers beyond the paper)
    and the figures beside it; returns the report's path. For another robot than the
    paper's (`flexmm.studies.paper.is_paper_robot`) the report is titled with its name and
    compares it with itself (`PaperStudy.self_comparison`), without the paper's numbers."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    figures = paper_figures(study, folder)
    extended = []
    if control is not None:
        from flexmm.studies.control_report import control_figure, control_report

        extended = control_report(control, control_figure(control, folder))
    rows = study.rows()
    if not study.paper_robot:
        text = _own_report(study, rows, figures, extended)
        body = "\n".join(text).encode()
        return write_file_atomically(folder / "README.md", lambda stream: stream.write(body))
    rep = "reported_errors"
    des = "design_rule"
    cor = CORNER_CALIBRATION
    wheelbase, track = calibrated_spec(study.spec, cor).suspension.footprint

    def v(case, quantity):
        return _value(rows, case, quantity)

    text = [
        "# Reproduction of the paper's results",
        "",
        "Regenerate with `flexmm report --out docs/reproduction`. Tip error: distance of the "
        "payload from the rigid forward kinematics of the commanded joint angles with the "
        "vehicle at its initial static equilibrium; `max_tip_error_vehicle_frame` uses the "
        "vehicle's actual pose instead (the arm's own error), the other reference the design "
        "brief asks for in S5.",
        "",
        "## The two calibrations",
        "",
        f"* **{des}** — the paper's stated rule, lowest natural frequency ≈ 3 × the 10 Hz "
        f"bandwidth: tube modulus raised to {CALIBRATIONS[des].youngs_modulus:.3g} Pa, rigid "
        f"joints; lowest frequency {study.lowest_frequency_hz[des]:.2f} Hz (joints clamped, "
        "base locked, arm extended). No common metal has that modulus (aluminium 69 GPa, "
        "steel 210 GPa): with Table 1's masses on a 2 mm wall tube the rule cannot hold.",
        f"* **{rep}** — the paper's S4 error: aluminium tubes (69 GPa) on compliant joints, "
        f"rotational stiffness {CALIBRATIONS[rep].joint_rotational_stiffness:.3g} N·m/rad "
        f"about each axis of each link's joint; lowest frequency "
        f"{study.lowest_frequency_hz[rep]:.2f} Hz — the design brief's estimate (≈ 5 Hz) "
        "from the bound on the static gravity sag.",
        f"* **{cor}** (S5 only) — the paper's S5 error: {rep}'s links, and the suspension "
        "corners' footprint (wheelbase and track in proportion; the paper gives neither) "
        f"scaled by {CALIBRATIONS[cor].corner_scale:.4g}, to "
        f"{wheelbase:.3g} × {track:.3g} m, so that S5's maximum tip error is 250 mm "
        f"(fitted by Newton's method on the exact sensitivities, `flexmm calibrate`): "
        f"{v(label('S5', cor), 'max_tip_error'):.4g} mm. Not fitted, it predicts peak "
        f"torques {v(label('S5', cor), 'peak_torque_joint1'):.4g} / "
        f"{v(label('S5', cor), 'peak_torque_joint2'):.4g} N·m (paper 250 / 1200; "
        f"{rep} {v(label('S5', rep), 'peak_torque_joint1'):.4g} / "
        f"{v(label('S5', rep), 'peak_torque_joint2'):.4g}) and a vehicle yaw swing of "
        f"{v(label('S5', cor), 'vehicle_yaw_swing'):.3g}° (paper 0.014°; {rep} "
        f"{v(label('S5', rep), 'vehicle_yaw_swing'):.3g}°), with a vehicle rotation swing "
        f"of {v(label('S5', cor), 'vehicle_rotation_swing'):.3g}°. A footprint that makes "
        "the error the paper's moves the yaw away from the paper's and the torques only "
        "part of the way: the three numbers do not come from one geometry of this vehicle.",
        "",
        "## Comparison",
        "",
        *_table(rows),
        "",
        "## What each difference is",
        "",
        f"* **S1 tip error** ({v('S1', 'max_tip_error'):.3g} vs 0.25 mm) — *physics*: with "
        "gravity-only feed-forward a PD joint lags by e ≈ θ̈/ω_b²; the paper's 150 N·m on "
        "joint 1 (matched here, "
        f"{v('S1', 'peak_torque_joint1'):.4g} N·m) means θ̈₁ ≈ 1.6 rad/s² on the extended "
        "arm, i.e. ≈ 0.6 mm at 1.5 m. The paper's two numbers cannot both hold; the motion "
        "(a *choice*: poses A, B and the quintic profile) was set by the torque.",
        f"* **Joint 2 torque** ({v('S1', 'peak_torque_joint2'):.4g} vs 900 N·m) — *physics*: "
        "the static torque of Table 1's arm fully extended is 678 N·m; 900 N·m would need "
        "2.5 rad/s² against 90 kg·m², far above what S1's small error allows.",
        f"* **S2** ({v('S2', 'max_tip_error'):.3g} vs 3.5 mm) — *choice*: the gravity sag "
        "g/Kp depends on the pose used to design Kp (here the extended pose B, the largest "
        "inertia).",
        f"* **S3** ({v(label('S3', rep), 'max_tip_error'):.3g} mm with {rep}, "
        f"{v(label('S3', des), 'max_tip_error'):.3g} mm with {des}; paper 2.25 mm) — "
        "*unknown* (link and joint stiffness): only the soft calibration gets near the "
        "paper's dynamic flexing, which is the design brief's argument.",
        f"* **S4/S1** ({v(label('S4/S1', rep), 'tip_error_ratio'):.3g} with {rep}; paper 48) "
        "— S4 is calibrated to 12 mm, so the ratio differs from 48 by S1's factor above.",
        f"* **S5** ({v(label('S5', rep), 'max_tip_error'):.4g} mm; paper ≈ 250 mm) — "
        "*unknown*: the suspension geometry. The rigid-body frequency targets fix only the "
        "translational stiffness; the tilt stiffness follows from where the springs are "
        "(here the corners of Table 1's 1 × 2 m box). Most of S5's error is the slow tilt of "
        "the vehicle as the arm's centre of mass moves (compare S5R, rigid links: "
        f"{v('S5R', 'max_tip_error'):.4g} mm), so it scales with the tilt compliance; the "
        "arm's own error in the vehicle frame is "
        f"{v(label('S5', rep), 'max_tip_error_vehicle_frame'):.3g} mm, S4's.",
        f"* **S5 torques** ({v(label('S5', rep), 'peak_torque_joint1'):.4g} / "
        f"{v(label('S5', rep), 'peak_torque_joint2'):.4g} N·m vs 250 / 1200) — *unknown and "
        "physics*: with ζ = 0.65 in every suspension mode the rocking is nearly quasi-static "
        "and changes the joint loads little; the paper's increase needs a livelier vehicle "
        "than its stated damping gives.",
        f"* **Vehicle yaw** ({v(label('S5', rep), 'vehicle_yaw_swing'):.3g}° vs 0.014°) — "
        "the same order: the yaw comes only from joint 1's reaction torque on the 10 Hz "
        "horizontal stiffness through the corner geometry.",
        "",
        *_interface_section(study),
        "## Convergence in elements and modes (S4)",
        "",
        "Elements per link and fixed-interface modes of links 2 and 3 (link 1 keeps none), "
        "each calibration, asked in whole bending pairs (the coordinates column counts what "
        "is kept); the default is 10 elements and the first pair, 2 modes "
        f"({_coordinates(study.spec, False)} coordinates on the suspension, "
        f"{_coordinates(study.spec, True)} locked).",
        "",
        "| calibration | elements | modes | coordinates | S4 max tip error [mm] | "
        "lowest frequency [Hz] |",
        "|---|---|---|---|---|---|",
        *_convergence_rows(study),
        "",
        *extended,
        "## Figures",
        "",
        *[f"![{p.stem}]({p.name})" for p in figures],
        "",
    ]
    body = "\n".join(text).encode()
    return write_file_atomically(folder / "README.md", lambda stream: stream.write(body))
