"""Compiled kernels (numba ``@njit(cache=True)``): each equation of the controller written once.

The LeafSystems (modular configuration) and the fused control system both call these functions; the
numpy-level wrappers in :mod:`rrc_drake.systems` and :mod:`rrc_drake.kinematics` only check inputs and
allocate outputs. Loops are written out instead of ``@``/``np.linalg``: numba's linear algebra needs SciPy's
BLAS, which this project does not depend on, and the matrices here are tiny (m ≤ 6, n ≤ a few tens).

- :mod:`~rrc_drake.kernels.laws`: Seraji's integral-plus-proportional law, position/constraint (4), (19)
  and force (5) forms.
- :mod:`~rrc_drake.kernels.chain`: the tip pose, the Jacobians and J̇θ̇ of a serial chain of revolute and
  prismatic joints from constants read off a MultibodyPlant.
- :mod:`~rrc_drake.kernels.trajectory`: the cosine and circle profiles.
- :mod:`~rrc_drake.kernels.linalg`: small dense products and solves.
- :mod:`~rrc_drake.kernels.constraint`: the optimality constraint (23) g = A ∂G/∂θ and ∂g/∂θ in one call.
- :mod:`~rrc_drake.kernels.dynamics`: the controller model's H, V_cc = C(θ, θ̇)θ̇ and G of the same chain
  (composite rigid bodies, Newton–Euler); its constants:
  :func:`rrc_drake.systems.dynamics_model.read_dynamics_constants`.

The first call of each kernel compiles it (LLVM); ``cache=True`` stores the machine code next to the
source, so later processes load it.

What keeps the cold compile short (measured on the fused step back to back on this 2-core machine, 53 s →
29 s, 22 s at its quickest; about 13 s of it is LLVM, 9 s numba's typing and lowering; ``NUMBA_OPT=0`` would
save only 3 s):

- no constant arguments to a compiled callee: numba types a constant as a literal and compiles the callee
  once per value (``_block(cf, ci, B_RHO)`` was compiled 21 times); pass the array, or make the helper
  ``inline="always"``;
- no slice assignment of an array (``x[a:b] = y``): its shape check compiles numba's string formatting
  into the kernel; use :func:`~rrc_drake.kernels.linalg.put` or a loop;
- one memory layout per argument (a Fortran-ordered 4×4 from Drake compiled the chain kernel twice);
- thin wrappers of the step inlined (``inline="always"``): each separately compiled function is optimized
  and code-generated again inside every caller;
- what only some runs need gets its own compiled call: map (18)'s constraint
  (:func:`~rrc_drake.kernels.step.constraint_step`) inside the step took every first run to 55 s.

May import: only other kernels (and numpy, numba).
"""

import os
from pathlib import Path

#: What ``make reproduce`` prints on a run that finds no compiled step in numba's cache.
FIRST_RUN_MESSAGE = (
    "First run: numba is compiling the controller's kernels to machine code (about 30 s on an idle 2-core "
    "machine, longer on a loaded one). It happens once: the code is cached ({where}) and later runs load it."
)


def cache_is_cold() -> bool:
    """Whether numba's cache holds no compiled fused step (:func:`rrc_drake.kernels.step.control_step`) yet,
    i.e. the next fast run compiles first (``NUMBA_CACHE_DIR``, else ``__pycache__`` beside the source)."""
    return not any(cache_folder().glob("step.control_step-*.nbi"))


def cache_folder() -> Path:
    """Where numba caches this package's kernels."""
    root = os.environ.get("NUMBA_CACHE_DIR")
    here = Path(__file__).resolve().parent
    if not root:
        return here / "__pycache__"
    # numba mirrors the source folder's absolute path under NUMBA_CACHE_DIR (without the drive/anchor)
    return Path(root) / here.relative_to(here.anchor)
