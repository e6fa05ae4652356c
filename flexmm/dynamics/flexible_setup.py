"""Assembly of a robot with flexible links: the Pinocchio model with elastic joints, the
reduced FE links, and the layout of the perturbation coordinates."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from flexmm.dynamics.coordinates import VEHICLE_NAMES, CoordinateLayout
from flexmm.dynamics.flexible import FlexibleLink, build_flexible_link, link_mass_properties
from flexmm.errors import SpecError
from flexmm.fem import DOF_NAMES
from flexmm.fem import MassProperties as FEMassProperties
from flexmm.model.flexible_urdf import FlexibleInterface, elastic_joint_name, flexible_urdf
from flexmm.model.robot import RobotModels, build_models
from flexmm.model.spec import RobotSpec

__all__ = ["FlexibleAttachment", "FlexibleSetup", "flexible_setup", "tube_inertia_changes"]


@dataclass(frozen=True)
class FlexibleAttachment:
    """Where a flexible link sits in the Pinocchio model and the coordinate vector.

    Attributes:
        link: its invariants.
        joint_id: Pinocchio joint that moves the link.
        elastic_joint_id: Pinocchio joint at its distal interface.
        eta: indices of η (Ψ's columns) in the full coordinate vector.
    """

    link: FlexibleLink
    joint_id: int
    elastic_joint_id: int
    eta: np.ndarray


@dataclass(frozen=True)
class FlexibleSetup:
    """A robot with flexible links, ready for the perturbation equations.

    Attributes:
        models: Pinocchio models with an elastic 6-DOF joint at each flexible link's distal
            interface (``<link>__elastic``).
        attachments: the reduced FE links and where they attach.
        layout: the perturbation coordinates (vehicle, joints, kept interface DOFs, modes).
        kept: indices of the full coordinates (Pinocchio's velocity vector, then the modal
            coordinates) that are perturbation coordinates: interface DOFs that are not
            Craig-Bampton boundary DOFs are held rigid and dropped.
        n_full: size of the full coordinate vector.
    """

    models: RobotModels
    attachments: tuple[FlexibleAttachment, ...]
    layout: CoordinateLayout
    kept: np.ndarray
    n_full: int


def _flexible_models(spec: RobotSpec) -> tuple[tuple[FlexibleInterface, ...], RobotModels]:
    """The spec's flexible links' interfaces and the Pinocchio models with their elastic
    joints (the links' inertias still the URDF's)."""
    text, interfaces = flexible_urdf(
        spec.model.urdf,
        tuple(f.link for f in spec.flexible),
        spec.model.tip_link,
        spec.model.urdf_text,
    )
    return tuple(interfaces), build_models(spec, text)


def _inertia(properties: FEMassProperties) -> pin.Inertia:
    return pin.Inertia(properties.mass, properties.center_of_mass, properties.inertia)


def tube_inertia_changes(spec: RobotSpec) -> dict[str, tuple[pin.Inertia, pin.Inertia]]:
    """``{link: (URDF inertia, inertia with its tube)}`` (link frame) of the flexible links
    whose mass follows their tube (``urdf_tube``), for `RobotModels.with_link_inertias`:
    every model of a run, rigid ones too, has the links' mass as their tube makes it."""
    following = {f.link: f for f in spec.flexible if f.urdf_tube is not None}
    if not following:
        return {}
    interfaces, models = _flexible_models(spec)
    model = models.fixed
    changes = {}
    for interface in interfaces:
        if interface.link in following:
            old = model.inertias[model.getJointId(interface.parent_joint)]
            new = link_mass_properties(following[interface.link], interface, old)
            changes[interface.link] = (old.copy(), _inertia(new))
    return changes


def flexible_setup(spec: RobotSpec, locked: bool) -> FlexibleSetup:
    """The spec's robot with its ``[flexible.*]`` links as reduced FE bodies."""
    if not spec.flexible:
        raise SpecError(
            str(spec.file),
            "flexible",
            "at least one [flexible.<link>] table for a flexible-link run",
        )
    order = [name for name in spec.model.arm_joints]
    link_specs = {f.link: f for f in spec.flexible}
    interfaces, models = _flexible_models(spec)
    model = models.model(locked)
    nv = model.nv
    names = [""] * nv
    if not locked:
        names[:6] = VEHICLE_NAMES
    for name in order:
        names[model.joints[model.getJointId(name)].idx_v] = name
    n_modal = 0
    attachments = []
    kept = list(range(nv))
    built = []
    for interface in interfaces:
        link_spec = link_specs[interface.link]
        joint_id = model.getJointId(interface.parent_joint)
        elastic_id = model.getJointId(elastic_joint_name(interface.link))
        link = build_flexible_link(link_spec, interface, model.inertias[joint_id])
        built.append((link, joint_id, elastic_id))
    changes = {
        link.name: (model.inertias[joint_id].copy(), _inertia(link.body.mass_properties()))
        for link, joint_id, _ in built
        if link.nonstructural is not None
    }
    if changes:  # links whose mass follows their tube (urdf_tube)
        models = models.with_link_inertias(changes)
        model = models.model(locked)
    modal_start = nv
    for link, joint_id, elastic_id in built:
        base = model.joints[elastic_id].idx_v
        for k, dof in enumerate(DOF_NAMES):
            names[base + k] = f"{link.name}.{dof}"
            if dof not in link.boundary_dofs:
                kept.remove(base + k)
        eta = []
        columns = [c for c in link.reduced.layout if c.node in ("end", None)]
        for c in columns:
            if c.kind == "boundary":
                eta.append(base + DOF_NAMES.index(c.dof))
            else:
                assert c.mode is not None  # a modal coordinate
                eta.append(modal_start + n_modal)
                names.append(f"{link.name}.mode{c.mode + 1}")
                n_modal += 1
        attachments.append(FlexibleAttachment(link, joint_id, elastic_id, np.array(eta)))
    kept += list(range(nv, nv + n_modal))
    kept_dofs = np.array(kept)
    kept_names = tuple(names[i] for i in kept_dofs)
    position = {full: reduced for reduced, full in enumerate(kept_dofs)}
    joints = np.array([position[model.joints[model.getJointId(n)].idx_v] for n in order])
    vehicle = np.arange(6) if not locked else np.zeros(0, dtype=int)
    elastic = np.array([i for i, n in enumerate(kept_names) if "." in n], dtype=int)
    layout = CoordinateLayout(kept_names, vehicle, joints, elastic)
    return FlexibleSetup(models, tuple(attachments), layout, kept_dofs, nv + n_modal)
