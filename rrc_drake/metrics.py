"""The metrics of one run (SPEC §8, issue 9): tracking errors, torques, contact, joint motion, saturation.

Every metric is computed from the aligned logs of :func:`~rrc_drake.diagrams.closed_loop.SimulateClosedLoop`
(row k: the sample t_k and what was applied over [t_k, t_{k+1})). Units: m, rad, N, N·m, rad/s, s.
"""

from __future__ import annotations

import numpy as np

from rrc_drake.diagrams.closed_loop import RunResult

#: The paper's scenarios' start-up window: metrics "after 0.1 s" exclude the transient of the initial 10 N
#: force error (SPEC §8). A scenario's ``settle_time`` sets its own.
SETTLE_S = 0.1


def after_key(name: str, settle_time: float) -> str:
    """The metric key of ``name`` over t ≥ settle_time, e.g. ``max_abs_Ef_after_0.1s`` (T written as %g)."""
    return f"{name}_after_{settle_time:g}s"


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
    s = run.signals
    t = s["t"]
    late = t >= settle_time - 1e-12
    Tn = np.linalg.norm(s["T"], axis=1)
    log_dt = float(t[1] - t[0]) if len(t) > 1 else 0.0

    def worst(e: np.ndarray) -> np.ndarray:  # per sample, the largest component (empty: no subspace)
        return np.abs(e).max(axis=1)

    def stat(fn, x: np.ndarray, window: np.ndarray | None = None):
        if x.ndim == 2 and x.shape[1] == 0:
            return None  # an empty subspace
        if window is not None:
            if not window.any():
                return None  # a run shorter than the settle time
            x = x[window]
        return float(fn(x))

    def rms(e: np.ndarray) -> float:
        return np.sqrt(np.mean(e**2))

    def keyed(e: np.ndarray) -> np.ndarray:  # the per-sample worst component, keeping "empty" visible
        return e if e.shape[1] == 0 else worst(e)[:, None]

    Ep, Eo, Ef, P = s["E_p"], s["E_o"], s["E_f"], s["P"]
    limits = np.full(s["T"].shape[1], np.inf) if effort_limits is None else np.asarray(effort_limits)
    saturated = np.any(np.abs(s["T"]) >= limits, axis=1)
    excursion = np.abs(s["theta"] - run.theta0[None, :])
    out = {
        "num_joints": int(s["theta"].shape[1]),
        "max_abs_Ep": stat(np.max, keyed(Ep)),
        "rms_Ep": stat(rms, Ep),
        "max_abs_Eo": stat(np.max, keyed(Eo)),
        after_key("max_abs_Ep", settle_time): stat(np.max, keyed(Ep), late),
        after_key("rms_Ep", settle_time): stat(rms, Ep, late),
        after_key("max_abs_Eo", settle_time): stat(np.max, keyed(Eo), late),
        after_key("max_abs_Ef", settle_time): stat(np.max, keyed(Ef), late),
        after_key("rms_Ef", settle_time): stat(rms, Ef, late),
        "max_torque_norm": float(Tn.max()),
        after_key("max_torque_norm", settle_time): stat(np.max, Tn, late),
        after_key("min_P", settle_time): stat(np.min, P, late),
        # Time the tip spent off the wall: logged samples with no contact force × log period.
        after_key("contact_lost_s", settle_time): stat(
            lambda p: np.sum(p.max(axis=1) <= 0.0) * log_dt, P, late
        ),
        "max_abs_thetadot": float(np.abs(s["thetadot"]).max()),
        "max_joint_excursion_rad": float(excursion.max()),
        "saturated_fraction": float(np.mean(saturated)),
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
