"""A run's logs, streamed: drained in chunks, aligned sample by sample, thinned for storage.

A run is advanced :data:`CHUNK_SAMPLES` controller samples at a time; after each chunk every
``VectorLogSink``'s log is moved out and cleared, so Drake's logs never hold more than one chunk. (Chunks end
on sample instants k·h, where the integrator stops anyway for the controller's events, so the integration is
the same bit for bit.) :class:`LogCollector` turns the raw rows into *aligned* rows: row k of every signal
belongs to the sample t_k. Drake publishes a logger at t_k before the discrete updates at t_k, so raw row i of
a held signal (:data:`HELD_SIGNALS`) is the value computed at t_{i−1}: a held signal is shifted by one row,
and the value computed at the last log time comes from its port at the end (or, if the run ended on that
sample, whose update did not happen, the previous row repeats).

The caller (``simulate_closed_loop``) names each aligned chunk's signals, feeds them to the full-rate metrics
(:class:`~rrc_drake.metrics.FullRateMetrics`) and keeps one row in ``simulator.log_decimation`` for the
RunResult, in a :class:`LogStore`:

- in memory (:class:`Thinned`) for a short run (at most :data:`IN_MEMORY_ROWS` stored rows) or on request;
- else on disk (:class:`SignalFiles`): every signal is appended, chunk by chunk, to ``<folder>/<name>.npy``
  (its header rewritten after each chunk, so the file is always a valid .npy of the rows so far) and returned
  memory-mapped (``numpy.load(mmap_mode="r")``). The process then holds one chunk, not the run: memory is
  flat in the duration. A thinned copy of at most about :data:`VIEW_ROWS` rows stays in memory for figures
  (``RunResult.view``).

Reading a long signal through its memory map makes its pages resident (they count in the process's memory),
so the project's own readers go through :func:`read_rows` / :func:`iter_rows` (plain file reads, a block at a
time), and :func:`write_npz` packs the files into an ``.npz`` block by block.
"""

from __future__ import annotations

import math
import os
import shutil
import zipfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from pydrake.systems.framework import Context
from pydrake.systems.primitives import VectorLogSink

#: Signals that are held between samples and logged one period late.
HELD_SIGNALS = ("T", "F", "F_c", "adaptive_state", "constraint_state", "control_state")

#: Controller samples per chunk: 2 s at 1 ms (a chunk is a few MB of rows and their named copies; 10 000
#: samples peaked 8.6 MB higher on a 25 s sim1b run).
CHUNK_SAMPLES = 2_000
#: A run that stores at most this many rows keeps them in memory when its caller names no folder (20 s at
#: 1 ms: at most a few tens of MB); a longer one streams them to disk.
IN_MEMORY_ROWS = 20_000
#: The rows of a long run's plotting view (``RunResult.view``): a figure of a run of more than
#: IN_MEMORY_ROWS stored rows plots one in s = ⌈rows / VIEW_ROWS⌉ (5000 points: more than a figure's pixels).
VIEW_ROWS = 5_000
#: Bytes per block when a signal file is read or packed (:func:`iter_rows`, :func:`write_npz`).
BLOCK_BYTES = 1024**2


class LogCollector:
    """Drains the loggers of one run chunk by chunk and yields aligned rows (module docstring)."""

    def __init__(self, loggers: dict[str, VectorLogSink]) -> None:
        self._loggers = loggers
        self._held = [name for name in loggers if name in HELD_SIGNALS]
        self._t = np.zeros(0)
        self._rows: dict[str, np.ndarray] = {}  # raw rows not yet aligned
        self._first = True
        self._last_held: dict[str, np.ndarray] = {}  # the last aligned held rows (for the repeat rule)

    def drain(self, context: Context) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Moves what the loggers hold into the collector (and clears them); returns the aligned rows that
        are complete: every sample but the last one seen, whose held values arrive with the next chunk."""
        for name, sink in self._loggers.items():
            log = sink.GetMutableLog(sink.GetMyMutableContextFromRoot(context))
            data = log.data().T.copy()  # rows: samples
            if name == "state":  # every loop logs the plant state; its times are every signal's
                self._t = np.concatenate([self._t, log.sample_times().copy()])
            if self._first and name in self._held:
                data = data[1:]  # raw row 0: the value before the first update
            previous = self._rows.get(name)
            self._rows[name] = data if previous is None else np.concatenate([previous, data])
            log.Clear()
        self._first = False
        count = min([len(self._t) - 1] + [len(self._rows[name]) for name in self._held])
        return self._take(max(count, 0))

    def _take(self, count: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        t, self._t = self._t[:count], self._t[count:]
        out = {}
        for name in self._loggers:
            out[name], self._rows[name] = self._rows[name][:count], self._rows[name][count:]
            if name in self._held and count:
                self._last_held[name] = out[name][-1]
        return t, out

    def finish(self, context: Context) -> tuple[np.ndarray, dict[str, np.ndarray], bool]:
        """The last aligned row (after the last :meth:`drain`), and whether its held values repeat the row
        before (the run ended on that sample, so its update did not happen)."""
        if len(self._t) == 0:
            return self._t, {name: self._rows[name][:0] for name in self._loggers}, False
        repeated = not context.get_time() > self._t[-1]
        for name in self._held:
            if repeated:
                last = self._last_held.get(name)
                if last is None:  # a run of one sample: nothing was computed before it
                    sink = self._loggers[name]
                    last = sink.get_input_port().Eval(sink.GetMyContextFromRoot(context))
            else:
                sink = self._loggers[name]
                last = sink.get_input_port().Eval(sink.GetMyContextFromRoot(context))
            self._rows[name] = np.asarray(last, dtype=float)[None, :]
        t, out = self._take(1)
        return t, out, repeated


def count_stored_rows(duration: float, period: float, decimation: int) -> int:
    """The rows a complete run stores: samples 0, d, 2d, … of the floor(duration/h) + 1 samples."""
    samples = math.floor(duration / period + 1e-9) + 1
    return -(-samples // int(decimation))


def choose_view_stride(rows: int) -> int:
    """One stored row in s for the plotting view: 1 for a run of at most IN_MEMORY_ROWS rows (its figures
    show every sample), else s = ⌈rows / VIEW_ROWS⌉."""
    return 1 if rows <= IN_MEMORY_ROWS else -(-int(rows) // VIEW_ROWS)


class _Decimated:
    """Keeps the rows of global sample index k ≡ 0 mod ``decimation`` of every chunk it is given."""

    def __init__(self, decimation: int) -> None:
        self._d = int(decimation)
        self._k = 0

    def _keep(self, rows: int) -> np.ndarray:
        keep = (np.arange(self._k, self._k + rows) % self._d) == 0
        self._k += rows
        return keep


#: A :class:`Thinned` signal's pieces are joined into one array when they reach this many: a long run's view
#: keeps a few rows per chunk, and 1800 chunks × 25 signals of small arrays (an hour of sim1b) held 45 000
#: array objects, about 4 MB more than the rows themselves.
JOIN_PARTS = 64


class Thinned(_Decimated):
    """Keeps one aligned row in ``decimation`` of every named signal (global sample index k ≡ 0 mod d)."""

    def __init__(self, decimation: int) -> None:
        super().__init__(decimation)
        self._parts: dict[str, list[np.ndarray]] = {}

    def add(self, signals: dict[str, np.ndarray]) -> None:
        keep = self._keep(len(signals["t"]))
        for name, value in signals.items():
            parts = self._parts.setdefault(name, [])
            parts.append(value[keep])
            if len(parts) >= JOIN_PARTS:
                self._parts[name] = [np.concatenate(parts)]

    def signals(self) -> dict[str, np.ndarray]:
        return {name: np.concatenate(parts) for name, parts in self._parts.items()}


class _NpyAppender:
    """One signal's ``.npy`` file, grown by appending rows; the header is rewritten after every append.

    numpy's version-1.0 header leaves room for the first axis to grow to 21 digits, so it keeps its length.
    """

    def __init__(self, path: Path, row_shape: tuple[int, ...], dtype: np.dtype) -> None:
        self.path, self.row_shape, self.dtype, self.rows = path, row_shape, np.dtype(dtype), 0
        self._file = open(path, "wb")  # open for the whole run; close() closes it
        self._write_header()
        self._data_offset = self._file.tell()

    def _write_header(self) -> None:
        header = {
            "descr": np.lib.format.dtype_to_descr(self.dtype),
            "fortran_order": False,
            "shape": (self.rows, *self.row_shape),
        }
        np.lib.format.write_array_header_1_0(self._file, header)

    def append(self, block: np.ndarray) -> None:
        if block.shape[1:] != self.row_shape or block.dtype != self.dtype:
            raise ValueError(
                f"{self.path.name}: rows of {block.shape[1:]} {block.dtype}, expected "
                f"{self.row_shape} {self.dtype}"
            )
        self._file.write(np.ascontiguousarray(block).data)
        self.rows += len(block)
        end = self._file.tell()
        self._file.seek(0)
        self._write_header()
        if self._file.tell() != self._data_offset:  # cannot happen with numpy's growth padding
            raise RuntimeError(f"{self.path}: the .npy header changed length")
        self._file.seek(end)

    def close(self) -> None:
        self._file.close()


class SignalFiles(_Decimated):
    """:class:`Thinned`'s rows, appended to ``<folder>/<name>.npy`` per signal as they stream (module
    docstring); :meth:`signals` returns them memory-mapped."""

    def __init__(self, folder: Path, decimation: int) -> None:
        super().__init__(decimation)
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._files: dict[str, _NpyAppender] = {}

    def add(self, signals: dict[str, np.ndarray]) -> None:
        keep = self._keep(len(signals["t"]))
        for name, value in signals.items():
            block = np.asarray(value)[keep]
            writer = self._files.get(name)
            if writer is None:
                writer = _NpyAppender(self.folder / f"{name}.npy", block.shape[1:], block.dtype)
                self._files[name] = writer
            writer.append(block)

    def signals(self) -> dict[str, np.ndarray]:
        out = {}
        for name, writer in self._files.items():
            writer.close()
            empty = writer.rows == 0 or 0 in writer.row_shape  # nothing to map
            out[name] = np.load(writer.path, mmap_mode=None if empty else "r")
        return out


class LogStore:
    """Where a run's stored rows go (module docstring): :class:`Thinned` in memory, or :class:`SignalFiles` in
    ``folder`` plus a thinned view in memory.

    Args:
        rows: the rows a complete run stores (:func:`count_stored_rows`), for the view's stride.
        folder: the signals' folder, or None: in memory.
    """

    def __init__(self, decimation: int, rows: int, folder: Path | None) -> None:
        self.folder = None if folder is None else Path(folder)
        self.view_stride = choose_view_stride(rows)
        self._rows = Thinned(decimation) if folder is None else SignalFiles(folder, decimation)
        # On disk, a long run's view is kept as it streams (reading it back would map the files).
        on_disk_and_long = folder is not None and self.view_stride > 1
        self._view = Thinned(decimation * self.view_stride) if on_disk_and_long else None

    def add(self, signals: dict[str, np.ndarray]) -> None:
        self._rows.add(signals)
        if self._view is not None:
            self._view.add(signals)

    def signals(self) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray] | None]:
        """(the stored signals, the view's signals or None where the view is a slice of them)."""
        return self._rows.signals(), None if self._view is None else self._view.signals()


def _file_backed(value: np.ndarray) -> tuple[str, int] | None:
    """(file, data offset) of a memory map that covers its whole ``.npy`` file's data; else None."""
    if not isinstance(value, np.memmap) or not getattr(value, "filename", None):
        return None
    if not value.flags.c_contiguous or value.nbytes == 0:
        return None
    try:
        if os.path.getsize(value.filename) != value.offset + value.nbytes:
            return None  # a slice of the file's array
    except OSError:
        return None
    return value.filename, value.offset


def read_rows(value: np.ndarray, start: int, stop: int) -> np.ndarray:
    """Rows [start, stop) of ``value`` as an array in memory; read from the file for a memory-mapped signal
    (so the map's pages do not become resident)."""
    start, stop = max(0, start), min(len(value), stop)
    backed = _file_backed(value)
    if backed is None or stop <= start:
        return np.array(value[start:stop])
    row = value.nbytes // len(value)
    data = np.fromfile(
        backed[0],
        dtype=value.dtype,
        count=(stop - start) * row // value.itemsize,
        offset=backed[1] + start * row,
    )
    return data.reshape((stop - start, *value.shape[1:]))


def iter_rows(value: np.ndarray, rows: int | None = None) -> Iterator[tuple[int, np.ndarray]]:
    """(first row, block) over ``value`` in blocks of ``rows`` rows (default: about :data:`BLOCK_BYTES`)."""
    if rows is None:
        row_bytes = max(value.nbytes // max(len(value), 1), 1)
        rows = max(1, BLOCK_BYTES // row_bytes)
    for start in range(0, len(value), rows):
        yield start, read_rows(value, start, start + rows)


def write_npz(path: Path, signals: dict[str, np.ndarray], compresslevel: int = 1) -> None:
    """``signals`` into an ``.npz`` (what ``numpy.savez_compressed`` writes: a zip of one ``.npy`` per name),
    a block at a time: a memory-mapped signal is copied from its file, never loaded whole. Deflate level 1:
    logs compress little more at higher levels and long runs pack several times faster."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=compresslevel) as archive:
        for name, value in signals.items():
            with archive.open(f"{name}.npy", "w", force_zip64=True) as entry:
                backed = _file_backed(value)
                if backed is None:
                    np.lib.format.write_array(entry, np.asanyarray(value), allow_pickle=False)
                    continue
                header = np.lib.format.header_data_from_array_1_0(value)
                np.lib.format.write_array_header_1_0(entry, header)
                with open(backed[0], "rb") as source:
                    source.seek(backed[1])
                    shutil.copyfileobj(source, entry, BLOCK_BYTES)
