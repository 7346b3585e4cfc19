"""Write the measured-curve files of the built-in ``generic_seat_curves`` seat: the generic
seat's present foam and recliner laws sampled as the curves a seat lab would measure, so
that a seat defined only by curves can be compared with the law-defined seat.

The curves are ESTIMATES (the generic seat's laws are estimates; docs/model.md,
"generic_seat"), not measurements; each CSV says so in its header.

* Foams: the test a lab runs is an indentation force-deflection test of the foam with a
  flat circular indenter (ISO 2439 type); the model's foam law is a pressure-deflection
  law, so force = pressure x indenter area (``INDENTER_AREA_M2``, the same number the seat
  file gives as ``indenter_area``). Loading: the Fig. 7 loading curve
  pL(d) = kl d + kq d^2 up to the test maximum; unloading: the path the Fig. 7 law takes
  back from that maximum -- down the hysteresis slope kh (never above pL) until it meets
  the unloading curve ur pL(d - uo), then along it to zero at the offset uo.
* Recliner: a quasi-static moment-rotation test of the seat back (Viano-type seat-back
  strength test): the elastic-plastic recliner law loaded to ``RECLINER_MAX_DEG`` and
  unloaded elastically.

    python tools/sample_seat_curves.py [OUTDIR]
"""

from __future__ import annotations

import math
import sys
import tomllib
from importlib import resources
from pathlib import Path

#: flat circular indenter of 200 mm diameter (estimate of the test set-up the curves stand
#: for: an indentation test of the ISO 2439 kind; the indenter size is not checked against
#: the standard's text)
INDENTER_AREA_M2 = math.pi * 0.1**2
#: test maxima [m]: deeper than the foams go in the Euro NCAP pulses (so the
#: straight-line extension beyond the last point is not used in the comparison)
FOAM_MAX_M = {"back_foam": 0.100, "cushion_foam": 0.100, "hr_foam": 0.050}
FOAM_STEP_M = {"back_foam": 0.005, "cushion_foam": 0.005, "hr_foam": 0.0025}
RECLINER_MAX_DEG = 30.0


def _foam_curves(f: dict) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    kl, kq = f["loading_linear"]["value"], f["loading_quadratic"]["value"]
    ur, kh = f["unloading_ratio"]["value"], f["hysteresis_slope"]["value"]
    uo = f["unloading_offset"]["value"] * 1e-3  # mm in the seat file
    assert f["unloading_offset"]["unit"] == "mm" and f["loading_linear"]["unit"] == "Pa/m"

    def pl(d: float) -> float:
        return kl * d + kq * d * d

    def pu(d: float) -> float:
        return ur * pl(d - uo) if d > uo else 0.0

    return pl, pu, kh, uo


def foam_tables(name: str, f: dict) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """(loading, unloading) points (deflection [m], force [N]) of one foam."""
    pl, pu, kh, uo = _foam_curves(f)
    dmax, step = FOAM_MAX_M[name], FOAM_STEP_M[name]
    n = round(dmax / step)
    loading = [(i * step, pl(i * step) * INDENTER_AREA_M2) for i in range(n + 1)]
    pmax = pl(dmax)

    def unload(d: float) -> float:  # the Fig. 7 law holds the pressure between pU and pL
        return min(pl(d), max(pu(d), pmax - kh * (dmax - d)))

    # the kink where the hysteresis line meets the unloading curve (bisection)
    lo, hi = uo, dmax
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if pmax - kh * (dmax - mid) > pu(mid):
            hi = mid
        else:
            lo = mid
    kink = 0.5 * (lo + hi)
    xs = sorted({uo, kink, dmax, *[i * step for i in range(n + 1) if uo < i * step < dmax]})
    unloading = [(x, unload(x) * INDENTER_AREA_M2) for x in xs]
    unloading[0] = (uo, 0.0)
    return loading, unloading


def recliner_tables(b: dict) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """(loading, unloading) points (rotation [deg], moment [N m]) of the recliner."""
    assert b["stiffness"]["unit"] == "N*m/deg" and b["post_yield_stiffness"]["unit"] == "N*m/deg"
    k, my, k2 = b["stiffness"]["value"], b["yield_moment"]["value"], b["post_yield_stiffness"]["value"]
    ey = my / k

    def m(e: float) -> float:
        return k * e if e <= ey else my + k2 * (e - ey)

    # the elastic branch in thirds, then the post-yield points beyond the yield rotation
    lx = [0.0, ey / 3, 2 * ey / 3, ey, *[e for e in (12.0, 16.0, 20.0, 25.0) if e > ey], RECLINER_MAX_DEG]
    loading = [(e, m(e)) for e in lx]
    mmax = m(RECLINER_MAX_DEG)
    eset = RECLINER_MAX_DEG - mmax / k
    ux = [eset, *[e for e in (20.0, 24.0, 28.0) if e > eset], RECLINER_MAX_DEG]
    unloading = [(e, mmax - k * (RECLINER_MAX_DEG - e)) for e in ux]
    unloading[0] = (eset, 0.0)
    return loading, unloading


HEADER = """# {what} of the generic seat's {part}: ESTIMATE, not a measurement.
# estimate: sampled by tools/sample_seat_curves.py from the generic seat's present {law}
# (src/bmh/data/environments/generic_seat.toml, whose values are themselves estimates),
# as the curve a {test} would record; loading up to the test maximum, then unloading.
"""


def _write(path: Path, header: str, cols: str, loading, unloading, fx: float, fmt: str) -> None:
    lines = [header.rstrip("\n"), cols]
    lines += [f"loading,{x * fx:{fmt}},{y:.6g}" for x, y in loading]
    # unloading as a lab records it: from the maximum down to the residual deflection
    lines += [f"unloading,{x * fx:{fmt}},{y:.6g}" for x, y in reversed(unloading)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else \
        Path(str(resources.files("bmh.data").joinpath("environments/generic_seat_curves")))
    out.mkdir(parents=True, exist_ok=True)
    env = tomllib.loads(resources.files("bmh.data").joinpath("environments/generic_seat.toml")
                        .read_text(encoding="utf-8"))
    for name, f in env["seat"]["foams"].items():
        loading, unloading = foam_tables(name, f)
        hdr = HEADER.format(what="Force-deflection curve", part=name.replace("_", " "),
                            law=f"Fig. 7 foam law [seat.foams.{name}]",
                            test="flat-indenter (200 mm diameter) indentation test of the foam (ISO 2439 kind)")
        _write(out / f"{name}.csv", hdr, "branch,deflection_mm,force_N", loading, unloading, 1e3, ".6g")
    loading, unloading = recliner_tables(env["seat"]["bodies"]["seat_back"])
    hdr = HEADER.format(what="Moment-rotation curve", part="seat-back recliner",
                        law="elastic-plastic recliner law [seat.bodies.seat_back]",
                        test="quasi-static seat-back moment-rotation (strength) test")
    _write(out / "recliner.csv", hdr, "branch,rotation_deg,moment_N*m", loading, unloading, 1.0, ".6g")
    print(f"wrote {sorted(p.name for p in out.glob('*.csv'))} to {out}")


if __name__ == "__main__":
    main()
