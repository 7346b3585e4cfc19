"""Tutorial 4: reproduce the seed paper -- the JARI rigid-seat case against Table 4 and Figs 11-15.

Himmetoglu, Acar, Bouazza-Marouf, Taylor 2009 (Proc. IMechE D 223, doi 10.1243/09544070JAUTO985)
simulated the JARI volunteer sled test: a rigid seat without head restraint, a 9.3 km/h pulse.
This script runs the shipped model in that case, prints the model's numbers beside the
paper's (Table 4's largest torso-segment rotations, the section 4 events, the pulse) and
writes the paper-style figures with the paper's values drawn on them.

    python docs/tutorials/paper.py                 # figures into docs/tutorials/img/paper
    python docs/tutorials/paper.py --out /tmp/p    # elsewhere
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import arguments

import bmh
from bmh.viz import write_plots
from bmh.viz.references import run_references


def main() -> None:
    args = arguments("paper", __doc__)
    # 1. the case: the shipped 50th-percentile male on the JARI rigid seat (bmh run jari)
    res = bmh.simulate("bmh50m", "jari")
    s = res.summary
    print(f"model {s['model']['name']}, seat {s['environment']['name']}, pulse dV "
          f"{s['pulse']['delta_v_kmh']:.2f} km/h, peak {s['pulse']['peak_accel_g']:.2f} g")

    # 2. the paper's numbers, with the model's beside them (the same list the figures draw)
    refs = run_references(s["environment"]["name"], s)
    shown = {"s": (1e3, "ms"), "m": (1e3, "mm"), "N*m": (1.0, "N m")}  # the units at the edges
    print(f"\n{'quantity':<44} {'reference':>22} {'model':>8}  unit")
    for r in refs:
        k, unit = shown.get(r.unit, (1.0, r.unit))
        if r.kind == "range" and r.lower is not None and r.upper is not None:
            ref = f"plausible {r.lower * k:g} to {r.upper * k:g}"
        elif r.kind == "range":  # one bound only (the neck moments)
            ref = f"plausible <= {r.upper * k:g}" if r.upper is not None else f"plausible >= {r.lower * k:g}"
        else:
            ref = f"{r.label.split(' (')[0]} {r.value * k:g}"
        model = "n/a" if r.model is None else f"{r.model * k:.3g}"
        flag = "  <- limit crossed" if r.crossed else ""
        print(f"{r.name.split(' (')[0][:44]:<44} {ref:>22} {model:>8}  {unit}{flag}")

    # 3. the differences that matter for Table 4
    worst = max((r for r in refs if r.quantity.startswith("torso_max") and r.label.startswith("paper")),
                key=lambda r: abs((r.model or 0.0) - (r.value or 0.0)))
    print(f"\nlargest Table 4 difference: {worst.name}, model {worst.model:.1f} vs paper {worst.value:g} deg")

    # 4. the figures (Figs 11, 12, 13, 15 and the pulse) with the references drawn
    files = write_plots(res.responses, args.out, summary=s)
    for f in files:
        print(f"wrote {f}")


if __name__ == "__main__":
    main()
