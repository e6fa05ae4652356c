"""The classic spin-up beam (Kane, Ryan & Banerjee 1987; Wu & Haug 1988) as a flexmm system:
a benchmark of the flexible layer and of geometric stiffening.

A uniform beam, L = 8 m, EI = 566.7 N m², EA = 5.03e6 N, ρA = 0.2019 kg/m, clamped to a hub
of zero radius in the horizontal plane (no gravity) whose angle follows the spin-up

    θ(t) = Ω_s/T_s (t²/2 + (T_s/2π)² (cos(2πt/T_s) − 1)),   t ≤ T_s,
    θ(t) = Ω_s (t − T_s/2),                                  t > T_s,

T_s = 15 s, Ω_s = 4 rad/s, simulated 30 s. Ω_s is above the beam's first bending frequency
(2.9 rad/s): without the stiffening of its centrifugal tension the linear model softens and
runs away, the classic failure of linear flexible-multibody codes that Kane et al. showed.

Use::

    system = spin_up_system(folder)      # writes spinup.urdf + spinup.toml into folder
    result = flexmm.simulate(system)
    deflection = tip_deflection(result)  # m, transverse to the rotating beam axis

The beam's section is a tube (inner radius half the outer) with these EI, EA and ρA
(R² + r² = 4 EI/EA, E = EA/A, ρ = ρA/A); torsion and out-of-plane bending are not excited.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from flexmm.control.system import build_system
from flexmm.dynamics.system import RobotSystem, SystemOptions
from flexmm.dynamics.trajectory import CallableTrajectory
from flexmm.fem import Material, circular_tube, straight_link
from flexmm.model.spec import load_spec
from flexmm.results import SimulationResult

__all__ = [
    "EA",
    "EI",
    "LENGTH",
    "OMEGA_S",
    "RHO_A",
    "T_END",
    "T_S",
    "spin",
    "spin_up_system",
    "tip_deflection",
]

LENGTH, EI, EA, RHO_A = 8.0, 566.7, 5.03e6, 0.2019
T_S, OMEGA_S, T_END = 15.0, 4.0, 30.0


def spin(t):
    """θ, θ̇, θ̈ of the spin-up, arrays like t."""
    t = np.asarray(t, dtype=float)
    w = 2 * np.pi / T_S
    during = t <= T_S
    theta = np.where(
        during,
        OMEGA_S / T_S * (t * t / 2 + (np.cos(w * t) - 1) / (w * w)),
        OMEGA_S * (t - T_S / 2),
    )
    rate = np.where(during, OMEGA_S / T_S * (t - np.sin(w * t) / w), OMEGA_S)
    accel = np.where(during, OMEGA_S / T_S * (1 - np.cos(w * t)), 0.0)
    return theta, rate, accel


def _section(ratio: float = 0.5):
    """Outer and inner diameter, E and ρ of a tube (inner/outer radius ``ratio``) with the
    beam's EI, EA and ρA: I/A = (R² + r²)/4 = EI/EA."""
    outer = math.sqrt(4 * EI / EA / (1 + ratio**2))
    area = math.pi * outer**2 * (1 - ratio**2)
    return 2 * outer, 2 * ratio * outer, EA / area, RHO_A / area


def spin_up_system(
    folder: str | Path,
    elements: int = 8,
    modes: int = 4,
    step: float = 2.5e-3,
    *,
    geometric_stiffening: bool = True,
) -> RobotSystem:
    """The spin-up beam as a `RobotSystem` (its URDF and sidecar written into ``folder``):
    ``elements`` beam elements, ``modes`` fixed-interface modes, the hub prescribed."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)

    diameter, inner, youngs, density = _section()
    material = Material.from_poisson_ratio(youngs, 0.3, density)
    body = straight_link(
        (0, 0, 0), (LENGTH, 0, 0), elements, circular_tube(diameter, inner, 0.3), material
    )
    props = body.mass_properties()
    inertia = props.inertia
    (folder / "spinup.urdf").write_text(f"""<?xml version="1.0"?>
<robot name="spinup">
  <link name="hub"><inertial><origin xyz="0 0 0"/><mass value="10"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="beam"><inertial><origin xyz="{float(props.center_of_mass[0])!r} 0 0"/>
    <mass value="{float(props.mass)!r}"/>
    <inertia ixx="{float(inertia[0][0])!r}" ixy="0" ixz="0" iyy="{float(inertia[1][1])!r}"
             iyz="0" izz="{float(inertia[2][2])!r}"/></inertial></link>
  <link name="tip"/>
  <joint name="hub_joint" type="revolute"><parent link="hub"/><child link="beam"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="1000" velocity="100" lower="-1000" upper="1000"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="beam"/><child link="tip"/>
    <origin xyz="{LENGTH} 0 0"/></joint>
</robot>
""")
    (folder / "spinup.toml").write_text(f"""
[model]
urdf = "spinup.urdf"
vehicle_link = "hub"
tip_link = "tip"
arm_joints = ["hub_joint"]
gravity = [0.0, 0.0, 0.0]
[vehicle]
locked = true
[motion]
pose_a_deg = [0.0]
pose_b_deg = [0.0]
settle = {T_END - T_S}
[simulation]
step = {step}
[flexible.beam]
elements = {elements}
normal_modes = {modes}
outer_diameter = {diameter!r}
inner_diameter = {inner!r}
youngs_modulus = {youngs!r}
poisson_ratio = 0.3
density = {density!r}
damping_ratio = 0.0
""")
    spec = load_spec(folder / "spinup.toml")

    def command(t):
        theta, rate, accel = spin(t)
        return theta[:, None], rate[:, None], accel[:, None]

    trajectory = CallableTrajectory(command, T_S, 1, vectorised=True)
    options = SystemOptions(locked=True, flexible=True, geometric_stiffening=geometric_stiffening)
    return build_system(spec, options, trajectory, controller=None)  # the hub prescribed


def tip_deflection(result: SimulationResult) -> np.ndarray:
    """The tip's deflection transverse to the rotating beam axis, −sin θ x + cos θ y, m."""
    theta = spin(result.t)[0]
    tip = result.tip_position
    return np.asarray(-np.sin(theta) * tip[:, 0] + np.cos(theta) * tip[:, 1])
