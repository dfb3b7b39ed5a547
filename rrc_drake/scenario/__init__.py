"""Scenarios: the schema dataclasses (loadable from YAML with ``yaml_load_typed``), the strict YAML check that
runs before Drake's loader, the hardware section's config, the field validation, and loading.

Loading a scenario reads and validates text only: it builds no plant (the model checks are in
:mod:`rrc_drake.checks`).

May import: rrc_drake.plant (its configs), rrc_drake.systems (their Params), rrc_drake.objectives,
rrc_drake.kinematics, rrc_drake.metrics, rrc_drake.console. Never a diagram, a check or a job.
"""

from rrc_drake import lazy_names

#: The package's public names, imported on first use (rrc_drake.lazy_names).
__getattr__, __all__ = lazy_names(
    __name__,
    {
        "LoadScenario": "rrc_drake.scenario.loading",
        "ReadScenario": "rrc_drake.scenario.loading",
        "Scenario": "rrc_drake.scenario.schema",
        "ScenarioError": "rrc_drake.scenario.errors",
    },
)
