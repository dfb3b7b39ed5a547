"""The runtime monitor's chatter check as a compiled kernel (rrc_drake.systems.monitor).

A sampled loop that is unstable at its controller period does not always blow up: its torque can stay
clipped at an effort limit, or flip sign at every sample (a pole near −1 of the discrete loop, a
Nyquist-frequency oscillation), while the joint speeds stay bounded. Per joint i and sample k::

    s_i,k = s_i,k−1 + 1  if |T_i,k| ≥ T_max,i          else 0   (consecutive samples at the effort limit)
    f_i,k = f_i,k−1 + 1  if T_i,k · T_i,k−1 < 0         else 0   (consecutive sign flips)

and the run is stopped when some s_i,k or f_i,k reaches the window W (in samples). The counters
[s (n) | f (n)] live in the caller's discrete state (the Context), never on a Python object, so a run is a
function of its Context alone. A torque of exactly 0 never counts as a flip (the first sample's T_{−1} = 0).
"""

import math

from numba import njit

#: What :func:`chatter_step` found: nothing, a joint held at its effort limit, a joint flipping sign.
CHATTER_NONE, CHATTER_SATURATED, CHATTER_FLIPPING = 0, 1, 2


@njit(cache=True)
def chatter_step(
    T, T_prev, effort, counts, counts_new, window, check_saturation, check_flips
):  # pragma: no cover (compiled)
    """One sample of the chatter counters; returns (kind, joint) of the first joint whose counter reached
    ``window``: kind :data:`CHATTER_NONE` (joint −1), :data:`CHATTER_SATURATED` or :data:`CHATTER_FLIPPING`.

    Args:
        T, T_prev: the torque of this sample and of the one before (n) [N·m].
        effort: the effort limits (n) [N·m] (+inf: never saturated).
        counts: [s | f] (2n) before this sample; ``counts_new`` (2n) receives them after it (may be
            ``counts``: each entry is read before it is written).
        window: W, in samples (≥ 1).
        check_saturation, check_flips: which of the two checks may stop the run (both counters always run).
    """
    n = T.shape[0]
    kind, joint = CHATTER_NONE, -1
    for i in range(n):
        s = counts[i] + 1.0 if abs(T[i]) >= effort[i] else 0.0
        f = counts[n + i] + 1.0 if T[i] * T_prev[i] < 0.0 else 0.0
        counts_new[i] = s
        counts_new[n + i] = f
        if kind == CHATTER_NONE:
            if check_saturation and s >= window:
                kind, joint = CHATTER_SATURATED, i
            elif check_flips and f >= window:
                kind, joint = CHATTER_FLIPPING, i
    return kind, joint


@njit(cache=True)
def _largest_abs(x):  # pragma: no cover (compiled)
    """max |x_i| (0 for an empty x), NaN if any entry is NaN."""
    out = 0.0
    for value in x:
        if value != value:
            return value
        out = max(out, abs(value))
    return out


@njit(cache=True)
def worst_sample(v, T, P):  # pragma: no cover (compiled)
    """(max |θ̇_i|, ‖T‖, max |P_i|), NaN where an entry is NaN."""
    torque = 0.0
    for x in T:
        torque += x * x
    return _largest_abs(v), math.sqrt(torque), _largest_abs(P)
