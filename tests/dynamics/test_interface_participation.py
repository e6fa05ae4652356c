"""Interface DOFs of the flexible links (issue 18): kept by default, dropped only when the
participation check says they carry nothing, and then physically right."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from flexmm.control.system import build_system
from flexmm.dynamics.interface_participation import (
    DROP_THRESHOLD,
    interface_participation,
)
from flexmm.dynamics.simulate import initial_perturbation, simulate
from flexmm.dynamics.system import SystemOptions
from flexmm.dynamics.trajectory import CallableTrajectory, PointToPoint
from flexmm.errors import FlexmmWarning
from flexmm.fem import DOF_NAMES
from flexmm.model.spec import load_spec

ALL_SIX = tuple(DOF_NAMES)

# The post: aluminium tube OD 50 / ID 46 mm, 0.5 m (the 3-D check arm's post).
POST = {"length": 0.5, "od": 0.05, "id": 0.046, "E": 69e9, "nu": 0.33, "rho": 2700.0}
DISC_INERTIA = 1.0  # kg·m², polar inertia of the disc on the post's top (≈ 4000 x the tube's)


def _post_spec(tmp_path, joint_stiffness=None):
    """A vertical tube spun about its own axis (z) by a revolute joint at its foot, a disc
    (2 kg, polar inertia DISC_INERTIA) on its top; the URDF inertia of the post is the FE
    tube's own, so tuning adds nothing."""
    from flexmm.fem import Material, circular_tube, straight_link

    p = POST
    material = Material.from_poisson_ratio(p["E"], p["nu"], p["rho"])
    body = straight_link(
        (0, 0, 0), (0, 0, p["length"]), 10, circular_tube(p["od"], p["id"], p["nu"]), material
    )
    props = body.mass_properties()
    inertia = props.inertia
    urdf = f"""<?xml version="1.0"?>
<robot name="post">
  <link name="base"><inertial><origin xyz="0 0 0"/><mass value="10"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="post"><inertial><origin xyz="0 0 {float(props.center_of_mass[2])!r}"/>
    <mass value="{float(props.mass)!r}"/>
    <inertia ixx="{float(inertia[0, 0])!r}" ixy="0" ixz="0" iyy="{float(inertia[1, 1])!r}"
             iyz="0" izz="{float(inertia[2, 2])!r}"/></inertial></link>
  <link name="disc"><inertial><origin xyz="0 0 0"/><mass value="2"/>
    <inertia ixx="0.6" ixy="0" ixz="0" iyy="0.6" iyz="0" izz="{DISC_INERTIA}"/></inertial>
  </link>
  <joint name="spin" type="revolute"><parent link="base"/><child link="post"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="1000" velocity="1000" lower="-1000" upper="1000"/></joint>
  <joint name="disc_joint" type="fixed"><parent link="post"/><child link="disc"/>
    <origin xyz="0 0 {p["length"]}"/></joint>
</robot>
"""
    (tmp_path / "post.urdf").write_text(urdf)
    joint = "" if joint_stiffness is None else f"joint_stiffness = {list(joint_stiffness)}"
    (tmp_path / "post.toml").write_text(f"""
[model]
urdf = "post.urdf"
vehicle_link = "base"
tip_link = "disc"
arm_joints = ["spin"]
gravity = [0.0, 0.0, 0.0]
[vehicle]
locked = true
[vehicle.suspension]
corners = [[1, 1, 0], [-1, 1, 0], [0, -1, 0]]
[control]
[motion]
pose_a_deg = [0.0]
pose_b_deg = [0.0]
[flexible.post]
elements = 10
normal_modes = 2
outer_diameter = {p["od"]}
inner_diameter = {p["id"]}
youngs_modulus = {p["E"]}
poisson_ratio = {p["nu"]}
density = {p["rho"]}
damping_ratio = 0.0
{joint}
""")
    return load_spec(tmp_path / "post.toml"), float(inertia[2, 2])


def _spin_up(rate, acceleration):
    """Joint angle ω₀ t + ½ α t²: the post spinning at ω₀ and speeding up at α."""
    return CallableTrajectory(
        lambda t: (
            np.array([rate * t + 0.5 * acceleration * t**2]),
            np.array([rate + acceleration * t]),
            np.array([acceleration]),
        ),
        1.0,
        1,
    )


@pytest.mark.parametrize("joint_k", (None, 2.0e4))
def test_post_twists_under_the_discs_torque_as_gj_over_l_says(tmp_path, joint_k):
    """A post spinning at 20 rad/s and speeding up at α = 50 rad/s²: its top twists back by
    θ = α L (I_disc + I_tube / 2) / (G J) (the disc's torque I α at the end, the tube's own
    polar inertia spread along it), plus α (I_disc + I_tube) / k through a joint spring k in
    series. The perturbation model's static deflection and the participation check's
    interface displacement both give it."""
    stiffness = None if joint_k is None else (1e9, 1e9, 1e9, joint_k, joint_k, joint_k)
    spec, tube_inertia = _post_spec(tmp_path, stiffness)
    alpha = 50.0
    system = build_system(
        spec,
        SystemOptions(locked=True, flexible=True),
        _spin_up(20.0, alpha),
        controller=None,
    )
    p = POST
    shear = p["E"] / (2 * (1 + p["nu"]))
    polar = math.pi / 32 * (p["od"] ** 4 - p["id"] ** 4)
    expected = -alpha * p["length"] * (DISC_INERTIA + tube_inertia / 2) / (shear * polar)
    if joint_k is not None:
        expected -= alpha * (DISC_INERTIA + tube_inertia) / joint_k
    x0 = initial_perturbation(system)
    twist = x0[system.perturbation.layout.index("post.rz")]
    print(f"twist {twist:.6e} rad, expected {expected:.6e} rad")
    assert twist == pytest.approx(expected, rel=1e-6)
    check = interface_participation(system)
    assert check.interface_displacement[0, 0, 5] == pytest.approx(expected, rel=1e-6)
    # no other interface DOF moves: the disc sits on the axis, the tube is axisymmetric
    others = np.delete(np.abs(x0[: len(ALL_SIX)]), DOF_NAMES.index("rz"))
    assert others.max() < 1e-9 * abs(expected)


def _paper_with(paper_spec, **dofs):
    links = tuple(
        dataclasses.replace(f, boundary_dofs=tuple(dofs.get(f.link, ALL_SIX)))
        for f in paper_spec.flexible
    )
    return dataclasses.replace(paper_spec, flexible=links)


@pytest.mark.parametrize("modes", (0, 2))
def test_a_planar_motion_keeps_the_out_of_plane_dofs_at_zero(paper_spec, modes):
    """Joint 1 held at 0: joints 2 and 3 swing the arm in the vertical plane of link 1's
    x and z axes, gravity in that plane. With all six interface DOFs kept, the out-of-plane
    ones (link 1: uy, rx, rz; links 2, 3, whose xy plane is that plane: uz, rx, ry) stay at
    zero (round-off) while the in-plane ones deflect.

    Links 2 and 3 keep 0 or 2 fixed-interface modes: a tube's bending modes come in
    degenerate pairs, and one mode alone (the sidecar's) is whichever combination of the
    pair the eigensolver returns, which leaves a 1e-6 out-of-plane coupling."""
    spec = _paper_with(paper_spec)
    spec = dataclasses.replace(
        spec,
        flexible=tuple(
            dataclasses.replace(f, normal_modes=modes if f.normal_modes else 0)
            for f in spec.flexible
        ),
    )
    motion = PointToPoint((0.0, math.radians(30), math.radians(-60)), (0.0, 0.0, 0.0), 2.5)
    system = build_system(spec, SystemOptions(locked=True, flexible=True), motion)
    result = simulate(system)
    names = system.perturbation.layout.names
    coordinates = result.extra["coordinates"]
    out_of_plane = {"link1": ("uy", "rx", "rz"), "link2": ("uz", "rx", "ry")}
    out_of_plane["link3"] = out_of_plane["link2"]
    out, inside = [], []
    for k, name in enumerate(names):
        link, _, dof = name.partition(".")
        if dof in ALL_SIX:
            (out if dof in out_of_plane[link] else inside).append(k)
    assert len(out) == 9 and len(inside) == 9
    in_plane = np.abs(coordinates[:, inside]).max()
    assert in_plane > 1e-4  # 0.1 mm or 0.1 mrad: the in-plane DOFs really deflect
    assert np.abs(coordinates[:, out]).max() < 1e-12 * in_plane
    assert result.tip_position[:, 1].std() < 1e-12  # the tip stays in the plane y = 0


def test_dropping_the_twist_of_link1_raises_a_warning_that_names_it(paper_spec):
    """The shipped model before issue 18 (bending DOFs only): link 1's twist carries ≈ 46 %
    of S3's quasi-static tip deflection (joint 1's acceleration torque through the twist
    and the joint spring about it), link 2's rx ≈ 7 %."""
    from flexmm.studies.cases import case_system

    bending = _paper_with(
        paper_spec,
        link1=("ux", "uy", "rx", "ry"),
        link2=("uy", "uz", "ry", "rz"),
        link3=("uy", "uz", "ry", "rz"),
    )
    with pytest.warns(FlexmmWarning) as caught:
        case_system("S3", bending, "reported_errors")
    messages = [str(w.message) for w in caught]
    assert any("'link1'" in m and "'rz'" in m for m in messages)
    assert any("'link2'" in m and "'rx'" in m for m in messages)
    # the axial DOFs dropped here carry < 1 %: not named
    assert not any("'ux'" in m and "'link2'" in m for m in messages)


def test_dropping_only_what_carries_nothing_is_silent(paper_spec):
    """Axial stretch carries < 1 % (measured: ≤ 0.3 %): dropping it warns of nothing."""
    from flexmm.studies.cases import case_system

    no_axial = _paper_with(
        paper_spec,
        link1=("ux", "uy", "rx", "ry", "rz"),
        link2=("uy", "uz", "rx", "ry", "rz"),
        link3=("uy", "uz", "rx", "ry", "rz"),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", FlexmmWarning)
        system = case_system("S4", no_axial, "reported_errors")
    check = interface_participation(system)
    assert check.share_of("link1", "uz") < DROP_THRESHOLD
    assert check.share_of("link2", "ux") < DROP_THRESHOLD
    assert check.share_of("link1", "rz") > 0.05


@pytest.mark.parametrize("case", ("S3", "S4", "S5"))
@pytest.mark.parametrize("calibration", ("design_rule", "reported_errors"))
def test_the_paper_model_keeps_every_dof_the_check_asks_for(paper_spec, case, calibration):
    """The reproduction runs on the sidecar's interface: all six DOFs of every link, so
    nothing is dropped and the check's shares of the DOFs that matter are what is kept."""
    from flexmm.studies.cases import case_system

    for link in paper_spec.flexible:
        assert tuple(sorted(link.boundary_dofs)) == tuple(sorted(ALL_SIX))
    with warnings.catch_warnings():
        warnings.simplefilter("error", FlexmmWarning)
        system = case_system(case, paper_spec, calibration)
    check = interface_participation(system)
    assert check.kept.all()
    assert check.offending() == []
    # the twist of link 1 carries joint 1's acceleration torque: more than 5 % everywhere
    assert check.share_of("link1", "rz") > 0.05
