"""Where does the linear rigid model leave the nonlinear one? S1 (rigid arm, locked) and S5R
(rigid arm on the suspension) run ever faster, by the perturbation method and by the
nonlinear ABA reference; printed: the largest joint deviation and vehicle rotation of each
run, and the difference of the two tip-error histories relative to the reference's peak.
The row where the difference passes 5 % places the validity thresholds of
`flexmm.dynamics.validity` (docs/reliability.md quotes this table). Not a timed test.

    python benchmarks/linearity_vs_aba.py
"""

from __future__ import annotations

import dataclasses

import numpy as np

import flexmm
from flexmm.dynamics.validity import linearisation_validity
from flexmm.studies.cases import case_system

DURATIONS = (2.5, 1.5, 1.0, 0.7, 0.5, 0.4, 0.3, 0.25)  # s, the A -> B motion


def main() -> None:
    spec = flexmm.load_spec(flexmm.paper_spec_path())
    print("case  duration  joint dev [rad]  vehicle rot [rad]  |e_lin - e_ABA| / max e_ABA")
    for case in ("S1", "S5R"):
        for duration in DURATIONS:
            motion = dataclasses.replace(spec.motion, duration=duration)
            fast = dataclasses.replace(spec, motion=motion)
            system = case_system(case, fast)
            linear = flexmm.simulate(system, validity="off")
            reference = flexmm.simulate_reference(system, step=2e-4)
            report = linearisation_validity(system, linear.t, linear.extra["coordinates"])
            joint = report.measures["joint_deviation_rad"].value
            vehicle = report.measures.get("vehicle_rotation_rad")
            difference = np.abs(linear.tip_error - reference.tip_error).max()
            relative = difference / reference.max_tip_error
            rot = "—" if vehicle is None else f"{vehicle.value:.4f}"
            percent = 100 * relative
            print(f"{case:<5} {duration:6.2f} s  {joint:14.4f}  {rot:>17}  {percent:10.2f} %")


if __name__ == "__main__":
    main()
