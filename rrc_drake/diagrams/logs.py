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

    Args:
        loggers: name → the run's log sinks.
        decimation: d ≥ 1 for :data:`DECIMATED_SIGNALS`.
        full_rate_columns: name → columns of a decimated signal that are also kept at every sample, under
            the name ``f"{name}_samples"`` (the fused system's measured signals inside its state).
    """

    def __init__(
        self,
        loggers: dict[str, VectorLogSink],
        decimation: int = 1,
        full_rate_columns: dict[str, np.ndarray] | None = None,
    ) -> None:
        self._loggers = loggers
        self._d = int(decimation)
        self._columns = full_rate_columns or {}
        self._chunks: dict[str, list[np.ndarray]] = {name: [] for name in loggers}
        self._times: list[np.ndarray] = []
        self._count = 0  # raw rows drained so far (the global sample index of the next row)

    def _decimated(self, name: str) -> bool:
        return self._d > 1 and name in DECIMATED_SIGNALS

    def drain(self, context: Context) -> None:
        """Moves what every logger holds into this collector and clears the loggers."""
        first = True
        for name, sink in self._loggers.items():
            log = sink.GetMutableLog(sink.GetMyMutableContextFromRoot(context))
            data = log.data().T.copy()  # rows: samples
            if first:
                self._times.append(log.sample_times().copy())
                rows, first = len(data), False
            if self._decimated(name):
                if name in self._columns:
                    self._chunks.setdefault(f"{name}_samples", []).append(data[:, self._columns[name]])
                index = np.arange(self._count, self._count + len(data))
                data = data[index % self._d == 0]
            self._chunks[name].append(data)
            log.Clear()
        self._count += rows if not first else 0

    def signals(self, context: Context, period: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(t, name → aligned rows) after the last :meth:`drain`; decimated signals get ``t_<name>``."""
        t = np.concatenate(self._times) if self._times else np.zeros(0)
        out: dict[str, np.ndarray] = {}
        now = context.get_time()
        for name, parts in self._chunks.items():
            data = np.concatenate(parts) if parts else np.zeros((0, 0))
            base = name.removesuffix("_samples")
            if base in HELD_SIGNALS and self._decimated(base) and not name.endswith("_samples"):
                rows = t[np.arange(len(t)) % self._d == 0]
                out[name] = data[1:]  # raw row i (i = d, 2d, …) was computed at t_i − h
                out[f"t_{name}"] = rows[1:] - period
                continue
            if base in HELD_SIGNALS and len(data) > 1:
                # Row i+1 holds what was computed at t_i. The value computed at the last log time was never
                # logged: if the run went past it, that sample's update happened and its value is held now;
                # if the run ended on it, the update did not happen and the row repeats.
                last = data[-1:]
                if now > t[-1]:
                    sink = self._loggers[base]
                    last = sink.get_input_port().Eval(sink.GetMyContextFromRoot(context))[None, :]
                    if name.endswith("_samples"):
                        last = last[:, self._columns[base]]
                data = np.vstack([data[1:], last])
            out[name] = data[: len(t)]
        return t, out
