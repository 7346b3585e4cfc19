"""Tutorial 3: a design study of a seat and how to read its report.

The generic production seat (a yielding recliner, foam, an adjustable head restraint) at the
Euro NCAP Rear-Mid pulse (16 km/h): how do the recliner's stiffness and yield moment and the
head restraint's backset change NIC, the head-restraint contact time and the torso's
rotation? The script runs a Latin-hypercube study (the same file format as
``bmh study``, docs/study.md), writes its report.html, and reads the report back the way a
person would: failed runs, responses whose runs split into groups, the best runs, and the
figures (copied out of the page into this tutorial's folder).

    python docs/tutorials/design_study.py                # 48 runs, figures into docs/tutorials/img/design_study
    python docs/tutorials/design_study.py --smoke        # the CI size: 6 runs
    python docs/tutorials/design_study.py --keep study/  # also keep the study folder (report.html, runs.csv)
"""

from __future__ import annotations

import base64
import re
import shutil
import sys
import tempfile
from html.parser import HTMLParser
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import arguments

from bmh.study import run_study

RESPONSES = ["criteria.NIC", "criteria.T_HRC", "peaks.head_rel_t1_rot_deg.max", "torso_max_rotation_deg.TS1"]


def study(runs: int) -> dict:
    # the ranges are design-space choices for this tutorial (not measured seats)
    return {
        "study": {"name": "tutorial_seat", "seed": 3,
                  "description": "generic seat at Rear-Mid: recliner stiffness and yield moment, backset"},
        "base": {"model": "bmh50m", "environment": "generic_seat", "pulse": "euroncap-mid"},
        "factors": [
            {"path": "seat.bodies.seat_back.stiffness", "name": "recliner_stiffness", "range": [60.0, 160.0],
             "unit": "N*m/deg"},
            {"path": "seat.bodies.seat_back.yield_moment", "name": "recliner_yield_moment", "range": [500.0, 1400.0],
             "unit": "N*m"},
            {"path": "head_restraint.backset", "name": "backset", "range": [20.0, 80.0], "unit": "mm"},
        ],
        "design": {"method": "lhs", "runs": runs},
        "responses": {"keep": RESPONSES},
        "report": {"best": 1, "rank_by": "criteria.NIC"},
    }


class Tables(HTMLParser):
    """The tables of report.html by their data-table name: a list of rows of cell texts."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self._name: str | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self._name = a.get("data-table") or f"table{len(self.tables)}"
            self.tables[self._name] = []
        elif tag == "tr" and self._name:
            self.tables[self._name].append([])
        elif tag in ("td", "th") and self._name:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None and self._name:
            self.tables[self._name][-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "table":
            self._name = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def notice(page: str, ident: str) -> str | None:
    """The text of a notice of the report (id ``failed-note`` or ``multimodal-note``), if any."""
    m = re.search(rf"id='{ident}'>(.*?)</(?:p|div)>\s*(?=<h2|<p|<div)", page, flags=re.S)
    if m is None:
        return None
    text = re.sub(r"<li>", "\n  - ", m.group(1))
    text = re.sub(r"</p>", "\n", text)
    return re.sub(r"<[^>]+>", "", text).strip()


def main() -> None:
    import argparse

    keep = argparse.ArgumentParser(add_help=False)
    keep.add_argument("--keep", type=Path, default=None)
    extra, rest = keep.parse_known_args()
    sys.argv = [sys.argv[0], *rest]
    args = arguments("design_study", __doc__)
    n = 6 if args.smoke else 48
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "study"
        runs = run_study(study(n), out)
        page = (out / "report.html").read_text(encoding="utf-8")
        if extra.keep is not None:
            shutil.copytree(out, extra.keep, dirs_exist_ok=True)
    ok = runs[runs["status"] == "ok"]
    print(f"{len(runs)} runs, {len(ok)} ok, {len(runs) - len(ok)} failed")

    # reading the report: 1. the notices at the top
    for ident, what in (("failed-note", "failed runs"), ("multimodal-note", "responses with more than one mode")):
        text = notice(page, ident)
        print(f"{what}: {text if text else 'none'}")

    # 2. the best run (lowest NIC) as the report's table shows it, units in the header
    t = Tables()
    t.feed(page)
    best = t.tables.get("best", [])
    if len(best) > 1:
        print("best run (report.html):")
        for head, cell in zip(best[0], best[1]):
            print(f"  {head}: {cell}")

    # 3. the figures the report holds, copied out as PNG files for this page
    images = re.findall(r"<img src='data:image/png;base64,([^']+)' alt='([^']+)'>", page)
    for data, alt in images:
        path = args.out / (alt.replace(" ", "_") + ".png")
        path.write_bytes(base64.b64decode(data))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
