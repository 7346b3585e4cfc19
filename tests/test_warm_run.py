"""A warm ``bmh run`` keeps Dask out of its process, and writes the same files.

Checked by invariants (which modules a process imported, and the NetCDF file read back
equal to the in-memory responses), never by timing: the speed is measured by
``benchmarks/startup.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

xr = pytest.importorskip("xarray")

SRC = Path(__file__).resolve().parents[1] / "src"

_CHILD = r"""
import json, sys
from pathlib import Path
mode, out = sys.argv[1], Path(sys.argv[2])
if mode == "hidden":
    from bmh.cli.commands_run import hide_dask_from_xarray
    assert hide_dask_from_xarray() is True
import bmh.run
r = bmh.run.simulate("bmh50m", "jari")
bmh.run.write_responses_netcdf(r.responses, out)
loaded = sorted({m.split(".")[0] + ("." + m.split(".")[1] if "." in m else "")
                 for m, v in sys.modules.items() if v is not None and (m == "dask" or m.startswith(("dask.", "distributed")))})
print(json.dumps({"loaded": loaded, "left_none": [m for m, v in sys.modules.items() if v is None and "distributed" in m]}))
"""


def _child(mode: str, out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    p = subprocess.run([sys.executable, "-c", _CHILD, mode, str(out)], capture_output=True, text=True, env=env,
                       timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_netcdf_same_with_and_without_dask(tmp_path: Path) -> None:
    plain = _child("plain", tmp_path / "plain.nc")
    hidden = _child("hidden", tmp_path / "hidden.nc")
    # without hiding, xarray still imports dask (it asks whether arrays are Dask arrays),
    # but writing the NetCDF file does not pull dask.distributed, and the refusal is undone
    assert "dask" in plain["loaded"]
    assert not any(m.startswith("distributed") or m == "dask.distributed" for m in plain["loaded"])
    assert plain["left_none"] == []
    # `bmh run` hides Dask: none of it is imported
    assert hidden["loaded"] == []
    with xr.open_dataset(tmp_path / "plain.nc", engine="h5netcdf") as a, \
            xr.open_dataset(tmp_path / "hidden.nc", engine="h5netcdf") as b:
        xr.testing.assert_identical(a.load(), b.load())
        assert a["t1_x_m"].attrs["units"] == "m" and a["time_s"].attrs["units"] == "s"


def test_netcdf_reads_back_as_the_responses(tmp_path: Path) -> None:
    import bmh.run

    r = bmh.run.simulate("bmh50m", "jari")
    path = tmp_path / "responses.nc"
    bmh.run.write_responses_netcdf(r.responses, path)
    assert sys.modules.get("dask.distributed", 0) is not None  # never left refused
    with xr.open_dataset(path, engine="h5netcdf") as back:
        xr.testing.assert_identical(back.load(), r.responses)


def test_hide_dask_is_a_no_op_once_dask_is_loaded() -> None:
    pytest.importorskip("dask")
    from bmh.cli.commands_run import hide_dask_from_xarray

    assert hide_dask_from_xarray() is False
    assert sys.modules["dask"] is not None


# --------------------------------------------------------------------------- drawing in a child process
@pytest.fixture(scope="module")
def jari_result():
    import bmh.run

    return bmh.run.simulate("bmh50m", "jari")


def _count_forks(monkeypatch) -> list[int]:
    """Count the os.fork calls (the child's own count stays in the child)."""
    if not hasattr(os, "fork"):
        pytest.skip("os.fork is not available on this platform (write_drawings is serial there)")
    calls = [0]
    real = os.fork

    def counting() -> int:
        calls[0] += 1
        return real()

    monkeypatch.setattr(os, "fork", counting)
    return calls


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_forked_drawing_writes_the_serial_files(jari_result, tmp_path, monkeypatch) -> None:
    import bmh.run

    forked, serial = tmp_path / "forked", tmp_path / "serial"
    forked.mkdir()
    serial.mkdir()
    forks = _count_forks(monkeypatch)
    monkeypatch.setattr(bmh.run, "_fork_available", lambda: True)  # whatever the machine's load
    bmh.run.write_drawings(jari_result, forked, plots=True, animation=True, viewer=True)
    assert forks == [1]
    monkeypatch.setattr(bmh.run, "_fork_available", lambda: False)
    bmh.run.write_drawings(jari_result, serial, plots=True, animation=True, viewer=True)
    assert forks == [1]
    a, b = _files(forked), _files(serial)
    assert sorted(a) == sorted(b) == ["animation.gif", "motion.png", "plots/fig11_t1.png", "plots/fig12_head.png",
                                      "plots/fig13_ic_spine.png", "plots/fig15_torso.png", "plots/pulse.png",
                                      "viewer.html"]
    for name in a:
        assert a[name] == b[name], name


def test_an_error_in_the_forked_plots_is_raised_here(jari_result, tmp_path, monkeypatch) -> None:
    import bmh.run
    import bmh.viz
    from bmh.errors import InputError

    monkeypatch.setattr(bmh.run, "_fork_available", lambda: True)
    forks = _count_forks(monkeypatch)

    def broken(*args, **kwargs):
        raise InputError("responses dataset lacks channel 'x' needed for the response plots")

    monkeypatch.setattr(bmh.viz, "write_plots", broken)
    monkeypatch.setattr("bmh.plots.write_plots", broken)
    with pytest.raises(InputError, match="lacks channel 'x'"):
        bmh.run.write_drawings(jari_result, tmp_path, plots=True, animation=False, viewer=True)
    assert forks == [1]
    assert (tmp_path / "viewer.html").is_file()  # the parent's part was drawn meanwhile


def test_serial_drawing_switch(monkeypatch) -> None:
    import bmh.run

    monkeypatch.setenv("BMH_SERIAL_DRAWING", "1")
    assert bmh.run._fork_available() is False


def test_hide_dask_is_a_no_op_once_xarray_is_loaded() -> None:
    from bmh.cli.commands_run import hide_dask_from_xarray

    assert "xarray" in sys.modules  # imported at the top of this file
    saved = {m: sys.modules.pop(m) for m in [m for m in sys.modules if m == "dask" or m.startswith("dask.")]}
    try:
        assert hide_dask_from_xarray() is False
        assert "dask" not in sys.modules
    finally:
        sys.modules.update(saved)
