"""Public entry points: simulate a case, and write a run directory.

``simulate`` returns an in-memory :class:`Result`; ``run_case`` also writes the run
directory (responses, summary, plots, animation) -- completely or not at all: everything
is written into a temporary sibling directory that replaces the target in one rename.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import xarray as xr

from bmh import responses as resp
from bmh.core import assemble
from bmh.errors import InputError
from bmh.fsutil import atomic_directory
from bmh.model import load_case
from bmh.model.spec import EnvironmentSpec, ModelSpec


@dataclass
class Result:
    """One simulated case."""

    model: ModelSpec
    environment: EnvironmentSpec
    responses: xr.Dataset
    summary: dict[str, Any]
    raw: assemble.RawResult = field(repr=False)
    timings_s: dict[str, float] = field(default_factory=dict)


def simulate(
    model: str | Path = "bmh50m",
    environment: str | Path = "jari",
    *,
    overrides: Mapping[str, Any] | None = None,
    pulse: Any = None,
    pulse_scale: float = 1.0,
    dt_s: float | None = None,
    duration_s: float | None = None,
    output_interval_s: float | None = None,
    integrator: str | None = None,
    criteria: bool = True,
) -> Result:
    """Simulate the occupant ``model`` in ``environment`` (built-in names or TOML paths).

    Parameters
    ----------
    overrides : mapping, optional
        ``{"joints.t3.stiffness": 600.0, ...}``: parameter paths of the model or
        environment file and new values (in the file's unit).
    pulse : path or (time_s, accel_m_s2), optional
        Replaces the environment's sled pulse.
    pulse_scale : float
        Factor on the sled acceleration (e.g. 35/9.3 for a 35 km/h version).
    dt_s, duration_s, output_interval_s, integrator : optional
        Override the environment's ``[simulation]`` settings (SI units).
    """
    t0 = time.perf_counter()
    mspec, espec = load_case(model, environment, overrides=overrides, pulse=pulse)
    if not (np.isfinite(pulse_scale) and pulse_scale >= 0):
        raise InputError(f"pulse_scale: {pulse_scale!r}, expected a number >= 0")
    cm = assemble.build(mspec, espec, pulse_scale=pulse_scale)
    assemble.equilibrate(cm)
    t1 = time.perf_counter()
    raw = assemble.run(cm, duration=duration_s, dt=dt_s, output_interval=output_interval_s,
                       integrator=integrator)
    t2 = time.perf_counter()
    ds = resp.compute_responses(raw)
    summary = resp.summarize(ds, raw)
    summary["run"] = {
        "integrator": integrator or espec.integrator,
        "dt_s": dt_s or espec.dt,
        "duration_s": duration_s or espec.duration,
        "output_interval_s": output_interval_s or espec.output_interval,
        "pulse_scale": pulse_scale,
        "overrides": {k: v for k, v in (overrides or {}).items()},
        "model_source": mspec.source_path,
        "environment_source": espec.source_path,
    }
    if criteria:
        try:
            from bmh.criteria import criteria_summary
        except ImportError:  # pragma: no cover - criteria module is part of the package
            criteria_summary = None
        if criteria_summary is not None:
            summary["criteria"] = criteria_summary(ds, strict=False)
    t3 = time.perf_counter()
    return Result(mspec, espec, ds, summary, raw,
                  {"setup": t1 - t0, "integrate": t2 - t1, "responses": t3 - t2})


def write_responses_csv(ds: xr.Dataset, path: Path) -> None:
    """CSV with ``time_s`` and every channel of :data:`bmh.responses.CHANNELS`."""
    cols = ["time_s", *resp.CHANNELS]
    data = np.column_stack([ds[c].values for c in cols])
    units = ",".join(["s", *(ds[c].attrs["units"] for c in resp.CHANNELS)])
    with open(path, "w") as fh:
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.8g")
    path.with_name("responses_units.csv").write_text(",".join(cols) + "\n" + units + "\n")


def write_parameters_csv(result: Result, path: Path) -> None:
    import csv

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["file", "path", "value", "unit", "source_class", "source"])
        for kind, params in (("model", result.model.parameters), ("environment", result.environment.parameters)):
            for p in params:
                w.writerow([kind, p.path, json.dumps(p.value), p.unit, p.source_class, p.source])


def run_case(
    out_dir: str | Path,
    model: str | Path = "bmh50m",
    environment: str | Path = "jari",
    *,
    plots: bool = True,
    animation: bool = True,
    viewer: bool | None = None,
    **kwargs: Any,
) -> Result:
    """Simulate and write ``out_dir`` (replaced as a whole; see module docstring).

    Files: ``responses.csv`` (+ ``responses_units.csv``), ``responses.nc``, ``summary.json``,
    ``parameters.csv``, ``plots/*.png``, ``animation.gif``, ``motion.png``, ``viewer.html``
    (``viewer``: default as ``animation``).
    """
    result = simulate(model, environment, **kwargs)
    with atomic_directory(out_dir) as tmp:
        t0 = time.perf_counter()
        write_responses_csv(result.responses, tmp / "responses.csv")
        result.responses.to_netcdf(tmp / "responses.nc", engine="h5netcdf")
        write_parameters_csv(result, tmp / "parameters.csv")
        if plots or animation:
            from bmh import plots as plotmod

            if plots:
                plotmod.write_plots(result.responses, tmp / "plots")
            if animation:
                plotmod.write_animation(result.responses, tmp / "animation.gif")
                plotmod.write_motion_strip(result.responses, tmp / "motion.png")
        if animation if viewer is None else viewer:  # the viewer follows `animation` by default
            from bmh.viz.viewer import write_viewer

            write_viewer(result.responses, tmp / "viewer.html")
        result.timings_s["write"] = time.perf_counter() - t0
        (tmp / "summary.json").write_text(json.dumps(result.summary, indent=2, default=json_default) + "\n")
    return result


def json_default(o: Any) -> Any:
    """JSON encoder for numpy scalars and arrays."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
