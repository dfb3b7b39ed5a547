"""Timing one controller update: a reference run's plant states replayed through a fresh context of each
configuration's diagram (the method is in the docstring of :mod:`rrc_drake.bench`)."""

from __future__ import annotations

import cProfile
import io
import pstats
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from rrc_drake.bench.settings import WARMUP
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.diagrams.loop_parts import ClosedLoop
from rrc_drake.scenario.schema import Scenario
from rrc_drake.simulation.simulate import simulate_closed_loop

#: Stages of one update of the modular configuration: the input ports of the controllers that belong to each.
STAGES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("reference signals", ("x_d", "xdot_d", "xddot_d", "P_d", "psi_d", "psidot_d", "psiddot_d")),
    ("task-space sensing", ("x", "xdot", "zdot")),
    ("force sensing", ("P",)),
    ("kinematic constraint", ("psi", "psidot")),
)
CONTROLLERS = ("cartesian_controller", "constraint_controller")
HOLDS = ("sample_and_hold", "sample_and_hold_dg")
FUSED = "fused_control"


class _ReplayTimer:
    """Replays a reference run's plant states through a fresh context of a closed loop (module docstring).

    Subclasses set ``self._T`` (the port whose value the plant reads) and its context ``self._T_ctx`` and may
    extend :meth:`_set_sample` and :meth:`_update`.

    Args:
        loop: the closed loop.
        times: the sample instants t_k [s].
        states: the plant state x(t_k) at each (N × 2n).
    """

    def __init__(self, loop: ClosedLoop, times: np.ndarray, states: np.ndarray) -> None:
        self.loop = loop
        self.times = np.asarray(times, dtype=float)
        self.states = np.asarray(states, dtype=float)
        self._diagram = loop.diagram
        self._plant = loop.arm.plant
        self._ctx = self._diagram.CreateDefaultContext()
        self._plant_ctx = self._plant.GetMyMutableContextFromRoot(self._ctx)
        self._dv = self._diagram.AllocateDiscreteVariables()
        self._T = None
        self._T_ctx = None

    def _reset(self) -> None:
        self._ctx.SetDiscreteState(self._diagram.CreateDefaultContext().get_discrete_state())

    def _count(self, samples: int | None) -> int:
        return len(self.times) if samples is None else min(samples, len(self.times))

    def _set_sample(self, k: int) -> None:
        self._ctx.SetTime(self.times[k])
        self._plant.SetPositionsAndVelocities(self._plant_ctx, self.states[k])

    def _update(self) -> np.ndarray:
        """One whole update: the discrete update, apply, T (returned)."""
        self._diagram.CalcForcedDiscreteVariableUpdate(self._ctx, self._dv)
        self._ctx.SetDiscreteState(self._dv)
        return self._T.Eval(self._T_ctx)

    def replay(self, samples: int | None = None) -> np.ndarray:
        """T_k [N·m] computed at each of the first ``samples`` samples (untimed; rows: samples)."""
        self._reset()
        out = []
        for k in range(self._count(samples)):
            self._set_sample(k)
            out.append(np.array(self._update(), copy=True))
        return np.array(out)

    def time_updates(self, repeats: int = 3, samples: int | None = None) -> np.ndarray:
        """Per-sample wall times [µs] of the pass with the smallest median (after WARMUP samples)."""
        best: np.ndarray | None = None
        count = self._count(samples)
        clock = time.perf_counter_ns
        for _ in range(max(1, repeats)):
            self._reset()
            out = np.empty(count)
            for k in range(count):
                self._set_sample(k)
                t0 = clock()
                self._update()
                out[k] = clock() - t0
            us = out[min(WARMUP, count - 1) :] * 1e-3
            if best is None or np.median(us) < np.median(best):
                best = us
        return best  # type: ignore[return-value]

    def cprofile(self, samples: int = 500, top: int = 12) -> list[dict]:
        """The top ``top`` functions by own time over ``samples`` updates, per update [µs]."""
        count = self._count(samples)
        self._reset()
        profiler = cProfile.Profile()
        for k in range(count):
            self._set_sample(k)
            profiler.enable()
            self._update()
            profiler.disable()
        stats = pstats.Stats(profiler, stream=io.StringIO())
        rows = []
        for (filename, line, func), (_, nc, tt, ct, _) in stats.stats.items():  # type: ignore[attr-defined]
            where = func if filename == "~" else f"{Path(filename).name}:{line}({func})"
            rows.append(
                {
                    "function": where,
                    "calls_per_update": nc / count,
                    "own_us_per_update": 1e6 * tt / count,
                    "cumulative_us_per_update": 1e6 * ct / count,
                }
            )
        rows.sort(key=lambda r: -r["own_us_per_update"])
        return rows[:top]


class FusedUpdateTimer(_ReplayTimer):
    """One update of the fused configuration: ``CalcForcedDiscreteVariableUpdate`` of the diagram (the
    fused system's update is its only discrete update), ``SetDiscreteState``, and the held T that the
    plant reads."""

    def __init__(self, loop: ClosedLoop, times: np.ndarray, states: np.ndarray) -> None:
        if loop.fused is None:
            raise ValueError("FusedUpdateTimer needs a fused closed loop (MakeClosedLoop(..., fused=True))")
        super().__init__(loop, times, states)
        # What the plant reads: its actuation input (fed from the fused state by a C++ Selector).
        plant = loop.arm.plant
        self._T = plant.get_actuation_input_port(loop.arm.model_instance)
        self._T_ctx = plant.GetMyContextFromRoot(self._ctx)


class UpdateTimer(_ReplayTimer):
    """One update of the modular configuration (module docstring), and its stages."""

    def __init__(self, loop: ClosedLoop, times: np.ndarray, states: np.ndarray) -> None:
        if loop.fused is not None:
            raise ValueError(
                "UpdateTimer times the modular configuration; use FusedUpdateTimer for a fused loop"
            )
        super().__init__(loop, times, states)
        d = self._diagram
        # The joint-state hold samples the plant state x(t_k), which is set with the sample (untimed: the
        # simulator's ZeroOrderHold update is a C++ copy); the other holds (∂g/∂θ) are sampled in the timed
        # update, since what they sample is computed there.
        hold = d.GetSubsystemByName(HOLDS[0])
        self._joint_hold_ctx = hold.GetMyMutableContextFromRoot(self._ctx)
        self._holds = []
        for name in HOLDS[1:]:
            if d.HasSubsystemNamed(name):
                hold = d.GetSubsystemByName(name)
                hctx = hold.GetMyMutableContextFromRoot(self._ctx)
                self._holds.append((hold.get_input_port(), hctx))
        ftot = d.GetSubsystemByName("ftot_map")
        self._T = ftot.GetOutputPort("T")
        self._T_ctx = ftot.GetMyContextFromRoot(self._ctx)
        # The controllers' input ports, per stage (for the breakdown).
        self._stage_ports: list[tuple[str, list]] = []
        for stage, names in STAGES:
            ports = []
            for cname in CONTROLLERS:
                if not d.HasSubsystemNamed(cname):
                    continue
                c = d.GetSubsystemByName(cname)
                cctx = c.GetMyContextFromRoot(self._ctx)
                ports += [(c.GetInputPort(n), cctx) for n in names if c.HasInputPort(n)]
            if ports:
                self._stage_ports.append((stage, ports))

    def _set_sample(self, k: int) -> None:
        super()._set_sample(k)
        self._joint_hold_ctx.SetDiscreteState(self.states[k])

    def _update(self) -> np.ndarray:
        """One whole update: controllers (pulling their inputs), holds, apply, T."""
        self._diagram.CalcForcedDiscreteVariableUpdate(self._ctx, self._dv)
        sampled = [(port.Eval(hctx), hctx) for port, hctx in self._holds]
        self._ctx.SetDiscreteState(self._dv)
        for value, hctx in sampled:
            hctx.SetDiscreteState(value)
        return self._T.Eval(self._T_ctx)

    def time_stages(self, samples: int | None = None) -> dict[str, float]:
        """Median wall time [µs] of each stage of the update, timed separately in the update's order."""
        count = self._count(samples)
        names = [s for s, _ in self._stage_ports] + ["adaptive laws", "holds + apply", "F→T map"]
        out = np.empty((count, len(names)))
        clock = time.perf_counter_ns
        self._reset()
        d, ctx, dv = self._diagram, self._ctx, self._dv
        for k in range(count):
            self._set_sample(k)
            marks = [clock()]
            for _, ports in self._stage_ports:
                for port, cctx in ports:
                    port.Eval(cctx)
                marks.append(clock())
            d.CalcForcedDiscreteVariableUpdate(ctx, dv)  # its inputs are cached now: the laws alone
            marks.append(clock())
            sampled = [(port.Eval(hctx), hctx) for port, hctx in self._holds]
            ctx.SetDiscreteState(dv)
            for value, hctx in sampled:
                hctx.SetDiscreteState(value)
            marks.append(clock())
            self._T.Eval(self._T_ctx)
            marks.append(clock())
            out[k] = np.diff(marks)
        med = np.median(out[min(WARMUP, count - 1) :], axis=0) * 1e-3
        return {name: float(v) for name, v in zip(names, med, strict=True)}


def update_stats(us: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(us)), "p95": float(np.percentile(us, 95))}


def update_timers(
    scenario: Scenario, controller: str, theta0: np.ndarray, log: Callable[[str], None] = print
) -> dict[str, _ReplayTimer]:
    """The reference run (the modular configuration, the scenario's own settings) and, per configuration, a
    timer
    replaying its samples on a fresh context of that configuration's diagram: {"fused": …, "modular": …}."""
    loop = MakeClosedLoop(scenario, controller, theta0)
    run = simulate_closed_loop(loop, scenario)
    if run.terminated_early:
        log(f"  note: the reference run of {scenario.name} {controller} stopped: {run.terminated_early}")
    states = run.signals["state"]
    return {
        "fused": FusedUpdateTimer(MakeClosedLoop(scenario, controller, theta0, fused=True), run.t, states),
        "modular": UpdateTimer(loop, run.t, states),
    }
