"""Every run says whether it stayed small: the linearisation's validity, a named error beyond
it, divergence caught relative to the system at its first step, and geometric stiffening
as a public switch whose absence makes a spinning beam run away."""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pytest
import tomllib

import flexmm
from flexmm.dynamics.validity import RUNAWAY_FACTOR, THRESHOLDS, linearisation_validity
from flexmm.errors import DivergenceError, FlexmmWarning, ValidityError
from flexmm.model.spec import parse_spec
from flexmm.studies.cases import case_system
from flexmm.studies.spin_up import OMEGA_S, spin_up_system, tip_deflection

PATH = flexmm.paper_spec_path()


def _with_modulus(youngs: float):
    with PATH.open("rb") as handle:
        data = tomllib.load(handle)
    data = copy.deepcopy(data)
    for link in data["flexible"].values():
        link["youngs_modulus"] = youngs
    return parse_spec(data, PATH)


def test_the_papers_s5_is_well_inside_the_linear_range():
    result = flexmm.simulate(case_system("S5"))
    validity = result.metadata["validity"]
    assert validity["level"] == "ok"
    for name, (warn, _) in THRESHOLDS.items():
        assert 0 <= validity[name]["value"] < warn, (name, validity[name])
    # the links flex far less than the vehicle rocks (the paper's point)
    assert (
        validity["deflection_over_length"]["value"] < THRESHOLDS["deflection_over_length"][0] / 10
    )
    assert validity["vehicle_rotation_rad"]["value"] > 0.01
    assert validity["deflection_over_length"]["where"] in ("link1", "link2", "link3")


def test_the_measures_are_the_largest_values_of_the_coordinates():
    """The vehicle rotation measure is the largest |ξ_rot| over the run, at its time."""
    system = case_system("S5")
    result = flexmm.simulate(system)
    coordinates = result.extra["coordinates"]
    report = linearisation_validity(system, result.t, coordinates)
    rotation = np.linalg.norm(coordinates[:, 3:6], axis=1)
    m = report.measures["vehicle_rotation_rad"]
    assert m.value == rotation.max() and m.time == result.t[np.argmax(rotation)]
    # measured block by block during the march, the same as in one pass afterwards
    assert dict(result.metadata["validity"]) == {
        k: dict(v) if isinstance(v, dict) else v for k, v in report.as_dict().items()
    }


def test_the_elastic_measures_are_the_largest_nodal_norms_bit_for_bit():
    """The links' elastic rotation and deflection measures are the largest norm of any FE
    node's rotation (deflection over the link's length) over the run: np.linalg.norm's."""
    from flexmm.dynamics.validity import _link_lengths

    system = case_system("S5")
    result = flexmm.simulate(system)
    pert = system.perturbation
    full = np.zeros((len(result.t), pert.n_full))
    full[:, pert.kept] = result.extra["coordinates"][:, : pert.size]
    report = linearisation_validity(system, result.t, result.extra["coordinates"])
    rotation, deflection = [], []
    for item, length in zip(pert.flexible, _link_lengths(system), strict=True):
        nodes = (full[:, item.eta] @ item.link.psi.T).reshape(len(result.t), -1, 6)
        rotation.append(np.linalg.norm(nodes[:, :, 3:], axis=2).max())
        deflection.append(np.linalg.norm(nodes[:, :, :3], axis=2).max() / length)
    assert report.measures["elastic_rotation_rad"].value == max(rotation) > 0
    assert report.measures["deflection_over_length"].value == max(deflection) > 0


def test_a_soft_arm_far_beyond_small_deflections_is_a_named_validity_error():
    """E = 1e8 Pa on the paper's tubes: today 2.26 m of tip error on a 1.5 m arm."""
    system = flexmm.build_system(_with_modulus(1e8), flexmm.SystemOptions(flexible=True))
    with pytest.raises(ValidityError, match="deflection_over_length") as info:
        flexmm.simulate(system)
    assert "link" in str(info.value) and "validity='warn'" in str(info.value)
    with pytest.warns(FlexmmWarning, match="deflection_over_length"):
        studied = flexmm.simulate(system, validity="warn")  # the opt-out for studies
    assert studied.metadata["validity"]["level"] == "error"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        flexmm.simulate(system, validity="off")


def test_a_run_that_runs_away_is_stopped_at_its_first_step_with_a_fitting_hint():
    """E = 1e-3 Pa: the links sag far beyond their length under gravity alone, so the run
    is stopped at its very first step (a link's measure past 10 x its error threshold), long
    before the absolute state bound, blaming the links, not the controller's gains."""
    system = flexmm.build_system(_with_modulus(1e-3), flexmm.SystemOptions(flexible=True))
    with pytest.raises(DivergenceError) as info:
        flexmm.simulate(system)
    assert info.value.step == 0 and str(info.value.coordinate).startswith("link")
    quantity = next(
        q for q in ("elastic_rotation_rad", "deflection_over_length") if q in info.value.hint
    )
    assert info.value.norm > RUNAWAY_FACTOR * THRESHOLDS[quantity][1]
    assert "too soft" in info.value.hint and "youngs_modulus" in info.value.hint


def test_a_bad_validity_mode_is_a_value_error():
    with pytest.raises(ValueError, match="validity"):
        flexmm.simulate(case_system("S1"), validity="maybe")


def test_without_geometric_stiffening_the_spinning_beam_runs_away(tmp_path):
    """Kane, Ryan & Banerjee's spin-up beam (Ω_s = 4 rad/s, above its first bending
    frequency, 2.9 rad/s): with K′ the tip deflection stays a fraction of the beam length
    and settles; without it the linear model softens and runs away, and the run is stopped
    with a hint that names the switch."""
    stiff = flexmm.simulate(spin_up_system(tmp_path / "on"))
    deflection = tip_deflection(stiff)
    assert np.abs(deflection).max() < 0.1 * 8.0  # m: a fraction of the 8 m beam
    assert OMEGA_S > 2.9
    soft = spin_up_system(tmp_path / "off", geometric_stiffening=False)
    with pytest.raises(DivergenceError) as info:
        flexmm.simulate(soft)
    assert "geometric stiffening is off" in info.value.hint
    assert info.value.time > 5.0  # it runs away once the spin passes the first frequency
