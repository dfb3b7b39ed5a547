"""The sweep's tables and figures, from its rows: results.csv, summary.md, figures/<variable>.png.

A *variable* is an override key with at least two distinct scalar values among the runs (numbers, text, or
one-element lists such as ``plant.mass_scale: [1.3]``); a *series* is a controller (``scenario/controller``
when the runs span several scenarios). The main metrics are max |E_p|, max |E_f| and max ‖T‖ after the
settle time, and min w/w_max where the scenario has a manipulability objective; statistics use the complete
and diverged runs (a diverged run's metrics cover the time until the monitor stopped it).
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path
from statistics import median
from typing import Any

from rrc_drake.metrics import after_key
from rrc_drake.sweep.columns import MAIN_METRICS, metric, scalar
from rrc_drake.sweep.folder import SweepFolder
from rrc_drake.sweep.spec import SCENARIO_KEY, Run, Sweep
from rrc_drake.sweep.store import FINISHED

__all__ = ["MAIN_METRICS", "report_files", "write_reports"]


def _key_label(rows: list[dict], name: str, after: bool) -> str:
    if not after:
        return name
    times = {(r.get("metrics") or {}).get("settle_time_s") for r in rows} - {None}
    return after_key(name, times.pop()) if len(times) == 1 else f"{name}_after_T"


def _series(rows: list[dict]) -> dict[str, list[dict]]:
    several = len({r.get("scenario") for r in rows}) > 1
    out: dict[str, list[dict]] = {}
    for r in rows:
        out.setdefault(f"{r.get('scenario')}/{r['controller']}" if several else r["controller"], []).append(r)
    return out


def variables(rows: list[dict]) -> dict[str, list]:
    """Override key → its distinct scalar values (in first-seen order), for keys with at least two (not
    ``scenario``: the series name the scenario when there are several)."""
    out: dict[str, list] = {}
    skip: set[str] = set()
    for r in rows:
        for key, value in r["overrides"].items():
            v = scalar(value)
            if v is None:
                skip.add(key)
            elif v not in out.setdefault(key, []):
                out[key].append(v)
    skip.add(SCENARIO_KEY)  # the series name the scenario already
    return {k: v for k, v in out.items() if k not in skip and len(v) > 1}


def _sort_values(values: list) -> list:
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    return sorted(values) if numeric else values


def _cell(value: Any) -> Any:
    if value is None or isinstance(value, (int, float, str, bool)):
        return value
    return json.dumps(value)


def write_csv(rows: list[dict], path: Path) -> None:
    """One row per run: id, scenario, controller, seed, status, every override, every scalar metric, error,
    task_wall_time_s (the row's ``wall_time_s``; the metric ``wall_time_s`` is the simulation's alone)."""
    overrides = list(dict.fromkeys(k for r in rows for k in r["overrides"]))
    metrics = list(
        dict.fromkeys(
            k
            for r in rows
            for k, v in (r.get("metrics") or {}).items()
            if k != "status" and (v is None or isinstance(v, (int, float, str, bool)))
        )
    )
    header = ["id", "scenario", "controller", "seed", "status", *overrides, *metrics, "error"]
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow([*header, "task_wall_time_s"])
        for r in rows:
            m = r.get("metrics") or {}
            cells = [r["id"], r.get("scenario"), r["controller"], r.get("seed"), r["status"]]
            cells += [_cell(r["overrides"].get(k)) for k in overrides]
            cells += [_cell(m.get(k)) for k in metrics]
            writer.writerow([*cells, r.get("error"), r.get("wall_time_s")])


def _num(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.4g}"


def _present(rows: list[dict]) -> list[tuple[str, bool, str]]:
    return [m for m in MAIN_METRICS if any(metric(r, m[0], m[1]) is not None for r in rows)]


def _per_series_table(rows: list[dict]) -> list[str]:
    lines = ["| series | metric | min | median | max | runs |", "|---|---|---:|---:|---:|---:|"]
    for name, group in _series(rows).items():
        for key, after, _ in _present(rows):
            values = [v for v in (metric(r, key, after) for r in group) if v is not None]
            if values:
                label = _key_label(group, key, after)
                stats = f"{_num(min(values))} | {_num(median(values))} | {_num(max(values))}"
                lines.append(f"| {name} | {label} | {stats} | {len(values)} |")
    return lines


def _variable_table(rows: list[dict], key: str, values: list) -> list[str]:
    """Medians of the main metrics at each value of ``key``: a column per series and metric it has."""
    columns = [
        (s, m, a, f"{s} {_key_label(group, m, a)}")
        for s, group in _series(rows).items()
        for m, a, _ in _present(group)
    ]
    series = _series(rows)
    lines = [f"| {key} | " + " | ".join(c[3] for c in columns) + " |", "|---|" + "---:|" * len(columns)]
    for value in _sort_values(values):
        cells = []
        for s, m, a, _ in columns:
            at = [r for r in series[s] if key in r["overrides"] and scalar(r["overrides"][key]) == value]
            found = [v for v in (metric(r, m, a) for r in at) if v is not None]
            cells.append(_num(median(found)) if found else "—")
        lines.append(f"| {value} | " + " | ".join(cells) + " |")
    return lines


def _status_table(rows: list[dict]) -> list[str]:
    """Runs by status: one column per status, a row per series and the total."""
    statuses = [s for s in ("complete", "diverged", "failed") if any(r["status"] == s for r in rows)]
    statuses += sorted({r["status"] for r in rows} - set(statuses))
    lines = ["| series | " + " | ".join(statuses) + " | runs |", "|---|" + "---:|" * (len(statuses) + 1)]
    for name, group in [*_series(rows).items(), ("all", rows)]:
        cells = [str(sum(r["status"] == s for r in group)) for s in statuses]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {len(group)} |")
    return lines


def summary_markdown(sweep: Sweep, runs: list[Run], rows: list[dict]) -> str:
    """summary.md: the runs by status, per series the main metrics' range, per variable their medians."""
    finished = [r for r in rows if r["status"] in FINISHED]
    files = sorted({run.scenario_file.name for run in runs})
    lines = [
        f"# Sweep `{sweep.name}`",
        "",
        f"{len(runs)} runs of {', '.join(files)} ({sweep.path.name}); {len(rows)} recorded"
        + (f", {len(runs) - len(rows)} not run yet" if len(rows) < len(runs) else "")
        + ". Each run is `rrc-drake simulate`'s fused configuration (fused control system, RK3 at 1e-4) and"
        " its metrics are those of simulate's metrics.json, w/w_max included where the scenario has a"
        " manipulability objective (w_max is computed once per worker for each plant, objective, θ(0) and"
        " trajectory). Statistics: the complete and diverged runs.",
        "",
        *_status_table(rows),
        "",
        "## Per controller (min / median / max)",
        "",
        *_per_series_table(finished),
    ]
    for key, values in variables(finished).items():
        lines += ["", f"## Median by `{key}`", "", *_variable_table(finished, key, values)]
    failed = [r for r in rows if r["status"] == "failed"]
    if failed:
        lines += ["", "## Failed runs", ""]
        lines += [
            f"- `{r['id']}` {r['controller']} {json.dumps(r['overrides'])}: {r['error']}" for r in failed[:20]
        ]
        if len(failed) > 20:
            lines.append(f"- … and {len(failed) - 20} more (results.jsonl)")
    return "\n".join(lines) + "\n"


def _file_name(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", key).strip("_") or "variable"


def report_files(runs: list[Run]) -> list[str]:
    """Every file that :func:`write_reports` may write for ``runs`` (relative to the folder)."""
    keys = dict.fromkeys(k for r in runs for k in r.overrides if k != SCENARIO_KEY)
    return ["results.csv", "summary.md", *(f"figures/{_file_name(k)}.png" for k in keys)]


def write_reports(sweep: Sweep, runs: list[Run], rows_by_id: dict[str, dict], folder: SweepFolder) -> None:
    """results.csv, summary.md and figures/ for the sweep's runs that have rows (in the sweep's order), each
    written atomically; figures of earlier variables are deleted only if the sweep wrote them."""
    from rrc_drake.sweep.figures import variable_figure

    rows = [rows_by_id[r.id] for r in runs if r.id in rows_by_id]
    folder.write_with("results.csv", lambda path: write_csv(rows, path))
    folder.write_text("summary.md", summary_markdown(sweep, runs, rows))
    finished = [r for r in rows if r["status"] in FINISHED]
    wanted = {f"figures/{_file_name(key)}.png": (key, values) for key, values in variables(finished).items()}
    for old in folder.owned_files("figures/"):  # an earlier spec's variables
        if old not in wanted:
            folder.remove(old)
    for rel, (key, values) in wanted.items():
        folder.write_with(
            rel,
            lambda path, k=key, v=values: variable_figure(
                sweep.name, k, _sort_values(v), _series(finished), path
            ),
        )
