"""Sweeps that lose nothing: every unclean case found by trying the sweep as a new user
would is a regression test here. Bad input (limits, messages, the command line, --out) exits 2 with one
line before any cluster starts; an --out that is not the sweep's own, of another spec or in use is refused;
results.jsonl survives SIGKILL, torn and edited lines; a killed worker's run is retried once, then failed;
SIGTERM is Ctrl-C; a scheduler that is refused or silent fails with exit 1. Runs are 0.05 s of sim1b;
waits poll with generous bounds (no timing is asserted)."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from distributed.diagnostics.plugin import WorkerPlugin  # noqa: E402

from rrc_drake.sweep import engine, load_sweep, main  # noqa: E402
from rrc_drake.sweep.folder import MANIFEST, SweepFolder, spec_sha256  # noqa: E402
from rrc_drake.sweep.spec import SweepError, expand  # noqa: E402
from rrc_drake.sweep.store import REJECTED  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SIM1B = REPO / "examples" / "sim1b.yaml"


def _sweep(tmp_path: Path, body: str = "", name: str = "sweep.yaml", values: str = "[5.0e3, 1.0e4]") -> Path:
    path = tmp_path / name
    path.write_text(
        f"name: faults\nscenario: {SIM1B}\noverrides: {{duration: 0.05}}\n"
        f"grid:\n  plant.wall.stiffness: {values}\n{body}"
    )
    return path


def _rows(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]


def _one_error(capsys, start: str = "rrc-drake: error: ") -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(start), err
    return err[0]


@pytest.fixture(scope="module")
def client():
    """Two worker processes of the sweep's own LocalCluster settings (engine.open_client)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        with engine.open_client(workers=2) as c:
            yield c


@pytest.fixture
def no_cluster(monkeypatch):
    """Fails the test if a cluster is started or joined."""

    def refuse(*args, **kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(engine, "open_client", refuse)


@pytest.fixture
def shared_cluster(monkeypatch, client):
    """``main`` runs on the module's cluster instead of starting its own."""
    monkeypatch.setattr(engine, "open_client", lambda *a, **k: contextlib.nullcontext(client))


# --------------------------------------------------------------------------------------------------------
# Bad input: exit 2, one line naming the field, before anything runs (the hangs and misleading messages)
# --------------------------------------------------------------------------------------------------------

_BOMB = "\n".join(
    ["  a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    + [f"  a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 9)]
)

BAD_SWEEPS = {
    "10^7 runs": (
        "grid:\n" + "".join(f"  k{i}: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n" for i in range(7)),
        "max_runs",
    ),
    "alias bomb": (f"overrides:\n{_BOMB}\n", "aliases"),
    "600 000 values": ("grid:\n  duration: [" + ", ".join(["0.1"] * 600_000) + "]\n", "at most 256 kB"),
    "seeds: [1.5]": ("seeds: [1.5]\n", "seeds[0] must be an integer, got 1.5"),
    "grid key 1": ("grid:\n  1: [1.0, 2.0]\n", "grid: the name '1' must be a string"),
    "controllers string": ("controllers: proposed\n", "controllers must be a list of strings"),
    "max_runs 0": ("max_runs: 0\n", "sweep max_runs: must be in [1, 1,000,000], got 0"),
}


@pytest.mark.parametrize("case", list(BAD_SWEEPS))
def test_bad_sweep_files_exit_2_naming_the_fault(tmp_path, capsys, no_cluster, case):
    body, expected = BAD_SWEEPS[case]
    path = tmp_path / "bad.yaml"
    path.write_text(f"name: bad\nscenario: {SIM1B}\n{body}")
    out = tmp_path / "out"
    assert main([str(path), "--out", str(out)]) == 2
    assert expected in _one_error(capsys)
    assert not out.exists()


def test_bad_command_line_exits_2_before_a_cluster(tmp_path, capsys, no_cluster):
    sweep, out = str(_sweep(tmp_path)), str(tmp_path / "out")
    file = tmp_path / "file.txt"
    file.write_text("not a folder\n")
    cases = [
        (["--out", ""], "the folder name is empty"),
        (["--out", str(file)], "is a file, not a folder"),
        (["--out", str(file / "sub")], "which is a file, not a folder"),
        (["--out", out, "--scheduler", ""], "--scheduler '': empty"),
        (["--out", out, "--scheduler", "not a url"], "not a scheduler address"),
        (["--out", out, "--scheduler", "foo://host:8786"], "unknown scheme 'foo'"),
        (["--out", out, "--scheduler", "tcp://host:99999"], "port 99999"),
        (["--out", out, "--workers", "0"], "--workers 0: must be 1 to"),
        (["--out", out, "--workers", "1000"], "--workers 1000: must be 1 to"),
    ]
    for args, expected in cases:
        assert main([sweep, *args]) == 2, args
        assert expected in _one_error(capsys), args
    assert not Path(out).exists()


def test_unwritable_out_exits_2_before_a_cluster(tmp_path, capsys, no_cluster):
    sweep = str(_sweep(tmp_path))
    places = [Path("/proc/rrc-drake-sweep-test/out")]  # cannot be created, even by root
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        places.append(locked / "out")
    for out in places:
        assert main([sweep, "--out", str(out)]) == 2
        assert f"--out {str(out)!r}: " in _one_error(capsys)


# --------------------------------------------------------------------------------------------------------
# The folder: never another's files, never another spec, one writer
# --------------------------------------------------------------------------------------------------------


def test_an_out_with_other_files_is_refused_and_never_touched(tmp_path, capsys, client):
    out = tmp_path / "out"
    (out / "figures").mkdir(parents=True)
    theirs = {"figures/fig2a.png": b"\x89PNG reproduce's figure", "metrics.json": b"{}"}
    for rel, data in theirs.items():
        (out / rel).write_bytes(data)
    sweep = load_sweep(_sweep(tmp_path))
    assert main([str(sweep.path), "--out", str(out), "--dry-run"]) == 2
    assert "holds files that no sweep wrote there ('figures/fig2a.png', 'metrics.json')" in _one_error(capsys)
    with pytest.raises(SweepError, match="no sweep wrote"):
        engine.run_sweep(sweep, out, client=client, progress=False)
    # --force writes beside them; they stay as they were, and the sweep's figure is listed as its own.
    outcome = engine.run_sweep(sweep, out, client=client, progress=False, force=True)
    assert outcome.counts == {"complete": 4}
    assert {rel: (out / rel).read_bytes() for rel in theirs} == theirs
    manifest = json.loads((out / MANIFEST).read_text())
    assert (
        "figures/plant.wall.stiffness.png" in manifest["written"]
        and "metrics.json" not in manifest["written"]
    )
    # A file at a path the sweep must write, which it did not write, is refused even with --force.
    other = tmp_path / "other"
    (other / "figures").mkdir(parents=True)
    (other / "figures" / "plant.wall.stiffness.png").write_bytes(b"mine")
    with pytest.raises(SweepError, match="not even with --force"):
        engine.run_sweep(sweep, other, client=client, progress=False, force=True)
    assert (other / "figures" / "plant.wall.stiffness.png").read_bytes() == b"mine"


def test_another_spec_is_refused_then_forced_without_mixing(tmp_path, capsys, client):
    out = tmp_path / "out"
    first = load_sweep(_sweep(tmp_path))
    engine.run_sweep(first, out, client=client, progress=False)
    assert json.loads((out / MANIFEST).read_text())["spec_sha256"] == spec_sha256(first, expand(first))
    changed = load_sweep(_sweep(tmp_path, name="changed.yaml", values="[1.0e4, 2.0e4]"))
    study = tmp_path / "study.yaml"
    study.write_text(f"name: another_study\nscenario: {SIM1B}\noverrides: {{duration: 0.05}}\n")
    for other in (changed, load_sweep(study)):
        assert main([str(other.path), "--out", str(out), "--dry-run"]) == 2
        assert "holds the results of another spec" in _one_error(capsys)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    with pytest.raises(SweepError, match="another spec"):
        engine.run_sweep(changed, out, client=client, progress=False)
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    # --force: the runs in common are kept, the first spec's other rows set aside; one row per run id.
    outcome = engine.run_sweep(changed, out, client=client, progress=False, force=True)
    assert (outcome.total, outcome.ran, outcome.skipped) == (4, 2, 2)
    rows, ids = _rows(out), {r.id for r in expand(changed)}
    assert len(rows) == 4 and {r["id"] for r in rows} == ids
    (aside,) = out.glob("results.*.jsonl")
    assert {r["id"] for r in map(json.loads, aside.read_text().splitlines())} == (
        {r.id for r in expand(first)} - ids
    )


def test_two_sweeps_into_one_out_are_refused(tmp_path, capsys, no_cluster):
    out = tmp_path / "out"
    path = _sweep(tmp_path)
    with SweepFolder(out):  # another sweep holds the lock
        assert main([str(path), "--out", str(out)]) == 2
        assert f"another sweep (pid {os.getpid()}) is writing there" in _one_error(capsys)


# --------------------------------------------------------------------------------------------------------
# results.jsonl: SIGKILL, torn and hand-edited lines
# --------------------------------------------------------------------------------------------------------


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "rrc_drake.sweep", *args, "--no-progress"],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: the cluster goes with it
    )


def _wait_for_rows(proc: subprocess.Popen, out: Path, rows: int = 1, timeout_s: float = 240.0) -> None:
    """Polls until results.jsonl holds ``rows`` complete lines (the sweep is running)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        path = out / "results.jsonl"
        if path.exists() and path.read_bytes().count(b"\n") >= rows:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise AssertionError("the sweep wrote no row")


def test_sigkill_then_resume_every_run_once(tmp_path, client):
    out = tmp_path / "out"
    path = _sweep(tmp_path, values="[" + ", ".join(f"{k}.0e3" for k in range(4, 10)) + "]")
    proc = _start([str(path), "--out", str(out), "--workers", "1"])
    try:
        _wait_for_rows(proc, out)
        running = proc.poll() is None
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
    assert running and proc.returncode == -signal.SIGKILL
    data = (out / "results.jsonl").read_bytes()
    lines = data.split(b"\n")
    for line in lines[:-1]:
        json.loads(line)  # every line the kill did not cut is a whole row
    # The kill may or may not have torn the last line; tear one more for certain.
    (out / "results.jsonl").write_bytes(data + b'{"id": "0123456789abcdef", "scen')
    sweep = load_sweep(path)
    outcome = engine.run_sweep(sweep, out, client=client, progress=False)
    rows = _rows(out)
    assert outcome.counts == {"complete": 12} and len(rows) == 12
    assert sorted(r["id"] for r in rows) == sorted(r.id for r in expand(sweep))
    assert (out / REJECTED).read_bytes().endswith(b'"scen\n')


def test_edited_and_undecodable_rows_are_set_aside_and_redone(tmp_path, capsys, client):
    out = tmp_path / "out"
    sweep = load_sweep(_sweep(tmp_path))
    engine.run_sweep(sweep, out, client=client, progress=False)
    lines = (out / "results.jsonl").read_bytes().splitlines()
    edited = json.loads(lines[0])
    del edited["overrides"]
    lines[0] = json.dumps(edited).encode()
    lines[1] = lines[1][:20] + b"\xff" + lines[1][20:]
    (out / "results.jsonl").write_bytes(b"\n".join(lines) + b"\n")
    assert main([str(sweep.path), "--out", str(out), "--dry-run"]) == 0
    assert "2 finished" in capsys.readouterr().out
    outcome = engine.run_sweep(sweep, out, client=client, progress=True)
    assert (outcome.ran, outcome.counts) == (2, {"complete": 4})
    note = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("rrc-drake: note: ")]
    assert len(note) == 1 and "line 1 (no 'overrides') and 1 more not used" in note[0]
    assert sorted(r["id"] for r in _rows(out)) == sorted(r.id for r in expand(sweep))
    assert (out / REJECTED).read_bytes().count(b"\n") == 2


# --------------------------------------------------------------------------------------------------------
# Exit codes, SIGTERM, a lost worker, a scheduler that is not there
# --------------------------------------------------------------------------------------------------------


def test_exit_3_for_an_unexpected_divergence_0_when_documented(tmp_path, capsys, shared_cluster):
    limit = "cases:\n  - {limits.max_joint_speed: 0.001}\n"
    path = _sweep(tmp_path, "controllers: [proposed]\n" + limit, values="[1.0e4]")
    assert main([str(path), "--out", str(tmp_path / "a"), "--no-progress"]) == 3
    line = _one_error(capsys, "rrc-drake: diverged: ")
    assert "stopped at t = " in line and "limits.max_joint_speed" in line
    documented = limit.replace("0.001}", "0.001, controllers.proposed.expected_status: diverged}")
    path = _sweep(tmp_path, "controllers: [proposed]\n" + documented, values="[1.0e4]")
    assert main([str(path), "--out", str(tmp_path / "b"), "--no-progress"]) == 0


def test_sigterm_is_handled_as_ctrl_c(tmp_path, client):
    out = tmp_path / "out"
    path = _sweep(tmp_path, values="[" + ", ".join(f"{k}.0e3" for k in range(4, 10)) + "]")
    proc = _start([str(path), "--out", str(out), "--workers", "1"])
    try:
        _wait_for_rows(proc, out)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    if proc.returncode == 0:
        pytest.skip("the sweep finished before SIGTERM arrived")  # a very fast machine
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].startswith("rrc-drake: terminated (SIGTERM)")
    outcome = engine.run_sweep(load_sweep(path), out, client=client, progress=False)
    assert outcome.counts == {"complete": 12} and len(_rows(out)) == 12


class KillOnRun(WorkerPlugin):
    """Kills its worker process (SIGKILL) as a run starts, the first ``kills`` times; counts the starts in
    a file (the workers are separate processes, replaced by their nannies). (A failed run's retry by the
    same command is tested in test_sweep.py.)"""

    def __init__(self, counter: str, kills: int) -> None:
        self.counter, self.kills = counter, kills

    def transition(self, key, start, finish, **kwargs) -> None:
        if finish == "executing" and str(key).startswith("run_one"):
            with open(self.counter, "a") as f:
                f.write(f"{os.getpid()}\n")
            with open(self.counter) as f:
                starts = len(f.readlines())
            if starts <= self.kills:
                os.kill(os.getpid(), signal.SIGKILL)


def test_a_killed_worker_is_retried_once_then_recorded_failed(tmp_path):
    out, counter = tmp_path / "out", tmp_path / "starts.txt"
    sweep = load_sweep(_sweep(tmp_path, "controllers: [proposed]\n", values="[1.0e4]"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        with engine.open_client(workers=1) as client:
            client.register_plugin(KillOnRun(str(counter), kills=2), name="kill-on-run")
            outcome = engine.run_sweep(sweep, out, client=client, progress=False)
            (row,) = _rows(out)
            assert outcome.counts == {"failed": 1} and counter.read_text().count("\n") == 2
            assert row["error"].startswith("KilledWorker: the worker process running it died, 2 times")
    assert (out / "summary.md").exists()  # the sweep finished: its reports are written


def test_a_refused_or_silent_scheduler_fails_with_exit_1(tmp_path, capsys):
    path = _sweep(tmp_path, "scheduler_timeout_s: 2\n")
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(4)  # accepts connections, never speaks
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        assert main([str(path), "--out", str(tmp_path / "out"), "--scheduler", address]) == 1
        line = _one_error(capsys, "rrc-drake: failed: ")
        assert "no scheduler answered within 2 s (scheduler_timeout_s)" in line
    assert main([str(path), "--out", str(tmp_path / "out"), "--scheduler", address]) == 1
    assert "connection refused" in _one_error(capsys, "rrc-drake: failed: ")
    assert not (tmp_path / "out").exists()
