"""Print the behaviour tables of docs/scaling.md ("Behaviour") for the shipped family.

``python tools/scaling_tables.py`` runs every member (bmh50m, bmh50f, bmh05f, bmh95m) on
jari at 9.3 km/h, on jari with the 16 km/h triangle, and on generic_seat at 8 km/h (its
16 km/h triangle x 0.5) and with the Rear-Mid pulse file, and prints the markdown tables.
Rerun after a recalibration or a change of the scaled models: the doc quotes these numbers.
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from bmh.env.pulse import power_triangle
from bmh.run import simulate
from bmh.units import G0, KMH

MEMBERS = ("bmh50m", "bmh50f", "bmh05f", "bmh95m")
DASH = "\u2013"  # the en dash of the doc's tables ("none" cells, "head\u2013T1")


def triangle_16kmh():
    """16 km/h, 91 ms power triangle with peak = 2 x mean, peak at mid-pulse (docs/scaling.md)."""
    dv = 16 * KMH
    mean = dv / 0.091
    return power_triangle(dv, 2 * mean, mean, 0.5)


def _peak(ds, name, scale=1.0):
    v = ds[name].values * scale
    i = int(np.argmax(np.abs(v)))
    return v[i], float(ds["time_s"].values[i])


def _travel_times(ds, mm=(30, 50, 70)):
    """First times [ms] at which the head CG has moved 30/50/70 mm rearward in the sled frame."""
    x = ds["node_x_m"].sel(node="head_cg").values
    t = ds["time_s"].values
    out = []
    for d in mm:
        hit = np.nonzero(x - x[0] <= -d * 1e-3)[0]
        out.append(f"{t[hit[0]] * 1e3:.1f}" if hit.size else DASH)
    return " / ".join(out) + " ms"


def _row(r, *, travel=True):
    s, ds = r.summary, r.responses
    c = s["criteria"]
    ax, tax = _peak(ds, "head_accel_x_m_s2", 1 / G0)
    ext = s["peaks"]["head_rel_t1_rot_deg"]
    ret = s["head_retraction"]
    cells = [f"{abs(ax):.2f} g @ {tax * 1e3:.1f} ms",
             f"{c['NIC']['value']:.1f} @ {c['NIC']['t_s'] * 1e3:.1f} ms",
             f"{c['Nkm']['value']:.3f}",
             f"{ret['value_m'] * 1e3:.1f} mm @ {ret['time_s'] * 1e3:.1f} ms",
             f"{ext['max']:.1f} deg @ {ext['t_max_s'] * 1e3:.0f} ms"]
    if travel:
        cells.append(_travel_times(ds))
    return cells


def main() -> None:
    print("| jari 9.3 km/h (no head restraint) | head ax peak | NIC | Nkm | retraction (S-shape) "
          f"| head{DASH}T1 extension | head CG 30 / 50 / 70 mm rearward |")
    print("|---|---|---|---|---|---|---|")
    for m in MEMBERS:
        print(f"| {m} | " + " | ".join(_row(simulate(m, "jari"))) + " |")
    print()
    print(f"| jari + 16 km/h triangle | head ax peak | NIC | Nkm | retraction (S-shape) | head{DASH}T1 extension |")
    print("|---|---|---|---|---|---|")
    for m in MEMBERS:
        print(f"| {m} | " + " | ".join(_row(simulate(m, "jari", pulse=triangle_16kmh()), travel=False)) + " |")
    print()
    mid = str(resources.files("bmh.data").joinpath("pulses").joinpath("euroncap_mid.csv"))
    print("| generic_seat | T-HRC | vs bmh50m | seat-back rotation at T-HRC | head CG travel to T-HRC "
          "| NIC | Nkm | head ax peak |")
    print("|---|---|---|---|---|---|---|---|")
    for label, kw in (("8 km/h", {"pulse_scale": 0.5}), ("Rear-Mid", {"pulse": mid})):
        ref = None  # bmh50m's T-HRC: the "vs bmh50m" column
        for m in MEMBERS:
            r = simulate(m, "generic_seat", **kw)
            s, ds = r.summary, r.responses
            thrc = s["criteria"]["T_HRC"]["value"]
            t = ds["time_s"].values
            if thrc is None:
                cells = ["none", DASH, "", ""]
            else:
                i = int(np.searchsorted(t, thrc))
                x = ds["node_x_m"].sel(node="head_cg").values
                if m == MEMBERS[0]:
                    ref = thrc
                vs = DASH if m == MEMBERS[0] or ref is None else f"{(thrc - ref) * 1e3:+.1f} ms"
                cells = [f"{thrc * 1e3:.1f} ms", vs,
                         f"{ds['seatback_rot_deg'].values[i]:.2f} deg", f"{(x[0] - x[i]) * 1e3:.0f} mm"]
            ax, tax = _peak(ds, "head_accel_x_m_s2", 1 / G0)
            cells += [f"{s['criteria']['NIC']['value']:.1f}", f"{s['criteria']['Nkm']['value']:.3f}",
                      f"{abs(ax):.1f} g @ {tax * 1e3:.0f} ms"]
            print(f"| {m}, {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
