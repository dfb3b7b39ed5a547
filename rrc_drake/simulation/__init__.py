"""Running a closed loop: :func:`~rrc_drake.simulation.simulate.simulate_closed_loop` (Drake's Simulator,
the integrator of the scenario, the runtime monitor's stop), the streamed logs, and the analyses of a run
(the manipulability along it).

May import: rrc_drake.diagrams and everything below it. Never a check, the hardware path, figures or a job.
"""

from rrc_drake import lazy_names

#: The package's public names, imported on first use (rrc_drake.lazy_names).
__getattr__, __all__ = lazy_names(
    __name__,
    {
        "simulate_closed_loop": "rrc_drake.simulation.simulate",
    },
)
