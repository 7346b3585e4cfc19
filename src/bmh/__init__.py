"""bmh -- the biofidelic multi-body human (BMH) model for rear-impact sled simulation.

The public API (every CLI command is one of these calls away)::

    import bmh
    res = bmh.simulate("bmh50m", "jari", overrides={"joints.t3.stiffness": 600.0})
    res.responses["t1_x_m"]            # xarray, with units
    bmh.run_case("results/jari")       # simulate and write the run folder (bmh run)
    bmh.criteria_summary(res.responses)  # whiplash criteria (bmh criteria)

=======================  ===============================================================
``simulate``             one case in memory (:func:`bmh.run.simulate`)
``run_case``             simulate and write a run folder (:func:`bmh.run.run_case`)
``Result``               what ``simulate`` returns
``load_model``           a model file -> validated SI spec (:mod:`bmh.model`)
``load_environment``     an environment file -> validated SI spec
``load_case``            both, with ``--set``-style overrides
``criteria_summary``     NIC, Nkm, neck loads, ... of a responses dataset (:mod:`bmh.criteria`)
``iso18571``             ISO/TS 18571 rating of two signals (:mod:`bmh.rating`)
``cfc_filter``           SAE J211 / ISO 6487 channel-frequency-class filter (:mod:`bmh.signal`)
``load_targets``         a targets file, checked (:mod:`bmh.calibration.targets`)
``score``                a run summary against targets
``calibrate``            CMA-ES identification of parameters (bmh calibrate)
``validate``             the validation report folder (bmh validate)
``make_executor``        serial / process pool / Dask executor for many runs
``InputError`` ...       the error classes (:mod:`bmh.errors`)
=======================  ===============================================================

The names are imported on first use, so ``import bmh`` stays light (no Numba compile,
no plotting).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from bmh.errors import BmhError, InputError, ModelDefinitionError, SimulationError

if TYPE_CHECKING:
    __version__: str
    from bmh.calibration import load_targets, score
    from bmh.calibration.calibrate import calibrate
    from bmh.criteria import criteria_summary
    from bmh.model import load_case, load_environment, load_model
    from bmh.rating import iso18571
    from bmh.run import Result, run_case, simulate
    from bmh.signal import cfc_filter
    from bmh.study import make_executor
    from bmh.validation import validate

#: public name -> module that defines it
_LAZY = {
    "simulate": "bmh.run",
    "run_case": "bmh.run",
    "Result": "bmh.run",
    "load_model": "bmh.model",
    "load_environment": "bmh.model",
    "load_case": "bmh.model",
    "criteria_summary": "bmh.criteria",
    "iso18571": "bmh.rating",
    "cfc_filter": "bmh.signal",
    "load_targets": "bmh.calibration",
    "score": "bmh.calibration",
    "calibrate": "bmh.calibration",
    "validate": "bmh.validation",
    "make_executor": "bmh.study",
}

__all__ = [
    "BmhError",
    "InputError",
    "ModelDefinitionError",
    "Result",
    "SimulationError",
    "__version__",
    "calibrate",
    "cfc_filter",
    "criteria_summary",
    "iso18571",
    "load_case",
    "load_environment",
    "load_model",
    "load_targets",
    "make_executor",
    "run_case",
    "score",
    "simulate",
    "validate",
]


def _read_version() -> str:
    """The version of this source tree: its pyproject.toml when run from a checkout
    (src layout), else the installed distribution's metadata."""
    import tomllib
    from pathlib import Path

    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        project = tomllib.loads(pyproject.read_text(encoding="utf-8")).get("project", {})
        if project.get("name") == "bmh" and isinstance(project.get("version"), str):
            return str(project["version"])
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        pass
    from importlib import metadata  # only when installed (it imports email, zipfile, ...: ~40 ms)

    try:
        return metadata.version("bmh")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def __getattr__(name: str) -> Any:
    if name == "__version__":  # read on first use: `import bmh` reads no file
        version = _read_version()
        globals()["__version__"] = version
        return version
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'bmh' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
