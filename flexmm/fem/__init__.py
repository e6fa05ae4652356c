"""Finite-element bodies and their Craig-Bampton reduction.

A small, exact FE library for the bodies of a robot: 3D Timoshenko beams, 6-DOF springs and
lumped masses assembled into sparse matrices (`FEBody`), mass properties and their tuning to
a rigid link's, natural modes, static and buckling solutions, and Craig-Bampton component
mode synthesis (`craig_bampton`).  SI units; six DOFs a node (``ux, uy, uz, rx, ry, rz``).
"""

from __future__ import annotations

from flexmm.fem.beam import (
    Beam,
    BeamFrame,
    BeamProperties,
    beam_frames,
    beam_geometric_stiffness,
    beam_properties,
    consistent_line_load,
    local_to_body,
    timoshenko_mass,
    timoshenko_stiffness,
)
from flexmm.fem.body import BeamGeometry, Element, FEBody, straight_link
from flexmm.fem.buckling import BucklingModes, buckling_modes
from flexmm.fem.constraints import (
    FixedDofs,
    LinearStructure,
    fixed_dof_indices,
    free_dof_indices,
    require_restrained,
    unrestrained_rigid_motions,
)
from flexmm.fem.craig_bampton import (
    CraigBamptonBody,
    CraigBamptonDiagnostics,
    ReducedBody,
    ReducedCoordinate,
    craig_bampton,
    craig_bampton_diagnostics,
)
from flexmm.fem.dofs import DOF_NAMES, DOFS_PER_NODE, dof_offset
from flexmm.fem.loads import line_load_vector, nodal_load_vector
from flexmm.fem.lumped import LumpedMass, lumped_mass_matrix
from flexmm.fem.mass_properties import (
    MassProperties,
    mass_properties_from_matrix,
    mass_properties_from_rigid_mass,
)
from flexmm.fem.material import Material
from flexmm.fem.modal import NaturalModes, natural_modes
from flexmm.fem.rigid_body import rigid_body_modes, rigid_transport, skew, unskew
from flexmm.fem.section import (
    Section,
    circular_tube,
    cowper_hollow_circle,
    cowper_rectangle,
    cowper_thin_walled_tube,
    generic_section,
    rectangle,
    solid_circle,
    thin_walled_tube,
)
from flexmm.fem.solvers import EigenPairs, is_positive_definite, lowest_eigenpairs
from flexmm.fem.spring import Spring, spring_matrix
from flexmm.fem.static import StaticSolution, solve_static
from flexmm.fem.tuning import MassTuningReport, TunedBody, tune_mass_properties

__all__ = [
    "DOFS_PER_NODE",
    "DOF_NAMES",
    "Beam",
    "BeamFrame",
    "BeamGeometry",
    "BeamProperties",
    "BucklingModes",
    "CraigBamptonBody",
    "CraigBamptonDiagnostics",
    "EigenPairs",
    "Element",
    "FEBody",
    "FixedDofs",
    "LinearStructure",
    "LumpedMass",
    "MassProperties",
    "MassTuningReport",
    "Material",
    "NaturalModes",
    "ReducedBody",
    "ReducedCoordinate",
    "Section",
    "Spring",
    "StaticSolution",
    "TunedBody",
    "beam_frames",
    "beam_geometric_stiffness",
    "beam_properties",
    "buckling_modes",
    "circular_tube",
    "consistent_line_load",
    "cowper_hollow_circle",
    "cowper_rectangle",
    "cowper_thin_walled_tube",
    "craig_bampton",
    "craig_bampton_diagnostics",
    "dof_offset",
    "fixed_dof_indices",
    "free_dof_indices",
    "generic_section",
    "is_positive_definite",
    "line_load_vector",
    "local_to_body",
    "lowest_eigenpairs",
    "lumped_mass_matrix",
    "mass_properties_from_matrix",
    "mass_properties_from_rigid_mass",
    "natural_modes",
    "nodal_load_vector",
    "rectangle",
    "require_restrained",
    "rigid_body_modes",
    "rigid_transport",
    "skew",
    "solid_circle",
    "solve_static",
    "spring_matrix",
    "straight_link",
    "thin_walled_tube",
    "timoshenko_mass",
    "timoshenko_stiffness",
    "tune_mass_properties",
    "unrestrained_rigid_motions",
    "unskew",
]
