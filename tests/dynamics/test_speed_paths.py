"""The fast path (matrices formed every 20 ms, interpolated, batched Newmark) gives the
results of the straightforward per-step path, stored in tests/data/reference_runs.npz by
benchmarks/make_reference_arrays.py before the optimisation."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from flexmm.dynamics.simulate import simulate
from flexmm.studies.cases import case_system

REFERENCE = np.load(Path(__file__).resolve().parents[1] / "data" / "reference_runs.npz")
CASES = [
    ("S1", "reported_errors", 1e-6),
    ("S4", "design_rule", 1e-6),
    ("S5", "reported_errors", 2e-5),
]  # S5: its vehicle path is sampled at 10 ms, was 5


def _relative(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def _invariant(system, coordinates):
    """The coordinates with each link's modal amplitudes replaced by their norm: a round
    tube's two bending planes have one frequency, so the solver (LAPACK/ARPACK, by version)
    may return any orthonormal basis of the pair, which rotates the amplitudes and not the
    motion (the tip error and the torques are compared as they are)."""
    names = system.perturbation.layout.names
    modal = [i for i, n in enumerate(names) if ".mode" in n]
    links = sorted({names[i].split(".mode")[0] for i in modal})
    kept = [i for i in range(len(names)) if i not in modal]
    norms = [
        np.linalg.norm(
            coordinates[:, [i for i in modal if names[i].startswith(f"{link}.mode")]], axis=1
        )
        for link in links
    ]
    return np.column_stack([coordinates[:, kept], *norms])


@pytest.mark.parametrize(("case", "calibration", "tolerance"), CASES)
def test_fast_path_reproduces_the_stored_per_step_results(case, calibration, tolerance):
    system = case_system(case, calibration=calibration)
    result = simulate(system, step=1e-3)
    key = f"{case}_{calibration}"
    coordinates = _invariant(system, result.extra["coordinates"])
    assert _relative(coordinates, _invariant(system, REFERENCE[f"{key}_coordinates"])) < tolerance
    assert _relative(result.tip_error, REFERENCE[f"{key}_tip_error"]) < tolerance
    assert _relative(result.joint_torque, REFERENCE[f"{key}_joint_torque"]) < tolerance


def test_matrices_at_every_step_reproduce_the_stored_results_to_round_off():
    system = case_system("S4", calibration="design_rule")
    exact = dataclasses.replace(
        system.spec, simulation=dataclasses.replace(system.spec.simulation, term_step=0.0)
    )
    result = simulate(
        dataclasses.replace(system, plant=dataclasses.replace(system.plant, spec=exact)), step=1e-3
    )
    key = "S4_design_rule"
    coordinates = _invariant(system, result.extra["coordinates"])
    assert _relative(coordinates, _invariant(system, REFERENCE[f"{key}_coordinates"])) < 1e-11
