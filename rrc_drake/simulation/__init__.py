"""Running a closed loop: :func:`~rrc_drake.simulation.simulate.simulate_closed_loop` (Drake's Simulator,
the integrator of the scenario, the runtime monitor's stop), the streamed logs, and the analyses of a run
(the manipulability along it).

May import: rrc_drake.diagrams and everything below it. Never a check, the hardware path, figures or a job.
"""

import importlib

#: The package's public names and their modules, imported on first use (PEP 562): importing one module of
#: the package (e.g. a light one from a process that must not load Drake) does not import the others.
_PUBLIC = {
    "simulate_closed_loop": "rrc_drake.simulation.simulate",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
