"""Streamed logs (rrc_drake.simulation.logs): with simulator.log_decimation d every signal keeps the rows of
samples 0, d, 2d, … exactly as the full log has them, the metrics are those of every sample, and draining
the loggers in chunks does not change the run."""

import dataclasses

import numpy as np
import pytest

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.metrics import compute_metrics
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import FAST_SIMULATOR
from rrc_drake.simulation import logs
from rrc_drake.simulation.simulate import simulate_closed_loop

SIGNALS = ("t", "theta", "thetadot", "T", "F", "y", "P", "E_p", "E_f", "adaptive_state")


def _scenario(name: str, fused: bool, decimation: int, duration: float):
    scenario = LoadScenario(filename=EXAMPLES_DIR / f"{name}.yaml")
    scenario.duration = duration
    settings = FAST_SIMULATOR if fused else scenario.simulator
    scenario.simulator = dataclasses.replace(settings, log_period=1e-3, log_decimation=decimation)
    return scenario


def _run(name: str, controller: str, fused: bool, decimation: int, duration: float = 0.25):
    scenario = _scenario(name, fused, decimation, duration)
    return scenario, simulate_closed_loop(MakeClosedLoop(scenario, controller, fused=fused), scenario)


@pytest.mark.parametrize("fused", [False, True])
@pytest.mark.parametrize(
    "name, controller, duration",
    [("sim1b", "proposed", 0.25), ("sim2", "proposed", 0.25), ("panda_table", "proposed", 0.6)],
)
def test_decimation_thins_the_logs_and_keeps_the_full_rate_metrics(name, controller, fused, duration):
    scenario, full = _run(name, controller, fused, 1, duration)
    _, thin = _run(name, controller, fused, 10, duration)
    for key in SIGNALS + (("psi", "constraint_state") if name == "sim2" else ()):
        np.testing.assert_array_equal(thin.signals[key], full.signals[key][::10], err_msg=key)
    limits = MakeClosedLoop(scenario, controller, fused=fused).arm.effort_limits
    a = compute_metrics(full, settle_time=scenario.settle_time, effort_limits=limits)
    b = compute_metrics(thin, settle_time=scenario.settle_time, effort_limits=limits)
    assert a.keys() == b.keys()
    for key, value in a.items():
        if key == "wall_time_s":
            continue
        if isinstance(value, float):
            assert b[key] == pytest.approx(value, rel=1e-12), key  # RMS: sums in another order
        else:
            assert b[key] == value, key
    with pytest.raises(ValueError, match="log_decimation"):
        compute_metrics(thin, settle_time=0.2)  # another window needs the samples the run did not keep


def test_streamed_metrics_equal_the_metrics_of_the_whole_log():
    """The metrics accumulated while a run streams equal those recomputed from its (full) logs."""
    _, run = _run("sim1b", "wp", True, 1, 0.3)
    streamed = compute_metrics(run, settle_time=0.1)
    run.full_rate = None  # recompute from run.signals
    again = compute_metrics(run, settle_time=0.1)
    for key, value in streamed.items():
        assert again[key] == (pytest.approx(value, rel=1e-12) if isinstance(value, float) else value), key


def test_chunks_do_not_change_the_run(monkeypatch):
    """Draining the loggers every 37 samples gives the same logs, bit for bit, as every 2000."""
    _, whole = _run("sim1b", "wp", True, 1, duration=0.2)
    monkeypatch.setattr("rrc_drake.simulation.simulate.CHUNK_SAMPLES", 37)
    assert logs.CHUNK_SAMPLES == 2_000
    _, chunked = _run("sim1b", "wp", True, 1, duration=0.2)
    for key in SIGNALS:
        np.testing.assert_array_equal(chunked.signals[key], whole.signals[key], err_msg=key)


def test_logs_on_disk_equal_the_logs_in_memory(tmp_path, monkeypatch):
    """Streamed to .npy files (one per signal, appended chunk by chunk) the logs are the in-memory ones, bit
    for bit; the RunResult returns them memory-mapped, and the files are valid .npy of every row."""
    monkeypatch.setattr("rrc_drake.simulation.simulate.CHUNK_SAMPLES", 37)  # many appends
    scenario = _scenario("sim2", True, 1, 0.2)
    memory = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=True), scenario, in_memory=True)
    disk = simulate_closed_loop(
        MakeClosedLoop(scenario, "proposed", fused=True), scenario, log_folder=tmp_path
    )
    assert memory.log_folder is None and disk.log_folder == tmp_path
    assert memory.signals.keys() == disk.signals.keys()
    for key, value in memory.signals.items():
        assert isinstance(disk.signals[key], np.memmap) or disk.signals[key].size == 0, key
        np.testing.assert_array_equal(disk.signals[key], value, err_msg=key)
        np.testing.assert_array_equal(np.load(tmp_path / f"{key}.npy"), value, err_msg=key)
    a = compute_metrics(memory, settle_time=0.1)
    b = compute_metrics(disk, settle_time=0.1)
    assert {k: v for k, v in a.items() if k != "wall_time_s"} == {
        k: v for k, v in b.items() if k != "wall_time_s"
    }


def test_a_long_run_goes_to_a_temporary_folder_that_goes_with_it(monkeypatch):
    """Without a folder, a run longer than IN_MEMORY_ROWS streams to a temporary folder (deleted with the
    RunResult); a short one stays in memory."""
    scenario = _scenario("sim1b", True, 1, 0.05)
    short = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=True), scenario)
    assert short.log_folder is None
    monkeypatch.setattr("rrc_drake.simulation.simulate.IN_MEMORY_ROWS", 10)
    long = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=True), scenario)
    folder = long.log_folder
    assert folder is not None and (folder / "theta.npy").exists()
    np.testing.assert_array_equal(long.signals["theta"], short.signals["theta"])
    del long
    import gc

    gc.collect()
    assert not folder.exists()


def test_the_view_of_a_long_run_on_disk_is_its_thinned_rows(tmp_path, monkeypatch):
    """RunResult.view keeps one stored row in ⌈rows / VIEW_ROWS⌉ (kept in memory as the run streamed), with
    the metrics of every sample; with log_decimation d the stride applies to the stored rows."""
    monkeypatch.setattr(logs, "VIEW_ROWS", 40)
    monkeypatch.setattr(logs, "IN_MEMORY_ROWS", 10)  # the rows a run keeps whole in its view
    scenario = _scenario("sim1b", True, 2, 0.3)  # 301 samples, 151 stored rows: stride 4
    loop = MakeClosedLoop(scenario, "wp", fused=True)
    run = simulate_closed_loop(loop, scenario, log_folder=tmp_path)
    assert len(run.t) == 151 and run.view_stride == 4
    view = run.view()
    assert view.decimated and view.log_folder is None
    for key, value in run.signals.items():
        assert not isinstance(view.signals[key], np.memmap), key
        np.testing.assert_array_equal(view.signals[key], value[::4], err_msg=key)
    assert compute_metrics(view, settle_time=0.1, effort_limits=loop.arm.effort_limits) == compute_metrics(
        run, settle_time=0.1, effort_limits=loop.arm.effort_limits
    )
    in_memory = _run("sim1b", "wp", True, 1, 0.05)[1]  # 51 rows: stride 2, sliced from the arrays
    assert in_memory.view_stride == 2
    np.testing.assert_array_equal(in_memory.view().signals["T"], in_memory.signals["T"][::2])
    monkeypatch.setattr(logs, "VIEW_ROWS", 20_000)
    assert _run("sim1b", "wp", True, 1, 0.05)[1].view_stride == 1


def test_thinned_rows_are_joined_as_they_stream():
    """A long run's view gets a few rows per chunk: Thinned joins its pieces every JOIN_PARTS chunks (an hour
    held 45 000 small arrays), and the rows are those of thinning the whole signal at once."""
    rng = np.random.default_rng(1)
    chunks = [rng.standard_normal((int(rng.integers(1, 9)), 3)) for _ in range(3 * logs.JOIN_PARTS + 5)]
    thinned = logs.Thinned(7)
    for chunk in chunks:
        thinned.add({"t": chunk[:, 0], "x": chunk})
    assert all(len(parts) < logs.JOIN_PARTS for parts in thinned._parts.values())
    whole = np.concatenate(chunks)
    np.testing.assert_array_equal(thinned.signals()["x"], whole[::7])
    np.testing.assert_array_equal(thinned.signals()["t"], whole[::7, 0])


def test_npz_written_block_by_block_is_numpys_npz(tmp_path):
    """write_npz copies a memory-mapped signal from its file and writes in-memory arrays as numpy does; the
    archive loads with numpy.load to the same arrays (also slices of a map: not copied as files)."""
    scenario = _scenario("sim1b", True, 1, 0.05)
    run = simulate_closed_loop(
        MakeClosedLoop(scenario, "proposed", fused=True), scenario, log_folder=tmp_path / "s"
    )
    extra = {
        "w": np.linspace(0.0, 1.0, len(run.t)),
        "T_tail": run.signals["T"][3:],
        "T_every_2": run.signals["T"][::2],
    }
    logs.write_npz(tmp_path / "run.npz", {**run.signals, **extra})
    with np.load(tmp_path / "run.npz") as archive:
        assert set(archive.files) == set(run.signals) | set(extra)
        for key, value in {**run.signals, **extra}.items():
            np.testing.assert_array_equal(archive[key], value, err_msg=key)
    theta = run.signals["theta"]
    np.testing.assert_array_equal(logs.read_rows(theta, 7, 19), theta[7:19])
    blocks = list(logs.iter_rows(theta, 10))
    assert [start for start, _ in blocks] == list(range(0, len(theta), 10))
    np.testing.assert_array_equal(np.concatenate([b for _, b in blocks]), theta)
