"""Scenarios: the schema dataclasses (loadable from YAML with ``yaml_load_typed``), the strict YAML check that
runs before Drake's loader, the hardware section's config, the field validation, and loading.

Loading a scenario reads and validates text only: it builds no plant (the model checks are in
:mod:`rrc_drake.checks`).

May import: rrc_drake.plant (its configs), rrc_drake.systems (their Params), rrc_drake.objectives,
rrc_drake.kinematics, rrc_drake.metrics, rrc_drake.console. Never a diagram, a check or a job.
"""

import importlib

#: The package's public names and their modules, imported on first use (PEP 562): importing one module of
#: the package (e.g. a light one from a process that must not load Drake) does not import the others.
_PUBLIC = {
    "LoadScenario": "rrc_drake.scenario.loading",
    "ReadScenario": "rrc_drake.scenario.loading",
    "Scenario": "rrc_drake.scenario.schema",
    "ScenarioError": "rrc_drake.scenario.errors",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
