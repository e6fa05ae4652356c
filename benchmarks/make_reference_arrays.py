"""Write tests/data/reference_runs.npz: outputs of the straightforward per-step path
(matrices assembled at every step: ``simulation.term_step = 0``, 1 ms steps), kept as the
reference the optimised path (terms formed every 20 ms and interpolated) is tested against.
Run only when the physics changes on purpose (last: the first bending pair kept whole on
links 2 and 3, after issue 18's six interface DOFs per link):

    python benchmarks/make_reference_arrays.py
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from flexmm.dynamics.simulate import simulate
from flexmm.studies.cases import case_system

CASES = (("S1", "reported_errors"), ("S5", "reported_errors"), ("S4", "design_rule"))


def main() -> None:
    arrays = {}
    for case, calibration in CASES:
        system = case_system(case, calibration=calibration)
        every_step = dataclasses.replace(
            system.spec, simulation=dataclasses.replace(system.spec.simulation, term_step=0.0)
        )
        plant = dataclasses.replace(system.plant, spec=every_step)
        result = simulate(dataclasses.replace(system, plant=plant), step=1e-3)
        key = f"{case}_{calibration}"
        arrays[f"{key}_coordinates"] = result.extra["coordinates"]
        arrays[f"{key}_tip_error"] = result.tip_error
        arrays[f"{key}_joint_torque"] = result.joint_torque
    out = Path(__file__).resolve().parents[1] / "tests" / "data" / "reference_runs.npz"
    np.savez_compressed(out, **arrays)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
