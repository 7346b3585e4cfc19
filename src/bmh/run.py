"""Public entry points: simulate a case, and write a run directory.

``simulate`` returns an in-memory :class:`Result`; ``run_case`` also writes the run
directory (responses, summary, plots, animation) -- completely or not at all, and never at
the cost of files bmh did not write (:func:`bmh.fsutil.output_directory`).

Before a run: the pulse is checked for plausibility (:func:`bmh.env.pulse.check_pulse_plausible`),
the masses and inertias against anthropometry (:func:`bmh.model.plausibility.check_masses`),
the duration against :data:`MAX_DURATION_S`, the step of ``rk4`` against
:data:`RK4_MAX_DT_S`, and the output folder for permission and disk space. ``force=True``
(``--force``) runs anyway; the overridden refusals are listed in ``summary["warnings"]``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bmh import responses as resp
from bmh.case import Case, CaseSpec, Result
from bmh.env import pulse as pulse_mod
from bmh.errors import BmhError, InputError
from bmh.fsutil import output_directory, round_floats
from bmh.model.spec import EnvironmentSpec, ModelSpec

if TYPE_CHECKING:
    import xarray as xr

    from bmh.core import assemble

__all__ = ["MAX_DURATION_S", "RK4_MAX_DT_S", "Result", "check_case_plausible", "check_duration", "run_case",
           "simulate", "write_parameters_csv", "write_responses_csv", "write_summary_json"]


#: longest simulated time [s]. estimate: a rear-impact sled test is over in < 0.5 s; each
#: simulated second at the default 0.1 ms output is ~25 MB of files and ~35 s of integration
MAX_DURATION_S = 5.0
#: largest step of the rk4 integrator [s] for the shipped models. Explicit RK4 is stable
#: only while dt * lambda <= 2.785, lambda the fastest decay rate of the joint damping
#: (D x = lambda M x; bmh.core.stability). computed: the neck's damping schedule raises
#: lambda to 6.6e5 1/s (bmh50m, from 250 ms; limit 0.0042 ms), 7.5e5 (bmh05f, 0.0037 ms),
#: 7.8e5 (bmh50f, 0.0036 ms), 6.0e5 (bmh95m, 0.0047 ms). 0.0025 ms: below the smallest
#: with a 30 % margin for the posture's change of M (~1 %) and for the contacts, and a
#: divisor of the 0.1 ms output interval. (The earlier 0.02 ms was the limit of the first
#: estimate's neck damping, 0.0199 ms; after the calibration rk4 ran away at 0.02 ms at
#: 135 ms into the JARI run, at 0.01 ms at 220 ms.) tests/test_convergence.py checks it
#: against every shipped model and that rk4 converges to the euler answer.
RK4_MAX_DT_S = 2.5e-6
#: bytes written per output sample (responses.csv + responses.nc; measured: 1.15 kB per
#: sample for the JARI run) and for plots/animation
BYTES_PER_SAMPLE = 1200
BYTES_FIXED = 8_000_000

def expected_output_bytes(duration_s: float, output_interval_s: float) -> int:
    """Rough size of a run folder [bytes] (for the disk-space check before a run)."""
    return int(BYTES_FIXED + BYTES_PER_SAMPLE * (duration_s / output_interval_s + 1))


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
    pulse_sign: float = 1.0,
    force: bool = False,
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
    pulse_sign : {1, -1}
        Sign applied to the pulse (-1 for data whose x axis points rearward).
    force : bool
        Run even when a plausibility check refuses (pulse, masses, duration, rk4 step); the
        refusals are listed in ``summary["warnings"]``.
    """
    t0 = time.perf_counter()
    if not (isinstance(pulse_scale, (int, float)) and math.isfinite(pulse_scale) and pulse_scale >= 0):
        raise InputError(f"pulse_scale: {pulse_scale}, expected a number >= 0")
    if pulse_sign not in (1, -1):
        raise InputError(f"pulse sign: {pulse_sign}, expected 1 or -1")
    spec = CaseSpec(str(model), str(environment), pulse=pulse, pulse_scale=pulse_scale,
                    overrides=tuple((overrides or {}).items()), warm_start=False, duration_s=duration_s,
                    dt_s=dt_s, output_interval_s=output_interval_s, integrator=integrator,
                    pulse_sign=pulse_sign, force=force)
    case = Case(spec)
    t_case = time.perf_counter() - t0
    result = case.result(criteria=criteria)
    result.timings_s["setup"] += t_case
    return result


def _rk4_failure_hint(cm: assemble.CoreModel, dt: float, duration: float) -> str:
    """What to say after an rk4 run ran away at the step dt [s]: this case's stability
    limit of the joint damping (bmh.core.stability), and a step below it -- never the step
    that just failed."""
    from bmh.core.stability import rk4_step_limit

    lim = rk4_step_limit(cm, duration)
    where = f"{lim.joint}'s damping, lambda = {lim.rate_1_s:.3g} 1/s at t = {lim.t_s * 1e3:.4g} ms"
    if dt > lim.dt_s:
        return (f"; rk4 is stable for this case only at dt < {lim.dt_s * 1e3:.3g} ms ({where}): pass a smaller "
                f"--dt, or use euler (damping implicit)")
    return (f"; dt = {dt * 1e3:.4g} ms is within this case's joint-damping limit of rk4 ({lim.dt_s * 1e3:.3g} ms, "
            f"{where}), so another law is too stiff for it (contacts, end stops): try --dt "
            f"{dt * 1e3 / 4:.3g}ms, or use euler")




def check_duration(duration_s: float) -> None:
    """Refuse a simulated time above :data:`MAX_DURATION_S` (not overridable: the memory of
    the run grows with it)."""
    if not duration_s <= MAX_DURATION_S:
        raise InputError(
            f"--duration {duration_s:.6g} s: expected at most {MAX_DURATION_S:g} s (a sled test is over "
            f"in < 0.5 s; each simulated second writes ~25 MB)")


def check_case_plausible(
    mspec: ModelSpec, espec: EnvironmentSpec, *, pulse: Any = None, pulse_scale: float = 1.0,
    duration_s: float | None = None, dt_s: float | None = None, integrator: str | None = None,
    force: bool = False,
) -> list[str]:
    """The checks before a run (see the module docstring): raise :class:`InputError` on the
    first refusal unless ``force``; return the refusals that ``force`` overrode."""
    from bmh.model.plausibility import check_masses

    warnings: list[str] = []
    check_duration(duration_s or espec.duration)
    step = dt_s or espec.dt
    if (integrator or espec.integrator) == "rk4" and step > RK4_MAX_DT_S * (1 + 1e-9):
        msg = (f"rk4 needs dt <= {RK4_MAX_DT_S * 1e3:g} ms for the shipped models (at {step * 1e3:.4g} ms it "
               f"runs away: explicit RK4 is stable only for dt < 2.785/lambda, and the neck's joint damping "
               f"on vertebrae of ~1.5e-4 kg m^2 decays at lambda up to 7.8e5 1/s); pass --dt "
               f"{RK4_MAX_DT_S * 1e3:g}ms, or use euler (damping implicit) at {espec.dt * 1e3:.4g} ms")
        if not force:
            raise InputError(msg + "; pass --force to run anyway")
        warnings.append(msg)
    duration = duration_s or espec.duration
    column = pulse_mod.pulse_unit_column(pulse) if isinstance(pulse, (str, Path)) else None
    if column is None and espec.pulse.name.startswith("csv:"):
        column = pulse_mod.pulse_unit_column(espec.pulse.name[4:])
    what = f"pulse {espec.pulse.name}" if pulse is None else (
        f"pulse file {str(pulse)!r}" if isinstance(pulse, (str, Path)) else "pulse")
    if pulse_scale == 0:  # no pulse on purpose (e.g. a settling run): nothing to check
        return warnings + check_masses(mspec, force=force, whole_occupant=not espec.root_fixed)
    _, problems = pulse_mod.check_pulse_plausible(
        np.asarray(espec.pulse.time_s), np.asarray(espec.pulse.accel_m_s2) * pulse_scale,
        what=what, run_duration_s=duration, column=column, force=force)
    warnings += problems
    warnings += check_masses(mspec, force=force, whole_occupant=not espec.root_fixed)
    return warnings


def write_responses_csv(ds: xr.Dataset, path: Path) -> None:
    """CSV with ``time_s`` and every channel of :data:`bmh.responses.CHANNELS`."""
    cols = ["time_s", *resp.CHANNELS]
    data = np.column_stack([ds[c].values for c in cols])
    units = ",".join(["s", *(ds[c].attrs["units"] for c in resp.CHANNELS)])
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.8g")
    path.with_name("responses_units.csv").write_text(",".join(cols) + "\n" + units + "\n", encoding="utf-8")


def write_parameters_csv(result: Result, path: Path) -> None:
    import csv

    with open(path, "w", newline="", encoding="utf-8") as fh:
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
    overwrite: bool = False,
    **kwargs: Any,
) -> Result:
    """Simulate and write ``out_dir`` (see :func:`bmh.fsutil.output_directory` for which
    folders may be written; ``overwrite`` writes into a folder holding other files, which
    are kept and listed in ``Result.output_notes``).

    The folder is checked before the simulation (files bmh did not write, permission, disk
    space for the requested duration). Files: ``responses.csv`` (+ ``responses_units.csv``),
    ``responses.nc``, ``summary.json``, ``parameters.csv``, ``plots/*.png``,
    ``animation.gif``, ``motion.png``, ``viewer.html`` (``viewer``: default as
    ``animation``) and the manifest ``.bmh-run.json``.
    """
    from bmh.model.load import load_environment

    duration, out_dt = kwargs.get("duration_s"), kwargs.get("output_interval_s")
    if duration is None or out_dt is None:
        try:
            espec = load_environment(environment)
        except (BmhError, OSError, ValueError):  # reported by simulate below, with the file's name
            espec = None
        duration = duration or (espec.duration if espec else 0.3)
        out_dt = out_dt or (espec.output_interval if espec else 1e-4)
    check_duration(duration)
    od = output_directory(out_dir, overwrite=overwrite, kind="run",
                          need_bytes=expected_output_bytes(duration, out_dt))
    result = simulate(model, environment, **kwargs)
    with od as tmp:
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
        write_summary_json(result.summary, tmp / "summary.json")
    result.output_notes = od.notes()
    return result


#: significant digits of the numbers in summary.json (float64 noise beyond them)
SUMMARY_DIGITS = 7


def write_summary_json(summary: Mapping[str, Any], path: Path) -> None:
    """summary.json: numbers rounded to :data:`SUMMARY_DIGITS` significant digits."""
    doc = round_floats(summary, SUMMARY_DIGITS)
    path.write_text(json.dumps(doc, indent=2, default=json_default, allow_nan=False) + "\n", encoding="utf-8")


def json_default(o: Any) -> Any:
    """JSON encoder for numpy scalars and arrays."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
