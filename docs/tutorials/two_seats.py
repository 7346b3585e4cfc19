"""Tutorial 2: two seats compared -- my seat (tutorial 1) beside a built-in seat class, and what to change.

``bmh compare`` (``bmh.compare.compare``; docs/seats.md) runs the Euro NCAP whiplash protocol
on every seat with the same occupant and writes one report.html and compare.json. This
script compares the seat of tutorial 1 (written by my_seat.py from its drawing and lab
curves) with the built-in 1997 high-retention seat class, reads compare.json the way a
person reads the page, and then tries the change the comparison points to as a third seat.

    python docs/tutorials/two_seats.py                   # figures into docs/tutorials/img/two_seats
    python docs/tutorials/two_seats.py --smoke           # the CI size: the same seats, 150 ms per pulse
    python docs/tutorials/two_seats.py --keep cmp/       # also keep the comparison folder (report.html, compare.json)
"""

from __future__ import annotations

import base64
import json
import re
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import my_seat
from _common import arguments

#: the criteria the page reads, with the names report.html gives them
SHOWN = {"NIC": "NIC", "upper_neck_fx_pos": "upper neck Fx(+)", "upper_neck_fz": "upper neck Fz",
         "t1_accel_x": "T1 x-acceleration", "t_hrc_start": "T-HRC start", "lower_neck_fx_abs": "lower neck Fx",
         "lower_neck_my_ext": "lower neck My ext.", "seatback_rotation_max": "seat-back rotation"}


def main() -> None:
    import argparse

    keep = argparse.ArgumentParser(add_help=False)
    keep.add_argument("--keep", type=Path, default=None)
    extra, rest = keep.parse_known_args()
    sys.argv = [sys.argv[0], *rest]
    args = arguments("two_seats", __doc__)

    from bmh.compare import compare

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        mine = my_seat.write_seat(work / "my_seat")
        # the change to try (see the page): the head restraint 25 mm higher, level with the
        # top of the head -- one number of the drawing, everything else the same
        raised = my_seat.write_seat(work / "my_seat_hr_up", drawing={
            **my_seat.DRAWING,
            "hr_height": (0.0, "mm", "estimate: tutorial 2's change -- head-restraint top level with the top of the head")})
        seats = [mine, "seat_high_retention_1997", raised]
        labels = ["my_seat", "seat_high_retention_1997", "my_seat_hr_up"]
        overrides = {"simulation.duration": 150.0} if args.smoke else {}
        res = compare(seats, labels=labels, protocol="euroncap-whiplash", overrides=overrides, out=work / "cmp")
        doc = json.loads((work / "cmp" / "compare.json").read_text(encoding="utf-8"))
        page = (work / "cmp" / "report.html").read_text(encoding="utf-8")
        assert doc["labels"] == list(res.seats)  # compare.json is res.doc, written

        # 1. the scores, as the top of report.html gives them
        print(f"compared {len(doc['labels'])} seats on {doc['protocol']}, occupant {doc['occupant']['model']}"
              + (" (150 ms per pulse: smoke size, not a protocol score)" if args.smoke else ""))
        for s in doc["seats"]:
            parts = [f"{k} {p['points']:.2f}" + (f" (capped by {', '.join(p['capped_by'])})" if p["capped_by"] else "")
                     for k, p in s["pulses"].items()]
            g = s["geometry"]
            print(f"{s['label']}: " + "; ".join(parts) + f"; geometry {g['points']:.2f} (backset {g['backset_mm']:.1f} mm, "
                  f"effective height {g['effective_height_mm']:.1f} mm); total {s['total']['points']:.2f} / "
                  f"{s['total']['max_points']:g}")

        # 2. per pulse, the criteria side by side (value and colour band), the limits in the row's unit
        for key, rows in doc["criteria"].items():
            print(f"\n{key}: {'criterion':<22} {'unit':<8} " + " ".join(f"{lab:>26}" for lab in doc["labels"])
                  + "   HPL / LPL / capping")
            for name, title in SHOWN.items():
                r = rows.get(name)
                if r is None:
                    continue
                cells = []
                for lab in doc["labels"]:
                    v = r["values"][lab]
                    colour = (r.get("colours") or {}).get(lab)
                    cells.append(f"{'n/a' if v is None else f'{v:.2f}'}{f' {colour}' if colour else ''}".rjust(26))
                lim = " / ".join("-" if r.get(k) is None else f"{r[k]:g}" for k in ("hpl", "lpl", "capping_limit")) \
                    if any(r.get(k) is not None for k in ("hpl", "lpl", "capping_limit")) else ""
                print(f"{key}: {title:<22} {r['unit']:<8} " + " ".join(cells) + f"   {lim}")
            for s in doc["seats"]:
                arts = s["pulses"][key]["end_stop_artefacts"]
                if arts:
                    print(f"{key}: {s['label']}: possible model artefacts: "
                          + ", ".join(sorted({f"{a['criterion']} ({a['joint']} stop)" for a in arts})))

        # 3. the figures of the page: the key curves of the seats overlaid, per pulse
        for alt, data in re.findall(r'<img alt="(curves [a-z]+)" src="data:image/png;base64,([^"]+)"', page):
            (args.out / (alt.replace(" ", "_") + ".png")).write_bytes(base64.b64decode(data))
        if extra.keep is not None:
            shutil.copytree(work / "cmp", extra.keep, dirs_exist_ok=True)
    print(f"\nwrote {', '.join(sorted(f.name for f in args.out.iterdir()))} into {args.out}")


if __name__ == "__main__":
    main()
