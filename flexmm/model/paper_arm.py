"""The paper's mobile manipulator: a 3-joint arm on a 250 kg vehicle.

Given by the paper (Table 1 and text): three revolute joints θ1 (vertical), θ2, θ3 (parallel
horizontal axes); thin-walled tube links OD 0.2 m, ID 0.196 m, lengths 0.5, 0.75, 0.75 m;
link mass and inertia of Table 1; actuators 20, 50, 20 kg; payload 25 kg; vehicle 250 kg,
(88.5, 26.0, 104.0) kg·m².

Chosen here, each with its reason:

* DH table ``d1 = 0.5, α1 = 90°; a2 = 0.75; a3 = 0.75``: the classic articulated arm that fits
  Fig. 2. Table 1's inertias are then expressed in the DH link frames: link 1's small
  inertia (0.2) is about y1, the vertical tube axis; links 2 and 3 have theirs about x2, x3.
* Centre of mass of every tube at mid-length (uniform tube; the paper gives no offset).
* Actuator i sits on the axis of joint i: actuator 1 (20 kg) on the vehicle deck under
  joint 1 (its stator is bolted to the vehicle), actuator 2 (50 kg) at the top of link 1,
  actuator 3 (20 kg) at the distal end of link 2.  Their inertia: solid spheres of the
  tube's radius (0.1 m); the paper gives none.
* Payload: 25 kg solid sphere of radius 0.1 m centred on the tip (origin of DH frame 3).
* Vehicle: Table 1's inertias are exactly those of a uniform box 1.0 × 2.0 × 0.5 m (X × Y ×
  Z) of 250 kg (I = m(b² + c²)/12 ...), so the vehicle is drawn as that box with its frame at
  its centre of mass.
* The arm is mounted at the centre of the top deck, (0, 0, 0.25) m in the vehicle frame: the
  paper's Fig. 2 shows it on top; the centre is the neutral choice (a yaw moment then comes
  only from joint 1's reaction torque, which is what the small 0.014° yaw of the paper
  suggests).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flexmm.model.arm_description import ArmDescription, Attachment, MassProperties, solid_sphere
from flexmm.model.dh import DHRow

__all__ = [
    "HEAVY_PAYLOAD_MASS",
    "PAPER_LINK_INNER_DIAMETER",
    "PAPER_LINK_OUTER_DIAMETER",
    "PAPER_PAYLOAD_MASS",
    "heavy_payload_urdf_path",
    "models_dir",
    "paper_arm",
    "paper_spec_path",
    "paper_urdf_path",
]

PAPER_LINK_OUTER_DIAMETER = 0.2  # m (paper, Fig. 3)
PAPER_LINK_INNER_DIAMETER = 0.196  # m (paper, Fig. 3)
_ACTUATOR_RADIUS = 0.1  # m: a sphere of the tube's radius (chosen)
_PAYLOAD_RADIUS = 0.1  # m: 25 kg steel-dense sphere (chosen)
PAPER_PAYLOAD_MASS = 25.0  # kg (paper)
#: Payload of the lift-off case S5L (`flexmm.studies.cases`), kg: 4 x the paper's, enough for a
#: wheel to leave the ground in the fastest manoeuvre joint 1's rate limit allows.
HEAVY_PAYLOAD_MASS = 100.0


def paper_arm(payload_mass: float = PAPER_PAYLOAD_MASS) -> ArmDescription:
    """The paper's arm and vehicle as an `ArmDescription`; ``payload_mass`` (kg) changes the
    payload sphere's mass (same radius), e.g. `HEAVY_PAYLOAD_MASS`."""
    lengths = (0.5, 0.75, 0.75)
    dh = (
        DHRow(d=lengths[0], a=0.0, alpha=np.pi / 2),
        DHRow(d=0.0, a=lengths[1], alpha=0.0),
        DHRow(d=0.0, a=lengths[2], alpha=0.0),
    )
    links = (
        MassProperties.principal(7.4, 1.6, 0.2, 1.6, com=(0.0, -lengths[0] / 2, 0.0)),
        MassProperties.principal(11.1, 0.1, 4.8, 4.8, com=(-lengths[1] / 2, 0.0, 0.0)),
        MassProperties.principal(11.1, 0.2, 4.7, 4.7, com=(-lengths[2] / 2, 0.0, 0.0)),
    )
    attachments = (
        Attachment("actuator_1", 0, solid_sphere(20.0, _ACTUATOR_RADIUS)),
        Attachment("actuator_2", 1, solid_sphere(50.0, _ACTUATOR_RADIUS)),
        Attachment("actuator_3", 2, solid_sphere(20.0, _ACTUATOR_RADIUS)),
        Attachment("payload", 3, solid_sphere(payload_mass, _PAYLOAD_RADIUS)),
    )
    return ArmDescription(
        name="paper_mobile_manipulator",
        dh=dh,
        joint_names=("joint1", "joint2", "joint3"),
        link_names=("link1", "link2", "link3"),
        links=links,
        link_lengths=lengths,
        link_radius=PAPER_LINK_OUTER_DIAMETER / 2,
        link_axes=((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
        attachments=attachments,
        vehicle_name="vehicle",
        vehicle=MassProperties.principal(250.0, 88.5, 26.0, 104.0),
        vehicle_size=(1.0, 2.0, 0.5),
        mount_xyz=(0.0, 0.0, 0.25),
        tip_name="payload",
        tip_frame=3,
        tip_xyz=(0.0, 0.0, 0.0),
    )


def models_dir() -> Path:
    """The repository's ``models/`` folder, or the copy installed inside the package."""
    here = Path(__file__).resolve()
    for candidate in (here.parents[2] / "models", here.parents[1] / "models"):
        if (candidate / "paper_arm.urdf").is_file():
            return candidate
    return here.parents[1] / "models"


def paper_urdf_path() -> Path:
    """Path of the committed, generated URDF of the paper's robot."""
    return models_dir() / "paper_arm.urdf"


def heavy_payload_urdf_path() -> Path:
    """Path of the committed, generated URDF of the paper's robot with the
    `HEAVY_PAYLOAD_MASS` payload (``paper_arm(HEAVY_PAYLOAD_MASS)``)."""
    return models_dir() / "paper_arm_heavy_payload.urdf"


def paper_spec_path() -> Path:
    """Path of the paper's sidecar spec (TOML)."""
    return models_dir() / "paper_arm.toml"
