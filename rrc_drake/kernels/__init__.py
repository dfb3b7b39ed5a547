"""Compiled kernels (numba ``@njit(cache=True)``): each equation of the controller written once.

The LeafSystems (modular diagram) and the fused control system both call these functions; the numpy-level
wrappers in :mod:`rrc_drake.systems` and :mod:`rrc_drake.kinematics` only check inputs and allocate
outputs. Loops are written out instead of ``@``/``np.linalg``: numba's linear algebra needs SciPy's BLAS,
which this project does not depend on, and the matrices here are tiny (m ≤ 6, n ≤ a few tens).

- :mod:`~rrc_drake.kernels.laws`: Seraji's integral-plus-proportional law, position/constraint (4), (19)
  and force (5) forms.
- :mod:`~rrc_drake.kernels.chain`: the tip pose, the Jacobians and J̇θ̇ of a serial chain of revolute and
  prismatic joints from constants read off a MultibodyPlant.
- :mod:`~rrc_drake.kernels.trajectory`: the cosine and circle profiles.
- :mod:`~rrc_drake.kernels.linalg`: small dense products and solves.

The first call of each kernel compiles it (LLVM); ``cache=True`` stores the machine code next to the
source, so later processes load it.
"""
