"""Which distal-interface DOFs of the flexible links carry the tip's deflection.

A Craig-Bampton link keeps the six DOFs of its distal interface by default (the
``boundary_dofs`` of ``[flexible.<link>]``). A DOF left out is not a boundary coordinate:
the downstream bodies are then attached to the link frame rigidly in that direction, so
the load they put on the link along that DOF (and the joint spring in series with it) no
longer deflects the tip. Whether that is allowed is measured here, not assumed:

*Participation check* (`interface_participation`). Along the nominal motion of a built
system (its case: gravity, base, command), each flexible link is loaded quasi-statically
as the perturbation equations load it (`flexmm.dynamics.flexible.nominal_nodal_load`:
its own inertial load −M̄ a, its weight M̄ S g and the downstream bodies' reaction at the
distal interface) and solved clamped at its joint on the *full* FE model (all six interface
DOFs free, the joint spring included). The interface displacement d(t) (six components, link
axes) moves the tip by J_k d_k for each DOF k, J_k the tip's translation per unit motion of
the elastic joint's DOF k (Pinocchio, world axes, nominal pose). The tip deflection is the
sum over every link and DOF; the *share* of DOF k of link i is

    share_ik = max_t |J_ik(t) d_ik(t)| / max_t |Σ_jl J_jl(t) d_jl(t)|.

A DOF may be dropped when its share is below ``DROP_THRESHOLD`` (1 %) in the cases the
model is used for. `check_dropped_interface_dofs` (run by
`flexmm.dynamics.system.build_plant` whenever a link keeps fewer than six) warns with a
`FlexmmWarning` naming every dropped DOF whose share exceeds it.

The check is quasi-static: it measures the compliance each DOF adds under the loads the
motion applies, not the dynamic amplification, which for the DOFs measured here (well above
the control bandwidth) is of order one and the same for each of them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from flexmm.dynamics.flexible import FlexibleLink, nominal_nodal_load
from flexmm.errors import FlexmmWarning, ModelError
from flexmm.fem import DOF_NAMES
from flexmm.model.spec import RobotSpec

if TYPE_CHECKING:  # argument types only; system imports this module
    from flexmm.dynamics.system import Plant, RobotSystem

__all__ = [
    "DROP_THRESHOLD",
    "InterfaceParticipation",
    "bending_only_dofs",
    "check_dropped_interface_dofs",
    "interface_participation",
    "with_boundary_dofs",
]

#: Largest share of the tip deflection a dropped interface DOF may carry (issue 18: 1 %).
DROP_THRESHOLD = 0.01

# Instants of the participation check: 101 over the simulated time (25 ms apart for the
# paper's 2.5 s manoeuvre and 0.5 s settling; the nominal loads vary over ~0.5 s).
_SAMPLES = 101


@dataclass(frozen=True, eq=False)
class InterfaceParticipation:
    """Quasi-static share of each interface DOF in the tip deflection along a motion.

    Attributes:
        links: flexible link names, in the model's order.
        times: instants of the check, s.
        interface_displacement: (links, N, 6) distal-interface displacement of each link
            (ux, uy, uz m; rx, ry, rz rad; link axes), all six DOFs free.
        contributions: (links, 6, N, 3) tip displacement (m, world axes) each DOF causes.
        tip_deflection: (N, 3) their sum.
        share: (links, 6) max_t |contribution| / max_t |tip deflection|.
        kept: (links, 6) the DOF is a boundary coordinate of the system checked.
    """

    links: tuple[str, ...]
    times: np.ndarray
    interface_displacement: np.ndarray
    contributions: np.ndarray
    tip_deflection: np.ndarray
    share: np.ndarray
    kept: np.ndarray

    def share_of(self, link: str, dof: str) -> float:
        """Share of ``dof`` (e.g. "rz") of ``link`` in the tip deflection."""
        return float(self.share[self.links.index(link), DOF_NAMES.index(dof)])

    def droppable(self, threshold: float = DROP_THRESHOLD) -> dict[str, tuple[str, ...]]:
        """For every link, the DOFs whose share is below ``threshold``."""
        return {
            link: tuple(d for k, d in enumerate(DOF_NAMES) if self.share[i, k] < threshold)
            for i, link in enumerate(self.links)
        }

    def offending(self, threshold: float = DROP_THRESHOLD) -> list[tuple[str, str, float]]:
        """(link, DOF, share) of every dropped DOF whose share is ``threshold`` or more."""
        return [
            (link, dof, float(self.share[i, k]))
            for i, link in enumerate(self.links)
            for k, dof in enumerate(DOF_NAMES)
            if not self.kept[i, k] and self.share[i, k] >= threshold
        ]

    @property
    def max_tip_deflection(self) -> float:
        """max_t |tip deflection|, m."""
        return float(np.linalg.norm(self.tip_deflection, axis=1).max())

    def summary(self) -> str:
        """A table of the shares, % (``*``: dropped DOF)."""
        lines = [
            f"quasi-static tip deflection, peak {1e3 * self.max_tip_deflection:.4g} mm; "
            "share of each interface DOF (%):",
            "link    " + "".join(f"{d:>9s}" for d in DOF_NAMES),
        ]
        for i, link in enumerate(self.links):
            cells = "".join(
                f"{100 * s:8.3f}{' ' if kept else '*'}"
                for s, kept in zip(self.share[i], self.kept[i], strict=True)
            )
            lines.append(f"{link:8s}{cells}")
        return "\n".join(lines)


def _clamped_node(link: FlexibleLink) -> object:
    nodes = [n for n in link.reduced.boundary_nodes if n != "end"]
    return nodes[0]


def _end_compliance(link: FlexibleLink) -> np.ndarray:
    """(n_fe, 6): displacement of the distal interface per unit nodal load, full FE model
    clamped at its joint (joint spring included), all six interface DOFs free."""
    body = link.body
    stiffness = body.stiffness_matrix().tocsc()
    fixed = body.dof_indices(_clamped_node(link))
    free = np.setdiff1d(np.arange(body.n_dof), fixed)
    end = body.dof_indices("end")
    position = np.searchsorted(free, end)
    unit = np.zeros((free.size, 6))
    unit[position, np.arange(6)] = 1.0
    # symmetric K: the interface row of K⁻¹ is the solution for a unit load at the interface
    solved = np.linalg.solve(stiffness[np.ix_(free, free)].toarray(), unit)
    out = np.zeros((body.n_dof, 6))
    out[free] = solved
    return out


def interface_participation(
    system: Plant | RobotSystem, samples: int = _SAMPLES
) -> InterfaceParticipation:
    """The participation check (module docstring) of a built flexible ``system`` (a `Plant`
    or a `RobotSystem`) along its nominal motion, at ``samples`` instants over its simulated
    time."""
    pert = system.perturbation
    if not pert.flexible:
        raise ModelError("interface participation: the system has no flexible links")
    times = np.linspace(0.0, system.t_end, int(samples))
    states = system.nominal.states(times)
    *_, kinematics = pert._rigid_many(states)
    model = pert.model
    data = model.createData()
    tip = system.models.tip_frame(system.locked)
    jacobians = np.zeros((len(times), 3, model.nv))
    for k, q in enumerate(states[0]):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        jacobians[k] = pin.getFrameJacobian(model, data, tip, pin.LOCAL_WORLD_ALIGNED)[:3]
    kept_names = set(pert.layout.names)
    links, displacement, parts, kept = [], [], [], []
    for item, kin in zip(pert.flexible, kinematics, strict=True):
        link = item.link
        d = nominal_nodal_load(link, kin) @ _end_compliance(link)
        base = model.joints[item.elastic_joint_id].idx_v
        columns = jacobians[:, :, base : base + 6]  # (N, 3, 6)
        parts.append(np.einsum("nik,nk->kni", columns, d))
        displacement.append(d)
        links.append(link.name)
        kept.append([f"{link.name}.{dof}" in kept_names for dof in DOF_NAMES])
    contributions = np.array(parts)
    tip = contributions.sum(axis=(0, 1))
    peak = np.linalg.norm(tip, axis=1).max()
    each = np.linalg.norm(contributions, axis=-1).max(axis=-1)
    share = each / peak if peak > 0 else np.zeros_like(each)
    return InterfaceParticipation(
        tuple(links), times, np.array(displacement), contributions, tip, share, np.array(kept)
    )


def check_dropped_interface_dofs(
    system: Plant | RobotSystem, threshold: float = DROP_THRESHOLD
) -> InterfaceParticipation | None:
    """Warn (`FlexmmWarning`) for every dropped interface DOF that carries ``threshold`` or
    more of the tip deflection; returns the check (None when every link keeps all six)."""
    if all(len(item.link.boundary_dofs) == 6 for item in system.perturbation.flexible):
        return None
    check = interface_participation(system)
    for link, dof, share in check.offending(threshold):
        warnings.warn(
            f"{system.spec.file}: flexible link '{link}': interface DOF '{dof}' is not in "
            "boundary_dofs (the bodies beyond the interface do not follow it) but carries "
            f"{100 * share:.3g} % of the quasi-static tip deflection along the motion (more "
            f"than {100 * threshold:.3g} %); keep it (see "
            "flexmm.dynamics.interface_participation)",
            FlexmmWarning,
            stacklevel=3,
        )
    return check


def bending_only_dofs(spec: RobotSpec) -> dict[str, tuple[str, ...]]:
    """For every flexible link whose tube runs along one of its frame's axes (from the joint
    to the distal interface), the four bending DOFs: all six less the stretch along and the
    twist about that axis (what the paper's 23-coordinate count keeps); other links: all
    six. For comparisons with the full interface."""
    from flexmm.model.flexible_urdf import flexible_urdf

    _, interfaces = flexible_urdf(
        spec.model.urdf,
        tuple(f.link for f in spec.flexible),
        spec.model.tip_link,
        spec.model.urdf_text,
    )
    out = {}
    for interface in interfaces:
        distal = np.asarray(interface.distal, dtype=float)
        axis = int(np.argmax(np.abs(distal)))
        off_axis = np.delete(distal, axis)
        if np.abs(off_axis).max() > 1e-9 * abs(distal[axis]):
            out[interface.link] = tuple(DOF_NAMES)
            continue
        dropped = (DOF_NAMES[axis], DOF_NAMES[3 + axis])
        out[interface.link] = tuple(d for d in DOF_NAMES if d not in dropped)
    return out


def with_boundary_dofs(spec: RobotSpec, dofs: dict[str, tuple[str, ...]]) -> RobotSpec:
    """``spec`` with the flexible links' ``boundary_dofs`` replaced as ``dofs`` says."""
    import dataclasses

    links = tuple(
        dataclasses.replace(f, boundary_dofs=tuple(dofs.get(f.link, f.boundary_dofs)))
        for f in spec.flexible
    )
    return dataclasses.replace(spec, flexible=links)
