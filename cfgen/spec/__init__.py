"""Stage 2, spec: a plant and its controller's parameters, read from TOML or from Python and
validated (`schema`), with the expressions (`expr`), the accepted ranges (`limits`), the
uncertainty (`uncertainty`), the run-time budget (`budget`), `--set` overrides, a generated
folder's spec read back (`folder`) and the `--order N` family (`family`).

The public entry points: `cfgen.spec.load(path)` and `cfgen.spec.from_dict(d)` return a `Spec`.
"""

from cfgen.spec.schema import (
    COMPENSATIONS,
    DEFAULT_RANGE,
    INTEGRATOR_COST,
    INTEGRATORS,
    MAX_NODES,
    MAX_OPERATIONS,
    MAX_ORDER,
    NETWORKS,
    RANGES,
    REALS,
    REFERENCES,
    SAFE_U,
    THETA_MAX_NORM,
    THETA_MAX_WEIGHTS,
    Actuator,
    Codegen,
    Compensation,
    Control,
    Design,
    Filter,
    Guard,
    Initial,
    Plant,
    Rbf,
    Spec,
    derived_restart_after,
    derived_x_limits,
    from_dict,
    keys,
    load,
)

__all__ = ["COMPENSATIONS", "NETWORKS", "REFERENCES", "DEFAULT_RANGE", "INTEGRATOR_COST", "INTEGRATORS",
           "MAX_NODES", "MAX_OPERATIONS", "MAX_ORDER", "RANGES", "REALS", "SAFE_U", "THETA_MAX_NORM",
           "THETA_MAX_WEIGHTS", "Actuator", "Codegen", "Compensation", "Control", "Design", "Filter", "Guard",
           "Initial", "Plant", "Rbf", "Spec", "derived_restart_after", "derived_x_limits", "from_dict", "keys", "load"]
