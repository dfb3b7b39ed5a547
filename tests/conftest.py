import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def forbid_dynamics(monkeypatch):
    """A function that, once called, makes every MultibodyPlant dynamics query (and the joints' damping)
    raise AssertionError("… dynamic model"): what a model-free controller must never read (docs/paper.md)."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import RevoluteJoint

    def forbidden(*args, **kwargs):
        raise AssertionError("a model-free controller read the dynamic model")

    def apply() -> None:
        for method in (
            "CalcMassMatrix",
            "CalcMassMatrixViaInverseDynamics",
            "CalcBiasTerm",
            "CalcGravityGeneralizedForces",
            "CalcInverseDynamics",
        ):
            monkeypatch.setattr(MultibodyPlant, method, forbidden)
        monkeypatch.setattr(RevoluteJoint, "default_damping", forbidden)

    return apply
