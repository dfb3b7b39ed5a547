"""rrc-drake: Cartesian position/force control of redundant robots (Colbaugh & Glass) on Drake.

Step 1 of the paper's partition, the model-free adaptive Cartesian controller, lives in
:mod:`rrc_drake.systems.adaptive`; step 2, the F→T maps, in :mod:`rrc_drake.systems.maps`. The plant (arm +
compliant wall) and closed-loop diagrams are built by :mod:`rrc_drake.diagrams`.
"""

from pathlib import Path

__version__ = "0.1.0"

#: The four-link arm of the paper's section 5 (SPEC §2).
FOUR_LINK_URDF: Path = Path(__file__).resolve().parent.parent / "models" / "four_link.urdf"
