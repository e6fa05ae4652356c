"""The nonlinear corner law: linear limit, piecewise/bump-stop closed forms, lift-off, its
wrench on the vehicle and their tangents against finite differences, validation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flexmm.errors import SpecError
from flexmm.model.corner_law import CornerLaw
from flexmm.model.nonlinear_suspension import NonlinearCorners, corner_names
from flexmm.model.suspension import Suspension

K = np.array([2.3e5, 2.2e5, 8.0e3])  # N/m, the paper's designed corner springs (S5)
CORNERS = np.array([[0.5, 1.0, -0.25], [-0.5, 1.0, -0.25], [-0.5, -1.0, -0.25], [0.5, -1.0, -0.25]])


def _suspension():
    return Suspension(damping=np.eye(6), corners=CORNERS, corner_stiffness=K)


PROGRESSIVE = CornerLaw(
    breakpoints=(-0.02, 0.05, 0.12),
    stiffness_ratios=(0.5, 1.0, 1.8, 2.5),
    bump_stop_travel=0.15,
    bump_stop_ratio=10.0,
    lift_off=True,
    contact_ramp=0.004,
)


def test_linear_limit_is_exactly_the_linear_spring():
    rng = np.random.default_rng(0)
    d = rng.normal(scale=0.1, size=(50, 3))
    correction, jacobian, normal = CornerLaw.linear().correction_world(d, K)
    assert CornerLaw.linear().is_linear
    assert not correction.any() and not jacobian.any()
    np.testing.assert_array_equal(normal, K[2] * -d[:, 2])


def test_piecewise_law_and_bump_stop_against_the_closed_form():
    """φ(δ) = ∫₀^δ r: below −0.02 slope 0.5, up to 0.05 slope 1, up to 0.12 slope 1.8, then
    2.5, plus 10 beyond 0.15."""
    law = PROGRESSIVE
    cases = {
        -0.01: -0.01,
        0.03: 0.03,
        0.08: 0.05 + 1.8 * 0.03,
        0.14: 0.05 + 1.8 * 0.07 + 2.5 * 0.02,
        0.17: 0.05 + 1.8 * 0.07 + 2.5 * 0.05 + 10.0 * 0.02,
        -0.05: -0.02 + 0.5 * -0.03,
    }
    for delta, phi in cases.items():
        value, _ = law.shape(np.array(delta))
        assert value == pytest.approx(phi, rel=1e-14)
    force, slope = law.normal_force(np.array([0.08, 0.17, -0.05]), K[2])
    np.testing.assert_allclose(force, K[2] * np.array([cases[0.08], cases[0.17], 0.0]))
    np.testing.assert_allclose(slope, K[2] * np.array([1.8, 12.5, 0.0]))


def test_no_tension_and_no_lateral_force_off_the_ground():
    d = np.array([[0.003, -0.002, 0.01], [0.003, -0.002, -0.0005], [0.003, -0.002, -0.2]])
    correction, _, normal = PROGRESSIVE.correction_world(d, K)
    total = correction + (-K * d)  # the law's own force: linear spring plus correction
    assert normal[0] == 0.0 and total[0, 2] == 0.0  # lifted 10 mm: no pull on the ground
    np.testing.assert_array_equal(total[0, :2], 0.0)  # and no friction
    np.testing.assert_allclose(total[1, :2], -K[:2] * d[1, :2] * 0.5 / 4)  # ramp: ½ mm of 4
    np.testing.assert_allclose(total[2, :2], -K[:2] * d[2, :2])  # well in contact: springs
    assert normal[2] > 0


def test_law_jacobian_equals_finite_differences():
    rng = np.random.default_rng(1)
    d = np.column_stack([rng.normal(scale=0.01, size=(40, 2)), rng.uniform(-0.2, 0.03, 40)])
    _, jacobian, _ = PROGRESSIVE.correction_world(d, K)
    eps = 1e-8
    for j in range(3):
        step = np.zeros(3)
        step[j] = eps
        plus = PROGRESSIVE.correction_world(d + step, K)[0]
        minus = PROGRESSIVE.correction_world(d - step, K)[0]
        np.testing.assert_allclose(jacobian[:, :, j], (plus - minus) / (2 * eps), atol=1e-3)


def _loaded_poses(seed, count=6):
    """Poses around the static sag of the 1.5 Hz suspension (≈ 0.1 m) with tilts large
    enough to lift some corners, none on a kink of the law."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        xi = np.concatenate(
            [rng.normal(scale=0.01, size=2), [-0.09], rng.normal(scale=0.08, size=3)]
        )
        out.append(pin.exp6(xi))
    return out


@pytest.mark.parametrize("seed", range(3))
def test_wrench_tangent_equals_finite_differences(seed):
    """∂ΔW/∂ξ for M' = M exp(ξ), geometry exact (the force keeps its world direction)."""
    corners = NonlinearCorners(_suspension(), PROGRESSIVE)
    eps = 1e-7
    for placement in _loaded_poses(seed):
        rot, pos = placement.rotation[None], placement.translation[None]
        _, jacobian, _ = corners.correction_many(rot, pos)
        fd = np.zeros((6, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = eps
            plus, minus = placement * pin.exp6(e), placement * pin.exp6(-e)
            w_plus = corners.correction_many(plus.rotation[None], plus.translation[None])[0][0]
            w_minus = corners.correction_many(minus.rotation[None], minus.translation[None])[0][0]
            fd[:, j] = (w_plus - w_minus) / (2 * eps)
        np.testing.assert_allclose(jacobian[0], fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_wrench_correction_is_the_law_minus_the_linear_springs():
    """ΔW = W_law − W_linear with W_linear the `Suspension` wrench (damping off)."""
    susp = _suspension()
    corners = NonlinearCorners(susp, PROGRESSIVE)
    for placement in _loaded_poses(7):
        rot, pos = placement.rotation, placement.translation
        d = corners.displacements(rot[None], pos[None])[0]
        correction, _, _ = PROGRESSIVE.correction_world(d, K)
        law_world = -K * d + correction
        law_local = law_world @ rot  # Rᵀ f for each corner
        expected = np.concatenate(
            [law_local.sum(axis=0), np.cross(CORNERS, law_local).sum(axis=0)]
        ) - susp.wrench(placement, np.zeros(6))
        got = corners.correction_many(rot[None], pos[None])[0][0]
        np.testing.assert_allclose(got, expected, atol=1e-9 * np.abs(expected).max())


def test_zero_correction_in_the_linear_range():
    """All corners compressed beyond the contact ramp and below the first breakpoint: the
    law is the linear spring, the correction and its tangent are exactly zero."""
    law = CornerLaw(breakpoints=(0.3,), stiffness_ratios=(1.0, 3.0), bump_stop_travel=0.4)
    corners = NonlinearCorners(_suspension(), law)
    placement = pin.exp6(np.array([0.002, -0.001, -0.1, 0.01, -0.02, 0.003]))
    wrench, jacobian, normal = corners.correction_many(
        placement.rotation[None], placement.translation[None]
    )
    assert (normal > 0).all()
    assert not wrench.any() and not jacobian.any()


def test_corner_names_from_their_position():
    assert corner_names(CORNERS) == ("front_left", "rear_left", "rear_right", "front_right")


BAD = [
    ({"stiffness_ratios": (1.0, -2.0), "breakpoints": (0.1,)}, "stiffness_ratios[1]", "> 0"),
    ({"stiffness_ratios": (0.0,)}, "stiffness_ratios[0]", "> 0"),
    ({"breakpoints": (0.1, 0.05), "stiffness_ratios": (1, 2, 3)}, "breakpoints", "increasing"),
    ({"breakpoints": (0.1, 0.1), "stiffness_ratios": (1, 2, 3)}, "breakpoints", "increasing"),
    ({"breakpoints": (0.1,), "stiffness_ratios": (1.0,)}, "stiffness_ratios", "2 ratios"),
    ({"breakpoints": (float("nan"),), "stiffness_ratios": (1, 2)}, "breakpoints[0]", "finite"),
    ({"bump_stop_travel": -0.1}, "bump_stop_travel", "> 0"),
    ({"bump_stop_travel": 0.1, "bump_stop_ratio": 0.0}, "bump_stop_ratio", "> 0"),
    ({"contact_ramp": -1e-3}, "contact_ramp", "≥ 0"),
    ({"lift_off": "yes"}, "lift_off", "true or false"),
]


@pytest.mark.parametrize(("fields", "key", "expected"), BAD, ids=[b[1] for b in BAD])
def test_bad_law_raises_a_spec_error_naming_the_key(fields, key, expected):
    with pytest.raises(SpecError) as info:
        CornerLaw(**fields)
    assert info.value.key == f"vehicle.suspension.nonlinear.{key}"
    assert expected in info.value.expected


def test_law_needs_corner_springs():
    with pytest.raises(ValueError, match="corner-spring"):
        NonlinearCorners(Suspension(damping=np.eye(6), stiffness=np.eye(6)), CornerLaw())
