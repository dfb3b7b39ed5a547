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
import time

import numpy as np

from rrc_drake.checks.gain_advice import self_motion
from rrc_drake.checks.stability_loop import GROWTH_TOLERANCE, LinearLoop, stable_bound
from rrc_drake.checks.stability_model import PlantLinearizer, PlantModel
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.schema import Scenario

__all__ = [
    "GROWTH_TOLERANCE",
    "MARGIN_LIMIT",
    "ControllerStability",
    "LinearLoop",
    "check_stability",
    "gain_field",
    "stability_of",
    "stable_bound",
]

#: The names of the stiffness/damping gains per subspace (for the messages).
GAIN_NAMES = {"force": ("K_pf", "K_vf")}

#: The largest factor the margin search tries: a subspace still stable there reports this (a lower bound).
MARGIN_LIMIT = 1000.0


def gain_field(controller: str, subspace: str, which: int) -> str:
    """The full field path of a subspace's stiffness (``which`` 0) or damping (1) gain's initial value."""
    return f"controllers.{controller}.{subspace}.{GAIN_NAMES.get(subspace, ('K_pp', 'K_vp'))[which]}.initial"


def _factor(c: float | None) -> str:
    if c is None:
        return "none stable"
    return f"≥ ×{c:g}" if c >= MARGIN_LIMIT else f"×{c:.3g}"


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
    margins: dict[str, float | None] = dataclasses.field(default_factory=dict)
    """Per subspace: the largest common factor of its law's K_pp and K_vp (K_pf and K_vf) that the check
    finds stable at both points, the others unchanged (≤ 1 for an unstable loop; :data:`MARGIN_LIMIT` if
    stable up to there; None: no factor of that law alone makes it stable)."""
    damping_margins: dict[str, float | None] = dataclasses.field(default_factory=dict)
    """The same for K_vp (K_vf) alone, K_pp (K_pf) unchanged."""
    damping_gains: dict[str, float] = dataclasses.field(default_factory=dict)
    """The largest diagonal K_vp(0) (K_vf(0)) of each subspace's law (for the messages)."""
    self_motion_inertia: list[float] = dataclasses.field(default_factory=list)
    """The eigenvalues of Nᵀ H N [kg·m²] at θ(0), the self-motion's inertia (controllers with map (18))."""
    self_motion_joint: str = ""
    """The joint that moves most in the lightest self-motion (its largest component in N)."""
    seconds: float = 0.0
    """The check's wall time for this controller [s] (its plant linearizations shared with the others)."""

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
            **{f"stability_margin_{k}": v for k, v in self.margins.items()},
            **{f"stability_damping_margin_{k}": v for k, v in self.damping_margins.items()},
            "stability_margin_limit": MARGIN_LIMIT,
            "stability_check_time_s": self.seconds,
        }
        if self.self_motion_inertia:
            out["stability_self_motion_inertia"] = self.self_motion_inertia
            out["stability_self_motion_joint"] = self.self_motion_joint
        if not self.stable:
            out |= {
                "stability_subspace": self.subspace,
                "stability_max_stable_damping_scale": self.damping_scale,
            }
            out["stability_max_stable_gain_scale"] = self.gain_scale
        return out

    def margin_text(self) -> str:
        """Per subspace, the factor by which its gains can grow (or must shrink) before the loop is unstable,
        with the largest stable damping gain by its field, and the self-motion's inertia."""
        parts = []
        for s, c in self.margins.items():
            cv = self.damping_margins.get(s)
            kv = self.damping_gains.get(s, 0.0)
            bound = ""
            if cv is not None and cv < MARGIN_LIMIT:
                bound = f", {gain_field(self.controller, s, 1)} ≤ {kv * cv:.4g}"
            parts.append(f"{s} {_factor(c)} (damping alone {_factor(cv)}{bound})")
        text = "gain margins (both gains of a law scaled together): " + "; ".join(parts)
        if self.self_motion_inertia:
            inertia = ", ".join(f"{x:.3g}" for x in self.self_motion_inertia)
            text += f"; self-motion inertia NᵀHN = {inertia} kg·m² (mostly {self.self_motion_joint})"
        return text

    def summary(self) -> str:
        """One line for a checked loop: ρ, the margins per subspace and the check's time."""
        verdict = "stable" if self.stable else "UNSTABLE"
        return (
            f"controllers.{self.controller}: sampled loop {verdict}, spectral radius "
            f"{self.spectral_radius:.6f} "
            f"(set by its slowest mode, not a margin); {self.margin_text()} [{self.seconds:.2f} s]"
        )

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
                + ", ".join(f"controllers.{self.controller}.{k} ρ = {v:.4g}" for k, v in self.halved.items())
                + f"); the dominant mode is {100 * self.null_space_share:.0f} % self-motion (null space of J)"
                + (
                    f", self-motion inertia NᵀHN = {', '.join(f'{x:.3g}' for x in self.self_motion_inertia)} "
                    f"kg·m² (mostly {self.self_motion_joint})"
                    if self.self_motion_inertia
                    else ""
                )
            )
        kp_field = gain_field(self.controller, self.subspace, 0)
        kv_field = gain_field(self.controller, self.subspace, 1)
        kp, kv = self.gains

        def scaled(c: float | None, what: str) -> str:
            return f"no stable {what} found" if c is None else f"×{c:.3g} ({what})"

        bound = (
            "no stable damping found"
            if self.damping_scale is None
            else f"{kv_field} ≤ {kv * self.damping_scale:.4g}"
        )
        extra = ""
        if self.subspace == "constraint" and self.self_motion_inertia:
            inertia = ", ".join(f"{x:.3g}" for x in self.self_motion_inertia)
            extra = f"; the self-motion's inertia NᵀHN = {inertia} kg·m² (mostly {self.self_motion_joint})"
        return (
            f"{head}: the controllers.{self.controller}.{self.subspace} gains cause it "
            f"(halving them: ρ = {self.halved[self.subspace]:.4g}); "
            f"stable at both points with {bound} "
            f"[{scaled(self.damping_scale, f'{kv_field} = {kv:g} scaled, {kp_field} unchanged')}], or both "
            f"{scaled(self.gain_scale, f'{kp_field} = {kp:g} and {kv_field} = {kv:g} scaled')}{extra}; "
            "--no-stability-check runs it anyway"
        )


def _gains(loop: LinearLoop, subspace: str) -> tuple[float, float]:
    """The largest diagonal K_pp(0), K_vp(0) (K_pf, K_vf) of a subspace's law, for the messages."""
    law = next(x.law.law for x in loop.laws if x.subspace == subspace)
    cols = law.column_slices()
    kp, kv = ("K_pf", "K_vf") if subspace == "force" else ("K_pp", "K_vp")
    return (float(np.max(np.diag(law.G0[:, cols[kp]]))), float(np.max(np.diag(law.G0[:, cols[kv]]))))


def _margin(loops: list[LinearLoop], subspace: str, damping_only: bool) -> float | None:
    """The largest stable factor at every point (the smallest of the points'; None if one has none)."""
    found = [loop.largest_stable_scale(subspace, damping_only, limit=MARGIN_LIMIT) for loop in loops]
    return None if any(c is None for c in found) else min(found)


def _self_motion(loop: LinearLoop, arm) -> tuple[list[float], str]:
    """The eigenvalues of NᵀHN at the loop's point and the joint moving most in the lightest self-motion."""
    N, NHN = self_motion(loop.J, np.linalg.inv(loop.plant.H_inv))
    if N.shape[1] == 0:
        return [], ""
    w, U = np.linalg.eigh(0.5 * (NHN + NHN.T))
    dq = N @ U[:, 0]
    i = int(np.argmax(np.abs(dq)))
    plant = arm.plant
    names = {
        plant.get_joint(k).velocity_start(): plant.get_joint(k).name()
        for k in plant.GetJointIndices(arm.model_instance)
        if plant.get_joint(k).num_velocities() == 1
    }
    return [float(x) for x in w], f"joint {i + 1} ({names.get(i, '?')}, {100 * abs(dq[i]):.0f} % of it)"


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
        start = time.perf_counter()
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
        for sub in loop.subspaces:
            result.margins[sub] = _margin(list(loops.values()), sub, damping_only=False)
            result.damping_margins[sub] = _margin(list(loops.values()), sub, damping_only=True)
            result.damping_gains[sub] = _gains(loop, sub)[1]
        if "constraint" in loop.subspaces or not result.stable:
            inertia, joint = _self_motion(loops["theta0"], linearizer.arm)
            result.self_motion_inertia, result.self_motion_joint = inertia, joint
        if not result.stable:
            _diagnose(result, loop)
        result.seconds = time.perf_counter() - start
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
    result.damping_scale = result.damping_margins[best]  # at both points (≤ 1: the loop is unstable)
    result.gain_scale = result.margins[best]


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
    for r in results.values():  # the margins, also of a stable loop (ρ alone does not say how close)
        print(f"{scenario.name}: {r.summary()}", flush=True)
    refused = [
        r.message()
        for name, r in results.items()
        if not r.stable and scenario.controllers[name].expected_status != "diverged"
    ]
    if refuse and refused:
        raise ScenarioError(f"stability check of {scenario.name!r}: " + "; ".join(refused))
    return {**{name: r.metrics() for name, r in results.items()}, **unchecked}
