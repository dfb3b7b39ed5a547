"""A run's logs, streamed: drained in chunks, aligned sample by sample, thinned for storage.

A run is advanced :data:`CHUNK_SAMPLES` controller samples at a time; after each chunk every
``VectorLogSink``'s log is moved out and cleared, so Drake's logs never hold more than one chunk. (Chunks end
on sample instants k·h, where the integrator stops anyway for the controller's events, so the integration is
the same bit for bit.) :class:`LogCollector` turns the raw rows into *aligned* rows: row k of every signal
belongs to the sample t_k. Drake publishes a logger at t_k before the discrete updates at t_k, so raw row i of
a held signal (:data:`HELD_SIGNALS`) is the value computed at t_{i−1}: a held signal is shifted by one row,
and the value computed at the last log time comes from its port at the end (or, if the run ended on that
sample, whose update did not happen, the previous row repeats).

The caller (``SimulateClosedLoop``) names each aligned chunk's signals, feeds them to the full-rate metrics
(:class:`~rrc_drake.metrics.FullRateMetrics`) and keeps one row in ``simulator.log_decimation`` for the
RunResult: a long run's memory is its decimated logs, not its samples.
"""

import numpy as np
from pydrake.systems.framework import Context
from pydrake.systems.primitives import VectorLogSink

#: Signals that are held between samples and logged one period late.
HELD_SIGNALS = ("T", "F", "F_c", "adaptive_state", "constraint_state", "control_state")

#: Controller samples per chunk: 10 s at 1 ms.
CHUNK_SAMPLES = 10_000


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


class Thinned:
    """Keeps one aligned row in ``decimation`` of every named signal (global sample index k ≡ 0 mod d)."""

    def __init__(self, decimation: int) -> None:
        self._d = int(decimation)
        self._k = 0
        self._parts: dict[str, list[np.ndarray]] = {}

    def add(self, signals: dict[str, np.ndarray]) -> None:
        rows = len(signals["t"])
        keep = (np.arange(self._k, self._k + rows) % self._d) == 0
        for name, value in signals.items():
            self._parts.setdefault(name, []).append(value[keep])
        self._k += rows

    def signals(self) -> dict[str, np.ndarray]:
        return {name: np.concatenate(parts) for name, parts in self._parts.items()}
