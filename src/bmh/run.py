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
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bmh import responses as resp
from bmh.case import Case, CaseSpec, Result
from bmh.checks import (  # the checks before a run (re-exported: they lived here)
    MAX_DURATION_S,
    RK4_MAX_DT_S,
    check_case_plausible,
    check_duration,
    check_time_options,
)
from bmh.errors import BmhError
from bmh.fsutil import output_directory, round_floats

if TYPE_CHECKING:
    import xarray as xr


__all__ = ["MAX_DURATION_S", "RK4_MAX_DT_S", "Result", "check_case_plausible", "check_duration",
           "check_time_options", "run_case", "simulate", "write_parameters_csv", "write_responses_csv",
           "write_responses_netcdf",
           "write_summary_json"]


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
    spec = CaseSpec(str(model), str(environment), pulse=pulse, pulse_scale=pulse_scale,
                    overrides=tuple((overrides or {}).items()), warm_start=False, duration_s=duration_s,
                    dt_s=dt_s, output_interval_s=output_interval_s, integrator=integrator,
                    pulse_sign=pulse_sign, force=force, at_rest=at_rest)
    case = Case(spec)
    t_case = time.perf_counter() - t0
    result = case.result(criteria=criteria)
    result.timings_s["setup"] += t_case
    return result


def write_responses_csv(ds: xr.Dataset, path: Path) -> None:
    """CSV with ``time_s``, every channel of :data:`bmh.responses.CHANNELS` and, for a case with
    muscle groups or a belt, each group's :data:`bmh.responses.MUSCLE_CHANNELS` and each belt
    segment's :data:`bmh.responses.BELT_CHANNELS` (columns ``<part>_<channel>``)."""
    cols = ["time_s", *resp.CHANNELS]
    arrays = [ds[c].values for c in cols]
    units_l = ["s", *(ds[c].attrs["units"] for c in resp.CHANNELS)]
    for dim, table in (("muscle_group", resp.MUSCLE_CHANNELS), ("belt_segment", resp.BELT_CHANNELS)):
        if dim not in ds.coords:
            continue
        for gi, g in enumerate(str(x) for x in ds[dim].values):
            for k in table:
                cols.append(f"{g}_{k}")
                arrays.append(ds[k].values[:, gi])
                units_l.append(ds[k].attrs["units"])
    data = np.column_stack(arrays)
    units = ",".join(units_l)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.8g")
    path.with_name("responses_units.csv").write_text(",".join(cols) + "\n" + units + "\n", encoding="utf-8")


def write_responses_netcdf(ds: xr.Dataset, path: Path) -> None:
    """responses.nc (NetCDF4/HDF5 through h5netcdf), without importing Dask's distributed.

    xarray's ``to_netcdf`` asks dask which scheduler is active, and dask, to tell whether a
    distributed ``Client`` is, imports the ``distributed`` package (~0.3 s of a warm
    ``bmh run``). When ``distributed`` was never imported in this process no ``Client`` can
    exist, so that import is refused for the duration of the write (dask and xarray catch
    the ImportError and take the local scheduler they would have found anyway); the file is
    the same. When ``distributed`` is already loaded, nothing is changed.
    """
    import sys

    names = ("distributed", "dask.distributed")
    block = not any(n in sys.modules for n in names)
    if block:
        for n in names:
            sys.modules[n] = None  # type: ignore[assignment]  # import -> ImportError
    try:
        ds.to_netcdf(path, engine="h5netcdf")
    finally:
        if block:
            for n in names:
                if n in sys.modules and sys.modules[n] is None:
                    del sys.modules[n]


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
    environment_note: str | None = None,
    **kwargs: Any,
) -> Result:
    """Simulate and write ``out_dir`` (see :func:`bmh.fsutil.output_directory` for which
    folders may be written; ``overwrite`` writes into a folder holding other files, which
    are kept and listed in ``Result.output_notes``).

    The folder is checked before the simulation (files bmh did not write, permission, disk
    space for the requested duration). Files: ``responses.csv`` (+ ``responses_units.csv``),
    ``responses.nc``, ``summary.json``, ``parameters.csv``, ``plots/*.png``,
    ``animation.gif``, ``motion.png``, ``viewer.html`` (``viewer``: default as
    ``animation``) and the manifest ``.bmh-run.json``. ``environment_note``: why this
    environment was used (e.g. ``bmh run --pulse X.csv`` without a case runs the JARI seat),
    written to ``summary["environment"]["note"]``.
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
    if environment_note:
        result.summary["environment"]["note"] = environment_note
    with od as tmp:
        t0 = time.perf_counter()
        data_files = (lambda: write_responses_csv(result.responses, tmp / "responses.csv"),
                      lambda: write_responses_netcdf(result.responses, tmp / "responses.nc"),
                      lambda: write_parameters_csv(result, tmp / "parameters.csv"))
        write_drawings(result, tmp, plots=plots, animation=animation,
                       viewer=animation if viewer is None else viewer,  # the viewer follows `animation` by default
                       before=data_files)
        result.timings_s["write"] = time.perf_counter() - t0
        write_summary_json(result.summary, tmp / "summary.json")
    result.output_notes = od.notes()
    return result


def write_drawings(result: Result, folder: Path, *, plots: bool, animation: bool, viewer: bool,
                   before: Sequence[Callable[[], Any]] = ()) -> None:
    """The drawn files of a run in ``folder``: ``plots/*.png`` (``plots``), ``animation.gif``
    and ``motion.png`` (``animation``), ``viewer.html`` (``viewer``); ``before``: other
    writers (the data files) called first.

    The response plots are the largest part (about half of a warm ``bmh run``); when there is
    other work to do and a second core, they are drawn in a forked child process while this
    one does the rest (:func:`_fork_available` says when). The files are the same either way;
    an error in the child is raised here, as it would have been raised serially.
    """
    ds, summary = result.responses, result.summary
    jobs: list[Callable[[], Any]] = []
    if animation or plots:
        from bmh import plots as plotmod  # matplotlib: imported before a fork, shared with the child

        if animation:
            jobs.append(lambda: plotmod.write_animation(ds, folder / "animation.gif"))
            jobs.append(lambda: plotmod.write_motion_strip(ds, folder / "motion.png"))
    if viewer:
        from bmh.viz.viewer import write_viewer

        jobs.append(lambda: write_viewer(ds, folder / "viewer.html", summary=summary))
    if plots:
        draw_plots = lambda: plotmod.write_plots(ds, folder / "plots", summary=summary)  # noqa: E731
        if (before or jobs) and _fork_available():
            child = _ForkedJob(draw_plots)
            try:
                for job in (*before, *jobs):
                    job()
            finally:
                child.wait()
            return
        jobs.insert(0, draw_plots)
    for job in (*before, *jobs):  # serially, in the order of the files' list
        job()


def _fork_available() -> bool:
    """Whether :func:`write_drawings` may fork: Linux (fork is the platform's process model;
    macOS system libraries are not fork-safe), at least two CPUs for this process and a core
    to spare (1-minute load average <= CPUs - 1), no other thread running (a fork copies only
    the calling thread: a lock held by another would stay held in the child), and not
    switched off by ``BMH_SERIAL_DRAWING=1``."""
    import os
    import threading

    if not sys.platform.startswith("linux") or os.environ.get("BMH_SERIAL_DRAWING", "") not in ("", "0"):
        return False
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not on Linux
        cpus = os.cpu_count() or 1
    try:
        busy = os.getloadavg()[0]
    except OSError:  # pragma: no cover - no load average
        busy = 0.0
    # a second process pays off only with a core to spare: on a busy machine the copied
    # memory and the child's own font caches cost more CPU (measured ~0.3 s) than it saves
    return cpus >= 2 and busy <= cpus - 1 and threading.active_count() == 1


class _ForkedJob:
    """``fn()`` run in a forked child process; :meth:`wait` joins it and raises its error.

    The child runs only ``fn`` and leaves with ``os._exit`` (no atexit handlers, no flush of
    the parent's buffers, the folder lock untouched); an exception is sent back pickled
    through a pipe (as text when it does not pickle)."""

    def __init__(self, fn: Callable[[], Any]) -> None:
        import os

        self._r, w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        self._pid = os.fork()
        if self._pid == 0:  # the child
            code = 0
            try:
                os.close(self._r)
                fn()
            except BaseException as exc:
                code = 1
                _send_exception(w, exc)
            finally:
                os._exit(code)
        os.close(w)

    def wait(self) -> None:
        import os
        import pickle

        with os.fdopen(self._r, "rb") as fh:
            payload = fh.read()
        _, status = os.waitpid(self._pid, 0)
        code = os.waitstatus_to_exitcode(status)
        if code == 0:
            return
        if payload:
            try:
                exc = pickle.loads(payload)
            except Exception:  # the text the child sent instead
                exc = None
            if isinstance(exc, BaseException):
                raise exc
            raise BmhError(f"drawing the response plots failed: {payload.decode('utf-8', 'replace')}")
        raise BmhError(f"drawing the response plots failed: the drawing process ended with code {code}")


def _send_exception(fd: int, exc: BaseException) -> None:
    import os
    import pickle

    try:
        data = pickle.dumps(exc)
        pickle.loads(data)  # it must come back whole, else send the text
    except Exception:
        data = f"{type(exc).__name__}: {exc}".encode()
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]
    os.close(fd)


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
