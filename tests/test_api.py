"""The public API of the package: ``import bmh`` and the names it offers."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import bmh

ROOT = Path(__file__).resolve().parents[1]


def test_every_public_name_resolves_to_its_implementation():
    import bmh.calibration
    import bmh.criteria
    import bmh.model
    import bmh.rating
    import bmh.run
    import bmh.validation

    assert bmh.simulate is bmh.run.simulate and bmh.run_case is bmh.run.run_case
    assert bmh.load_model is bmh.model.load_model and bmh.load_case is bmh.model.load_case
    assert bmh.criteria_summary is bmh.criteria.criteria_summary and bmh.iso18571 is bmh.rating.iso18571
    assert bmh.load_targets is bmh.calibration.load_targets and bmh.validate is bmh.validation.validate
    for name in bmh.__all__:
        assert getattr(bmh, name) is not None, name
    assert set(bmh.__all__) <= set(dir(bmh))


def test_unknown_attribute_is_an_attribute_error():
    try:
        bmh.simulat  # noqa: B018
    except AttributeError as exc:
        assert "simulat" in str(exc)
    else:
        raise AssertionError("bmh.simulat resolved")


def test_version_is_the_project_version():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert bmh.__version__ == project["version"]


def test_cli_version_is_the_installed_metadata(capsys):
    # `bmh --version` reads the installed distribution (importlib.metadata), which the
    # editable install of the tests built from pyproject.toml's version
    from bmh.cli.main import main

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"bmh {project['version']}\n"


def test_import_bmh_is_light():
    # the API names are imported on first use: `import bmh` compiles nothing, plots nothing
    code = "import sys, bmh; print(sorted(m for m in ('numba', 'matplotlib', 'xarray', 'scipy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(ROOT / "src"), "PATH": ""})
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_simulate_through_the_package():
    res = bmh.simulate("bmh50m", "jari", criteria=False)
    assert isinstance(res, bmh.Result)
    assert res.summary["pulse"]["delta_v_kmh"] > 9.0


def test_py_typed_marks_the_package():
    # PEP 561: the marker sits in the package directory, next to __init__.py, and the
    # wheel ships it
    pkg = ROOT / "src" / "bmh"
    assert (pkg / "__init__.py").is_file() and (pkg / "py.typed").is_file()
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["bmh"]
    assert "py.typed" in data


def test_all_lists_exactly_the_lazy_names_and_the_errors():
    assert set(bmh.__all__) == set(bmh._LAZY) | {"BmhError", "InputError", "ModelDefinitionError",
                                                 "SimulationError", "__version__"}


def test_run_case_writes_a_readable_run_folder(tmp_path):
    import json

    import xarray as xr

    out = tmp_path / "run"
    res = bmh.run_case(out, plots=False, animation=False, criteria=False)
    with xr.open_dataset(out / "responses.nc", engine="h5netcdf") as ds:
        assert float(ds["t1_x_m"].min()) == res.summary["peaks"]["t1_x_m"]["min"]
        assert ds["t1_x_m"].attrs["units"] == "m"
    written = json.loads((out / "summary.json").read_text(encoding="utf-8"))  # numbers rounded for the file
    assert written["pulse"]["delta_v_kmh"] == pytest.approx(res.summary["pulse"]["delta_v_kmh"], rel=1e-6)
