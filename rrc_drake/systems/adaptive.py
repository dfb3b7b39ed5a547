r"""Seraji's adaptive Cartesian position, force and constraint controllers (eqs (4), (5), (6), (19)).

Step 1 of the paper's partition: compute the Cartesian control input F = [F_p; F_f] from task-space signals,
the desired trajectory and the force sensor only. Nothing here reads a plant or a dynamic model
(docs/paper.md).

Position law (4), l = size of the position subspace (units: m, N, s)::

    E_p = x_d − x,   Ė_p = ẋ_d − ẋ,   r_p = W_p E_p + W_v Ė_p                          [m]
    F_p = d_p + K_pp E_p + K_vp Ė_p + C x_d + B ẋ_d + A ẍ_d                            [N]

Constraint law (19), the same law with its own defaults, on ψ ∈ R^r (units of ψ are the user's, g(θ))::

    E_c = ψ_d − ψ,   Ė_c = ψ̇_d − ψ̇,   r_c = W_p E_c + W_v Ė_c
    F_c = d_p + K_pp E_c + K_vp Ė_c + C ψ_d + B ψ̇_d + A ψ̈_d

Force law (5), j = size of the force subspace::

    E_f = P_d − P,   r_f = W_pf E_f + W_If ∫E_f                                          [N]
    F_f = d_f + K_I ∫E_f + K_pf E_f − K_vf ż + P_d                                      [N]

Cartesian input (6): F = [F_p; F_f] ∈ R^m, m = l + j.

Every gain K multiplying a regressor s (and the auxiliary signal d, whose regressor is 1) follows Seraji's
integral-plus-proportional adaptation law (docs/adaptation-law.md)::

    K(t) = K(0) + k1 ∫₀ᵗ r sᵀ dt + k2 r sᵀ,      d(t) = d(0) + δ1 ∫₀ᵗ r dt + δ2 r

with k1, k2, δ1, δ2 ≥ 0; all rates zero freezes the law at fixed-gain PD + feed-forward. For l > 1 the gains
are l×l matrices and r is an l-vector. The regressors are E_p, Ė_p, x_d, ẋ_d, ẍ_d (gains K_pp, K_vp, C, B,
A) for (4) and (19), and ∫E_f, E_f, −ż (gains K_I, K_pf, K_vf) for (5). One implementation,
:class:`IntegralProportionalLaw`, serves all three: it stacks the gains into G = [d | K_1 | … | K_q] (l×p,
p = 1 + q·l) and the regressors into σ = [1; s_1; …; s_q] so that the law output is G σ.

Sign convention (docs/frames-and-signs.md): the controller works in the constraint frame C whose z_C axis
points *into* the wall. P is the measured contact force (P > 0 in contact), ż is the rate of the
force-subspace coordinate z_C (the penetration rate), and F_f > 0 pushes the tip into the wall.

Discrete time and timing convention. The controllers are discrete LeafSystems with period h (1 ms by
default). Integrals are forward-Euler sums, with sample k at t_k = k h::

    I_k     = Σ_{i<k} h r_i σ_iᵀ                 (I_0 = 0)
    G_k     = G(0) + k1 ⊙ I_k + k2 ⊙ r_k σ_kᵀ     (the rates act per column block)
    u_k     = G_k σ_k                             (+ P_d,k for the force law)
    I_{k+1} = I_k + h r_k σ_kᵀ
    ∫E_f:   X_k = Σ_{i<k} h E_f,i,  X_{k+1} = X_k + h E_f,k   (X_k is the regressor and enters r_f at k)

At each t_k the periodic discrete update reads the inputs at t_k, computes u_k with the gains G_k and stores
u_k in the discrete state together with I_{k+1}, X_{k+1} and G_k. The output ports return the stored u_k, so
the output is held over [t_k, t_{k+1}) with no one-sample delay. Before the first update (at t = 0) the held
output is zero. All state lives in the Context, never on the Python object, so two runs from fresh contexts
are identical.
A ``LogVectorOutput`` publishing at period h samples before the update at the same instant, so its entry
at t_k shows u_{k−1} (and the state after the update at t_{k−1}); the plant sees u_k over [t_k, t_{k+1}).

Layout of the discrete state (one group, exposed whole on the "adaptive_state" output port): first the held
outputs of every law in order (for the Cartesian controller [F_p; F_f], which is also the "F" port), then one
block per law: the position/constraint block is [I (l·p) | G (l·p)], the force block is
[X = ∫E_f (j) | I (j·p) | G (j·p)]; I and G are the l×p matrices above flattened row-major, with column
blocks [d | K_1 | … | K_q] (position/constraint: [d_p | K_pp | K_vp | C | B | A]; force:
[d_f | K_I | K_pf | K_vf]). The stored G is G_k, the gain that produced the held u_k; the stored I and X are
those to use at the next sample. Initially u = 0, I = 0, X = 0, G = G(0). ``unpack_adaptive_state`` returns
named arrays, also from logged data.
"""

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiscreteStateIndex,
    DiscreteValues,
    InputPort,
    LeafSystem,
)

from rrc_drake.kernels.laws import force_law, ip_law_step, tracking_law

__all__ = [
    "AdaptiveCartesianController",
    "AdaptiveConstraintController",
    "AdaptiveForceController",
    "AdaptiveGain",
    "AdaptivePositionController",
    "ConstraintLawParams",
    "ForceLawParams",
    "IntegralProportionalLaw",
    "OrientationLawParams",
    "PositionLawParams",
]


# ----------------------------------------------------------------------------------------------------------
# Parameters
# ----------------------------------------------------------------------------------------------------------


def _check_number(name: str, value: object, *, minimum: float | None = None, strict: bool = False) -> None:
    """Raises ValueError naming ``name`` unless ``value`` is a finite number (≥ or > ``minimum``)."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} = {value!r} must be finite")
    if minimum is not None:
        if strict and not v > minimum:
            raise ValueError(f"{name} = {value!r} must be > {minimum}")
        if not strict and not v >= minimum:
            raise ValueError(f"{name} = {value!r} must be ≥ {minimum}")


@dataclasses.dataclass
class AdaptiveGain:
    """One adaptive gain K(t) = K(0) + k1 ∫₀ᵗ r sᵀ dt + k2 r sᵀ (or the auxiliary signal d, regressor 1).

    Units: with r in [r] and the regressor s in [s], k1 is in [K]/([r][s]·s) and k2 in [K]/([r][s]).
    """

    initial: float = 0.0
    """K(0): the initial gain; for l > 1, K(0) = initial·I (for d: d(0) = initial·1), unless
    ``initial_values`` is given."""

    k1: float = 0.0
    """k1 (δ1 for d): integral adaptation rate, ≥ 0."""

    k2: float = 0.0
    """k2 (δ2 for d): proportional adaptation rate, ≥ 0."""

    initial_values: list[float] = dataclasses.field(default_factory=list)
    """Optional K(0) overriding ``initial``: empty (use ``initial``); l values (a diagonal K(0), or d(0)); or
    l·l values (a full K(0), row-major; gains only)."""

    def validate(self, name: str = "AdaptiveGain") -> None:
        """Raises ValueError naming the offending field ``name.field`` and its value.

        Not run on construction: the parameter set holding the gain validates it under its full name
        (e.g. "PositionLawParams.K_pp.k1").
        """
        _check_number(f"{name}.initial", self.initial)
        _check_number(f"{name}.k1", self.k1, minimum=0.0)
        _check_number(f"{name}.k2", self.k2, minimum=0.0)
        for i, v in enumerate(self.initial_values):
            _check_number(f"{name}.initial_values[{i}]", v)

    def initial_matrix(self, size: int, width: int, name: str = "AdaptiveGain") -> np.ndarray:
        """K(0) as a size×width array (width = size for a gain matrix, 1 for d)."""
        values = np.asarray(self.initial_values, dtype=float)
        if values.size == 0:
            return self.initial * (np.eye(size) if width == size else np.ones((size, 1)))
        if values.size == size:
            return np.diag(values) if width == size else values.reshape(size, 1)
        if width == size and values.size == size * size:
            return values.reshape(size, size)
        if width != size or size == 1:
            expected = f"{size}"
        else:
            expected = f"{size} (diagonal) or {size * size} (row-major)"
        raise ValueError(
            f"{name}.initial_values = {list(self.initial_values)!r} has {values.size} entries; "
            f"expected 0, {expected} for size {size}"
        )


def _validate_law(params: object, strict_weight: str, weight: str, gains: tuple[str, ...]) -> None:
    """A law's parameters: the error weight > 0, the other weight ≥ 0, every gain an AdaptiveGain."""
    cls = type(params).__name__
    _check_number(f"{cls}.{strict_weight}", getattr(params, strict_weight), minimum=0.0, strict=True)
    _check_number(f"{cls}.{weight}", getattr(params, weight), minimum=0.0)
    _check_number(f"{cls}.leakage", params.leakage, minimum=0.0)
    for name in gains:
        gain = getattr(params, name)
        if not isinstance(gain, AdaptiveGain):
            raise ValueError(f"{cls}.{name} = {gain!r} is not an AdaptiveGain")
        gain.validate(f"{cls}.{name}")


@dataclasses.dataclass
class PositionLawParams:
    """Parameters of the position law (4) (defaults: docs/adaptation-law.md, row "position").

    Units below for (4): E_p in m, Ė_p in m/s, r_p in m. The same dataclass serves the constraint law (19)
    (see :class:`ConstraintLawParams`), where m is replaced by the units of ψ and N by those of F_c.
    """

    W_p: float = 1.0
    """W_p: weight of E_p in r_p = W_p E_p + W_v Ė_p, dimensionless, > 0."""

    W_v: float = 0.0882
    """W_v: weight of Ė_p in r_p [s], ≥ 0."""

    d_p: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 2.30e5, 241.0))
    """d_p: auxiliary signal [N]; δ1 [N/(m·s)], δ2 [N/m]."""

    K_pp: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(444.0, 2.17e6))
    """K_pp: position (stiffness) gain on E_p [N/m]; k1 [N/(m³·s)], k2 [N/m³]."""

    K_vp: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(1130.0, 6.85e4))
    """K_vp: velocity (damping) gain on Ė_p [N·s/m]; k1 [N·s/m³], k2 [N·s²/m³]."""

    C: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 9.88e3))
    """C: feed-forward gain on x_d [N/m]; k1 [N/(m³·s)], k2 [N/m³]."""

    B: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 3.60e6))
    """B: feed-forward gain on ẋ_d [N·s/m]; k1 [N·s/m³], k2 [N·s²/m³]."""

    A: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 3.83e4))
    """A: feed-forward gain on ẍ_d [N·s²/m = kg]; k1 [N·s³/m³], k2 [N·s⁴/m³]."""

    leakage: float = 0.0
    """σ ≥ 0 [1/s]: σ-modification of every integral, İ = r sᵀ − σ I (0: the paper's law, no leakage)."""

    def validate(self) -> None:
        """Raises ValueError naming the offending field and its value."""
        _validate_law(self, "W_p", "W_v", ("d_p", "K_pp", "K_vp", "C", "B", "A"))

    def __post_init__(self) -> None:
        self.validate()


@dataclasses.dataclass
class ConstraintLawParams(PositionLawParams):
    """Parameters of the constraint law (19), per component of ψ (defaults: docs/adaptation-law.md, row
    "constraint").

    The fields are those of :class:`PositionLawParams` (the paper reuses the symbols d_p, K_pp, K_vp, C, B,
    A in (19)); only the defaults differ: r_c = E_c + 0.1 Ė_c, d: (0, 1000, 0), K_pc: (2000, 0),
    K_vc: (400, 0), no feed-forward.
    """

    W_v: float = 0.1
    d_p: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 1000.0))
    K_pp: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(2000.0, 0.0))
    K_vp: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(400.0, 0.0))
    C: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 0.0))
    B: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 0.0))
    A: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 0.0))


@dataclasses.dataclass
class OrientationLawParams(PositionLawParams):
    """Parameters of the position law (4) on orientation rows: E_o [rad], Ė_o [rad/s], F_o [N·m].

    The fields are those of :class:`PositionLawParams` in rotational units (K_pp [N·m/rad], K_vp
    [N·m·s/rad], d_p [N·m]). The defaults are a fixed-gain PD (no adaptation, no feed-forward) that holds a
    light tool; a scenario sets its own (examples/panda_table.yaml).
    """

    W_v: float = 0.05
    d_p: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 0.0))
    K_pp: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(300.0, 0.0))
    K_vp: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(5.0, 0.0))
    C: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 0.0))
    B: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 0.0))
    A: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 0.0))


@dataclasses.dataclass
class ForceLawParams:
    """Parameters of the force law (5) (defaults: docs/adaptation-law.md, row "force").

    Units: E_f in N, ∫E_f in N·s, ż in m/s, r_f in N.
    """

    W_pf: float = 1.0
    """W_pf: weight of E_f in r_f = W_pf E_f + W_If ∫E_f, dimensionless, > 0."""

    W_If: float = 11.6
    """W_If: weight of ∫E_f in r_f [1/s], ≥ 0 (our choice of r_f; the paper does not print it)."""

    d_f: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(0.0, 19.2, 0.0))
    """d_f: auxiliary signal [N]; δ1 [1/s], δ2 dimensionless."""

    K_I: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(29.6, 3.53))
    """K_I: integral force gain on ∫E_f [1/s]; k1 [1/(N²·s³)], k2 [1/(N²·s²)]."""

    K_pf: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(3.20, 0.331))
    """K_pf: proportional force gain on E_f, dimensionless; k1 [1/(N²·s)], k2 [1/N²]."""

    K_vf: AdaptiveGain = dataclasses.field(default_factory=lambda: AdaptiveGain(585.0, 0.0))
    """K_vf: damping gain on −ż [N·s/m]; k1 [s/m²], k2 [s²/m²]."""

    leakage: float = 0.0
    """σ ≥ 0 [1/s]: σ-modification of every gain integral, İ = r sᵀ − σ I (0: the paper's law)."""

    def validate(self) -> None:
        """Raises ValueError naming the offending field and its value."""
        _validate_law(self, "W_pf", "W_If", ("d_f", "K_I", "K_pf", "K_vf"))

    def __post_init__(self) -> None:
        self.validate()


# ----------------------------------------------------------------------------------------------------------
# The one generic adaptation law
# ----------------------------------------------------------------------------------------------------------


class IntegralProportionalLaw:
    r"""Seraji's integral-plus-proportional law for a stack of gains, in forward-Euler discrete time.

    The gains [d | K_1 | … | K_q] are stacked column-wise into G (size×p, p = Σ widths; d has width 1 and
    regressor 1, a gain matrix has width ``size``), the regressors into σ = [1; s_1; …; s_q] (p). At sample k,
    with period h::

        G_k     = G(0) + k1 ⊙ I_k + k2 ⊙ (r_k σ_kᵀ)      (k1, k2: one rate per column block, i.e. per gain)
        u_k     = G_k σ_k
        I_{k+1} = I_k + h r_k σ_kᵀ,   I_0 = 0
        I_{k+1} = (1 − h σ_L) I_k + h r_k σ_kᵀ   with the optional σ-modification ("leakage" σ_L [1/s])

    The leakage is Ioannou's σ-modification, the discrete form of İ = r sᵀ − σ_L I: it bounds the slow drift
    of the gains under persistent small errors (noise, unmodelled terms) at the price of a small steady
    error; σ_L = 0 (the default) is the paper's law.

    i.e. for each gain K_k = K(0) + k1·I_k + k2·r_k s_kᵀ with I_k = Σ_{i<k} h r_i s_iᵀ, the discrete form of
    K(t) = K(0) + k1 ∫₀ᵗ r sᵀ dt + k2 r sᵀ (and d_k = d(0) + δ1 Σ_{i<k} h r_i + δ2 r_k).

    The law's state block is [I | G] (2·size·p entries, each matrix row-major): I_k is read from it and
    [I_{k+1} | G_k] written to the new block. All of it lives in the caller's arrays (the Context).

    Args:
        size: the length of r and of the law output (l, j or r), ≥ 1.
        gains: (name, AdaptiveGain, width) per column block, in the order of the regressor stack.
        period: the sampling period h [s], > 0.
        owner: a prefix naming the parameter set in error messages (e.g. "PositionLawParams").
    """

    def __init__(
        self,
        size: int,
        gains: Sequence[tuple[str, AdaptiveGain, int]],
        period: float,
        owner: str = "",
        leakage: float = 0.0,
    ):
        self.size = _check_size("size", size)
        self.h = _check_period(period)
        _check_number(f"{owner}.leakage" if owner else "leakage", leakage, minimum=0.0)
        if leakage * self.h >= 1.0:
            raise ValueError(f"{owner}.leakage = {leakage!r} must be < 1/period = {1.0 / self.h:g} [1/s]")
        self.decay = 1.0 - leakage * self.h
        """1 − hσ: the integrals' factor per sample (1 without leakage)."""
        self.names: tuple[str, ...] = tuple(name for name, _, _ in gains)
        self.widths: tuple[int, ...] = tuple(width for _, _, width in gains)
        blocks, k1, k2 = [], [], []
        for name, gain, width in gains:
            label = f"{owner}.{name}" if owner else name
            gain.validate(label)
            blocks.append(gain.initial_matrix(self.size, width, label))
            k1 += [float(gain.k1)] * width
            k2 += [float(gain.k2)] * width
        self.G0: np.ndarray = np.hstack(blocks)
        """G(0), size×p."""
        self.k1: np.ndarray = np.array(k1)
        """k1 per column of G (p)."""
        self.k2: np.ndarray = np.array(k2)
        """k2 per column of G (p)."""
        self.p: int = self.G0.shape[1]
        self.n: int = self.size * self.p
        """Number of entries of G (and of I); the state block has 2n."""
        # The rates and G(0) over the flattened (row-major) matrices.
        self._G0_flat = self.G0.ravel().copy()

    @property
    def initial_state(self) -> np.ndarray:
        """The block [I_0 | G(0)] = [0 | G(0)] (2n)."""
        return np.concatenate((np.zeros(self.n), self._G0_flat))

    def step(self, block: np.ndarray, r: np.ndarray, sigma: np.ndarray, block_new: np.ndarray) -> np.ndarray:
        """One sample: reads I_k from ``block``, writes [I_{k+1} | G_k] into ``block_new``, returns u_k.

        The kernel :func:`rrc_drake.kernels.laws.ip_law_step` (``block_new`` may be ``block``).

        Args:
            block: the state block [I_k | G_{k−1}] (2n), read only.
            r: the filtered error r_k (size; a float when size is 1).
            sigma: the stacked regressor σ_k (p).
            block_new: the state block to write (2n).

        Returns:
            u_k = G_k σ_k (size).
        """
        u = np.empty(self.size)
        r = np.atleast_1d(np.asarray(r, dtype=float))
        ip_law_step(block, block_new, self.G0, self.k1, self.k2, self.decay, self.h, r, sigma, u)
        return u

    def column_slices(self) -> dict[str, slice]:
        """The columns of G holding each named gain."""
        out, c = {}, 0
        for name, width in zip(self.names, self.widths, strict=True):
            out[name] = slice(c, c + width)
            c += width
        return out


# ----------------------------------------------------------------------------------------------------------
# Laws: how each equation builds r and σ from its inputs
# ----------------------------------------------------------------------------------------------------------


class _TrackingLaw:
    """The tracking law (4)/(19) on signals of size ``size``: regressors E, Ė, y_d, ẏ_d, ÿ_d.

    State block: [I | G] of its :class:`IntegralProportionalLaw`.
    """

    GAINS = ("d_p", "K_pp", "K_vp", "C", "B", "A")

    def __init__(
        self,
        size: int,
        params: PositionLawParams,
        input_names: Sequence[str],
        output_name: str,
        period: float,
    ):
        if not isinstance(params, PositionLawParams):
            raise TypeError(f"params must be a PositionLawParams (or ConstraintLawParams), got {params!r}")
        params.validate()
        self.size = size
        self.input_names = tuple(input_names)
        self.output_name = output_name
        self.W_p = float(params.W_p)
        self.W_v = float(params.W_v)
        gains = [(n, getattr(params, n), 1 if n == "d_p" else size) for n in self.GAINS]
        self.law = IntegralProportionalLaw(size, gains, period, type(params).__name__, params.leakage)
        self.state_size = 2 * self.law.n
        self.initial_state = self.law.initial_state
        self.matrix_offset = 0
        """Offset of [I | G] in this law's block."""
        law = self.law
        self._args = (self.W_p, self.W_v, law.G0, law.k1, law.k2, law.decay, law.h)
        self.gain_prefix = "o_" if output_name == "F_o" else ""

    def kernel_args(self) -> tuple:
        """(W_p, W_v, G0, k1, k2, decay, h): the constants :func:`rrc_drake.kernels.laws.tracking_law` takes
        after its per-sample inputs (the fused step packs them)."""
        return self._args

    def update(self, inputs: list[np.ndarray], z: np.ndarray, z_new: np.ndarray) -> np.ndarray:
        """Reads the inputs at t_k and the block z; writes the new block into z_new; returns u_k.

        The kernel :func:`rrc_drake.kernels.laws.tracking_law`.
        """
        u = np.empty(self.size)
        tracking_law(z, z_new, *inputs, *self._args, u)
        return u

    def vectors(self) -> list[tuple[str, int, int]]:
        """(name, offset, size) of the plain vectors in this law's block."""
        return []


class _ForceLaw:
    """The force law (5) on signals of size ``size``: regressors ∫E_f, E_f, −ż; output + P_d.

    State block: [X = ∫E_f (size) | I | G].
    """

    GAINS = ("d_f", "K_I", "K_pf", "K_vf")

    def __init__(
        self,
        size: int,
        params: ForceLawParams,
        input_names: Sequence[str],
        output_name: str,
        period: float,
    ):
        if not isinstance(params, ForceLawParams):
            raise TypeError(f"params must be a ForceLawParams, got {params!r}")
        params.validate()
        self.size = size
        self.input_names = tuple(input_names)
        self.output_name = output_name
        self.W_pf = float(params.W_pf)
        self.W_If = float(params.W_If)
        self.h = float(period)
        gains = [(n, getattr(params, n), 1 if n == "d_f" else size) for n in self.GAINS]
        self.law = IntegralProportionalLaw(size, gains, period, type(params).__name__, params.leakage)
        self.state_size = size + 2 * self.law.n
        self.initial_state = np.concatenate((np.zeros(size), self.law.initial_state))
        self.matrix_offset = size
        law = self.law
        self._args = (self.W_pf, self.W_If, law.G0, law.k1, law.k2, law.decay, law.h)
        self.gain_prefix = ""

    def kernel_args(self) -> tuple:
        """(W_pf, W_If, G0, k1, k2, decay, h): the constants :func:`rrc_drake.kernels.laws.force_law` takes
        after its per-sample inputs (the fused step packs them)."""
        return self._args

    def update(self, inputs: list[np.ndarray], z: np.ndarray, z_new: np.ndarray) -> np.ndarray:
        """Reads the inputs at t_k and the block z; writes the new block into z_new; returns u_k (+ P_d).

        The kernel :func:`rrc_drake.kernels.laws.force_law`.
        """
        u = np.empty(self.size)
        force_law(z, z_new, *inputs, *self._args, u)
        return u

    def vectors(self) -> list[tuple[str, int, int]]:
        """(name, offset, size) of the plain vectors in this law's block."""
        return [("int_E_f", 0, self.size)]


# ----------------------------------------------------------------------------------------------------------
# The LeafSystems
# ----------------------------------------------------------------------------------------------------------


def _check_size(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} = {value!r} must be an integer ≥ 1")
    return int(value)


def _check_period(period: object) -> float:
    _check_number("period", period, minimum=0.0, strict=True)
    return float(period)  # type: ignore[arg-type]


class _AdaptiveLawSystem(LeafSystem):
    """A discrete LeafSystem running a list of laws in ONE periodic discrete update.

    Every law declares its vector input ports (in ``input_names``) and its output port (``output_name``); the
    state layout is [u_1 | … | u_N | block_1 | … | block_N] (see the module docstring). Subclasses only choose
    the laws; ``combined_output_name`` adds a port with all outputs [u_1; …; u_N].
    """

    def __init__(
        self, laws: Sequence[_TrackingLaw | _ForceLaw], period: float, combined_output_name: str = ""
    ):
        super().__init__()
        self._h = _check_period(period)
        self._laws = tuple(laws)
        for law in self._laws:
            if law.law.h != self._h:
                raise ValueError(f"law period {law.law.h} differs from the system period {self._h}")
        names = [n for law in self._laws for n in law.input_names]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate input port names {names!r}")
        self._m = sum(law.size for law in self._laws)

        # Input ports, in law order; handles kept per law.
        self._law_ports: list[list[InputPort]] = [
            [self.DeclareVectorInputPort(name=n, size=law.size) for n in law.input_names]
            for law in self._laws
        ]

        # State slices: outputs first, then one block per law.
        self._u_slices: list[slice] = []
        self._z_slices: list[slice] = []
        c = 0
        for law in self._laws:
            self._u_slices.append(slice(c, c + law.size))
            c += law.size
        for law in self._laws:
            self._z_slices.append(slice(c, c + law.state_size))
            c += law.state_size
        x0 = np.concatenate([np.zeros(self._m), *[law.initial_state for law in self._laws]])
        self._n_state = x0.size
        self._x0 = x0
        self._state_index: DiscreteStateIndex = self.DeclareDiscreteState(BasicVector(x0))
        self._update_plan = tuple(
            zip(
                [law.update for law in self._laws],
                self._law_ports,
                self._u_slices,
                self._z_slices,
                strict=True,
            )
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=self._h, offset_sec=0.0, update=self._Update)
        # The same update on demand (CalcForcedDiscreteVariableUpdate), e.g. to step a controller by hand.
        self.DeclareForcedDiscreteUpdateEvent(self._Update)

        # Outputs: the held u's (slices of the state), and the whole state.
        ticket = {self.xd_ticket()}
        for law, sl in zip(self._laws, self._u_slices, strict=True):
            self.DeclareVectorOutputPort(
                name=law.output_name,
                size=law.size,
                calc=self._MakeSliceCalc(sl),
                prerequisites_of_calc=ticket,
            )
        if combined_output_name:
            self.DeclareVectorOutputPort(
                name=combined_output_name,
                size=self._m,
                calc=self._MakeSliceCalc(slice(0, self._m)),
                prerequisites_of_calc=ticket,
            )
        self.DeclareStateOutputPort("adaptive_state", self._state_index)

    @property
    def period(self) -> float:
        """The sampling period h [s]."""
        return self._h

    @property
    def laws(self) -> tuple[_TrackingLaw | _ForceLaw, ...]:
        """The laws, in the order of the state layout (module docstring)."""
        return self._laws

    def _MakeSliceCalc(self, sl: slice):
        def calc(context: Context, output: BasicVector) -> None:
            output.SetFromVector(context.get_discrete_state(0).get_value()[sl])

        return calc

    @property
    def initial_state(self) -> np.ndarray:
        """The discrete state before the first sample: held outputs 0, integrals 0, gains G(0)."""
        return self._x0.copy()

    def _Update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = context.get_discrete_state(0).get_value()
        x_new = discrete_state.get_mutable_vector(0).get_mutable_value()
        for update, ports, u_sl, z_sl in self._update_plan:
            x_new[u_sl] = update([p.Eval(context) for p in ports], x[z_sl], x_new[z_sl])

    def step_laws(self, inputs: Sequence[Sequence[np.ndarray]], x: np.ndarray, x_new: np.ndarray) -> None:
        """The periodic update without ports: ``inputs`` per law, in the order of its input port names.

        Reads the state ``x`` (this system's layout) and writes the next state into ``x_new``, exactly as the
        periodic discrete update does with the port values; used by systems that own the laws' signals.
        """
        for (update, _, u_sl, z_sl), values in zip(self._update_plan, inputs, strict=True):
            x_new[u_sl] = update(values, x[z_sl], x_new[z_sl])

    def unpack_adaptive_state(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Splits a discrete-state vector (n,), or a log of them (n, N), into named arrays.

        Names: each law's held output ("F_p", "F_o", "F_f", "F_c"); per gain g ("d_p", "K_pp", …, "d_f",
        "K_I", …; the orientation law's gains carry the prefix "o_", e.g. "o_K_pp"),
        "g" is the gain G_k that produced the held output and "I_g" the integral I_{k+1} = Σ_{i≤k} h r_i s_iᵀ
        to be used at the next sample; "int_E_f" is X_{k+1} = Σ_{i≤k} h E_f,i.

        Returns:
            name → array of shape (size,) for vectors, (size, size) for gains, (size, 1) for d's; a log
            gets a trailing sample axis N.
        """
        x = np.asarray(x, dtype=float)
        if x.shape[:1] != (self._n_state,):
            raise ValueError(f"x has shape {x.shape}; expected ({self._n_state},) or ({self._n_state}, N)")
        tail = x.shape[1:]
        out: dict[str, np.ndarray] = {}
        for law, u_sl, z_sl in zip(self._laws, self._u_slices, self._z_slices, strict=True):
            out[law.output_name] = x[u_sl]
            for name, offset, size in law.vectors():
                a = z_sl.start + offset
                out[name] = x[a : a + size]
            a = z_sl.start + law.matrix_offset
            n, shape = law.law.n, (law.size, law.law.p, *tail)
            I, G = x[a : a + n].reshape(shape), x[a + n : a + 2 * n].reshape(shape)
            prefix = law.gain_prefix  # "o_" for the orientation law: its gains share the position law's names
            for gain, cols in law.law.column_slices().items():
                out[f"{prefix}{gain}"] = G[:, cols]
                out[f"I_{prefix}{gain}"] = I[:, cols]
        return out


_POSITION_INPUTS = ("x_d", "xdot_d", "xddot_d", "x", "xdot")
_FORCE_INPUTS = ("P_d", "P", "zdot")


class AdaptivePositionController(_AdaptiveLawSystem):
    """Seraji's adaptive position law (4), discrete with period h.

    F_p = d_p + K_pp E_p + K_vp Ė_p + C x_d + B ẋ_d + A ẍ_d, E_p = x_d − x, r_p = W_p E_p + W_v Ė_p, every
    gain adapted by :class:`IntegralProportionalLaw` (see the module docstring for timing and layout).

    Input ports (size l): "x_d", "xdot_d", "xddot_d" [m, m/s, m/s²], "x", "xdot" [m, m/s].
    Output ports: "F_p" (l) [N], "adaptive_state" (the whole discrete state).
    """

    _INPUTS = _POSITION_INPUTS
    _OUTPUT = "F_p"
    _PARAMS: type[PositionLawParams] = PositionLawParams

    def __init__(self, l: int, params: PositionLawParams | None = None, period: float = 1e-3):
        size = _check_size("l", l)
        params = self._PARAMS() if params is None else params
        super().__init__([_TrackingLaw(size, params, self._INPUTS, self._OUTPUT, period)], period)


class AdaptiveConstraintController(AdaptivePositionController):
    """The constraint law (19): the position law on ψ ∈ R^r with the defaults :class:`ConstraintLawParams`.

    F_c = d_p + K_pp E_c + K_vp Ė_c + C ψ_d + B ψ̇_d + A ψ̈_d, E_c = ψ_d − ψ, r_c = W_p E_c + W_v Ė_c.

    Input ports (size r): "psi_d", "psidot_d", "psiddot_d", "psi", "psidot".
    Output ports: "F_c" (r), "adaptive_state".
    """

    _INPUTS = ("psi_d", "psidot_d", "psiddot_d", "psi", "psidot")
    _OUTPUT = "F_c"
    _PARAMS = ConstraintLawParams

    def __init__(self, r: int, params: PositionLawParams | None = None, period: float = 1e-3):
        size = _check_size("r", r)
        super().__init__(size, params, period)


class AdaptiveForceController(_AdaptiveLawSystem):
    """Seraji's adaptive force law (5), discrete with period h.

    F_f = d_f + K_I ∫E_f + K_pf E_f − K_vf ż + P_d, E_f = P_d − P, r_f = W_pf E_f + W_If ∫E_f.

    Input ports (size j): "P_d", "P" [N], "zdot" [m/s] (rate of z_C, positive into the wall).
    Output ports: "F_f" (j) [N], positive pushes into the wall; "adaptive_state".
    """

    def __init__(self, j: int, params: ForceLawParams | None = None, period: float = 1e-3):
        size = _check_size("j", j)
        params = ForceLawParams() if params is None else params
        super().__init__([_ForceLaw(size, params, _FORCE_INPUTS, "F_f", period)], period)


_ORIENTATION_INPUTS = ("o_d", "odot_d", "oddot_d", "o", "odot")


def _check_part(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} = {value!r} must be an integer ≥ 0")
    return int(value)


class AdaptiveCartesianController(_AdaptiveLawSystem):
    """The Cartesian controller (6): F = [F_p; F_o; F_f] from laws (4) and (5) in ONE discrete update.

    The position subspace (size l) holds l_p translational axes and l_o = ``num_orientation`` orientation
    axes; each has its own position law (4) because their units differ (m and N against rad and N·m).
    The orientation law tracks x_o → 0 (its desired values o_d, ȯ_d, ö_d are 0 for a held orientation; see
    :mod:`rrc_drake.kinematics`). Any split with m = l + j ≥ 1 works: a subspace of size 0 has no law and no
    ports (a pure position task has j = 0, a pure force task l = 0).

    Input ports: "x_d", "xdot_d", "xddot_d", "x", "xdot" (l_p); "o_d", "odot_d", "oddot_d", "o", "odot"
    (l_o); "P_d", "P", "zdot" (j).
    Output ports: "F" (m) [N, N·m], "F_p" (l_p), "F_o" (l_o), "F_f" (j), "adaptive_state".
    """

    def __init__(
        self,
        l: int,
        j: int,
        position_params: PositionLawParams | None = None,
        force_params: ForceLawParams | None = None,
        period: float = 1e-3,
        orientation_params: PositionLawParams | None = None,
        num_orientation: int = 0,
    ):
        l_ = _check_part("l", l)
        j_ = _check_part("j", j)
        l_o = _check_part("num_orientation", num_orientation)
        if l_o > l_:
            raise ValueError(f"num_orientation = {l_o} exceeds the position subspace l = {l_}")
        if l_ + j_ < 1:
            raise ValueError("the task needs at least one axis: l + j ≥ 1")
        self.l_p, self.l_o, self.j = l_ - l_o, l_o, j_
        position_params = PositionLawParams() if position_params is None else position_params
        orientation_params = OrientationLawParams() if orientation_params is None else orientation_params
        force_params = ForceLawParams() if force_params is None else force_params
        laws: list[_TrackingLaw | _ForceLaw] = []
        if self.l_p:
            laws.append(_TrackingLaw(self.l_p, position_params, _POSITION_INPUTS, "F_p", period))
        if self.l_o:
            laws.append(_TrackingLaw(self.l_o, orientation_params, _ORIENTATION_INPUTS, "F_o", period))
        if self.j:
            laws.append(_ForceLaw(self.j, force_params, _FORCE_INPUTS, "F_f", period))
        super().__init__(laws, period, combined_output_name="F")
        self._zeros_o = np.zeros(self.l_o)

    def law_inputs(
        self,
        x_d: np.ndarray,
        xdot_d: np.ndarray,
        xddot_d: np.ndarray,
        P_d: np.ndarray,
        y: np.ndarray,
        ydot: np.ndarray,
        P: np.ndarray,
    ) -> list[list[np.ndarray]]:
        """The inputs of :meth:`step_laws` from the samples: desired x_d… (l_p), P_d (j), y, ẏ (m), P (j)."""
        l_p, l = self.l_p, self.l_p + self.l_o
        inputs = []
        if self.l_p:
            inputs.append([x_d, xdot_d, xddot_d, y[:l_p], ydot[:l_p]])
        if self.l_o:
            zero = self._zeros_o  # a held orientation: x_o → 0 at rest
            inputs.append([zero, zero, zero, y[l_p:l], ydot[l_p:l]])
        if self.j:
            inputs.append([P_d, P, ydot[l:]])
        return inputs
