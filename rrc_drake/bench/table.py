"""The printed report of the benchmark: one short function per section of :func:`format_table`, the targets
(docs/performance.md) with their verdicts (:func:`targets`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from rrc_drake.bench.settings import (
    CLOSED_LOOP_VS_PLANT_TARGET,
    CONFIGURATIONS,
    JIT_COMPILE_TARGET_S,
    RTF_TARGET,
    SCALING_CONTROLLERS,
    SCALING_TARGET,
    SCALING_TARGET_CONTROLLER,
    UPDATE_TARGET_US,
)

LABELS = {"proposed": "proposed (16)", "wp": "WP (27)", "constrained": "constrained (18)"}


def _num(x: float | None, width: int, digits: int = 1) -> str:
    if x is None or not math.isfinite(x):
        return f"{'n/a':>{width}s}"
    return f"{x:{width}.{digits}f}"


def verdict(ok: bool | None) -> str:
    """ "met", "NOT MET", or "n/a" (nothing measured)."""
    return "n/a" if ok is None else ("met" if ok else "NOT MET")


@dataclass(frozen=True)
class Target:
    """A performance target (docs/performance.md): ``value ≤ bound`` (``at_most``) or ``value ≥ bound``."""

    label: str
    bound: float
    at_most: bool

    def met(self, value: float | None) -> bool | None:
        """Whether ``value`` meets the target; None if nothing (or NaN) was measured."""
        if value is None or not math.isfinite(value):
            return None
        return value <= self.bound if self.at_most else value >= self.bound

    def cell(self, value: float | None) -> str:
        """E.g. "≤  20  met", "≥ 0.6  NOT MET"."""
        return f"{'≤' if self.at_most else '≥'} {self.bound:>3g}  {verdict(self.met(value))}"


def scaling_ratio(scaling: dict, controller: str) -> float | None:
    """The update of ``controller`` at the largest n over its cost at the smallest (None: not measured)."""
    values = scaling.get(f"{controller}_us") or []
    first, last = (values[0], values[-1]) if len(values) > 1 else (None, None)
    if first is None or last is None or not (math.isfinite(first) and math.isfinite(last)) or first <= 0:
        return None
    return last / first


def _scaling_label(result: dict) -> str:
    n = result.get("scaling", {}).get("n") or []
    span = f"n = {n[-1]} / n = {n[0]}" if len(n) > 1 else "largest n / smallest n"
    return f"{SCALING_TARGET_CONTROLLER} update, {span} [×]"


def targets(result: dict) -> list[tuple[Target, float | None]]:
    """Every performance target with the fused configuration's measured value (None: not measured)."""
    rows: list[tuple[Target, float | None]] = []
    for key, bound in UPDATE_TARGET_US.items():
        stats = result.get("update_us", {}).get(key)
        rows.append(
            (Target(f"update {LABELS[key]} [µs]", bound, True), None if stats is None else stats["median"])
        )
    for key, bound in RTF_TARGET.items():
        rows.append(
            (Target(f"real-time factor {key} [×]", bound, False), result.get("realtime_factor", {}).get(key))
        )
    closed = Target("closed loop vs plant alone, sim1b", CLOSED_LOOP_VS_PLANT_TARGET, False)
    rows.append((closed, result.get("closed_loop_vs_plant_sim1b")))
    ratio = scaling_ratio(result.get("scaling", {}), SCALING_TARGET_CONTROLLER)
    rows.append((Target(_scaling_label(result), SCALING_TARGET, True), ratio))
    rows.append((Target("cold numba compile [s]", JIT_COMPILE_TARGET_S, True), result.get("jit_compile_s")))
    return rows


def _configuration_lines(result: dict) -> list[str]:
    configuration = result.get("configuration", {})
    if not configuration:
        return []
    lines = ["", "configurations (the targets are the fused configuration's):"]
    return lines + [f"  {name:<8s} {text}" for name, text in configuration.items()]


def _update_lines(result: dict) -> list[str]:
    d_updates = result.get("modular", {}).get("update_us", {})
    lines = [
        "",
        f"  {'controller update [µs]':<24s}{'fused median':>12s}{'p95':>8s}{'modular median':>16s}{'p95':>8s}"
        "   target (fused)",
    ]
    for key, stats in result["update_us"].items():
        d = d_updates.get(key, {})
        target = Target(LABELS[key], UPDATE_TARGET_US[key], True)
        lines.append(
            f"  {LABELS[key]:<24s}{_num(stats['median'], 12)}{_num(stats['p95'], 8)}"
            f"{_num(d.get('median'), 16)}{_num(d.get('p95'), 8)}   " + target.cell(stats["median"])
        )
    return lines


def _realtime_lines(result: dict) -> list[str]:
    diagram = result.get("modular", {})
    d_rtf, d_ref = diagram.get("realtime_factor", {}), diagram.get("realtime_factor_reference", {})
    lines = [
        "",
        f"  {'real-time factor [×]':<24s}{'fused':>12s}{'modular':>10s}{'modular, ref.':>15s}"
        "   target (fused)",
    ]
    for key, rtf in result["realtime_factor"].items():
        cell = Target(key, RTF_TARGET[key], False).cell(rtf) if key in RTF_TARGET else ""
        lines.append(
            f"  {key:<24s}{_num(rtf, 12, 2)}{_num(d_rtf.get(key), 10, 2)}{_num(d_ref.get(key), 15, 2)}   "
            + cell
        )
    lines.append(
        "  (fused and modular at the fast simulator settings; modular, ref.: the scenarios' own settings, as "
        "reproduce --modular runs it; plant_only_sim1b: the plant alone replaying the torques of "
        "sim1b_proposed)"
    )
    if "closed_loop_vs_plant_sim1b" in result:
        ratio = result["closed_loop_vs_plant_sim1b"]
        target = Target("closed loop vs plant", CLOSED_LOOP_VS_PLANT_TARGET, False)
        lines.append(
            f"  {'closed loop / plant alone':<24s}{_num(ratio, 12, 2)}{'':>25s}   " + target.cell(ratio)
        )
    return lines


def _scaling_lines(result: dict) -> list[str]:
    blocks = [("fused", result.get("scaling", {})), ("modular", result.get("modular", {}).get("scaling", {}))]
    blocks = [(c, sc) for c, sc in blocks if sc.get("n")]
    if not blocks:
        return []
    n = blocks[0][1]["n"]
    lines = ["", "scaling: update median [µs] on planar n-link arms"]
    lines.append(f"  {'n':<24s}" + "".join(f"{k:>9d}" for k in n))
    for c, sc in blocks:
        for key in SCALING_CONTROLLERS:
            lines.append(f"  {c + ' ' + key:<24s}" + "".join(_num(v, 9) for v in sc[f"{key}_us"]))
    for key in SCALING_CONTROLLERS:
        ratios = {c: scaling_ratio(sc, key) for c, sc in blocks}
        if ratios.get("fused") is None:
            continue
        line = f"  fused {key} n = {n[-1]} / n = {n[0]}: {ratios['fused']:.2f}×"
        if key == SCALING_TARGET_CONTROLLER:
            line += f" (target ≤ {SCALING_TARGET:.0f}×: {verdict(ratios['fused'] <= SCALING_TARGET)})"
        if ratios.get("modular") is not None:
            line += f"; modular {ratios['modular']:.2f}×"
        lines.append(line)
    return lines


def _jit_lines(result: dict) -> list[str]:
    if "jit_compile_s" not in result:
        return []
    value = result["jit_compile_s"]
    detail = result.get("profile", {}).get("jit_compile", {})
    parts = f" (cold {detail['cold_s']:.2f} s − warm {detail['warm_s']:.2f} s)" if "cold_s" in detail else ""
    target = Target("jit", JIT_COMPILE_TARGET_S, True)
    return [
        "",
        "numba compile from a cold cache (first fused sim1b run, fresh NUMBA_CACHE_DIR, in a subprocess):",
        f"  {'jit_compile_s':<24s}{_num(value, 12, 2)} s{parts}   " + target.cell(value),
    ]


def _percent(x: float) -> str:
    return f"{100 * x:g} %"


def _fused_vs_modular_lines(result: dict) -> list[str]:
    if "fused_vs_modular" not in result:
        return []
    fvr = result["fused_vs_modular"]
    if fvr is None:
        return ["", "fused vs modular at reference accuracy: skipped (no reference runs)"]
    tol = fvr["tolerance"]
    tolerance = f"{_percent(tol['proposed'])} proposed, {_percent(tol['wp'])} WP"
    lines = [
        "",
        "fused vs modular at reference accuracy: worst relative difference of the run metrics "
        f"(tolerance {tolerance})",
    ]
    for key, e in fvr["runs"].items():
        lines.append(
            f"  {key:<24s}{_num(100 * e['worst_rel_diff'], 10, 4)} %  ({e['worst_metric']}: "
            f"{e['fused']:.6g} vs {e['modular']:.6g})  "
            + ("agree" if e["agree"] else "DISAGREE")
            + (f"  terminated: {e['terminated_early']}" if "terminated_early" in e else "")
        )
    agree = [k for k, e in fvr["runs"].items() if e["agree"]]
    disagree = [k for k in fvr["runs"] if k not in agree]
    lines.append(
        f"  all within {tolerance}: {verdict(fvr['agree'])} (pass: {', '.join(agree) or 'none'}; "
        f"fail: {', '.join(disagree) or 'none'})"
    )
    return lines


def _stage_lines(result: dict) -> list[str]:
    stages = result.get("profile", {}).get("stages_us", {})
    if not stages:
        return []
    lines = ["", "profile (diagram): median cost of each stage of one update [µs]"]
    names = list(dict.fromkeys(n for st in stages.values() for n in st))
    lines.append("  stage                    " + "".join(f"{k:>13s}" for k in stages))
    for name in names:
        cells = "".join(f"{stages[k][name]:13.1f}" if name in stages[k] else f"{'':>13s}" for k in stages)
        lines.append(f"  {name:<24s} {cells}")
    return lines


def _missed_update_lines(result: dict) -> list[str]:
    """What dominates an update over its target: cProfile (fused), the stages (modular configuration)."""
    profile = result.get("profile", {})
    stages, top = profile.get("stages_us", {}), profile.get("cprofile_top", {})
    d_updates = result.get("modular", {}).get("update_us", {})
    lines = []
    for key, stats in result["update_us"].items():
        target = UPDATE_TARGET_US[key]
        rows = top.get("fused", {}).get(key)
        if stats["median"] > target and rows:
            lines.append(
                f"  fused {LABELS[key]} misses its target; dominated by (cProfile, own time): "
                + ", ".join(f"{r['function']} {r['own_us_per_update']:.1f} µs" for r in rows[:3])
            )
        d = d_updates.get(key)
        if d is not None and d["median"] > target and key in stages:
            st = stages[key]
            order = sorted(st, key=st.get, reverse=True)  # type: ignore[arg-type]
            lines.append(
                f"  modular {LABELS[key]} is over the target; dominated by: "
                + ", ".join(f"{n} {st[n]:.1f} µs" for n in order[:3])
            )
    return lines


def _run_profile_lines(result: dict) -> list[str]:
    runs = result.get("profile", {}).get("runs", {})
    if not any(runs.values()):
        return []
    lines = ["", "profile: where a whole run's wall time goes [s] (fast simulator settings)"]
    lines.append(f"  {'':<24s}{'wall':>10s}{'plant':>10s}{'updates':>10s}{'other':>10s} (loggers, events)")
    columns = ("wall_s", "plant_integration_s", "controller_updates_s", "other_s")
    for c in CONFIGURATIONS:
        for key, r in runs.get(c, {}).items():
            lines.append(f"  {c + ' ' + key:<24s}" + "".join(_num(r[k], 10, 3) for k in columns))
    for key, target in RTF_TARGET.items():
        rtf = result["realtime_factor"].get(key)
        r = runs.get("fused", {}).get(key)
        if rtf is not None and rtf < target and r and r["controller_updates_s"] is not None:
            parts = {
                "plant integration": r["plant_integration_s"],
                "controller updates": r["controller_updates_s"],
                "loggers/events": r["other_s"],
            }
            worst = max(parts, key=parts.get)  # type: ignore[arg-type]
            lines.append(
                f"  fused {key} misses ≥ {target:.0f}×; dominated by {worst} "
                f"({parts[worst] / r['wall_s']:.0%} of the wall time)"
            )
    return lines


def _cprofile_lines(result: dict) -> list[str]:
    top = result.get("profile", {}).get("cprofile_top", {})
    lines = []
    for c in CONFIGURATIONS:
        for key, rows in top.get(c, {}).items():
            lines += ["", f"cProfile, {c} {LABELS[key]}: top functions by own time [µs per update]"]
            for row in rows[:8]:
                lines.append(
                    f"  {row['own_us_per_update']:7.2f} own {row['cumulative_us_per_update']:8.2f} cum "
                    f"{row['calls_per_update']:5.1f}×  {row['function']}"
                )
    return lines


def _integrator_lines(result: dict) -> list[str]:
    """The integrator table: real-time factor [×] and worst relative metric difference against the
    reference runs, per setting and run; the chosen setting."""
    table = result.get("integrators")
    if not table:
        return []
    settings = table["settings"]
    runs = list(next(iter(settings.values()))["runs"])
    tol = table["tolerance"]
    lines = [
        "",
        "integrators (fused configuration): real-time factor [×] / worst relative metric difference vs the "
        f"reference runs (within {tol['proposed']:.1%} proposed, {tol['wp']:.0%} WP: *)",
        f"  {'':<12s}" + "".join(f"{k:>22s}" for k in runs) + f"{'wall [s]':>10s}",
    ]
    for name, entry in settings.items():
        cells = []
        for k in runs:
            r = entry["runs"][k]
            mark = "*" if r["within"] else " "
            cells.append(f"{r['realtime_factor']:9.2f} / {r['worst_rel_diff']:8.2e}{mark}")
        lines.append(f"  {name:<12s}" + "".join(f"{c:>22s}" for c in cells) + _num(entry["wall_s"], 10, 2))
    lines.append(
        f"  fastest within the tolerances: {table.get('fastest', table['chosen'])}; "
        f"chosen: {table['chosen']} "
        "(error control unless a fixed step is more than 10 % faster)"
    )
    return lines


def _hil_lines(result: dict) -> list[str]:
    """The loop timing of the real-time HIL run over memq (rrc_drake.hardware)."""
    h = result.get("hil_memq")
    if not h:
        return []
    return [
        "",
        f"hil over memq, real time ({h['sim_time_s']:g} s, {h['status']}): controller update p50 / p99 / max "
        f"{h['update_us_p50']:.0f} / {h['update_us_p99']:.0f} / {h['update_us_max']:.0f} µs; "
        f"{h['late_cycles']} of {h['cycles']} cycles late (> 1.5 periods apart); status age p50 / p99 / max "
        f"{h['status_age_ms_p50']:.2f} / {h['status_age_ms_p99']:.2f} / {h['status_age_ms_max']:.2f} ms",
    ]


def _target_lines(result: dict) -> list[str]:
    rows = targets(result)
    met = sum(t.met(v) is True for t, v in rows)
    lines = ["", f"targets (docs/performance.md; fused configuration): {met} of {len(rows)} met"]
    for target, value in rows:
        lines.append(f"  {target.label:<40s}{_num(value, 10, 2)}   " + target.cell(value))
    return lines


#: The sections of the table, in order.
SECTIONS = (
    _configuration_lines,
    _update_lines,
    _realtime_lines,
    _scaling_lines,
    _jit_lines,
    _fused_vs_modular_lines,
    _hil_lines,
    _integrator_lines,
    _stage_lines,
    _missed_update_lines,
    _run_profile_lines,
    _cprofile_lines,
    _target_lines,
)


def format_table(result: dict) -> str:
    """The printed report: both configurations' updates, real-time factors and scaling, with the targets and
    verdicts of the fused configuration; the cold compile time; fused vs modular at reference accuracy; the
    profile, and
    what dominates where a target is not met; a summary of the targets."""
    return "\n".join(line for section in SECTIONS for line in section(result))
