"""The sweep engine: grid expansion and stable ids, overrides at dotted paths, every
run checked before the first starts, the rows of results.jsonl, resuming, failed runs, and a row's metrics
equal to what ``rrc-drake simulate`` writes for the same scenario and controller. Runs are 0.05-0.1 s long,
on at most 2 workers."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from rrc_drake.scenario.loading import LoadScenario  # noqa: E402
from rrc_drake.scenario.schema import Scenario  # noqa: E402
from rrc_drake.sweep import expand, load_sweep, main  # noqa: E402
from rrc_drake.sweep import worker as sweep_worker  # noqa: E402
from rrc_drake.sweep.engine import run_sweep  # noqa: E402
from rrc_drake.sweep.spec import SEED_FIELD, SweepError, set_dotted  # noqa: E402
from rrc_drake.sweep.store import ROW_KEYS  # noqa: E402
from rrc_drake.sweep.validate import validate_runs  # noqa: E402

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SIM1B = EXAMPLES / "sim1b.yaml"


def _write(tmp_path: Path, text: str, name: str = "sweep.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _short_sweep(tmp_path: Path, grid: str = "plant.wall.stiffness: [5.0e3, 1.0e4]", extra: str = "") -> Path:
    return _write(
        tmp_path,
        f"name: short\nscenario: {SIM1B}\noverrides: {{duration: 0.05}}\ngrid:\n  {grid}\n{extra}",
    )


def _lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def client():
    """Two single-threaded worker processes, shared by the tests that run simulations."""
    with warnings.catch_warnings():  # "Port 8787 is already in use": another cluster runs on this machine
        warnings.simplefilter("ignore", UserWarning)
        cluster = distributed.LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None, silence_logs=40
        )
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


def test_grid_expands_in_order_with_stable_ids(tmp_path):
    path = _short_sweep(
        tmp_path,
        "plant.wall.stiffness: [5.0e3, 1.0e4]\n  duration: [0.05, 0.1]",
        "cases:\n  - {plant.payload.mass: 1.0}\n",
    )
    runs = expand(load_sweep(path))
    assert len(runs) == (2 * 2 + 1) * 2  # grid points and the case, × proposed, wp
    assert [
        (r.overrides.get("plant.wall.stiffness"), r.overrides["duration"], r.controller) for r in runs[:4]
    ] == [
        (5000.0, 0.05, "proposed"),
        (5000.0, 0.05, "wp"),
        (5000.0, 0.1, "proposed"),
        (5000.0, 0.1, "wp"),
    ]
    assert (
        runs[-1].overrides == {"duration": 0.05, "plant.payload.mass": 1.0} and runs[-1].source == "cases[0]"
    )
    ids = [r.id for r in runs]
    assert len(set(ids)) == len(ids) and all(len(i) == 16 and int(i, 16) >= 0 for i in ids)
    assert [r.id for r in expand(load_sweep(path))] == ids  # stable
    # The id follows the scenario's content, not its comments or layout.
    commented = tmp_path / "sim1b.yaml"
    commented.write_text("# a comment\n" + SIM1B.read_text())
    moved = _write(tmp_path, path.read_text().replace(str(SIM1B), str(commented)), "moved.yaml")
    assert [r.id for r in expand(load_sweep(moved))] == ids
    commented.write_text(SIM1B.read_text().replace("P_d: [10.0]", "P_d: [12.0]"))
    assert not set(r.id for r in expand(load_sweep(moved))) & set(ids)


def test_overrides_set_nested_fields_and_list_entries(tmp_path):
    doc = {"plant": {"wall": {"stiffness": 1.0}}, "controllers": {"wp": {"map": "weighted_pseudoinverse"}}}
    set_dotted(doc, "plant.wall.stiffness", 2.0)
    set_dotted(doc, "controllers.wp.force.K_pf.k1", 0.5)  # mappings created on the way
    set_dotted(doc, "plant.gravity.1", 0.0, Scenario)  # a missing list starts as the schema's default
    assert doc["plant"] == {"wall": {"stiffness": 2.0}, "gravity": [0.0, 0.0, 0.0]}
    assert doc["controllers"]["wp"] == {"map": "weighted_pseudoinverse", "force": {"K_pf": {"k1": 0.5}}}
    for bad in ("plant.gravity.3", "plant.wall.stiffness.x", "plant..wall"):
        with pytest.raises(SweepError, match="plant"):
            set_dotted(doc, bad, 1.0)
    path = _write(
        tmp_path,
        f"name: nested\nscenario: {SIM1B}\noverrides: {{duration: 0.05, plant.gravity.1: 0.0}}\n"
        "grid:\n  controllers.wp.force.K_pf.k1: [0.25]\n",
    )
    (run,) = [r for r in expand(load_sweep(path)) if r.controller == "wp"]
    scenario = LoadScenario(data=run.yaml)
    assert scenario.duration == 0.05 and scenario.plant.gravity == [0.0, 0.0, 0.0]
    assert scenario.controllers["wp"].force.K_pf.k1 == 0.25
    assert scenario.controllers["proposed"].force.K_pf.k1 != 0.25


def test_a_bad_override_exits_2_naming_it_before_any_run(tmp_path, capsys):
    out = tmp_path / "out"
    path = _short_sweep(tmp_path, "plant.wall.stifness: [5.0e3, 1.0e4]")
    assert main([str(path), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        "rrc-drake: error: sweep grid 'plant.wall.stifness' = 5000.0: "
    )
    assert "unknown key" in err[0] and not out.exists()
    # A value out of range (each value is checked), and a controller the scenario does not have.
    path = _short_sweep(tmp_path, "plant.wall.stiffness: [1.0e4, -1.0]")
    assert main([str(path), "--out", str(out), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sweep grid 'plant.wall.stiffness' = -1.0: " in err[0] and "positive" in err[0]
    path = _short_sweep(tmp_path, extra="controllers: [proposed, nope]\n")
    assert main([str(path), "--out", str(out), "--dry-run"]) == 2
    assert "'nope' is not a controller of sim1b.yaml" in capsys.readouterr().err
    assert not out.exists()


def test_seeds_set_the_sensor_seed_or_fail_naming_it(tmp_path):
    sweep = load_sweep(_short_sweep(tmp_path, extra="seeds: [1, 2]\ncontrollers: [proposed]\n"))
    runs = expand(sweep)
    assert [r.seed for r in runs] == [1, 2, 1, 2]
    if "sensors" in {f.name for f in dataclasses.fields(Scenario)}:
        validate_runs(sweep, runs)
        assert [LoadScenario(data=r.yaml).sensors.seed for r in runs] == [1, 2, 1, 2]
    else:  # before the scenario has sensors, a sweep with seeds is bad input naming the field
        with pytest.raises(SweepError, match=f"sweep seeds '{SEED_FIELD}' = 1: "):
            validate_runs(sweep, runs)


def test_rows_reports_and_resume(tmp_path, client):
    out = tmp_path / "out"
    sweep = load_sweep(_short_sweep(tmp_path))
    first = run_sweep(sweep, out, client=client, progress=False)
    assert (first.total, first.ran, first.skipped, first.counts) == (4, 4, 0, {"complete": 4})
    rows = _lines(out)
    assert len(rows) == 4 and {r["id"] for r in rows} == {r.id for r in expand(sweep)}
    for row in rows:
        assert tuple(row) == ROW_KEYS and row["status"] == "complete" and row["error"] is None
        assert row["metrics"]["sim_time_s"] == pytest.approx(0.05) and row["wall_time_s"] > 0
        assert {"max_abs_Ep", "max_abs_Ef_after_0.1s", "max_torque_norm_after_0.1s"} <= set(row["metrics"])
    csv = (out / "results.csv").read_text().splitlines()
    assert len(csv) == 5 and csv[0].startswith(
        "id,scenario,controller,seed,status,duration,plant.wall.stiffness,"
    )
    assert "| all | 4 | 4 |" in (out / "summary.md").read_text()
    assert (out / "figures" / "plant.wall.stiffness.png").read_bytes()[:4] == b"\x89PNG"
    again = run_sweep(sweep, out, client=client, progress=False)  # nothing left to run
    assert (again.ran, again.skipped) == (0, 4) and _lines(out) == rows
    # An interrupted write: the last row lost, half a line left. The rerun runs that one run only.
    text = (out / "results.jsonl").read_text().splitlines(keepends=True)
    (out / "results.jsonl").write_text("".join(text[:3]) + text[3][:40])
    resumed = run_sweep(sweep, out, client=client, progress=False)
    assert (resumed.ran, resumed.skipped) == (1, 3)
    assert sorted(r["id"] for r in _lines(out)) == sorted(r["id"] for r in rows)


def test_a_failed_run_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    real = sweep_worker.simulate_metrics

    def fails_for_wp(text: str, controller: str) -> dict:
        if controller == "wp":
            raise RuntimeError("boom\nsecond line")
        return real(text, controller)

    monkeypatch.setattr(sweep_worker, "simulate_metrics", fails_for_wp)
    out = tmp_path / "out"
    sweep = load_sweep(_short_sweep(tmp_path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        cluster = distributed.LocalCluster(
            n_workers=1, processes=False, threads_per_worker=1, dashboard_address=None
        )
    with cluster, distributed.Client(cluster) as client:
        outcome = run_sweep(sweep, out, client=client, progress=False)
        assert outcome.counts == {"complete": 2, "failed": 2}
        rows = _lines(out)
        failed = [r for r in rows if r["status"] == "failed"]
        assert {r["controller"] for r in failed} == {"wp"}
        assert all(r["error"] == "RuntimeError: boom" and r["metrics"] is None for r in failed)
        assert "## Failed runs" in (out / "summary.md").read_text()
        monkeypatch.setattr(sweep_worker, "simulate_metrics", real)  # the rerun retries the failed runs
        retried = run_sweep(sweep, out, client=client, progress=False)
    assert (retried.ran, retried.counts) == (2, {"complete": 4})
    assert len(_lines(out)) == 4 and len({r["id"] for r in _lines(out)}) == 4


def test_a_row_has_simulates_metrics(tmp_path, client):
    from rrc_drake.cli import main as cli_main

    scenario = tmp_path / "short_sim2.yaml"
    text = (EXAMPLES / "sim2.yaml").read_text().replace("name: sim2", "name: short_sim2")
    scenario.write_text(
        "\n".join("duration: 0.1" if ln.startswith("duration:") else ln for ln in text.splitlines())
    )
    assert cli_main(["simulate", str(scenario), "--out", str(tmp_path / "simulate")]) == 0
    expected = json.loads((tmp_path / "simulate" / "metrics.json").read_text())["short_sim2"]
    out = tmp_path / "out"
    run_sweep(
        load_sweep(_write(tmp_path, f"name: same\nscenario: {scenario}\n")),
        out,
        client=client,
        progress=False,
    )
    rows = {r["controller"]: r for r in _lines(out)}
    assert set(rows) == set(expected) == {"proposed", "wp"}
    for name, metrics in expected.items():
        got = dict(rows[name]["metrics"])
        assert "min_w_over_wmax" in got and got.pop("wall_time_s") > 0
        metrics.pop("wall_time_s")
        # simulate's pre-run stability check (rrc_drake.checks.stability) is not run for sweep rows
        metrics = {k: v for k, v in metrics.items() if not k.startswith("stability_")}
        assert got == metrics, name


def test_dry_run_and_module_entry_point(tmp_path, capsys):
    path = _short_sweep(tmp_path, "plant.wall.stiffness: [5.0e3, 1.0e4, 2.0e4]")
    assert main([str(path), "--out", str(tmp_path / "out"), "--dry-run"]) == 0
    assert "short: 6 runs" in capsys.readouterr().out and not (tmp_path / "out").exists()
    done = subprocess.run([sys.executable, "-m", "rrc_drake.sweep", "--help"], capture_output=True, text=True)
    assert done.returncode == 0 and "--scheduler" in done.stdout
    for study in ("robustness", "maps", "rho"):
        assert load_sweep(EXAMPLES / "sweeps" / f"{study}.yaml").name == study
