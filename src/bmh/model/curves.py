"""Measured curves of a seat: a foam's force-deflection curve and a recliner's
moment-rotation curve, each with a loading and an unloading branch, read from a CSV file
whose header names the units, checked and converted to SI (:class:`MeasuredCurve`).

File form (docs/model.md, "Measured curves")::

    # comment lines: what was measured, by whom, or how the curve was estimated
    branch,deflection_mm,force_N
    loading,0,0
    loading,10,62
    ...
    unloading,5,0
    ...

A moment-rotation curve has the columns ``branch,rotation_deg,moment_N*m``. Each branch
lists its points in order of deflection (increasing or decreasing: a lab's unloading
record runs from the maximum down); the loading branch starts at zero deflection and
zero force; the unloading branch ends where the loading branch ends (the maximum of the
test) and starts at its residual deflection, where the force is zero.
"""

from __future__ import annotations

import csv
import itertools
import math
from importlib import resources
from pathlib import Path
from typing import Any

from bmh.errors import ModelDefinitionError
from bmh.model.spec import MeasuredCurve
from bmh.units import UNITS


def _err(path: str, msg: str) -> ModelDefinitionError:
    return ModelDefinitionError(f"{path}: {msg}")

#: curve kind -> (abscissa name, its dimension, ordinate name, its dimension)
CURVE_KINDS = {
    "force_deflection": ("deflection", "length", "force", "force"),
    "moment_rotation": ("rotation", "angle", "moment", "torque"),
}
#: fewest points of a branch (a straight line and one more: a curve)
MIN_POINTS = 3


def data_file(name: Any, src: str) -> Path:
    """A file named in a data file: relative to that file (a built-in's to the bmh.data
    folder it lives in)."""
    f = Path(str(name))
    if f.is_absolute():
        return f
    if src.startswith("bmh:"):
        return Path(str(resources.files("bmh.data").joinpath(src[4:]))).parent / f
    return Path(src).parent / f if src and not src.startswith("<") else f


SI_OF = {"length": "m", "angle": "rad", "force": "N", "torque": "N*m"}


_Points = list[tuple[int, float, float]]  # (line, x, y) of one branch


def read_curve(file: Path, kind: str, where: str, source: str = "") -> MeasuredCurve:
    """Read and check a loading/unloading curve CSV (module docstring); ``where`` names the
    entry in messages. Refused, with the item named: a missing file, a header without
    units or with a unit of the wrong kind, an unknown branch, a non-number, a negative
    value, fewer than :data:`MIN_POINTS` points in a branch, a deflection that does not
    run one way along a branch, a loading branch not starting at (0, 0) or not rising, an
    unloading branch not ending at the loading maximum, not starting at zero force or not
    rising, and an unloading branch above the loading branch."""
    xname, _, yname, _ = CURVE_KINDS[kind]
    name = file.name
    rows = _curve_rows(file, where)
    if not rows:
        raise _err(where, f"{name}: no header, expected 'branch,{xname}_<unit>,{yname}_<unit>'")
    (fx, fy), units = _curve_header(rows[0], kind, name, where)
    pts = _curve_points(rows[1:], kind, units, name, where)
    ordered = {br: _branch_in_order(br, ps, kind, units, name, where) for br, ps in pts.items()}
    ld, ul = ordered["loading"], ordered["unloading"]
    _check_curve_ends(ld, ul, kind, units, name, where)
    _check_unloading_below_loading(ld, ul, kind, units, name, where)

    def si(ps: _Points) -> tuple[tuple[float, ...], tuple[float, ...]]:
        return tuple(x * fx for _, x, _ in ps), tuple(y * fy for _, _, y in ps)

    return MeasuredCurve(si(ld), si(ul), str(file), source)


def _curve_rows(file: Path, where: str) -> list[tuple[int, list[str]]]:
    """The (line number, cells) of the file's rows that are neither blank nor comments."""
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as e:
        raise _err(f"{where}.file", f"{str(file)!r}: cannot be read ({e.strerror or e})") from None
    return [(i + 1, r) for i, r in enumerate(csv.reader(text.splitlines()))
            if r and not r[0].lstrip().startswith("#") and any(c.strip() for c in r)]


def _curve_header(row: tuple[int, list[str]], kind: str, name: str,
                  where: str) -> tuple[tuple[float, float], tuple[str, str]]:
    """The header ``branch,<x>_<unit>,<y>_<unit>``: (the factors to SI, the two units)."""
    xname, xdim, yname, ydim = CURVE_KINDS[kind]
    hline, header = row
    header = [h.strip() for h in header]
    want = f"'branch,{xname}_<unit>,{yname}_<unit>' with <unit> one of {sorted(UNITS[xdim])} and " \
           f"{sorted(UNITS[ydim])}"
    if len(header) != 3 or header[0] != "branch":
        raise _err(where, f"{name} line {hline}: header {','.join(header)!r}, expected {want}")
    factors = []
    for col, qname, dim in ((header[1], xname, xdim), (header[2], yname, ydim)):
        if not col.startswith(qname + "_") or col[len(qname) + 1:] not in UNITS[dim] or not col[len(qname) + 1:]:
            unit = col[len(qname) + 1:] if col.startswith(qname + "_") else "(none)"
            raise _err(where, f"{name} line {hline}: column {col!r} (unit {unit}), expected "
                       f"'{qname}_<unit>' with a unit of {dim}: {sorted(u for u in UNITS[dim] if u)}")
        factors.append(UNITS[dim][col[len(qname) + 1:]])
    return (factors[0], factors[1]), (header[1][len(xname) + 1:], header[2][len(yname) + 1:])


def _curve_points(rows: list[tuple[int, list[str]]], kind: str, units: tuple[str, str], name: str,
                  where: str) -> dict[str, _Points]:
    """The data rows by branch (loading, unloading): finite numbers >= 0, in file order."""
    xname, _, yname, _ = CURVE_KINDS[kind]
    pts: dict[str, _Points] = {"loading": [], "unloading": []}
    for line, r in rows:
        if len(r) != 3:
            raise _err(where, f"{name} line {line}: {','.join(r)!r}, expected three values "
                       f"(branch, {xname}, {yname})")
        br = r[0].strip()
        if br not in pts:
            raise _err(where, f"{name} line {line}: branch {br!r}, expected 'loading' or 'unloading'")
        vals = []
        for txt, qn, u in ((r[1], xname, units[0]), (r[2], yname, units[1])):
            try:
                v = float(txt)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise _err(where, f"{name} line {line}: {qn} {txt.strip()!r}, expected a finite number")
            if v < 0.0:
                raise _err(where, f"{name} line {line}: {qn} {v:g} {u}, expected >= 0 (a compression and its "
                           "resisting force are counted positive)")
            vals.append(v)
        pts[br].append((line, vals[0], vals[1]))
    return pts


def _branch_in_order(br: str, ps: _Points, kind: str, units: tuple[str, str], name: str, where: str) -> _Points:
    """Branch ``br`` with the x running one way (returned rising) and y rising with x."""
    xname, _, yname, _ = CURVE_KINDS[kind]
    if len(ps) < MIN_POINTS:
        raise _err(where, f"{name}: {br} branch with {len(ps)} point(s), expected at least {MIN_POINTS}")
    inc = ps[1][1] > ps[0][1]
    for (l0, x0, _), (l1, x1, _) in itertools.pairwise(ps):
        if not ((x1 > x0) if inc else (x1 < x0)):
            raise _err(where, f"{name} line {l1}: {br} {xname} {x1:g} {units[0]} after {x0:g} {units[0]} "
                       f"(line {l0}), expected the {xname} to run one way along a branch (non-monotonic)")
    if not inc:
        ps = ps[::-1]
    for (l0, _, y0), (l1, _, y1) in itertools.pairwise(ps):
        if not y1 > y0:
            raise _err(where, f"{name} line {l1}: {br} {yname} {y1:g} {units[1]} at a larger {xname} than "
                       f"{y0:g} {units[1]} (line {l0}), expected the {yname} to rise with the {xname} "
                       "along each branch")
    return ps


def _check_curve_ends(ld: _Points, ul: _Points, kind: str, units: tuple[str, str], name: str, where: str) -> None:
    """Loading from (0, 0); unloading from the loading maximum's x down to zero force."""
    xname = CURVE_KINDS[kind][0]
    if ld[0][1] != 0.0 or ld[0][2] != 0.0:
        raise _err(where, f"{name} line {ld[0][0]}: loading starts at ({ld[0][1]:g} {units[0]}, {ld[0][2]:g} "
                   f"{units[1]}), expected (0, 0): the unloaded {'foam' if kind == 'force_deflection' else 'back'}")
    if ul[0][2] != 0.0:
        raise _err(where, f"{name} line {ul[0][0]}: unloading ends at {ul[0][2]:g} {units[1]}, expected 0 at its "
                   f"residual {xname} (the last point of the unloading record)")
    if not math.isclose(ul[-1][1], ld[-1][1], rel_tol=1e-9, abs_tol=0.0):
        raise _err(where, f"{name} line {ul[-1][0]}: unloading starts at {ul[-1][1]:g} {units[0]}, expected the "
                   f"maximum {xname} of the loading branch, {ld[-1][1]:g} {units[0]}")


def _interp(ps: _Points, x: float) -> float:
    """The branch's y at ``x`` (linear between its points; NaN outside them)."""
    for (_, x0, y0), (_, x1, y1) in itertools.pairwise(ps):
        if x0 <= x <= x1:
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return math.nan


def _check_unloading_below_loading(ld: _Points, ul: _Points, kind: str, units: tuple[str, str], name: str,
                                   where: str) -> None:
    """Every point of each branch checked against the other branch where both are defined."""
    yname = CURVE_KINDS[kind][2]
    tol = 1e-9 * ld[-1][2]
    for line, x, y in ul:
        lv = _interp(ld, x)
        if y > lv + tol:
            raise _err(where, f"{name} line {line}: unloading {yname} {y:g} {units[1]} at {x:g} {units[0]} above "
                       f"the loading branch there ({lv:.6g} {units[1]}), expected unloading at or below loading "
                       "(a foam or a recliner gives back less than it took)")
    for line, x, y in ld:
        if x >= ul[0][1]:
            uv = _interp(ul, x)
            if uv > y + tol:
                raise _err(where, f"{name} line {line}: loading {yname} {y:g} {units[1]} at {x:g} {units[0]} below "
                           f"the unloading branch there ({uv:.6g} {units[1]}), expected unloading at or below "
                           "loading")
