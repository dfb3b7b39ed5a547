"""rrc-drake: Cartesian position/force control of redundant robots (Colbaugh & Glass) on Drake.

Step 1 of the paper's partition, the model-free adaptive Cartesian controller, lives in
:mod:`rrc_drake.systems.adaptive`; step 2, the F→T maps, in :mod:`rrc_drake.systems.maps`. The plant (arm +
compliant wall) and closed-loop diagrams are built by :mod:`rrc_drake.diagrams`.
"""

import importlib
from collections.abc import Callable
from pathlib import Path

__version__ = "0.1.0"


def _data_dir(name: str) -> Path:
    """models/ or examples/: in a source checkout (editable install) the top-level folder; in a regular
    install the package data rrc_drake/data/<name> (pyproject.toml maps the folders there)."""
    root = Path(__file__).resolve().parent.parent
    if (root / "pyproject.toml").is_file() and (root / name).is_dir():
        return root / name
    return Path(__file__).resolve().parent / "data" / name


#: The four-link arm of the paper's section 5 (docs/frames-and-signs.md): models/four_link.urdf.
FOUR_LINK_URDF: Path = _data_dir("models") / "four_link.urdf"

#: The paper's scenarios: examples/sim1a.yaml, sim1b.yaml, sim2.yaml.
EXAMPLES_DIR: Path = _data_dir("examples")


def lazy_names(package: str, public: dict[str, str]) -> tuple[Callable[[str], object], list[str]]:
    """(``__getattr__``, ``__all__``) of a package face whose names are imported on first use (PEP 562):
    importing one module of the package (e.g. a light one, from a process that must not load Drake) does not
    import the others. ``public`` maps each name to the module that defines it."""

    def attribute(name: str) -> object:
        if name in public:
            return getattr(importlib.import_module(public[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return attribute, sorted(public)
