"""The paper's cases: results are reproducible and round-trip through save/load."""

from __future__ import annotations

import numpy as np
import pytest

from flexmm.results import load_result
from flexmm.studies.cases import CASES, run_case


def test_cases_are_the_papers():
    assert CASES["S1"].locked and CASES["S1"].feedforward == "gravity"
    assert CASES["S2"].locked and CASES["S2"].feedforward == "none"
    assert CASES["S3"].flexible and CASES["S3"].locked and not CASES["S3"].gravity
    assert CASES["S4"].flexible and CASES["S4"].locked and CASES["S4"].gravity
    assert CASES["S5"].flexible and not CASES["S5"].locked
    assert not CASES["S5R"].locked and not CASES["S5R"].flexible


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


def test_calibrations_still_meet_their_targets(paper_spec):
    """design_rule: lowest natural frequency 30 Hz (1%); reported_errors: S4 = 12 mm (2%)."""
    from flexmm.studies.cases import calibrated_spec, lowest_frequency

    assert lowest_frequency(calibrated_spec(paper_spec, "design_rule")) == pytest.approx(
        30.0, rel=0.01
    )
    s4 = run_case("S4", paper_spec, calibration="reported_errors")
    assert s4.max_tip_error == pytest.approx(0.012, rel=0.02)


def test_the_corner_geometry_calibration_gives_s5_the_papers_250_mm(paper_spec):
    """corner_geometry: the reported_errors links, the suspension corners' footprint scaled
    (CORNER_GEOMETRY_SCALE, 4 digits) so that S5 = the paper's 250 mm (0.1 %); S4 is the
    reported_errors one (the vehicle is locked there, its corners do nothing)."""
    from flexmm.studies.cases import CORNER_GEOMETRY_SCALE, calibrated_spec

    s5 = run_case("S5", paper_spec, calibration="corner_geometry")
    assert s5.max_tip_error == pytest.approx(0.25, rel=1e-3)
    spec = calibrated_spec(paper_spec, "corner_geometry")
    wheelbase, track = spec.suspension.footprint
    assert (wheelbase, track) == pytest.approx((CORNER_GEOMETRY_SCALE, 2 * CORNER_GEOMETRY_SCALE))


@pytest.mark.parametrize("calibration", ["design_rule", "reported_errors"])
def test_tip_errors_grow_from_s3_to_s4_to_s5(calibration, paper_spec):
    """Flexing alone < flexing under gravity < flexing on the rocking vehicle (paper §4)."""
    s3, s4, s5 = (
        run_case(c, paper_spec, calibration=calibration).max_tip_error for c in ("S3", "S4", "S5")
    )
    s1 = run_case("S1", paper_spec).max_tip_error
    print(
        f"{calibration}: S4/S1 = {s4 / s1:.3g} (paper 48), S5/S4 = {s5 / s4:.3g} "
        f"(paper {250 / 12:.3g})"
    )
    assert s3 < s4 < s5
    assert s1 < s4
