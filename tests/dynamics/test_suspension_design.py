"""Suspension design by mode shape: tracked X, Y, Z frequencies of coupled rigid-body modes,
and the named error with the nearest reachable targets when the corners cannot meet them."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
import scipy.optimize

from flexmm.dynamics.suspension_design import (
    SuspensionTargetsError,
    design_suspension,
    rigid_vehicle_modes,
    target_clusters,
    tracked_frequencies,
)
from flexmm.errors import FlexmmError
from flexmm.model.paper_arm import models_dir
from flexmm.model.robot import build_models
from flexmm.model.spec import load_spec
from flexmm.model.suspension import Suspension

NAMES = ("x", "y", "z", "rx", "ry", "rz")
TARGETS = np.array([10.0, 10.0, 1.5])


@pytest.fixture(scope="module", params=["ur5", "ur10"])
def ur_design(request, tmp_path_factory):
    """The shipped UR5 sidecar with ``model.arm`` the UR5 or the UR10, rigid (its
    [flexible.*] tables cut): the arm, its models, its design pose and its design."""
    text = (models_dir() / "ur5_on_vehicle.toml").read_text()
    assert 'arm = "ur5"' in text
    text = text.replace('arm = "ur5"', f'arm = "{request.param}"')
    path = tmp_path_factory.mktemp(request.param) / "arm_on_vehicle.toml"
    path.write_text(text[: text.index("[flexible.")])
    spec = load_spec(path)
    models = build_models(spec)
    pose = spec.pose(spec.suspension.design_pose)
    return request.param, models, pose, design_suspension(spec.suspension, models, pose)


@pytest.fixture(scope="module")
def paper(paper_spec, paper_models):
    return paper_spec, paper_models, paper_spec.pose(paper_spec.suspension.design_pose)


def _linearised(models, suspension: Suspension, joints: np.ndarray):
    """Independent of the design: the rest of the rigid robot on ``suspension`` by Newton
    on gravity − wrench from the reference pose, then M and K there (Pinocchio's gravity
    derivative plus the springs' tangent) and the generalised eigenproblem."""
    model = models.floating
    data = model.createData()
    q = pin.neutral(model)
    q[2] = 0.0
    q[7:] = joints
    for _ in range(100):
        placement = pin.XYZQUATToSE3(q[:7])
        residual = pin.computeGeneralizedGravity(model, data, q)[:6] - suspension.wrench(
            placement, np.zeros(6)
        )
        if np.abs(residual).max() < 1e-9:
            break
        tangent = pin.computeGeneralizedGravityDerivatives(model, data, q)[
            :6, :6
        ] + suspension.stiffness_at(placement)
        step = np.zeros(model.nv)
        step[:6] = -np.linalg.solve(tangent, residual)
        q = pin.integrate(model, q, step)
    else:
        raise AssertionError("no rest found")
    mass = pin.crba(model, data, q)[:6, :6]
    mass = np.triu(mass) + np.triu(mass, 1).T
    stiffness = pin.computeGeneralizedGravityDerivatives(model, data, q)[
        :6, :6
    ] + suspension.stiffness_at(pin.XYZQUATToSE3(q[:7]))
    stiffness = 0.5 * (stiffness + stiffness.T)
    eigval, modes = scipy.linalg.eigh(stiffness, mass)
    return np.sqrt(eigval) / (2 * np.pi), modes, mass, stiffness


def _tracked_by_rayleigh(modes, mass, stiffness, clusters):
    """The module's definition, written out again: modes named by the assignment of
    largest total kinetic-energy share; in each cluster, the Rayleigh quotient of the
    M-orthogonal projection of each translation on the cluster's modes."""
    share = modes * (mass @ modes)
    coordinate, mode = scipy.optimize.linear_sum_assignment(-share)
    name_of = {int(i): NAMES[int(c)] for c, i in zip(coordinate, mode, strict=True)}
    frequencies, shapes = {}, {}
    for cluster in clusters:
        phi = modes[:, [i for i in range(6) if name_of[i] in cluster]]
        for axis in cluster:
            e = np.zeros(6)
            e[NAMES.index(axis)] = 1.0
            u = phi @ (phi.T @ mass @ e)  # projection of the rigid translation
            frequencies[axis] = np.sqrt((u @ stiffness @ u) / (u @ mass @ u)) / (2 * np.pi)
            shapes[axis] = u / np.sqrt(u @ mass @ u)
    return np.array([frequencies[a] for a in "xyz"]), shapes, name_of


def test_ur5_and_ur10_meet_symmetric_targets_in_the_independent_linearisation(ur_design):
    """10/10/1.5 Hz for a UR5 and a UR10 on the paper's 250 kg vehicle (the UR10 was
    refused, "no mode is dominated by translation x"): the rest and modes of the designed
    springs, found again here, give X, Y, Z within 1e-6."""
    _, models, pose, design = ur_design
    freqs, modes, mass, stiffness = _linearised(models, design.suspension, pose)
    np.testing.assert_allclose(freqs, design.frequencies, rtol=1e-7)
    tracked, _, _ = _tracked_by_rayleigh(modes, mass, stiffness, design.clusters)
    assert design.clusters == (("x", "y"), ("z",))
    np.testing.assert_allclose(tracked, TARGETS, rtol=1e-6)
    np.testing.assert_allclose(design.tracked, TARGETS, rtol=1e-9)
    assert design.frequency_of("x") == pytest.approx(10.0, rel=1e-9)


def test_the_ur10_x_and_y_modes_mix_so_no_mode_is_dominated_by_x(ur_design):
    """Why a per-mode "X mode" does not exist for the UR10: its two 10 Hz modes each carry
    x and y kinetic energy in comparable shares, y the larger in both."""
    arm, models, pose, design = ur_design
    freqs, modes, mass, _ = _linearised(models, design.suspension, pose)
    share = modes * (mass @ modes)
    pair = [i for i, name in enumerate(design.dominant) if name in ("x", "y")]
    assert np.all(np.abs(freqs[pair] - 10.0) < 0.1)  # near-coincident, not coincident
    assert abs(freqs[pair[1]] - freqs[pair[0]]) > 0.01
    if arm == "ur10":
        assert np.all(share[0, pair] > 0.25) and np.all(share[1, pair] > 0.25)
        largest = [NAMES[int(np.argmax(share[:, i]))] for i in range(6)]
        assert "x" not in largest


def test_the_tracked_x_shape_is_the_clusters_most_x_direction(ur_design):
    """The tracked X shape u_x: its largest kinetic-energy share is in x, and no other
    combination of the cluster's modes has a larger x participation |vᵀ M e_x| / |v|_M
    (u_x is the M-orthogonal projection of e_x on the cluster)."""
    _, models, pose, design = ur_design
    freqs, modes, mass, stiffness = _linearised(models, design.suspension, pose)
    _, shapes, name_of = _tracked_by_rayleigh(modes, mass, stiffness, design.clusters)
    pair = [i for i in range(6) if name_of[i] in ("x", "y")]
    for axis in ("x", "y"):
        u = shapes[axis]
        share = u * (mass @ u)
        assert NAMES[int(np.argmax(share))] == axis
        best = abs(u @ mass[:, NAMES.index(axis)])
        angles = np.linspace(0, np.pi, 181)
        for angle in angles:
            v = modes[:, pair] @ np.array([np.cos(angle), np.sin(angle)])
            assert abs(v @ mass[:, NAMES.index(axis)]) <= best * (1 + 1e-12)
    _, library_shapes = tracked_frequencies(freqs, modes, mass, design.clusters)
    for k, axis in enumerate("xyz"):
        np.testing.assert_allclose(library_shapes[:, k], shapes[axis], atol=1e-9)


def test_tracked_frequencies_do_not_depend_on_the_basis_of_coincident_modes(paper):
    """The paper's X and Y modes are coincident (10 and 10 Hz): any rotation of the pair is
    an eigenbasis, and gives the same tracked frequencies."""
    spec, models, pose = paper
    design = design_suspension(spec.suspension, models, pose)
    freqs, modes, mass, _ = rigid_vehicle_modes(models, design.suspension, design.equilibrium)
    pair = [design.dominant.index("x"), design.dominant.index("y")]
    assert freqs[pair[1]] == pytest.approx(freqs[pair[0]], rel=1e-12)
    reference, _ = tracked_frequencies(freqs, modes, mass, design.clusters)
    for angle in (0.3, 1.0, 2.5):
        c, s = np.cos(angle), np.sin(angle)
        rotated = modes.copy()
        rotated[:, pair] = modes[:, pair] @ np.array([[c, -s], [s, c]])
        tracked, _ = tracked_frequencies(freqs, rotated, mass, design.clusters)
        np.testing.assert_allclose(tracked, reference, rtol=1e-12)


def test_the_papers_design_is_unchanged(paper):
    """The per-mode design of the paper's robot (kx, ky, kz before the shape tracking, as
    recorded in S5's metadata) to 1e-9: its x and y modes do not couple."""
    spec, models, pose = paper
    design = design_suspension(spec.suspension, models, pose)
    np.testing.assert_allclose(
        design.suspension.corner_stiffness,
        [230678.86705191378, 225622.19001011425, 8011.68799060374],
        rtol=1e-9,
    )
    assert design.dominant == ("ry", "z", "rx", "x", "y", "rz")
    np.testing.assert_allclose(design.tracked, TARGETS, rtol=1e-9)
    np.testing.assert_allclose(design.frequencies[[3, 4, 1]], TARGETS, rtol=1e-9)


@pytest.mark.parametrize("scale", [0.41, 0.46, 0.47, 0.50, 0.52])
def test_a_small_footprint_soft_in_tilt_still_gets_its_design(paper, scale):
    """The paper's corners drawn in to ``scale`` of their footprint: the tilt modes fall to
    0.76-1.0 Hz and the vehicle's rest tilts far from the unloaded pose. A full Newton step
    of the rest from there ran away (these scales failed with 'no stable rest'); halved
    until the residual falls it converges, and the targets are met."""
    spec, models, pose = paper
    wheelbase, track = spec.suspension.footprint
    suspension = spec.suspension.with_footprint(scale * wheelbase, scale * track)
    design = design_suspension(suspension, models, pose)
    np.testing.assert_allclose(design.tracked, TARGETS, rtol=1e-9)
    assert design.frequencies.min() > 0.7


def test_unreachable_targets_name_the_target_and_the_nearest_reachable_ones(paper):
    """X = Y = 3 Hz, Z = 1.5 Hz on the paper's robot: the y-translation mode would change
    places with roll. The error names Y, meets X and Z, and its nearest targets are met by
    the springs it gives (checked on the independent linearisation) and by a new design."""
    spec, models, pose = paper
    susp = dataclasses.replace(spec.suspension, frequency_x=3.0, frequency_y=3.0)
    with pytest.raises(SuspensionTargetsError) as info:
        design_suspension(susp, models, pose)
    error = info.value
    assert isinstance(error, FlexmmError)
    assert error.unmet == ("y",)
    assert error.nearest is not None and error.corner_stiffness is not None
    assert error.nearest[0] == pytest.approx(3.0, rel=1e-6)
    assert error.nearest[2] == pytest.approx(1.5, rel=1e-6)
    assert 3.2 < error.nearest[1] < 3.6
    text = str(error)
    assert "cannot meet Y 3 Hz" in text and "Nearest reachable targets" in text
    assert "rx" in error.reason  # the mode it would swap with
    assert pickle.loads(pickle.dumps(error)).args == error.args

    springs = Suspension(
        damping=np.zeros((6, 6)),
        corners=np.array(susp.corners),
        corner_stiffness=np.array(error.corner_stiffness),
    )
    _, modes, mass, stiffness = _linearised(models, springs, pose)
    clusters = target_clusters(error.nearest)
    tracked, _, _ = _tracked_by_rayleigh(modes, mass, stiffness, clusters)
    np.testing.assert_allclose(tracked, error.nearest, rtol=1e-6)

    fx, fy, fz = error.nearest
    nearest = dataclasses.replace(susp, frequency_x=fx, frequency_y=fy, frequency_z=fz)
    again = design_suspension(nearest, models, pose)
    np.testing.assert_allclose(again.tracked, error.nearest, rtol=1e-6)


def test_a_translation_below_pitch_is_refused_with_the_nearest_targets(paper):
    """X = 1 Hz on the paper's robot puts the x-translation among pitch and heave (0.9 and
    1.5 Hz) and they swap shapes; the error says which targets go and how far."""
    spec, models, pose = paper
    susp = dataclasses.replace(spec.suspension, frequency_x=1.0)
    with pytest.raises(SuspensionTargetsError) as info:
        design_suspension(susp, models, pose)
    error = info.value
    assert error.unmet and set(error.unmet) <= {"x", "z"}
    assert error.nearest is not None
    for axis, target, nearest in zip("xyz", error.targets, error.nearest, strict=True):
        if axis not in error.unmet:
            assert nearest == pytest.approx(target, rel=1e-6)
        else:
            assert abs(np.log(nearest / target)) > 1e-3


def test_target_clusters():
    assert target_clusters([10.0, 10.0, 1.5]) == (("x", "y"), ("z",))
    assert target_clusters([10.0, 10.5, 1.5]) == (("x", "y"), ("z",))
    assert target_clusters([10.0, 12.0, 1.5]) == (("x",), ("y",), ("z",))
    assert target_clusters([1.5, 10.0, 1.5]) == (("x", "z"), ("y",))
    assert target_clusters([10.0, 10.0, 10.5]) == (("x", "y", "z"),)
