r"""A stability check of the sampled closed loop before the run: a linear necessary condition, not a proof.

For each controller of a scenario, the loop of :mod:`rrc_drake.checks.stability_model` (the simulated
plant sampled with zero-order hold at the controller period, the sensors' delay, the controller's own
kinematics, the laws (4), (5), (19) about zero error with their initial gains, the F→T map of the run) is
assembled at two points: θ(0), and the start of contact (the tip moved from θ(0) onto the wall and pressed
to P = P_d(0): the Panda starts 1 mm above its table). Its spectral radius ρ (the largest |pole|) is
reported in metrics.json. Above :func:`stable_bound` (1 + 1e-4 at 1 ms) at either point, the linearized loop
grows by ×ρ per sample from there: the check refuses it (exit 2, before any run) and names

- the subspace whose gains cause it: of position, orientation, force and constraint, the one whose
  stiffness and damping gains (K_pp and K_vp; for the force law K_pf and K_vf), halved with the others
  unchanged, lower ρ most; none if no halving removes a quarter of ρ − 1 (then the dominant mode's share
  of θ in the null space of J is given: 100 % is an unstable self-motion);
- the largest scale of that subspace's K_vp (K_pp unchanged), and of both K_pp and K_vp, that the check
  finds stable there (a bisection on the scale).

Off the wall (θ(0) of the Panda) the force axis has no position feedback: the modes whose task motion is
mostly along the force rows drift toward the wall by design and are left out there (the start of contact
checks that axis). ``--no-stability-check`` runs a refused loop anyway. A controller whose scenario
documents it as failing (``expected_status: diverged``) is reported, never refused. The check is linear and
local: a loop that passes can still fail (saturation, large initial errors driving the adaptive gains,
leaving the wall), so it is a necessary condition only; it changes no run. docs/stability.md.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from rrc_drake.checks.stability_loop import GROWTH_TOLERANCE, LinearLoop, stable_bound
from rrc_drake.checks.stability_model import PlantLinearizer, PlantModel
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.schema import Scenario

__all__ = [
    "GROWTH_TOLERANCE",
    "ControllerStability",
    "LinearLoop",
    "check_stability",
    "stability_of",
    "stable_bound",
]

#: The names of the stiffness/damping gains per subspace (for the messages).
GAIN_NAMES = {"force": ("K_pf", "K_vf")}


@dataclasses.dataclass
class ControllerStability:
    """The check's result for one controller (the metrics.json entries: :meth:`metrics`)."""

    controller: str
    period: float
    radius: dict[str, float]
    pole: complex
    point: str
    null_space_share: float
    subspace: str | None = None
    halved: dict[str, float] = dataclasses.field(default_factory=dict)
    damping_scale: float | None = None
    gain_scale: float | None = None
    gains: tuple[float, float] = (0.0, 0.0)

    @property
    def spectral_radius(self) -> float:
        return max(self.radius.values())

    @property
    def stable(self) -> bool:
        return self.spectral_radius <= stable_bound(self.period)

    def metrics(self) -> dict[str, object]:
        out: dict[str, object] = {
            "stability_spectral_radius": self.spectral_radius,
            **{f"stability_spectral_radius_{k}": v for k, v in self.radius.items()},
            "stability_dominant_pole": [self.pole.real, self.pole.imag],
            "stability_stable": self.stable,
        }
        if not self.stable:
            out |= {
                "stability_subspace": self.subspace,
                "stability_max_stable_damping_scale": self.damping_scale,
            }
            out["stability_max_stable_gain_scale"] = self.gain_scale
        return out

    def message(self) -> str:
        """One line: why the loop is refused and what the check finds stable."""
        p = self.pole
        pole = f"{p.real:.3g}" if abs(p.imag) < 1e-12 else f"{p.real:.3g}{p.imag:+.3g}j"
        head = (
            f"controllers.{self.controller}: the sampled loop is unstable at {self.point} (spectral radius "
            f"{self.spectral_radius:.4g} > 1, pole {pole})"
        )
        if self.subspace is None:
            return (
                f"{head}: no subspace's gains cause it (halving each: "
                + ", ".join(f"{k} ρ = {v:.4g}" for k, v in self.halved.items())
                + f"); the dominant mode is {100 * self.null_space_share:.0f} % self-motion (null space of J)"
            )
        kp_name, kv_name = GAIN_NAMES.get(self.subspace, ("K_pp", "K_vp"))
        kp, kv = self.gains

        def scaled(c: float | None, what: str) -> str:
            return f"no stable {what} found" if c is None else f"×{c:.3g} ({what})"

        return (
            f"{head}: the {self.subspace} gains cause it "
            f"(halving them: ρ = {self.halved[self.subspace]:.4g}); "
            f"stable there with {kv_name} ≤ {kv * (self.damping_scale or 0):.4g} "
            f"[{scaled(self.damping_scale, f'{kv_name} = {kv:g} scaled, {kp_name} unchanged')}], or both "
            f"{scaled(self.gain_scale, f'{kp_name} = {kp:g} and {kv_name} = {kv:g} scaled')}; "
            "--no-stability-check runs it anyway"
        )


def _gains(loop: LinearLoop, subspace: str) -> tuple[float, float]:
    """The largest diagonal K_pp(0), K_vp(0) (K_pf, K_vf) of a subspace's law, for the messages."""
    law = next(x.law.law for x in loop.laws if x.subspace == subspace)
    cols = law.column_slices()
    kp, kv = ("K_pf", "K_vf") if subspace == "force" else ("K_pp", "K_vp")
    return (float(np.max(np.diag(law.G0[:, cols[kp]]))), float(np.max(np.diag(law.G0[:, cols[kv]]))))


def stability_of(scenario: Scenario, theta0: np.ndarray) -> dict[str, ControllerStability]:
    """The check for every controller of ``scenario`` (nothing is refused here).

    Raises:
        ScenarioError: the plant cannot be linearized (a discrete plant: ``plant.time_step`` > 0).
    """
    if scenario.plant.time_step > 0:
        raise ScenarioError("plant.time_step: the stability check needs the continuous plant (time_step 0)")
    theta0 = np.asarray(theta0, dtype=float)
    out: dict[str, ControllerStability] = {}
    plants: dict[tuple[float, str], PlantModel] = {}
    contact_theta = None
    linearizers: dict[float, PlantLinearizer] = {}
    for name, config in scenario.controllers.items():
        if config.kind != "paper":  # the baselines' laws are not linearized (check_stability: not checked)
            continue
        if config.period not in linearizers:
            linearizers[config.period] = PlantLinearizer(scenario, config.period)
        linearizer = linearizers[config.period]
        points = {"theta0": theta0}
        if scenario.task_frame.j:
            if contact_theta is None:
                kin = TaskKinematics(
                    linearizer.arm.plant, linearizer.arm.tip_frame, scenario.task_frame, theta0
                )
                try:
                    contact_theta = linearizer.contact_start(scenario, kin, theta0)
                except ValueError as e:
                    raise ScenarioError(f"plant.wall: stability check: {e}") from e
            points["contact"] = contact_theta
        loops = {}
        for point, theta in points.items():
            key = (config.period, point)
            if key not in plants:
                plants[key] = linearizer.linearize(theta)
            loops[point] = LinearLoop(scenario, name, theta0, plants[key], linearizer.arm)
        radius = {point: loop.radius() for point, loop in loops.items()}
        worst = max(radius, key=radius.get)
        loop = loops[worst]
        pole, share = loop.dominant()
        where = "θ(0)" if worst == "theta0" else "the start of contact"
        result = ControllerStability(name, config.period, radius, pole, where, share)
        if not result.stable:
            _diagnose(result, loop)
        out[name] = result
    return out


def _diagnose(result: ControllerStability, loop: LinearLoop) -> None:
    """Fills in the subspace whose gains cause the instability and the largest stable scales there."""
    rho = result.spectral_radius
    result.halved = {s: loop.radius({s: (0.5, 0.5)}) for s in loop.subspaces}
    best = min(result.halved, key=result.halved.get) if result.halved else None
    if best is None or result.halved[best] - 1.0 > 0.75 * (rho - 1.0):  # no clear cause
        return
    result.subspace = best
    result.gains = _gains(loop, best)
    result.damping_scale = loop.largest_stable_scale(best, damping_only=True)
    result.gain_scale = loop.largest_stable_scale(best, damping_only=False)


def check_stability(scenario: Scenario, theta0: np.ndarray, refuse: bool = True) -> dict[str, dict]:
    """The check's metrics per controller; with ``refuse``, a ScenarioError (exit 2) for unstable loops.

    A controller with ``expected_status: diverged`` is never refused (its scenario shows it failing). A
    discrete plant (``plant.time_step`` > 0) is not checked (ρ reported as None).

    Raises:
        ScenarioError: one line per refused controller, or the plant cannot be linearized.
    """
    if scenario.plant.time_step > 0:  # a discrete (SAP) plant: not linearized here, not refused
        return {name: {"stability_spectral_radius": None} for name in scenario.controllers}
    try:
        results = stability_of(scenario, theta0)
    except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
        if refuse:
            text = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise ScenarioError(
                f"stability check of {scenario.name!r} failed: {text} (--no-stability-check skips it)"
            ) from e
        return {name: {"stability_spectral_radius": None} for name in scenario.controllers}
    unchecked = {  # the baseline kinds (docs/baselines.md): the linear model covers the paper's laws only
        name: {"stability_spectral_radius": None, "stability_not_checked": f"kind {c.kind}"}
        for name, c in scenario.controllers.items()
        if c.kind != "paper"
    }
    refused = [
        r.message()
        for name, r in results.items()
        if not r.stable and scenario.controllers[name].expected_status != "diverged"
    ]
    if refuse and refused:
        raise ScenarioError(f"stability check of {scenario.name!r}: " + "; ".join(refused))
    return {**{name: r.metrics() for name, r in results.items()}, **unchecked}
