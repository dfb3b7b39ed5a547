"""The metrics of one run (docs/paper.md): tracking errors, torques, contact, joint motion, saturation.

Every metric is computed from the aligned logs of :func:`~rrc_drake.simulation.simulate.simulate_closed_loop`
(row k: the sample t_k and what was applied over [t_k, t_{k+1})). Units: m, rad, N, N·m, rad/s, s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: The paper's scenarios' start-up window: metrics "after 0.1 s" exclude the transient of the initial 10 N
#: force error (docs/paper.md). A scenario's ``settle_time`` sets its own.
SETTLE_S = 0.1


def after_key(name: str, settle_time: float) -> str:
    """The metric key of ``name`` over t ≥ settle_time, e.g. ``max_abs_Ef_after_0.1s`` (T written as %g)."""
    return f"{name}_after_{settle_time:g}s"


class FullRateMetrics:
    """The sample-by-sample parts of the metrics, accumulated over chunks of aligned samples.

    ``simulate_closed_loop`` feeds every sample of a run as it streams (the stored logs may be decimated);
    :func:`compute_metrics` feeds a whole RunResult at once. Sums of squares give the RMS values, running
    extremes the rest; a subspace of size 0 gives None.
    """

    def __init__(self, theta0: np.ndarray, settle_time: float, effort_limits: np.ndarray | None) -> None:
        self.theta0 = np.asarray(theta0, dtype=float)
        self.settle_time = float(settle_time)
        n = self.theta0.size
        self.limits = np.full(n, np.inf) if effort_limits is None else np.asarray(effort_limits, dtype=float)
        self.samples = 0
        self.first_times: list[float] = []
        self.acc: dict[str, float] = {}
        self.sizes: dict[str, int] = {}

    def _max(self, key: str, value: float) -> None:
        self.acc[key] = max(self.acc.get(key, -np.inf), value)

    def _sum(self, key: str, value: float) -> None:
        self.acc[key] = self.acc.get(key, 0.0) + value

    def add(self, s: dict[str, np.ndarray]) -> None:
        """One chunk of aligned samples: t, E_p, E_o, E_f, T, P, theta, thetadot (rows: samples)."""
        t = s["t"]
        if len(t) == 0:
            return
        self.first_times = (self.first_times + [float(x) for x in t[:2]])[:2]
        self.samples += len(t)
        late = t >= self.settle_time - 1e-12
        for name in ("E_p", "E_o", "E_f", "P"):
            self.sizes[name] = s[name].shape[1]
        for name, window in (("all", slice(None)), ("late", late)):
            if not np.any(np.ones(len(t), bool)[window]):
                continue
            self._sum(f"n_{name}", float(np.count_nonzero(np.ones(len(t), bool)[window])))
            for e in ("E_p", "E_o", "E_f"):
                x = s[e][window]
                if x.size:
                    self._max(f"max_{e}_{name}", float(np.abs(x).max()))
                    self._sum(f"sq_{e}_{name}", float(np.sum(x * x)))
            Tn = np.linalg.norm(s["T"][window], axis=1)
            self._max(f"max_T_{name}", float(Tn.max()))
        if late.any() and s["P"].shape[1]:
            P = s["P"][late]
            self.acc["min_P_late"] = min(self.acc.get("min_P_late", np.inf), float(P.min()))
            self._sum("lost_late", float(np.sum(P.max(axis=1) <= 0.0)))
        self._max("max_thetadot", float(np.abs(s["thetadot"]).max()))
        self._max("max_excursion", float(np.abs(s["theta"] - self.theta0[None, :]).max()))
        self._sum("saturated", float(np.sum(np.any(np.abs(s["T"]) >= self.limits, axis=1))))

    def _rms(self, e: str, window: str) -> float | None:
        n = self.acc.get(f"n_{window}")
        if not n or not self.sizes.get(e):
            return None
        return float(np.sqrt(self.acc[f"sq_{e}_{window}"] / (n * self.sizes[e])))

    def _get(self, key: str, subspace: str | None = None) -> float | None:
        if subspace is not None and not self.sizes.get(subspace):
            return None
        return self.acc.get(key)

    def result(self) -> dict:
        """The metric keys of :func:`compute_metrics` that come from the samples."""
        T = self.settle_time
        log_dt = self.first_times[1] - self.first_times[0] if len(self.first_times) > 1 else 0.0
        late = bool(self.acc.get("n_late"))
        lost = self.acc.get("lost_late", 0.0) * log_dt if late and self.sizes.get("P") else None
        return {
            "max_abs_Ep": self._get("max_E_p_all", "E_p"),
            "rms_Ep": self._rms("E_p", "all"),
            "max_abs_Eo": self._get("max_E_o_all", "E_o"),
            after_key("max_abs_Ep", T): self._get("max_E_p_late", "E_p"),
            after_key("rms_Ep", T): self._rms("E_p", "late"),
            after_key("max_abs_Eo", T): self._get("max_E_o_late", "E_o"),
            after_key("max_abs_Ef", T): self._get("max_E_f_late", "E_f"),
            after_key("rms_Ef", T): self._rms("E_f", "late"),
            "max_torque_norm": self.acc.get("max_T_all", 0.0),
            after_key("max_torque_norm", T): self.acc.get("max_T_late"),
            after_key("min_P", T): self._get("min_P_late", "P") if late else None,
            # Time the tip spent off the wall: samples with no contact force × the sample period.
            after_key("contact_lost_s", T): lost,
            "max_abs_thetadot": self.acc.get("max_thetadot", 0.0),
            "max_joint_excursion_rad": self.acc.get("max_excursion", 0.0),
            "saturated_fraction": self.acc.get("saturated", 0.0) / max(self.samples, 1),
        }


def metric_keys(settle_time: float) -> list[str]:
    """The keys of the measured metrics of a run with ``settle_time`` T, those an ``acceptance`` bound may
    name: the sample-by-sample ones of :class:`FullRateMetrics` (``*_after_{T}s`` for t ≥ T) and
    ``min_w_over_wmax`` (a scenario with a manipulability objective)."""
    return [*FullRateMetrics(np.zeros(1), settle_time, None).result(), "min_w_over_wmax"]


def acceptance_verdict(
    metrics: dict, upper: dict[str, float], lower: dict[str, float], note: str = ""
) -> dict:
    """The verdict of one run on its bounds: each metric ≤ its ``upper`` bound and ≥ its ``lower`` bound.

    A metric that was not measured (None: e.g. an "after" metric of a run that stopped before the settle
    time) or is NaN fails its bound. Returns ``{"verdict": "pass" | "fail" | "no bounds", "bounds":
    [{"metric", "kind" ("max" or "min"), "bound", "value", "pass"}, ...]}``, with ``"note"`` if given (why
    the run is judged by fewer bounds, e.g. a documented divergence).
    """
    bounds = []
    for kind, table in (("max", upper), ("min", lower)):
        for key, bound in table.items():
            value = metrics.get(key)
            ok = value is not None and bool(value <= bound if kind == "max" else value >= bound)
            bounds.append({"metric": key, "kind": kind, "bound": float(bound), "value": value, "pass": ok})
    verdict = "no bounds" if not bounds else "pass" if all(b["pass"] for b in bounds) else "fail"
    out: dict = {"verdict": verdict, "bounds": bounds}
    if note:
        out["note"] = note
    return out


def _same_limits(full: FullRateMetrics, effort_limits: np.ndarray | None) -> bool:
    limits = np.full(full.theta0.size, np.inf) if effort_limits is None else np.asarray(effort_limits)
    return bool(np.array_equal(full.limits, limits))


def compute_metrics(
    run: RunResult,
    w: np.ndarray | None = None,
    wmax: np.ndarray | None = None,
    settle_time: float = SETTLE_S,
    effort_limits: np.ndarray | None = None,
) -> dict:
    """The metrics of docs/paper.md for one run (units: m, rad, N, N·m, rad/s, s).

    Keys ``*_after_{T}s`` (T = ``settle_time``, %g) cover t ≥ T and are null for a run that ends sooner; a
    key whose subspace is empty (no position, orientation or force rows) is null. ``saturated_fraction`` is
    the fraction of samples with any joint's torque at its effort limit (``effort_limits``, +∞: never).
    """
    full = run.full_rate
    if full is None or full.settle_time != settle_time or not _same_limits(full, effort_limits):
        if run.decimated:
            raise ValueError(
                "a run logged with simulator.log_decimation > 1 has its metrics for its own settle time and "
                "effort limits only (they are computed from every sample while it runs)"
            )
        full = FullRateMetrics(run.theta0, settle_time, effort_limits)
        full.add(run.signals)
    out = {
        "num_joints": int(run.theta0.size),
        **full.result(),
        "settle_time_s": float(settle_time),
        "theta0": [float(v) for v in run.theta0],
        "sim_time_s": float(run.sim_time_s),
        "wall_time_s": float(run.wall_time_s),
    }
    if w is not None and wmax is not None:
        out["min_w_over_wmax"] = float(np.min(w / wmax))
    out["status"] = run.status  # "complete", or "diverged" (stopped by the runtime monitor or an error)
    out["stopped_at_s"] = run.stopped_at_s
    if run.terminated_early:
        out["terminated_early"] = run.terminated_early
    return out


@dataclass
class RunResult:
    """Logged signals of one run, as arrays with one row per logged sample (time in ``t``)."""

    scenario: str
    controller: str
    theta0: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    wall_time_s: float = 0.0
    sim_time_s: float = 0.0
    terminated_early: str = ""
    stopped_at_s: float | None = None
    full_rate: FullRateMetrics | None = None
    """The metrics' sums over every sample, accumulated while the run streamed (rrc_drake.metrics)."""
    decimated: bool = False
    """Whether ``signals`` keep one sample in ``simulator.log_decimation`` (> 1)."""
    log_folder: Path | None = None
    """The folder of the signals' ``.npy`` files (``signals`` are their memory maps); None: in memory."""
    view_stride: int = 1
    """:meth:`view` keeps one row in this many (1: the view is the run itself)."""
    view_signals: dict[str, np.ndarray] | None = field(default=None, repr=False)
    """The view's rows, kept in memory while a run on disk streamed (None: sliced from ``signals``)."""

    @property
    def status(self) -> str:
        """ "complete" (ran to the scenario's duration) or "diverged" (stopped: :attr:`terminated_early`)."""
        return "diverged" if self.terminated_early else "complete"

    @property
    def t(self) -> np.ndarray:
        return self.signals["t"]

    def view(self) -> RunResult:
        """This run thinned to at most about ``logs.VIEW_ROWS`` rows per signal, in memory: what a figure of
        a long run plots (reading every row of a run on disk would make its files resident). The metrics
        stay those of every sample (``full_rate``); a short run is its own view."""
        if self.view_stride == 1 and self.view_signals is None:
            return self
        rows = self.view_signals
        if rows is None:
            rows = {name: value[:: self.view_stride] for name, value in self.signals.items()}
        return dataclasses.replace(
            self, signals=dict(rows), decimated=True, log_folder=None, view_stride=1, view_signals=None
        )


def diverged_runs(results: dict) -> list[str]:
    """The runs of ``results`` (scenario → controller → metrics) whose status is not the one their scenario
    documents (``controllers.<name>.expected_status``, "complete" by default), one line each:
    "scenario/controller stopped at t = … s: reason" (or "… completed, expected to diverge")."""
    lines = []
    for scenario, controllers in results.items():
        for controller, m in controllers.items():
            status, expected = m.get("status", "complete"), m.get("expected_status", "complete")
            if status == expected:
                continue
            if status == "complete":
                lines.append(f"{scenario}/{controller} completed, but its scenario expects it to diverge")
            else:
                at = m.get("stopped_at_s")
                when = f" at t = {at:.6g} s" if isinstance(at, (int, float)) else ""
                reason = m.get("terminated_early") or m.get("status")
                lines.append(f"{scenario}/{controller} stopped{when}: {reason}")
    return lines


def failed_bounds(results: dict) -> list[str]:
    """The acceptance bounds that fail in ``results`` (scenario → controller → metrics with their
    ``"acceptance"`` verdict), one line each: "scenario/controller: metric = value > bound (max)"."""
    lines = []
    for scenario, controllers in results.items():
        for controller, m in controllers.items():
            for b in m.get("acceptance", {}).get("bounds", []):
                if b["pass"]:
                    continue
                bound = f"acceptance.{b['kind']} {b['bound']:g}"
                if b["value"] is None:
                    lines.append(f"{scenario}/{controller}: {b['metric']} not measured ({bound})")
                else:
                    relation = ">" if b["kind"] == "max" else "<"
                    lines.append(
                        f"{scenario}/{controller}: {b['metric']} = {b['value']:.4g} {relation} {bound}"
                    )
    return lines
