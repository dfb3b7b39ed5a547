"""What refuses a scenario before anything runs: the input checks (model names, the model, the fields with
the model's sizes, θ(0)), the plausibility checks and the stability check of the sampled loop. Each stage
reports every problem it finds at once (one line each, naming the dotted field).

May import: rrc_drake.simulation, rrc_drake.diagrams and everything below them. Never the hardware path,
figures or a job.
"""

import importlib

#: The package's public names and their modules, imported on first use (PEP 562): importing one module of
#: the package (e.g. a light one from a process that must not load Drake) does not import the others.
_PUBLIC = {
    "CheckedScenario": "rrc_drake.checks.input",
    "LoadChecked": "rrc_drake.checks.input",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
