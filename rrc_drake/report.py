"""metrics.md: the metrics tables, the paper's claims checked against them, and every scenario's
``acceptance`` bounds with each run's verdict, each stated with its numbers (nothing here is asserted: a
claim that fails says "does NOT hold", a bound that fails "FAIL").
"""

from __future__ import annotations

import json
from pathlib import Path

from rrc_drake.metrics import SETTLE_S, after_key

#: What each configuration runs (docs/performance.md, "The modular and fused configurations").
CONFIGURATIONS = {
    "fused": "fused control system (one update per sample), runge_kutta3, accuracy 1e-4, max_step 1e-2",
    "modular": "one Drake system per signal, the scenario's simulator settings (default runge_kutta3, "
    "accuracy 1e-6, max_step 1e-3)",
}

PAPER_SCENARIOS = ("sim1a", "sim1b", "sim2")


def _metric_rows(T: float) -> list[tuple[str, str, float]]:
    """(key, label, scale) of the metrics table, for the settle time T [s]."""
    a = f"after {T:g} s"
    return [
        ("num_joints", "joints n", 1.0),
        ("max_abs_Ep", "max abs E_p [mm]", 1e3),
        ("rms_Ep", "RMS E_p [mm]", 1e3),
        (after_key("max_abs_Ep", T), f"max abs E_p {a} [mm]", 1e3),
        ("max_abs_Eo", "max abs E_o [mrad]", 1e3),
        (after_key("max_abs_Eo", T), f"max abs E_o {a} [mrad]", 1e3),
        (after_key("max_abs_Ef", T), f"max abs E_f {a} [N]", 1.0),
        (after_key("rms_Ef", T), f"RMS E_f {a} [N]", 1.0),
        ("max_torque_norm", "max ‖T‖ [N·m]", 1.0),
        (after_key("max_torque_norm", T), f"max ‖T‖ {a} [N·m]", 1.0),
        (after_key("min_P", T), f"min P {a} [N]", 1.0),
        (after_key("contact_lost_s", T), f"time off the wall {a} [s]", 1.0),
        ("max_abs_thetadot", "max abs θ̇ [rad/s]", 1.0),
        ("max_joint_excursion_rad", "max joint excursion [rad]", 1.0),
        ("saturated_fraction", "samples with a joint at its effort limit", 1.0),
        ("min_w_over_wmax", "min w/w_max", 1.0),
        ("wall_time_s", "wall time [s]", 1.0),
    ]


def metrics_markdown(results: dict) -> str:
    lines = []
    configurations = {c.get("configuration") for cs in results.values() for c in cs.values()}
    for configuration in sorted(configurations - {None}):
        lines.append(f"Configuration: {configuration}: {CONFIGURATIONS[configuration]}.\n")
    for scenario, controllers in results.items():
        names = list(controllers)
        T = next(iter(controllers.values())).get("settle_time_s", SETTLE_S)
        lines.append(f"### {scenario}\n")
        lines.append("| metric | " + " | ".join(names) + " |")
        lines.append("|---|" + "---:|" * len(names))
        for key, label, scale in _metric_rows(T):
            if not any(key in controllers[c] for c in names):
                continue  # not measured
            long_runs = all(controllers[c].get("sim_time_s", 0.0) >= T for c in names)
            if long_runs and all(controllers[c].get(key) is None for c in names):
                continue  # an empty subspace (no orientation or force rows) in every run
            cells = [
                f"{controllers[c][key] * scale:.4g}" if controllers[c].get(key) is not None else "n/a"
                for c in names
            ]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        keys = (after_key("max_torque_norm", T), "max_abs_Ep", after_key("rms_Ef", T))
        if {"proposed", "wp"} <= set(names) and all(
            controllers[c].get(k) for c in ("proposed", "wp") for k in keys
        ):
            p, w = controllers["proposed"], controllers["wp"]
            lines.append("")
            ratio = [w[k] / p[k] for k in keys]
            lines.append(
                f"WP / proposed: max ‖T‖ after {T:g} s ×{ratio[0]:.3g}, max abs E_p ×{ratio[1]:.3g}, "
                f"RMS E_f after {T:g} s ×{ratio[2]:.3g}."
            )
        lines.append("")
    return "\n".join(lines)


#: The subspaces of the stability check's margins, in their columns' order.
SUBSPACES = ("position", "orientation", "force", "constraint")


def _margin_cell(m: dict, subspace: str) -> str:
    c, cv = m.get(f"stability_margin_{subspace}", "absent"), m.get(f"stability_damping_margin_{subspace}")
    if c == "absent":
        return "—"
    limit = m.get("stability_margin_limit")

    def factor(x: float | None) -> str:
        if x is None:
            return "none"
        return f"≥ ×{x:g}" if limit is not None and x >= limit else f"×{x:.3g}"

    return f"{factor(c)} (K_v {factor(cv)})"


def stability_markdown(results: dict) -> str:
    """Per scenario: the stability check of each controller (docs/stability.md): ρ and, per subspace, the
    factor by which that law's gains (both; in brackets its velocity gain alone) can grow before the sampled
    loop is unstable, the check's time; then the self-motion's inertia, the null-space basis each controller
    of map (18) runs with (what ``null_space: auto`` chose) and the model notes."""
    lines = [
        "## The stability check and the model\n",
        "ρ is the sampled loop's spectral radius at the controller period: the slowest mode sets it (the "
        "force law's integral, near 1), not how close the gains are to instability. The margins say that: "
        "the factor by which each subspace's gains (K_pp and K_vp; the force law's K_pf and K_vf) can grow, "
        "the others unchanged, before the check finds the loop unstable (K_v: the velocity gain alone); "
        "below 1 for a refused loop. docs/stability.md.\n",
    ]
    for scenario, controllers in results.items():
        lines.append(f"### {scenario}\n")
        lines.append("| controller | ρ | " + " | ".join(SUBSPACES) + " | check [s] |")
        lines.append("|---|---:|" + "---:|" * len(SUBSPACES) + "---:|")
        notes: list[str] = []
        for name, m in controllers.items():
            rho = m.get("stability_spectral_radius")
            if rho is None:
                why = f" ({m['stability_not_checked']})" if m.get("stability_not_checked") else ""
                lines.append(f"| {name} | not checked{why} |" + " |" * len(SUBSPACES) + " |")
            else:
                t = m.get("stability_check_time_s")
                cells = [_margin_cell(m, s) for s in SUBSPACES]
                time_cell = f"{t:.2f}" if isinstance(t, (int, float)) else "—"
                lines.append(f"| {name} | {rho:.6f} | " + " | ".join(cells) + f" | {time_cell} |")
            if m.get("stability_self_motion_inertia"):
                inertia = ", ".join(f"{x:.3g}" for x in m["stability_self_motion_inertia"])
                notes.append(
                    f"- {name}: the self-motion's inertia NᵀHN at θ(0) = {inertia} kg·m² "
                    f"(mostly {m.get('stability_self_motion_joint', '?')})."
                )
            if m.get("null_space"):
                norm = m.get("null_space_partitioned_norm")
                shown = "undefined (J₁ singular)" if norm is None else f"{norm:.3g}"
                notes.append(
                    f"- {name}: null space `{m['null_space']}`: runs the {m.get('null_space_basis')} basis "
                    f"(‖A‖₂ of (24) at θ(0): {shown}; `auto` takes (24) up to 3)."
                )
        model_notes = next((m["model_notes"] for m in controllers.values() if m.get("model_notes")), [])
        for note in model_notes:
            notes.append(f"- model: {note}")
        if not model_notes and any(m.get("model_notes") is not None for m in controllers.values()):
            notes.append("- model: no notes (Drake parsed it without warnings).")
        lines.append("")
        lines.extend(notes)
        lines.append("")
    return "\n".join(lines)


def claims_markdown(results: dict) -> str:
    """The paper's claims (section 5), each checked against the measured metrics (not asserted)."""

    def verdict(ok: bool) -> str:
        return "holds" if ok else "does NOT hold"

    lines = ["## The paper's claims, checked\n"]
    if "sim1a" in results:
        p, w = results["sim1a"]["proposed"], results["sim1a"]["wp"]
        ep = max(p["max_abs_Ep"], w["max_abs_Ep"])
        ef = max(p["max_abs_Ef_after_0.1s"], w["max_abs_Ef_after_0.1s"])
        lines.append(
            f"- sim1a, both controllers track (|E_p| < 1 mm, |E_f| < 1 N after 0.1 s): "
            f"{verdict(ep < 1e-3 and ef < 1.0)} (worst |E_p| {ep * 1e3:.3g} mm, |E_f| {ef:.3g} N)."
        )
    for name in ("sim1b", "sim2"):
        if name not in results:
            continue
        p, w = results[name]["proposed"], results[name]["wp"]
        torque = w["max_torque_norm_after_0.1s"] / p["max_torque_norm_after_0.1s"]
        track = w["max_abs_Ep"] / p["max_abs_Ep"]
        force = w["rms_Ef_after_0.1s"] / p["rms_Ef_after_0.1s"]
        lines.append(
            f"- {name}, WP needs much larger torque and tracks worse: {verdict(torque > 2 and track > 1)} "
            f"(WP/proposed: max ‖T‖ after 0.1 s ×{torque:.3g}, max |E_p| ×{track:.3g}, "
            f"RMS E_f after 0.1 s ×{force:.3g}; WP off the wall for {w['contact_lost_s_after_0.1s']:.3g} s)."
        )
    if "sim2" in results and "min_w_over_wmax" in results["sim2"]["proposed"]:
        ratio = results["sim2"]["proposed"]["min_w_over_wmax"]
        lines.append(
            f"- sim2, w stays very nearly at w_max (proposed, absolute-angle measure): min w/w_max = "
            f"{ratio:.4f} ({verdict(ratio > 0.95)} at a 5 % margin)."
        )
    return "\n".join(lines) + "\n"


def _cell(bound: dict | None) -> str:
    if bound is None:
        return "—"
    shown = "not measured" if bound["value"] is None else f"{bound['value']:.4g}"
    relation = "≤" if bound["kind"] == "max" else "≥"
    return f"{shown} ({relation} {bound['bound']:.4g}): {'pass' if bound['pass'] else '**FAIL**'}"


def _verdict_cell(acceptance: dict) -> str:
    verdict = acceptance.get("verdict", "no bounds")
    text = {"pass": "**pass**", "fail": "**FAIL**", "no bounds": "not judged"}.get(verdict, verdict)
    return f"{text} ({acceptance['note']})" if acceptance.get("note") else text


def acceptance_markdown(results: dict) -> str:
    """Every scenario's verdicts (the runs' ``"acceptance"``, from the scenarios' ``acceptance`` blocks):
    per bound (rows: "metric ≤" for ``max``, "metric ≥" for ``min``) the value, the bound and pass/fail of
    each controller's run, then each run's verdict, and how a run that stopped ended."""
    lines = ["## Acceptance: every scenario's bounds, checked\n"]
    unbounded = []
    for scenario, controllers in results.items():
        verdicts = {name: m.get("acceptance", {}) for name, m in controllers.items()}
        rows: dict[tuple[str, str], dict[str, dict]] = {}
        for name, acceptance in verdicts.items():
            for b in acceptance.get("bounds", []):
                rows.setdefault((b["kind"], b["metric"]), {})[name] = b
        if not rows:
            notes = [f"{n} ({v['note']})" for n, v in verdicts.items() if v.get("note")]
            if notes:
                lines.append(f"- {scenario}: not judged: {'; '.join(notes)}.\n")
            else:
                unbounded.append(scenario)
            continue
        names = list(controllers)
        lines.append(f"### {scenario}\n")
        lines.append("| bound | " + " | ".join(names) + " |")
        lines.append("|---|" + "---|" * len(names))
        for (kind, metric), by_run in rows.items():
            label = f"{metric} {'≤' if kind == 'max' else '≥'}"
            lines.append(f"| {label} | " + " | ".join(_cell(by_run.get(n)) for n in names) + " |")
        lines.append("| verdict | " + " | ".join(_verdict_cell(verdicts[n]) for n in names) + " |")
        for name, m in controllers.items():
            if m.get("terminated_early"):
                expected = m.get("expected_status") == "diverged"
                at = m.get("stopped_at_s")
                when = f" at t = {at:.6g} s" if isinstance(at, (int, float)) else ""
                how = " (as its scenario expects)" if expected else ""
                lines.append(f"\n- {name} stopped{when}{how}: {m['terminated_early']}.")
        lines.append("")
    if unbounded:
        lines.append(f"Not judged (no `acceptance` block in the scenario): {', '.join(unbounded)}.\n")
    return "\n".join(lines)


def _claims_apply(paper: dict) -> bool:
    """The claims divide full-run metrics of both controllers: every one must be there (and non-zero);
    a run cut short (shorter than 0.1 s, or diverged early) has none to divide."""
    need = ("max_abs_Ep", "max_abs_Ef_after_0.1s", "max_torque_norm_after_0.1s", "rms_Ef_after_0.1s")
    return all(
        "wp" in c
        and "proposed" in c
        and all(c[k].get(key) for k in ("wp", "proposed") for key in need)
        and c["wp"].get("contact_lost_s_after_0.1s") is not None
        for c in paper.values()
    )


def write_outputs(results: dict, out: Path) -> None:
    """metrics.json (every run's metrics with its ``"acceptance"`` verdict) and metrics.md: the verdicts
    of every scenario's bounds, the paper's claims (if its scenarios are there), the metrics tables, and the
    stability check's margins with the model notes and the null-space bases (:func:`stability_markdown`)."""
    (out / "metrics.json").write_text(json.dumps(results, indent=2))
    text = metrics_markdown(results)
    paper = {k: v for k, v in results.items() if k in PAPER_SCENARIOS}
    if paper and _claims_apply(paper):
        text = claims_markdown(paper) + "\n" + text
    text = acceptance_markdown(results) + "\n" + text + "\n" + stability_markdown(results)
    (out / "metrics.md").write_text(text)
