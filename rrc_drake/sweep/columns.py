"""The metric columns of a sweep's rows, read by its tables (:mod:`~rrc_drake.sweep.report`) and its
figures (:mod:`~rrc_drake.sweep.figures`)."""

from __future__ import annotations

import math
from typing import Any

from rrc_drake.metrics import after_key

#: (metric, over t ≥ settle time, label with units).
MAIN_METRICS = (
    ("max_abs_Ep", False, "max |E_p| [m]"),
    ("max_abs_Ef", True, "max |E_f| after T [N]"),
    ("max_torque_norm", True, "max ‖T‖ after T [N·m]"),
    ("min_w_over_wmax", False, "min w/w_max"),
)


def metric(row: dict, name: str, after: bool) -> float | None:
    """A row's main metric (the key with the run's own settle time); None if absent or not finite."""
    m = row.get("metrics") or {}
    key = after_key(name, m.get("settle_time_s", 0.1)) if after else name
    value = m.get(key)
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None


def scalar(value: Any) -> Any:
    """A plottable value: numbers, text, bools; a one-element list is its element; else None."""
    if isinstance(value, list) and len(value) == 1:
        value = value[0]
    return value if isinstance(value, (int, float, str, bool)) else None
