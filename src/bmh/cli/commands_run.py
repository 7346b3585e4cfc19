"""`bmh run` and `bmh model show`."""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import tomllib
from collections.abc import Iterator
from typing import Any

import click

from bmh.errors import InputError

_DUR = re.compile(r"^\s*([0-9.eE+-]+)\s*(ms|s)\s*$")


def parse_duration(text: str, option: str) -> float:
    """'0.1ms' / '300 ms' / '0.3s' -> seconds. A unit is required."""
    m = _DUR.match(text)
    if not m:
        raise InputError(f"{option} {text!r}: expected a number with a unit, e.g. 0.1ms or 0.3s")
    try:
        v = float(m.group(1))
    except ValueError:
        raise InputError(f"{option} {text!r}: expected a number with a unit, e.g. 0.1ms") from None
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{option} {text!r}: expected a finite time > 0 with a unit, e.g. 0.1ms or 0.3s")
    return v * (1e-3 if m.group(2) == "ms" else 1.0)


def parse_set(items: tuple[str, ...]) -> dict[str, object]:
    """KEY=VALUE pairs; VALUE is read as a TOML value (number, [a, b], "text")."""
    out: dict[str, object] = {}
    for it in items:
        if "=" not in it:
            raise InputError(f"--set {it!r}: expected KEY=VALUE, e.g. joints.t3.stiffness=600")
        key, val = it.split("=", 1)
        key = key.strip()
        if not key:
            raise InputError(f"--set {it!r}: empty KEY")
        try:
            out[key] = tomllib.loads(f"v = {val.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = val.strip()
    return out


@contextlib.contextmanager
def stdout_may_close() -> Iterator[None]:
    """Report lines to a reader that may stop early (``bmh run ... | head -1``): a closed
    stdout (BrokenPipeError) ends the report quietly -- the results are already written, so
    it is not an error. (Left alone, click turns it into exit code 1 without a word.) The
    rest of the output goes to /dev/null, so the interpreter's final flush cannot fail."""
    try:
        yield
    except BrokenPipeError:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
        except (OSError, ValueError):  # pragma: no cover - no file descriptor behind sys.stdout
            pass


def hide_dask_from_xarray() -> bool:
    """Make this process look to xarray as if Dask were not installed (``bmh run`` only).

    A single run creates no Dask arrays, yet xarray imports dask (and dask.array on the first
    variable it builds, dask.distributed when writing a NetCDF file) to ask whether an array
    is one: ~0.5 s of a warm ``bmh run`` of 1-2 s. xarray supports running without Dask and
    takes exactly the NumPy paths it takes for NumPy data with Dask installed, so the results
    and files are the same. Done only when neither dask nor xarray is imported yet (xarray
    remembers whether dask is installed; ``main([...])`` called in a process that already
    uses them changes nothing); returns whether it was done. A ``None`` in ``sys.modules``
    makes ``import dask`` raise ImportError.
    """
    if any(m in ("dask", "xarray") or m.startswith(("dask.", "xarray.")) for m in sys.modules):
        return False
    sys.modules["dask"] = None  # type: ignore[assignment]
    return True


def register(cli: click.Group) -> None:
    @cli.command("run")
    @click.argument("case", required=False, default=None)
    @click.option("--out", "out", required=True, type=click.Path(), help="Run folder to write: new, empty or written by bmh before (then replaced).")
    @click.option("--overwrite", is_flag=True, help="Write into a folder holding other files too (bmh replaces only its own files and keeps the others).")
    @click.option("--force", is_flag=True, help="Run even if a plausibility check of the pulse, masses or rk4 step refuses (recorded in summary.json).")
    @click.option("--pulse-sign", "pulse_sign", type=click.Choice(["1", "-1"]), default="1", show_default=True, help="Sign applied to the pulse: -1 for data whose x axis points rearward.")
    @click.option("--model", "model", default=None, help="Occupant model: built-in name or TOML file [default: the one the environment names, else bmh50m].")
    @click.option("--env", "env", default=None, help="Environment TOML file (instead of a built-in CASE).")
    @click.option("--pulse", "pulse", default=None, type=click.Path(dir_okay=False), help="Sled pulse CSV: time_s and accel_x_m_s2 or accel_x_g.")
    @click.option("--pulse-scale", "pulse_scale", default=1.0, type=float, show_default=True, help="Factor on the sled acceleration.")
    @click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a parameter by its TOML path (value in the file's unit). Repeatable.")
    @click.option("--dt", "dt", default=None, help="Integration step with unit, e.g. 0.05ms.")
    @click.option("--duration", "duration", default=None, help="Simulated time with unit, e.g. 300ms.")
    @click.option("--output-interval", "output_interval", default=None, help="Sampling interval of the responses, e.g. 0.1ms (default: the environment's, 0.1 ms for jari, also with --dt).")
    @click.option("--integrator", type=click.Choice(["euler", "rk4"]), default=None, help="Time integrator (default: the environment's).")
    @click.option("--no-plots", is_flag=True, help="Do not write plots/.")
    @click.option("--no-animation", is_flag=True, help="Do not write animation.gif / motion.png.")
    def run_cmd(case, out, overwrite, force, pulse_sign, model, env, pulse, pulse_scale, sets, dt, duration, output_interval, integrator, no_plots, no_animation):
        """Simulate a case and write DIR: responses.csv/.nc, summary.json, plots, animation.

        CASE is a built-in environment (jari, generic_seat). Without CASE, --env or --pulse is needed
        (--pulse alone runs the JARI seat with that pulse).
        """
        hide_dask_from_xarray()
        from bmh.run import run_case

        if case is not None and env is not None:
            raise InputError("give either CASE or --env, not both")
        environment = env or case
        seat_note = None
        if environment is None:
            if pulse is None:
                raise InputError("nothing to run: give a CASE (e.g. jari), --env FILE or --pulse FILE")
            environment = "jari"
            seat_note = (f"no CASE or --env given: the seat is the built-in JARI rigid seat (jari: rigid seat, "
                         f"no head restraint, no belt) with the pulse {os.path.basename(pulse)}; give a CASE "
                         "(e.g. generic_seat) or --env FILE for another seat")
        if model is None:  # the model the environment is built for (head_neck: the head-neck model)
            from bmh.model.load import default_model

            model = default_model(environment)
        kwargs = dict(
            overrides=parse_set(sets), pulse=pulse, pulse_scale=pulse_scale,
            dt_s=parse_duration(dt, "--dt") if dt else None,
            duration_s=parse_duration(duration, "--duration") if duration else None,
            output_interval_s=parse_duration(output_interval, "--output-interval") if output_interval else None,
            integrator=integrator, pulse_sign=int(pulse_sign), force=force,
        )
        res = run_case(out, model, environment, plots=not no_plots, animation=not no_animation,
                       overwrite=overwrite, environment_note=seat_note, **kwargs)
        with stdout_may_close():
            _report_run(res, out)


    @cli.group("model")
    def model_grp():
        """Inspect the model definition."""

    @model_grp.command("show")
    @click.option("--model", "model", default="bmh50m", show_default=True, help="Occupant model: built-in name or TOML file.")
    @click.option("--env", "env", default="jari", show_default=True, help="Environment: built-in name or TOML file.")
    @click.option("--source-class", "source_class", default=None, type=click.Choice(["seed", "src", "derived", "estimate", "calibrated", "user"]), help="Only parameters of this source class.")
    @click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Apply overrides before showing.")
    def show_cmd(model, env, source_class, sets):
        """Print the parameter table (path, value, unit, source)."""
        from bmh.model import load_case

        mspec, espec = load_case(model, env, overrides=parse_set(sets))
        rows = [("model", p) for p in mspec.parameters] + [("environment", p) for p in espec.parameters]
        if source_class:
            rows = [r for r in rows if r[1].source_class == source_class]
        w = max(len(p.path) for _, p in rows) if rows else 10
        click.echo(f"# {mspec.name} ({mspec.total_mass:.3f} kg, {len(mspec.bodies)} bodies, {len(mspec.joints)} joints) in {espec.name}")
        click.echo(f"{'parameter':<{w}}  {'value':>18}  {'unit':<10}  source")
        for _kind, p in rows:
            v = p.value if not isinstance(p.value, list) else "[" + ", ".join(f"{x:g}" for x in p.value) + "]"
            if isinstance(v, float):
                v = f"{v:g}"
            click.echo(f"{p.path:<{w}}  {v!s:>18}  {p.unit:<10}  {p.source}")
        counts: dict[str, int] = {}
        for _, p in rows:
            counts[p.source_class] = counts.get(p.source_class, 0) + 1
        click.echo("# source classes: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))


def _report_run(res: Any, out: str) -> None:
    """The lines `bmh run` prints after writing ``out``."""
    s = res.summary
    p = s["pulse"]
    ev = s["events"]
    click.echo(f"wrote {out}")
    if s["environment"].get("note"):  # the seat bmh chose (no CASE or --env): said first
        click.echo(f"  seat: {s['environment']['note']}")
    for note in res.output_notes:
        click.echo(f"  {note}")
    for w in s.get("warnings", []):
        click.echo(f"  warning (--force): {w}", err=True)
    click.echo(f"  model {s['model']['name']} ({s['model']['total_mass_kg']:.3f} kg), environment {s['environment']['name']}")
    click.echo(f"  pulse dV {p['delta_v_kmh']:.2f} km/h, peak {p['peak_accel_g']:.2f} g, mean {p['mean_accel_g']:.2f} g, duration {p['duration_s'] * 1e3:.1f} ms"
               + (f" (in the simulated {p['window_end_s'] * 1e3:.0f} ms; the whole record: dV {p['record']['delta_v_kmh']:.2f} km/h "
                  f"over {p['record']['end_s'] * 1e3:.0f} ms)" if "record" in p and p.get("window_end_s") else ""))
    sep = ev["pelvis_seatback_separation_s"]
    ret = ev["max_head_retraction_s"]
    click.echo(("  max head retraction at " + (f"{ret * 1e3:.1f} ms" if ret is not None else "(none: the head never "
                                               "moves 1 mm rearward relative to T1)"))
               + "; pelvis leaves the seat back at "
               + (f"{sep * 1e3:.1f} ms" if sep is not None else "(never)"))
    click.echo("  largest torso rotations [deg]: " + ", ".join(f"{k} {v:+.1f}" for k, v in s["torso_max_rotation_deg"].items()))
    tm = res.timings_s
    click.echo(f"  time: setup {tm['setup']:.2f} s, integration {tm['integrate'] * 1e3:.1f} ms, responses {tm['responses'] * 1e3:.0f} ms, files {tm.get('write', 0):.2f} s")
