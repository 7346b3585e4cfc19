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
import re
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from bmh import responses as resp
from bmh.core import assemble
from bmh.env import pulse as pulse_mod
from bmh.errors import BmhError, InputError, SimulationError
from bmh.fsutil import output_directory, round_floats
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
    #: lines the user should know about the output folder (files kept, stale folders removed)
    output_notes: list[str] = field(default_factory=list)


#: longest simulated time [s]. estimate: a rear-impact sled test is over in < 0.5 s; each
#: simulated second at the default 0.1 ms output is ~25 MB of files and ~35 s of integration
MAX_DURATION_S = 5.0
#: largest step of the rk4 integrator [s] for the shipped model. measured (this file's
#: history): rk4 runs away at 0.1 ms (62.4 ms into the JARI run) and at 0.05 ms runs to a
#: wrong answer (TS1 -54 deg instead of +21.8 deg); 0.02 ms matches 0.01 ms to 1e-6 deg
RK4_MAX_DT_S = 2e-5
#: bytes written per output sample (responses.csv + responses.nc; measured: 1.15 kB per
#: sample for the JARI run) and for plots/animation
BYTES_PER_SAMPLE = 1200
BYTES_FIXED = 8_000_000

# the equilibrium error of bmh.core quotes the solver's own words ("`ftol` termination
# condition is satisfied."), which say nothing to a user: they are dropped here
_SCIPY_WORDS = re.compile(r"(?<=of body weight): [^;)]*")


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
    at_rest: bool = False,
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
    at_rest : bool
        A run without a pulse on purpose (the seated occupant must stay where it is): the
        pulse is multiplied by 0 and not checked; ``pulse_scale`` must be left at 1 or be 0.
        Without it a zero pulse (``pulse_scale=0``) is refused like any implausible pulse.
    """
    t0 = time.perf_counter()
    if isinstance(pulse_scale, bool) or not (isinstance(pulse_scale, (int, float)) and math.isfinite(pulse_scale)
                                             and pulse_scale >= 0):
        raise InputError(f"pulse_scale: {pulse_scale!r}, expected a number >= 0")
    if at_rest:
        if pulse_scale not in (0, 1):
            raise InputError(f"pulse_scale: {pulse_scale!r} with at_rest, expected none (an at-rest run has no pulse)")
        pulse_scale = 0.0
    if pulse_sign not in (1, -1):
        raise InputError(f"pulse sign: {pulse_sign}, expected 1 or -1")
    check_time_options(dt_s, duration_s, output_interval_s)
    mspec, espec = load_case(model, environment, overrides=overrides, pulse=pulse)
    if dt_s is not None and output_interval_s is None:
        # the environment's output interval stays (a finer step does not mean finer output);
        # a step that does not divide it samples every whole number of steps above it
        out_dt = espec.output_interval
        k = out_dt / dt_s
        output_interval_s = out_dt if abs(k - round(k)) <= 1e-6 and round(k) >= 1 else dt_s * max(1, math.ceil(k - 1e-9))
    if (dt_s, duration_s, output_interval_s, integrator) != (None, None, None, None):
        from bmh.model.environment_file import CLI_SETTING_NAMES, check_sim_settings

        check_sim_settings(duration_s or espec.duration, dt_s or espec.dt, output_interval_s or espec.output_interval,
                           integrator or espec.integrator, names=CLI_SETTING_NAMES)
    warnings = check_case_plausible(
        mspec, espec, pulse=pulse, pulse_scale=pulse_scale * pulse_sign, duration_s=duration_s,
        dt_s=dt_s, integrator=integrator, force=force, at_rest=at_rest)
    duration = duration_s or espec.duration
    try:
        cm = assemble.build(mspec, espec, pulse_scale=pulse_scale * pulse_sign)
        assemble.equilibrate(cm)
        t1 = time.perf_counter()
        raw = assemble.run(cm, duration=duration_s, dt=dt_s, output_interval=output_interval_s,
                           integrator=integrator)
    except SimulationError as exc:
        msg = _SCIPY_WORDS.sub("", str(exc))
        used = integrator or espec.integrator
        if used == "rk4" and "numerical failure" in msg:
            msg += f"; rk4 needs dt <= {RK4_MAX_DT_S * 1e3:g} ms for this model (--dt {RK4_MAX_DT_S * 1e3:g}ms)"
        if msg != str(exc):
            raise SimulationError(msg) from None
        raise
    t2 = time.perf_counter()
    ds = resp.compute_responses(raw)
    summary = resp.summarize(ds, raw)
    a_used = np.asarray(espec.pulse.accel_m_s2) * pulse_scale * pulse_sign
    prep, _ = pulse_mod.pulse_problems(np.asarray(espec.pulse.time_s), a_used, run_duration_s=duration)
    summary["pulse"] = _pulse_summary(prep, summary.get("pulse", {}))
    summary["run"] = {
        "integrator": integrator or espec.integrator,
        "dt_s": dt_s or espec.dt,
        "duration_s": duration,
        "output_interval_s": output_interval_s or espec.output_interval,
        "pulse_scale": pulse_scale,
        "pulse_sign": pulse_sign,
        "force": bool(force),
        "at_rest": bool(at_rest),
        "overrides": {k: v for k, v in (overrides or {}).items()},
        "model_source": mspec.source_path,
        "environment_source": espec.source_path,
    }
    summary["warnings"] = warnings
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


def _pulse_summary(prep: dict[str, Any], old: Mapping[str, Any]) -> dict[str, Any]:
    from bmh.units import G0

    w, r = prep["window"], prep["record"]
    out = {"delta_v_kmh": w["delta_v"] * 3.6, "peak_accel_g": w["peak"] / G0,
           "mean_accel_g": w["mean"] / G0, "duration_s": w["duration"],
           "window_end_s": prep["window_end_s"]}
    if prep["record_end_s"] > (prep["window_end_s"] or 0.0):
        out["record"] = {"delta_v_kmh": r["delta_v"] * 3.6, "peak_accel_g": r["peak"] / G0,
                         "mean_accel_g": r["mean"] / G0, "duration_s": r["duration"],
                         "end_s": prep["record_end_s"]}
    if "definition" in old:
        out["definition"] = old["definition"] + " (over the simulated window)"
    return out


def check_time_options(dt_s: Any = None, duration_s: Any = None, output_interval_s: Any = None) -> None:
    """Refuse a time option (``--dt``, ``--duration``, ``--output-interval``; SI) that is
    not a finite number > 0 -- before anything divides by it."""
    for opt, v in (("--dt", dt_s), ("--duration", duration_s), ("--output-interval", output_interval_s)):
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise InputError(f"{opt} {v!r} s: expected a finite time > 0, e.g. {opt} "
                             + {"--dt": "0.1ms", "--duration": "300ms", "--output-interval": "0.1ms"}[opt])


def check_duration(duration_s: float, name: str = "--duration") -> None:
    """Refuse a simulated time above :data:`MAX_DURATION_S` (not overridable: the memory of
    the run grows with it); ``name``: the setting's name in the message."""
    if not duration_s <= MAX_DURATION_S:
        raise InputError(
            f"{name} {duration_s:.6g} s: expected at most {MAX_DURATION_S:g} s (a sled test is over "
            f"in < 0.5 s; each simulated second writes ~25 MB)")


def check_case_plausible(
    mspec: ModelSpec, espec: EnvironmentSpec, *, pulse: Any = None, pulse_scale: float = 1.0,
    duration_s: float | None = None, dt_s: float | None = None, integrator: str | None = None,
    force: bool = False, at_rest: bool = False,
) -> list[str]:
    """The checks before a run (see the module docstring): raise :class:`InputError` on the
    first refusal unless ``force``; return the refusals that ``force`` overrode.

    The pulse checked is the one the occupant feels: the environment's (or ``pulse``) times
    ``pulse_scale`` (sign included), so a scaled or overridden pulse meets the same limits.
    ``at_rest``: a run without a pulse on purpose (``pulse_scale`` 0, e.g. a settling
    check): the pulse is not checked. A zero pulse without ``at_rest`` is refused."""
    from bmh.model.environment_file import head_restraint_problems
    from bmh.model.plausibility import check_masses

    warnings: list[str] = []
    check_duration(duration_s or espec.duration, "--duration" if duration_s else "simulation.duration")
    step = dt_s or espec.dt
    if (integrator or espec.integrator) == "rk4" and step > RK4_MAX_DT_S * (1 + 1e-9):
        msg = (f"rk4 needs dt <= {RK4_MAX_DT_S * 1e3:g} ms for this model (at {step * 1e3:.4g} ms it runs away "
               f"or drifts: measured with bmh50m in jari, rk4 runs away at 0.1 ms and is wrong at 0.05 ms); "
               f"pass --dt {RK4_MAX_DT_S * 1e3:g}ms, or use euler at {espec.dt * 1e3:.4g} ms")
        if not force:
            raise InputError(msg + "; pass --force to run anyway")
        warnings.append(msg)
    duration = duration_s or espec.duration
    column = pulse_mod.pulse_unit_column(pulse) if isinstance(pulse, (str, Path)) else None
    if column is None and espec.pulse.name.startswith("csv:"):
        column = pulse_mod.pulse_unit_column(espec.pulse.name[4:])
    what = f"pulse {espec.pulse.name}" if pulse is None else (
        f"pulse file {str(pulse)!r}" if isinstance(pulse, (str, Path)) else "pulse")
    if pulse_scale != 1:
        what += f" scaled by {pulse_scale:g}"
    origin = ("csv" if isinstance(pulse, (str, Path)) or espec.pulse.name.startswith("csv:") else
              "array" if pulse is not None else "parametric")
    if at_rest:
        if pulse_scale != 0:
            raise InputError(f"pulse_scale: {pulse_scale:g} with at_rest, expected 0 (an at-rest run has no pulse)")
    else:
        _, problems = pulse_mod.check_pulse_plausible(
            np.asarray(espec.pulse.time_s), np.asarray(espec.pulse.accel_m_s2) * pulse_scale,
            what=what, run_duration_s=duration, column=column, origin=origin, force=force)
        warnings += problems
    warnings += check_masses(mspec, force=force, whole_occupant=not espec.root_fixed)
    hr_problems = head_restraint_problems(espec)
    if hr_problems and not force:
        more = f" ({len(hr_problems) - 1} more)" if len(hr_problems) > 1 else ""
        raise InputError(f"{hr_problems[0]}{more}; pass --force to run anyway")
    warnings += hr_problems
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
    check_time_options(kwargs.get("dt_s"), duration, out_dt)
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
    try:
        result = simulate(model, environment, **kwargs)
    except BaseException:
        od.close()  # nothing will be written: release the folder lock now
        raise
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
