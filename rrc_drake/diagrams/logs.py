"""Collecting a run's logs: in chunks (bounded memory), decimating the adaptive states, aligning held signals.

A run is advanced :data:`CHUNK_SAMPLES` controller samples at a time; after each chunk every
``VectorLogSink``'s log is moved into numpy arrays and cleared, so Drake's logs never hold more than one
chunk. (Chunks end on sample instants k·h, where the integrator stops anyway for the controller's events,
so the integration is the same bit for bit.) With ``simulator.log_decimation`` d > 1, the signals in
:data:`DECIMATED_SIGNALS` (the adaptive laws' gains and integrals, which are most of what a run logs) keep
one row in d; every signal the metrics read stays at full rate.

Alignment (module docstring of :mod:`rrc_drake.diagrams.closed_loop`): Drake publishes a logger at t_k
before the discrete updates at t_k, so row i of a held signal's raw log is the value computed at t_{i−1}.
Full-rate held signals are shifted by one row (the last value read from the port); a decimated held signal
keeps the raw rows i = d, 2d, … and stamps them t_i − h, the sample that computed them.
"""

import numpy as np
from pydrake.systems.framework import Context
from pydrake.systems.primitives import VectorLogSink

#: Signals that are held between samples and logged one period late.
HELD_SIGNALS = ("T", "F", "F_c", "adaptive_state", "constraint_state", "control_state")

#: Signals kept one row in ``log_decimation`` (the adaptive states).
DECIMATED_SIGNALS = ("adaptive_state", "constraint_state", "control_state")

#: Controller samples per chunk: 10 s at 1 ms.
CHUNK_SAMPLES = 10_000


class LogCollector:
    """Drains the loggers of one run chunk by chunk (see the module docstring).

    The rows go into arrays allocated once for the whole run (``capacity`` rows, grown if a run logs more),
    so a long run's memory is its signals once, not their chunks plus a concatenated copy.

    Args:
        loggers: name → the run's log sinks.
        decimation: d ≥ 1 for :data:`DECIMATED_SIGNALS`.
        full_rate_columns: name → columns of a decimated signal that are also kept at every sample, under
            the name ``f"{name}_samples"`` (the fused system's measured signals inside its state).
        capacity: the expected number of logged samples (duration / period + 1).
    """

    def __init__(
        self,
        loggers: dict[str, VectorLogSink],
        decimation: int = 1,
        full_rate_columns: dict[str, np.ndarray] | None = None,
        capacity: int = 0,
    ) -> None:
        self._loggers = loggers
        self._d = int(decimation)
        self._columns = full_rate_columns or {}
        self._capacity = max(int(capacity), 1)
        self._arrays: dict[str, np.ndarray] = {}
        self._rows: dict[str, int] = {}
        self._count = 0  # raw rows drained so far (the global sample index of the next row)

    def _decimated(self, name: str) -> bool:
        return self._d > 1 and name in DECIMATED_SIGNALS

    def _append(self, name: str, data: np.ndarray, capacity: int) -> None:
        array, rows = self._arrays.get(name), self._rows.get(name, 0)
        if array is None or rows + len(data) > len(array):
            grown = np.empty((max(capacity, 2 * (rows + len(data))), data.shape[1]))
            if array is not None:
                grown[:rows] = array[:rows]
            self._arrays[name] = array = grown
        array[rows : rows + len(data)] = data
        self._rows[name] = rows + len(data)

    def drain(self, context: Context) -> None:
        """Moves what every logger holds into this collector and clears the loggers."""
        rows = 0
        for i, (name, sink) in enumerate(self._loggers.items()):
            log = sink.GetMutableLog(sink.GetMyMutableContextFromRoot(context))
            data = log.data().T  # rows: samples (a view of the log, copied into the arrays below)
            if i == 0:
                self._append("t", log.sample_times()[:, None], self._capacity)
                rows = len(data)
            if self._decimated(name):
                if name in self._columns:
                    self._append(f"{name}_samples", data[:, self._columns[name]], self._capacity)
                index = np.arange(self._count, self._count + len(data))
                self._append(name, data[index % self._d == 0], self._capacity // self._d + 2)
            else:
                self._append(name, data, self._capacity)
            log.Clear()
        self._count += rows

    def signals(self, context: Context, period: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(t, name → aligned rows) after the last :meth:`drain`; decimated signals get ``t_<name>``."""
        t = self._arrays["t"][: self._rows["t"], 0] if "t" in self._arrays else np.zeros(0)
        out: dict[str, np.ndarray] = {}
        now = context.get_time()
        for name, array in self._arrays.items():
            if name == "t":
                continue
            data = array[: self._rows[name]]
            base = name.removesuffix("_samples")
            if base in HELD_SIGNALS and self._decimated(base) and not name.endswith("_samples"):
                rows = t[np.arange(len(t)) % self._d == 0]
                out[name] = data[1:]  # raw row i (i = d, 2d, …) was computed at t_i − h
                out[f"t_{name}"] = rows[1 : len(data)] - period
                continue
            if base in HELD_SIGNALS and len(data) > 1:
                # Row i+1 holds what was computed at t_i (shifted in place). The value computed at the last
                # log time was never logged: if the run went past it, that sample's update happened and its
                # value is held now; if the run ended on it, the update did not happen and the row repeats.
                last = data[-1].copy()
                if now > t[-1]:
                    sink = self._loggers[base]
                    last = sink.get_input_port().Eval(sink.GetMyContextFromRoot(context))
                    if name.endswith("_samples"):
                        last = last[self._columns[base]]
                data[:-1] = data[1:]
                data[-1] = last
            out[name] = data[: len(t)]
        return t, out
