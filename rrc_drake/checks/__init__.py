"""What refuses a scenario before anything runs: the input checks (model names, the model, the fields with
the model's sizes, θ(0)), the plausibility checks and the stability check of the sampled loop. Each stage
reports every problem it finds at once (one line each, naming the dotted field).

May import: rrc_drake.simulation, rrc_drake.diagrams and everything below them. Never the hardware path,
figures or a job.
"""

from rrc_drake import lazy_names

#: The package's public names, imported on first use (rrc_drake.lazy_names).
__getattr__, __all__ = lazy_names(
    __name__,
    {
        "CheckedScenario": "rrc_drake.checks.input",
        "LoadChecked": "rrc_drake.checks.input",
    },
)
