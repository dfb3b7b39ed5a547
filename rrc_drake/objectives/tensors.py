"""Exact derivative tensors of a serial revolute chain's tip kinematics, and the chain state at one θ.

Derivative tensors of a serial chain of revolute joints (world frame W, tip point E, angles θ [rad]).
With a_i the world unit axis of joint i and o_i a point on it, the columns of the tip Jacobian are
J_k = ∂p_WE/∂θ_k = a_k × (p_WE − o_k) [m/rad]. Joints are numbered from the base, so θ_l rotates a_k, o_k
only for l < k, with ∂a_k/∂θ_l = a_l × a_k. Then (Jacobi identity) ::

    ∂J_k/∂θ_l        = a_min(k,l) × J_max(k,l)                    (symmetric in k, l)
    ∂²J_k/∂θ_l∂θ_q   = a_s1 × (a_s2 × J_s3),  (s1 ≤ s2 ≤ s3) = sorted(k, l, q)   (symmetric in k, l, q)

(the second line is ∂/∂θ_q (a_i × J_j), i = min(k, l), j = max(k, l), by the product rule). Only a_i and
J_k enter, so one spatial-Jacobian evaluation gives everything (the angular rows of the tip's spatial Jacobian
are the a_i). Task-frame (constraint frame C) versions are R_CW times these: J = R_CW J_W, etc.

Array layouts: J (m×n); dJ (m×n×n) with dJ[i, j, k] = ∂J[i, j]/∂θ_k; d2J (m×n×n×n) with
d2J[i, j, k, q] = ∂²J[i, j]/∂θ_k∂θ_q; grad (n,), hess (n×n); A (r×n); dA (r×n×n) with
dA[a, j, k] = ∂A[a, j]/∂θ_k; dg_dtheta (r×n).

Everything here is kinematics only (docs/paper.md): joint axes and the tip Jacobian; :class:`ChainState` holds
one θ's evaluation and :class:`SerialChainKinematics` builds it from a
:class:`~rrc_drake.kinematics.TaskKinematics`.
"""

from __future__ import annotations

import itertools
from functools import lru_cache

import numpy as np
from pydrake.multibody.tree import RevoluteJoint

from rrc_drake.kernels import objectives as kernels
from rrc_drake.kinematics import TaskKinematics

# _LEVI_CIVITA[k, r, c] = ε_{r k c}, so that skew(a)[r, c] = Σ_k a_k ε_{r k c} and skew(a) b = a × b.
_LEVI_CIVITA = np.zeros((3, 3, 3))
for _r, _k, _c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[_k, _r, _c] = 1.0
    _LEVI_CIVITA[_c, _r, _k] = -1.0
_LEVI_CIVITA_FLAT = _LEVI_CIVITA.reshape(3, 9)


def _skew(a: np.ndarray) -> np.ndarray:
    """skew(a) (n×3×3) with skew(a)[i] b = a_i × b, for a (n×3)."""
    return (a @ _LEVI_CIVITA_FLAT).reshape(-1, 3, 3)


@lru_cache(maxsize=64)
def _sorted_index_maps(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat gather indices for dJ (min(k,l)·n + max(k,l)) and d2J (sorted triple s1·n² + s2·n + s3)."""
    k, l = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    pair = np.minimum(k, l) * n + np.maximum(k, l)
    t = np.sort(np.stack(np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")), axis=0)
    triple = t[0] * n * n + t[1] * n + t[2]
    pair.setflags(write=False)
    triple.setflags(write=False)
    return pair, triple


@lru_cache(maxsize=64)
def _diagonal_index(n: int) -> np.ndarray:
    """idx[j, c] = flat index of X[j, c, j] in an (n, 3, n) array X."""
    j = np.arange(n)[:, None]
    idx = j * 3 * n + np.arange(3)[None, :] * n + j
    idx.setflags(write=False)
    return idx


def _check_axes_and_jacobian(a: np.ndarray, J_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(a, dtype=float)
    J_W = np.asarray(J_W, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"joint axes a must be n×3, got shape {a.shape}")
    if J_W.shape != (3, a.shape[0]):
        raise ValueError(f"tip Jacobian J_W must be 3×{a.shape[0]} (3×n), got shape {J_W.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(J_W))):
        raise ValueError("joint axes a and tip Jacobian J_W must be finite")
    return a, J_W


def tip_jacobian_derivatives(
    a: np.ndarray, J_W: np.ndarray, order: int = 2
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """World-frame derivatives of the tip Jacobian of a serial revolute chain, from axes and Jacobian.

    Args:
        a: world unit joint axes a_i (n×3), joints numbered from the base.
        J_W: world tip Jacobian J_W = ∂p_WE/∂θ (3×n) [m/rad], columns J_k = a_k × (p_WE − o_k).
        order: 1 for dJ only, 2 for dJ and d2J.

    Returns:
        dJ_W (3×n×n), dJ_W[c, k, l] = ∂J_W[c, k]/∂θ_l = (a_min(k,l) × J_max(k,l))_c [m/rad²], and
        d2J_W (3×n×n×n), d2J_W[c, k, l, q] = (a_s1 × (a_s2 × J_s3))_c with s = sorted(k, l, q) [m/rad³]
        (None if order < 2).
    """
    a, J_W = _check_axes_and_jacobian(a, J_W)
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    return _tip_jacobian_derivatives(a, J_W, order)


def _first_derivatives(a: np.ndarray, J_W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(skew(a) (n×3×3), C (n×3×n) with C[i, :, j] = a_i × J_j, dJ_W (3×n×n))."""
    n = a.shape[0]
    pair, _ = _sorted_index_maps(n)
    skew_a = _skew(a)
    C = skew_a @ J_W
    # dJ_W[c, k, l] = C[min, c, max]; gather from C laid out as (c, i·n + j).
    dJ_W = C.transpose(1, 0, 2).reshape(3, n * n)[:, pair]
    return skew_a, C, dJ_W


def _second_derivatives(skew_a: np.ndarray, C: np.ndarray) -> np.ndarray:
    """d2J_W (3×n×n×n): F[p, c, i, j] = (a_p × (a_i × J_j))_c by one matmul, gathered at sorted triples."""
    n = skew_a.shape[0]
    _, triple = _sorted_index_maps(n)
    F = (skew_a.reshape(3 * n, 3) @ C.transpose(1, 0, 2).reshape(3, n * n)).reshape(n, 3, n * n)
    return F.transpose(1, 0, 2).reshape(3, n * n * n)[:, triple]


def _tip_jacobian_derivatives(
    a: np.ndarray, J_W: np.ndarray, order: int
) -> tuple[np.ndarray, np.ndarray | None]:
    skew_a, C, dJ_W = _first_derivatives(a, J_W)
    return dJ_W, _second_derivatives(skew_a, C) if order >= 2 else None


def _contract_second_derivatives(
    a: np.ndarray, J_W: np.ndarray, skew_a: np.ndarray, C: np.ndarray, V: np.ndarray
) -> np.ndarray:
    """T[k, q] = Σ_l V_l · ∂²J_l/∂θ_k∂θ_q (n×n) in O(n²), without forming the n³ tensor: the compiled
    kernel :func:`rrc_drake.kernels.objectives.contract_second_derivatives` (its docstring has the sums).
    ``skew_a`` and ``C`` are accepted for the older signature and not used."""
    out = np.empty((a.shape[0], a.shape[0]))
    kernels.contract_second_derivatives(_c(a), _c(J_W), _c(V), out)
    return out


def _c(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float)


def tip_derivative_tensors(
    a: np.ndarray, o: np.ndarray, p_WE: np.ndarray, order: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """J_W, ∂J_W/∂θ and ∂²J_W/∂θ² of the tip of a serial revolute chain, exact, from a_i, o_i and p_WE.

    Args:
        a: world unit joint axes a_i (n×3), from the base outwards.
        o: world points o_i on the axes (n×3) [m].
        p_WE: world tip position (3,) [m].
        order: 1 or 2 (highest derivative of J computed).

    Returns:
        (J_W (3×n), dJ_W (3×n×n), d2J_W (3×n×n×n) or None); layouts as in the module docstring.
    """
    a = np.asarray(a, dtype=float)
    o = np.asarray(o, dtype=float)
    p_WE = np.asarray(p_WE, dtype=float)
    if o.shape != a.shape or p_WE.shape != (3,):
        raise ValueError(
            f"o must have the shape of a ({a.shape}) and p_WE shape (3,), got {o.shape} and {p_WE.shape}"
        )
    J_W = (_skew(a) @ (p_WE - o)[:, :, None])[:, :, 0].T
    dJ_W, d2J_W = tip_jacobian_derivatives(a, J_W, order)
    return J_W, dJ_W, d2J_W


def axis_derivatives(a: np.ndarray) -> np.ndarray:
    """∂a_k/∂θ_l (3×n×n), [:, k, l] = a_l × a_k for l < k and 0 otherwise: the θ-derivative of the angular-
    velocity Jacobian, whose columns are the world joint axes a_k (n×3) of a serial revolute chain."""
    n = a.shape[0]
    X = np.cross(a[None, :, :], a[:, None, :])  # X[k, l] = a_l × a_k
    X *= np.tri(n, n, -1)[:, :, None]
    return X.transpose(2, 0, 1)


class ChainState:
    """A serial revolute arm's kinematics at one θ: y, J (frame C), axes, and lazy derivative tensors.

    Attributes:
        q: θ (n,) [rad].
        y: y_C = f(θ) (m,) [m].
        J: J_C (m×n) [m/rad].
        a: world joint axes (n×3).
        J_W: world tip Jacobian (3×n) [m/rad].
        R_CW: the task rows' weights on the translational Jacobian (m×3): J = R_CW J_W + S_w Aᵀ.
        S_w: the task rows' weights on the angular-velocity Jacobian (m×3; its columns are the axes a_i),
            for orientation rows (:meth:`~rrc_drake.kinematics.TaskFrameConfig.task_rows`); None without.
    """

    __slots__ = (
        "J",
        "J_W",
        "R_CW",
        "S_w",
        "_C",
        "_d2J",
        "_d2J_W",
        "_dJ",
        "_dJ_W",
        "_skew_a",
        "a",
        "q",
        "y",
    )

    def __init__(
        self,
        q: np.ndarray,
        y: np.ndarray,
        J_W: np.ndarray,
        a: np.ndarray,
        R_CW: np.ndarray,
        J: np.ndarray | None = None,
        S_w: np.ndarray | None = None,
    ) -> None:
        self.q = q
        self.y = y
        self.J_W = J_W
        self.a = a
        self.R_CW = R_CW
        self.S_w = S_w
        if J is None:
            J = R_CW @ J_W if S_w is None else R_CW @ J_W + S_w @ a.T
        self.J = J
        self._dJ_W: np.ndarray | None = None
        self._skew_a: np.ndarray | None = None
        self._C: np.ndarray | None = None
        self._d2J_W: np.ndarray | None = None
        self._dJ: np.ndarray | None = None
        self._d2J: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.J.shape[1]

    @property
    def m(self) -> int:
        return self.J.shape[0]

    def _ensure(self, order: int) -> None:
        if self._dJ_W is None:
            self._skew_a, self._C, self._dJ_W = _first_derivatives(self.a, self.J_W)
        if order >= 2 and self._d2J_W is None:
            self._d2J_W = _second_derivatives(self._skew_a, self._C)

    @property
    def dJ_W(self) -> np.ndarray:
        """∂J_W/∂θ (3×n×n) [m/rad²]."""
        self._ensure(1)
        return self._dJ_W

    @property
    def d2J_W(self) -> np.ndarray:
        """∂²J_W/∂θ² (3×n×n×n) [m/rad³]."""
        self._ensure(2)
        return self._d2J_W

    @property
    def dJ(self) -> np.ndarray:
        """∂J_C/∂θ (m×n×n) [m/rad²], dJ[i, j, k] = ∂J[i, j]/∂θ_k."""
        if self._dJ is None:
            n = self.n
            self._dJ = np.empty((self.m, n, n))
            kernels.first_derivatives(self.a_c, self.J_W_c, self.R_c, self._dJ)
            if self.S_w is not None:
                self._dJ += (self.S_w @ axis_derivatives(self.a).reshape(3, n * n)).reshape(self.m, n, n)
        return self._dJ

    def _translational_only(self, what: str) -> None:
        if self.S_w is not None:
            raise ValueError(
                f"{what} of orientation rows are not implemented (manipulability needs them); with "
                "task_frame.orientation_axes use the 'posture' or 'joint_limits' objective"
            )

    @property
    def d2J(self) -> np.ndarray:
        """∂²J_C/∂θ² (m×n×n×n) [m/rad³]."""
        self._translational_only("second derivatives ∂²J/∂θ²")
        if self._d2J is None:
            self._ensure(2)
            n = self.n
            self._d2J = (self.R_CW @ self._d2J_W.reshape(3, n**3)).reshape(self.m, n, n, n)
        return self._d2J

    def contract_d2J(self, M: np.ndarray) -> np.ndarray:
        """Σ_ij M[i, j] ∂²J[i, j]/∂θ_k∂θ_q (n×n), for M (m×n): the O(n²) kernel, never the n³ tensor."""
        self.require_second_derivatives()
        V = M.T @ self.R_CW  # V_l = R_CWᵀ M[:, l] (n×3)
        return _contract_second_derivatives(self.a, self.J_W, None, None, V)

    def require_second_derivatives(self) -> None:
        """Raises ValueError for orientation rows, whose second derivatives are not implemented."""
        self._translational_only("second derivatives ∂²J/∂θ²")

    @property
    def a_c(self) -> np.ndarray:
        """``a`` as a C-contiguous array (the kernels' layout)."""
        return _c(self.a)

    @property
    def J_W_c(self) -> np.ndarray:
        return _c(self.J_W)

    @property
    def R_c(self) -> np.ndarray:
        return _c(self.R_CW)


class SerialChainKinematics:
    """Exact θ-derivatives of a serial revolute arm's tip kinematics in the constraint frame.

    Wraps a :class:`~rrc_drake.kinematics.TaskKinematics` (its plant, tip frame and constraint frame) and
    reads its evaluation (:meth:`~rrc_drake.kinematics.TaskKinematics.evaluate`, one ``SetPositions`` +
    ``CalcJacobianSpatialVelocity`` + ``CalcPointsPositions``, memoized there), so a sensor, an F→T map and
    a kinematic constraint built on one TaskKinematics share θ_k's plant evaluation. The angular rows of the
    tip's spatial Jacobian are the world joint axes a_i, the translational rows are J_W, and every derivative
    tensor follows from them (module docstring). The ChainState for the last θ is memoized.

    Raises:
        ValueError: if the arm's joints are not n revolute joints forming a chain from the base to the tip
            frame in velocity-index order.
    """

    def __init__(self, kinematics: TaskKinematics) -> None:
        plant = kinematics.plant
        self.kinematics = kinematics
        self.plant = plant
        self.n = kinematics.n
        self.m = kinematics.m
        # Without orientation rows J = R_CW J_W exactly as before; with them J = S_v J_W + S_w Aᵀ.
        self.R_CW = kinematics.S_v if kinematics.l_o else kinematics.task_frame.R_CW
        self.S_w = kinematics.S_w if kinematics.l_o else None
        self.p_WCo = kinematics.task_frame.p_WCo
        self.tip = kinematics.tip
        joints = [
            plant.get_joint(i) for i in plant.GetJointIndices() if plant.get_joint(i).num_velocities() > 0
        ]
        joints.sort(key=lambda jnt: jnt.velocity_start())
        if len(joints) != self.n or not all(isinstance(jnt, RevoluteJoint) for jnt in joints):
            raise ValueError(
                "SerialChainKinematics needs an arm whose n moving joints are all revolute, got "
                f"{[type(jnt).__name__ for jnt in joints]}"
            )

        def welded(body) -> set:
            return {b.index() for b in plant.GetBodiesWeldedTo(body)} | {body.index()}

        for prev, nxt in itertools.pairwise(joints):
            if nxt.parent_body().index() not in welded(prev.child_body()):
                raise ValueError(
                    f"SerialChainKinematics needs a serial chain numbered from the base: joint "
                    f"{nxt.name()!r} does not hang from joint {prev.name()!r}'s child body"
                )
        if self.n and self.tip.body().index() not in welded(joints[-1].child_body()):
            raise ValueError(
                "SerialChainKinematics needs the tip frame on the last link "
                f"({joints[-1].child_body().name()!r}), got a frame on {self.tip.body().name()!r}"
            )
        self._last: ChainState | None = None

    def evaluate(self, q: np.ndarray) -> ChainState:
        """The :class:`ChainState` at θ = q (memoized on the last q)."""
        q = np.asarray(q, dtype=float)
        last = self._last
        if last is not None and q.shape == last.q.shape and q.tobytes() == last.q.tobytes():
            return last
        if q.shape != (self.n,):
            raise ValueError(f"joint positions θ must have size {self.n}, got shape {q.shape}")
        if not np.isfinite(q).all():
            raise ValueError(f"joint positions θ must be finite, got {q}")
        # The shared TaskKinematics evaluation (memoized there too): the sensor and the F→T map read the
        # same θ_k, so one plant evaluation serves them all.
        s = self.kinematics.evaluate(q)
        state = ChainState(s.q, s.y, s.Jv_WE, s.Jw_WE.T.copy(), self.R_CW, J=s.J, S_w=self.S_w)
        self._last = state
        return state
