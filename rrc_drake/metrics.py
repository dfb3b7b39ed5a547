"""The metrics of one run (SPEC §8, issue 9): tracking errors, torques, contact, joint motion, saturation.

Every metric is computed from the aligned logs of :func:`~rrc_drake.diagrams.closed_loop.SimulateClosedLoop`
(row k: the sample t_k and what was applied over [t_k, t_{k+1})). Units: m, rad, N, N·m, rad/s, s.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the metrics depend on numpy only; closed_loop imports FullRateMetrics from here
    from rrc_drake.diagrams.closed_loop import RunResult

#: The paper's scenarios' start-up window: metrics "after 0.1 s" exclude the transient of the initial 10 N
#: force error (SPEC §8). A scenario's ``settle_time`` sets its own.
SETTLE_S = 0.1


def after_key(name: str, settle_time: float) -> str:
    """The metric key of ``name`` over t ≥ settle_time, e.g. ``max_abs_Ef_after_0.1s`` (T written as %g)."""
    return f"{name}_after_{settle_time:g}s"


class FullRateMetrics:
    """The sample-by-sample parts of the metrics, accumulated over chunks of aligned samples.

    ``SimulateClosedLoop`` feeds every sample of a run as it streams (the stored logs may be decimated);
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
    """The metrics of SPEC §8 and issue 9 for one run (units: m, rad, N, N·m, rad/s, s).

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
