"""The paper's cases: results are reproducible and round-trip through save/load."""

from __future__ import annotations

import numpy as np

from flexmm.results import load_result
from flexmm.scenarios import CASES, run_case


def test_cases_are_the_papers_rigid_ones():
    assert CASES["S1"].locked and CASES["S1"].feedforward == "gravity"
    assert CASES["S2"].locked and CASES["S2"].feedforward == "none"
    assert not CASES["S5R"].locked


def test_two_runs_are_bit_identical_and_round_trip_through_save_load(tmp_path):
    first = run_case("S1")
    second = run_case("S1")
    for name, array in first.arrays().items():
        assert np.array_equal(array, second.arrays()[name]), name
    first.save(tmp_path / "S1")
    loaded = load_result(tmp_path / "S1")
    for name, array in first.arrays().items():
        assert (
            np.array_equal(array, loaded.arrays()[name])
            and array.dtype == loaded.arrays()[name].dtype
        ), name
    assert loaded.metadata_dict() == first.metadata_dict()


def test_metadata_records_inputs_and_versions():
    result = run_case("S2")
    meta = result.metadata_dict()
    assert meta["spec"]["control"]["feedforward"] == "none"
    assert len(meta["urdf_sha256"]) == 64 and len(meta["spec_sha256"]) == 64
    assert set(meta["versions"]) == {"flexmm", "pin", "numpy", "scipy"}
    assert meta["controller"]["kp_Nm_per_rad"][1] > 0
