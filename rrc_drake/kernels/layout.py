"""The fused step's packed constants: the layout of ``cf`` (floats) and ``ci`` (ints) and the step's status
codes, in one place for the writer (:class:`StepConstants`, filled by
:class:`rrc_drake.systems.fused.FusedControlSystem`) and the reader (:mod:`rrc_drake.kernels.step`).

``ci[:HEADER]`` holds the sizes and choices (the ``I_*`` indices), then one (offset, size) pair per named
float block of ``cf`` (the ``B_*`` indices: block b at ``ci[HEADER + 2b]``, ``ci[HEADER + 2b + 1]``), then
the int tail (the joints' kinds, at ``ci[I_KINDS]``).

The constants are plain module-level ints: numba reads them as compile-time constants of the kernels that
import them.
"""

import numpy as np

# -- the header of ``ci``: sizes and choices ------------------------------------------------------------
#: n joints, m task rows, l_p position rows, l_o orientation rows, j force rows, r = n − m (map (18)), k
#: motion rows of the tip (2 planar, 3 spatial).
I_N, I_M, I_LP, I_LO, I_J, I_R, I_K = 0, 1, 2, 3, 4, 5, 6
#: the map (``MAP_*``), gravity compensation, clipping to the effort limits, the force mode (0: τ_c, 1: P
#: given), the trajectory profile (``TRAJ_*``), a measured joint state, the chain kernel, force noise.
I_MAP, I_GRAVITY, I_CLIP, I_FORCE, I_TRAJ, I_MEASURED, I_CHAIN, I_NOISE = 7, 8, 9, 10, 11, 12, 13, 14
#: the circle profile's two position rows.
I_CIRCLE_A, I_CIRCLE_B = 15, 16
#: offsets in the discrete state of y, ẏ, P, ψ, the Cartesian controller, the constraint controller and the
#: monitor's chatter counters (T is at 0).
I_Y, I_YDOT, I_P, I_PSI, I_CTRL, I_CON, I_MON = 17, 18, 19, 20, 21, 22, 23
#: offset in ``ci`` of the joints' kinds (n ints, in the tail after the block table).
I_KINDS = 24
#: map (18)'s constraint: its objective's term count, its null-space basis, whether the task has orientation
#: rows.
I_CON_TERMS, I_CON_NULL, I_CON_ORIENT = 25, 26, 27
HEADER = 28

# -- the float blocks of ``cf`` ---------------------------------------------------------------------------
(
    B_XPRE,  # the chain kernel's constants: the joints' fixed transforms before them,
    B_AXES,  # their axes,
    B_XPOST,  # the fixed transforms after them,
    B_XTIP,  # the tip frame on the last body
    B_RCW,  # R_CW: world to constraint frame C
    B_PWC,  # p_WCo: C's origin in world
    B_ROW,  # R_OW: the orientation rows
    B_RD,  # R_d: the held orientation
    B_RC,  # R_c: the tip's motion rows (force from τ_c)
    B_RF,  # R_f: the force rows
    B_TRAJ,  # the trajectory profile's arguments
    B_PD0,  # P_d(0)
    B_PDOT,  # Ṗ_d
    B_LAW_P,  # law (4), position: [W_1, W_2, decay, h | G0 | k1 | k2]
    B_LAW_O,  # the orientation law, same layout
    B_LAW_F,  # law (5), force, same layout
    B_LAW_C,  # law (19), the constraint, same layout
    B_LIMITS,  # the runtime monitor: [max joint speed, max torque norm, max contact force]
    B_EFFORT,  # the effort limits (n)
    B_RHO,  # map (18)'s ρ
    B_CHATTER,  # the chatter check: [window, check saturation, check sign flips | effort (n)]
    B_CON_SV,  # map (18)'s constraint kernel (rrc_drake.objectives.constraint.pack_constraint): S_v,
    B_CON_SW,  # S_w,
    B_CON_TERMS,  # the objective's terms,
    B_CON_B,  # the projected basis B,
    B_CON_MAXCOND,  # the largest accepted condition number
) = range(26)
NUM_BLOCKS = 26

# -- choices ----------------------------------------------------------------------------------------------
#: I_MAP: (16), (18), (8), (15), (27).
MAP_JT, MAP_CONSTRAINED, MAP_MIN_TORQUE, MAP_MIN_KE, MAP_WP = 0, 1, 2, 3, 4
#: I_TRAJ: the cosine profile, the circle, a waypoint spline sampled by the caller.
TRAJ_COSINE, TRAJ_CIRCLE, TRAJ_WAYPOINTS = 0, 1, 2

# -- the step's status ------------------------------------------------------------------------------------
STATUS_OK = 0
#: The runtime monitor's limits passed (rrc_drake.systems.monitor): joint speed, torque norm, contact force.
STATUS_JOINT_SPEED, STATUS_TORQUE_NORM, STATUS_CONTACT_FORCE = 1, 2, 3
#: The joint state is not finite (NaN or inf).
STATUS_NOT_FINITE = 4
#: A model-based map's kernel failed with status s (rrc_drake.kernels.maps): STATUS_MAP_FAILED + s.
STATUS_MAP_FAILED = 10
#: A chatter stop: STATUS_CHATTER · kind + joint (kind of rrc_drake.kernels.monitor, joint 0-based).
STATUS_CHATTER = 1000


class StepConstants:
    """The writer of ``cf`` and ``ci`` (module docstring): header entries, named float blocks, the int
    tail; :meth:`pack` gives the two contiguous arrays the step reads."""

    def __init__(self) -> None:
        self.ints = np.zeros(HEADER + 2 * NUM_BLOCKS, dtype=np.int64)
        self._floats: list[np.ndarray] = []
        self._size = 0
        self._tail: list[np.ndarray] = []

    def header(self, index: int, value: int) -> None:
        self.ints[index] = int(value)

    def block(self, b: int, *values) -> None:
        """Float block b: the values (arrays, numbers), flattened row-major and concatenated."""
        flat = (
            np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in values]) if values else np.zeros(0)
        )
        self.ints[HEADER + 2 * b] = self._size
        self.ints[HEADER + 2 * b + 1] = flat.size
        self._floats.append(flat)
        self._size += flat.size

    def int_tail(self, values: np.ndarray) -> int:
        """Appends ints after the block table; returns their offset in ``ci``."""
        offset = self.ints.size + sum(t.size for t in self._tail)
        self._tail.append(np.asarray(values, dtype=np.int64))
        return offset

    def pack(self) -> tuple[np.ndarray, np.ndarray]:
        cf = np.concatenate(self._floats) if self._floats else np.zeros(0)
        return np.ascontiguousarray(cf), np.ascontiguousarray(np.concatenate([self.ints, *self._tail]))
