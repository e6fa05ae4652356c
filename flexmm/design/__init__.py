"""Design with exact sensitivities: the lightest arm that meets a tip-error bound.

The perturbation equations are linear in the perturbation, so a run's derivatives with
respect to design parameters are cheap and exact (`flexmm.dynamics.sensitivity`): the tubes'
diameters and walls, their material, the joints' stiffness, the control bandwidth
(`flexmm.design.variables`). On them, `design_arm` finds the lightest tubes that keep a
case's tip error within a bound and its torques within the actuators' limits
(`flexmm.design.optimise`), and `write_design` writes the sidecar that runs it::

    result = flexmm.design.design_arm(case="S4", max_tip_error=1e-3)
    flexmm.design.write_design(result, "D")       # D/design.toml, design.json, tip_error.png

``flexmm design --case S4 --max-tip-error 0.001 --out D`` does both.
"""

from __future__ import annotations

from flexmm.design.evaluate import (
    DIFFERENTIATED_CONTROLLERS,
    KS_RHO,
    Evaluation,
    evaluate,
    ks_aggregate,
    lowest_frequency,
)
from flexmm.design.optimise import (
    SLENDERNESS_LIMIT,
    DesignProblem,
    StartResult,
    optimise,
    solve,
    spec_at,
)
from flexmm.design.study import (
    DesignResult,
    design_arm,
    design_summary,
    gradient_check,
    write_design,
)
from flexmm.design.variables import (
    MANUFACTURING_BOUNDS,
    DesignVariable,
    design_variables,
    prepared_spec,
)

__all__ = [
    "DIFFERENTIATED_CONTROLLERS",
    "KS_RHO",
    "MANUFACTURING_BOUNDS",
    "SLENDERNESS_LIMIT",
    "DesignProblem",
    "DesignResult",
    "DesignVariable",
    "Evaluation",
    "StartResult",
    "design_arm",
    "design_summary",
    "design_variables",
    "evaluate",
    "gradient_check",
    "ks_aggregate",
    "lowest_frequency",
    "optimise",
    "prepared_spec",
    "solve",
    "spec_at",
    "write_design",
]
