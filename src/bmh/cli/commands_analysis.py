"""CLI commands for analysis: ``bmh criteria``, ``bmh rate``, ``bmh export``.

Each command is a thin layer over one public function: :func:`bmh.criteria.criteria_summary`,
:func:`bmh.rating.iso18571` and :func:`bmh.io.isomme.write_isomme`. Bad input raises
:class:`bmh.errors.InputError`, which ``bmh.cli.main.main`` prints as one line.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import click

from bmh.errors import InputError

RESPONSES_FILE = "responses.nc"


def load_responses(run_dir: Path) -> Any:
    """Load ``RUN_DIR/responses.nc`` into memory as an :class:`xarray.Dataset`.

    Parameters
    ----------
    run_dir : pathlib.Path
        Run folder holding ``responses.nc``.

    Returns
    -------
    xarray.Dataset
        The responses dataset (schema in ``docs/conventions.md``).

    Raises
    ------
    InputError
        The folder or the file is missing or not readable as netCDF.
    """
    import xarray as xr

    if not run_dir.is_dir():
        raise InputError(f"run folder {str(run_dir)!r} does not exist; expected a folder "
                         f"holding {RESPONSES_FILE}")
    path = run_dir / RESPONSES_FILE
    if not path.is_file():
        raise InputError(f"run folder {str(run_dir)!r}: {RESPONSES_FILE} is missing; "
                         "expected the responses of a run (bmh run)")
    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return ds.load()
    except (OSError, ValueError) as exc:
        raise InputError(f"responses file {str(path)!r} cannot be read ({exc}); expected a "
                         "netCDF file written by bmh") from None


def _fmt(x: Any) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.6g}"
    return str(x)


def format_criteria_table(crit: dict[str, Any]) -> str:
    """Plain-text table of a ``criteria`` object (one row per criterion).

    Parameters
    ----------
    crit : dict
        Output of :func:`bmh.criteria.criteria_summary`.

    Returns
    -------
    str
        The table (columns: criterion, value, unit, t_ms, note), in the units shown at the
        edges (:func:`bmh.units.shown_unit`: ms, mm, g, deg; the JSON stays SI).
    """
    from bmh.units import shown_unit

    def peak(ch: str, v: Any) -> str:  # a channel peak in the unit its name ends with, shown
        unit = next((u for end, u in (("_m_s2", "m/s^2"), ("_m", "m"), ("_rad", "rad"), ("_s", "s"))
                     if ch.endswith(end)), "")
        factor, shown = shown_unit(unit)
        text = _fmt(v * factor if isinstance(v, (int, float)) else v)
        return text if shown == "1" else f"{text} {shown}"

    rows = [("criterion", "value", "unit", "t_ms", "note")]
    for key, item in crit.items():
        notes = []
        if key == "Nkm" and item.get("mode"):
            notes.append(f"mode {item['mode']}")
        status = item.get("status", "")
        for tag in ("[UNVERIFIED]", "[MISSING]"):
            if tag in status:
                notes.append(f"status {tag}")
        if item.get("value") is None and item.get("reason"):
            notes.append(item["reason"])
        for ch, pk in item.get("channels", {}).items():
            notes.append(f"{ch} max {peak(ch, pk['max'])} at {peak('_s', pk['t_max_s'])}, "
                         f"min {peak(ch, pk['min'])} at {peak('_s', pk['t_min_s'])}")
        cfc = ", ".join(f"{k} {v}" for k, v in item.get("cfc", {}).items() if v is not None)
        if cfc:
            notes.append(f"CFC {cfc}")
        factor, unit = shown_unit(item.get("unit") or "")
        value, t = item.get("value"), item.get("t_s")
        rows.append((key, _fmt(value * factor if isinstance(value, (int, float)) else value),
                     unit if item.get("unit") else "", _fmt(t * 1e3 if isinstance(t, (int, float)) else t),
                     "; ".join(notes)))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ["  ".join(r[i].ljust(widths[i]) for i in range(4)) + "  " + r[4] for r in rows]
    return "\n".join(line.rstrip() for line in lines)


def read_signal_csv(path: Path, column: str | None) -> tuple[list[float], list[float], str]:
    """Read a ``time_s`` column and one value column from a CSV file.

    Parameters
    ----------
    path : pathlib.Path
        CSV file with a header row.
    column : str or None
        Value column; ``None`` = the only column besides ``time_s``.

    Returns
    -------
    time_s, values : list of float
        The two columns [s] and [unit of the column].
    column : str
        Name of the value column used.

    Raises
    ------
    InputError
        Missing file or column, ambiguous column, non-numeric or non-finite cells.
    """
    if not path.is_file():
        raise InputError(f"CSV file {str(path)!r} does not exist; expected a CSV with a "
                         "'time_s' column")
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            try:
                header = [h.strip() for h in next(reader)]
            except StopIteration:
                raise InputError(f"CSV file {str(path)!r} is empty; expected a header row with "
                                 "'time_s'") from None
            rows = [r for r in reader if any(cell.strip() for cell in r)]
    except UnicodeDecodeError as exc:
        raise InputError(f"CSV file {str(path)!r}: not UTF-8 text (byte {exc.start}); expected a "
                         "UTF-8 CSV file") from None
    if "time_s" not in header:
        raise InputError(f"CSV file {str(path)!r}: no 'time_s' column (columns: {header}); "
                         "expected a 'time_s' column")
    others = [h for h in header if h != "time_s"]
    if column is None:
        if len(others) != 1:
            raise InputError(f"CSV file {str(path)!r} has value columns {others}; expected "
                             "exactly one, or choose one with --column (or --ref-column/--sim-column)")
        column = others[0]
    elif column not in header:
        raise InputError(f"CSV file {str(path)!r}: column {column!r} is missing (columns: "
                         f"{header}); expected the column given by --column/--ref-column/--sim-column")
    it, iv = header.index("time_s"), header.index(column)
    ts, vs = [], []
    for lineno, row in enumerate(rows, start=2):
        out = []
        for idx, name in ((it, "time_s"), (iv, column)):
            cell = row[idx].strip() if idx < len(row) else ""
            try:
                v = float(cell)
            except ValueError:
                raise InputError(f"CSV file {str(path)!r}, line {lineno}, column {name!r}: "
                                 f"{cell!r} is not a number; expected a number") from None
            if not math.isfinite(v):
                raise InputError(f"CSV file {str(path)!r}, line {lineno}, column {name!r}: "
                                 f"{cell!r}; expected a finite number")
            out.append(v)
        ts.append(out[0])
        vs.append(out[1])
    return ts, vs, column


@click.command("criteria")
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the criteria object as JSON.")
def criteria_command(run_dir: Path, as_json: bool) -> None:
    """Whiplash injury criteria of a run (RUN_DIR/responses.nc)."""
    from bmh.criteria import criteria_summary

    crit = criteria_summary(load_responses(run_dir))
    if as_json:
        click.echo(json.dumps(crit, indent=2, allow_nan=False))
    else:
        click.echo(format_criteria_table(crit))


#: units of a rated signal: spelling -> (dimension, factor to SI)
SIGNAL_UNITS: dict[str, tuple[str, float]] = {
    "m": ("length", 1.0), "mm": ("length", 1e-3), "cm": ("length", 1e-2),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180.0),
    "m/s^2": ("acceleration", 1.0), "m/s2": ("acceleration", 1.0), "m_s2": ("acceleration", 1.0),
    "g": ("acceleration", 9.80665),
    "m/s": ("velocity", 1.0), "m_s": ("velocity", 1.0), "km/h": ("velocity", 1 / 3.6), "kmh": ("velocity", 1 / 3.6),
    "n": ("force", 1.0), "kn": ("force", 1e3),
    "n*m": ("moment", 1.0), "nm": ("moment", 1.0), "n_m": ("moment", 1.0),
    "1": ("1", 1.0),
}


def unit_of_column(column: str) -> str | None:
    """The unit a bmh-style column name ends with (``head_rot_deg`` -> ``deg``,
    ``t1_accel_x_m_s2`` -> ``m_s2``), or None."""
    low = column.lower()
    for suffix in ("m_s2", "m_s", "kmh", "deg", "rad", "mm", "cm", "kn", "nm", "n", "g", "m"):
        if low.endswith("_" + suffix):
            return suffix
    return None


def _unit_factor(unit: str | None, option: str) -> tuple[str | None, float]:
    if unit is None:
        return None, 1.0
    key = unit.strip().lower()
    if key not in SIGNAL_UNITS:
        raise InputError(f"{option} {unit!r}: unknown unit; expected one of "
                         f"{sorted({k for k in SIGNAL_UNITS if '_' not in k})}")
    return SIGNAL_UNITS[key]


@click.command("rate")
@click.argument("ref_csv", type=click.Path(path_type=Path))
@click.argument("sim_csv", type=click.Path(path_type=Path))
@click.option("--column", default=None, metavar="NAME",
              help="Value column of both files (default: the only column besides time_s).")
@click.option("--ref-column", default=None, metavar="NAME", help="Value column of REF_CSV (default: --column).")
@click.option("--sim-column", default=None, metavar="NAME", help="Value column of SIM_CSV (default: --column).")
@click.option("--ref-unit", default=None, metavar="UNIT",
              help="Unit of the REF_CSV values, e.g. g, m/s^2, deg, mm, N (default: from the column name's suffix).")
@click.option("--sim-unit", default=None, metavar="UNIT",
              help="Unit of the SIM_CSV values (default: from the column name's suffix).")
@click.option("--json", "as_json", is_flag=True, help="Print the scores as JSON.")
def rate_command(ref_csv: Path, sim_csv: Path, column: str | None, ref_column: str | None,
                 sim_column: str | None, ref_unit: str | None, sim_unit: str | None,
                 as_json: bool) -> None:
    """ISO/TS 18571 rating of SIM_CSV against the reference REF_CSV.

    Both files are resampled to 10 kHz over the time span they share. Values with known
    units (given, or read from the column names: _g, _m_s2, _deg, _rad, _mm, _m, _n, _nm)
    are converted to SI before rating, so a reference in g rates against bmh's m/s^2.
    """
    from bmh.rating import ISO18571_SAMPLE_RATE_HZ, iso18571
    from bmh.signal import common_time_base

    t_ref, y_ref, col_ref = read_signal_csv(ref_csv, ref_column or column)
    t_sim, y_sim, col_sim = read_signal_csv(sim_csv, sim_column or column)
    u_ref = ref_unit or unit_of_column(col_ref)
    u_sim = sim_unit or unit_of_column(col_sim)
    d_ref, f_ref = _unit_factor(u_ref, "--ref-unit" if ref_unit else f"unit of column {col_ref!r}")
    d_sim, f_sim = _unit_factor(u_sim, "--sim-unit" if sim_unit else f"unit of column {col_sim!r}")
    if d_ref is not None and d_sim is not None and d_ref != d_sim:
        raise InputError(f"reference {col_ref!r} is in {u_ref} ({d_ref}), comparison {col_sim!r} in "
                         f"{u_sim} ({d_sim}); expected the same quantity (set --ref-unit/--sim-unit)")
    if (d_ref is None) != (d_sim is None):
        known, unknown = (u_ref, col_sim) if d_sim is None else (u_sim, col_ref)
        raise InputError(f"the unit of {unknown!r} is unknown while the other file's is {known}; "
                         "expected both units (pass --ref-unit and --sim-unit)")
    y_ref = [v * f_ref for v in y_ref]
    y_sim = [v * f_sim for v in y_sim]
    t, ref, sim = common_time_base(t_ref, y_ref, t_sim, y_sim, ISO18571_SAMPLE_RATE_HZ,
                                   names=(str(ref_csv), str(sim_csv)))
    res = iso18571(t, ref, sim)
    if as_json:
        out = {**res.as_dict(), "reference": str(ref_csv), "comparison": str(sim_csv),
               "reference_column": col_ref, "comparison_column": col_sim,
               "reference_unit": u_ref, "comparison_unit": u_sim,
               "t_start_s": float(t[0]), "t_end_s": float(t[-1])}
        click.echo(json.dumps(out, indent=2, allow_nan=False))
        return
    units = f" (both in SI; {u_ref} and {u_sim} converted)" if d_ref is not None and u_ref != u_sim else ""
    click.echo(f"ISO/TS 18571 rating of {sim_csv} ({col_sim}) against {ref_csv} ({col_ref}){units}: "
               f"{res.n_samples} samples at 10 kHz, t = {t[0]:.6g} .. {t[-1]:.6g} s")
    for name in ("overall", "corridor", "phase", "magnitude", "slope"):
        extra = f"  (shift {res.shift_s:+.6g} s)" if name == "phase" else ""
        click.echo(f"{name:<10} {getattr(res, name):.4f}{extra}")


@click.command("export")
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["isomme"]), required=True,
              help="Export format.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), required=True,
              help="Folder to create (the ISO-MME test folder).")
@click.option("--test-number", default=None, help="Test number (default: the --out name).")
@click.option("--overwrite", is_flag=True,
              help="Write into a folder holding files bmh did not write (they are kept).")
def export_command(run_dir: Path, fmt: str, out_dir: Path, test_number: str | None,
                   overwrite: bool) -> None:
    """Export a run (RUN_DIR/responses.nc) to an exchange format."""
    from bmh.io.isomme import read_isomme, write_isomme

    ds = load_responses(run_dir)
    if fmt == "isomme":  # the only choice click accepts
        notes: list[str] = []
        path = write_isomme(ds, out_dir, test_number=test_number, overwrite=overwrite, notes=notes)
        n = len(read_isomme(path).channels)
        click.echo(f"wrote ISO-MME test with {n} channels to {path}")
        for note in notes:
            click.echo(f"  {note}")


def register(cli: click.Group) -> None:
    """Add the analysis commands (criteria, rate, export) to the ``bmh`` command group."""
    cli.add_command(criteria_command)
    cli.add_command(rate_command)
    cli.add_command(export_command)
