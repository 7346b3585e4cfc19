"""The tutorials (docs/tutorials/) run in their smoke size, and their pages show what the
scripts write: each page's *Run it* command is the script run here; every figure a page shows
is in the repository and is one of the files the script writes."""

from __future__ import annotations

import re
import runpy
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from test_docs_commands import read_blocks

ROOT = Path(__file__).resolve().parents[1]
TUT = ROOT / "docs" / "tutorials"

#: script -> (figures it writes, lines its output must hold)
EXPECT = {
    "paper": (["fig11_t1.png", "fig12_head.png", "fig13_ic_spine.png", "fig15_torso.png", "pulse.png"],
              [r"^TS1 largest rotation +paper 22\.3 +-?[0-9.]+ +deg$",
               r"^time of maximum head retraction +paper 89 +[0-9.]+ +ms$",
               r"^pelvis loses seat-back contact +paper 175 +[0-9.]+ +ms$",
               r"^TS1\* largest rotation +volunteer 17 +-?[0-9.]+ +deg$",
               r"^sled delta-V +paper 9\.3 +9\.3 +km/h$"]),
    "python_api": (["overrides.png", "study.png"],
                   [r"^study: 4 runs, 4 ok$", r"^as a pandas table: 3001 rows x 2 columns$"]),
    "my_seat": (["curves.png", "motion_mid.png", "time_histories_high.png", "time_histories_mid.png"],
                [r"^seat loads: \d+ parameters \(derived \d+, estimate \d+, seed \d+, src \d+\)$",
                 r"^a malformed curve is refused: seat\.bodies\.seat_back\.curve: recliner\.csv line 17: unloading "
                 r"ends at 180 N\*m, expected 0 ",
                 r"^seated \(mixed rule, hips relaxed: True\): recline -2\.0 deg ",
                 r"^seat at t = 0: H-point .* back 23\.0 deg, cushion 10\.0 deg, torso [0-9.]+ deg$",
                 r"^head restraint at t = 0: backset 35\.0 mm, height -25\.0 mm$",
                 r"^loaded contacts: pelvis_on_pan, pelvis_on_back, thighs_on_pan, feet_on_floor$",
                 r"^mid: [0-9.]+ / 1\.5 points, capped by: ", r"^high: [0-9.]+ / 1\.5 points, capped by: ",
                 r"^  NIC \[m\^2/s\^2\]: [0-9.]+ \((green|yellow|orange|brown|red)",
                 r"^static geometry: [0-9.]+ / 1 points \(backset 35\.0 mm, effective height [0-9.]+ mm\)$",
                 r"^total: [0-9.]+ / 4 points ", r"^report notice: "]),
    "two_seats": (["curves_high.png", "curves_mid.png"],
                  [r"^compared 3 seats on euroncap-whiplash, occupant bmh50m ",
                   r"^my_seat: mid [0-9.]+.*; geometry [0-9.]+ \(backset 35\.0 mm, effective height [0-9.]+ mm\); total ",
                   r"^seat_high_retention_1997: mid .*\(backset 50\.0 mm, ",
                   r"^my_seat_hr_up: mid .*\(backset 35\.0 mm, ",
                   r"^mid: NIC +m\^2/s\^2 .* 11 / 24 / 27$", r"^high: NIC +m\^2/s\^2 .* 13 / 23 / 25\.5$"]),
    "design_study": (["main_effects.png", "scatter_matrix.png"],
                     [r"^6 runs, 6 ok, 0 failed$", r"^best run \(report\.html\):$",
                      r"^  criteria\.T_HRC \[ms\]: [0-9.]+$", r"^  backset \[mm\]: [0-9.]+$"]),
}


def _run_line(name: str) -> str:
    """The page's first command: ``python docs/tutorials/<name>.py ...``."""
    blocks = [b for b in read_blocks(TUT / f"{name}.md") if b.lang == "bash"]
    assert blocks, f"{name}.md has no command block"
    line = blocks[0].lines[0]
    assert line.startswith(f"python docs/tutorials/{name}.py"), line
    return line


@pytest.mark.parametrize("name", sorted(EXPECT))
def test_tutorial_runs_and_its_page_shows_its_figures(name: str, tmp_path: Path, capsys, monkeypatch) -> None:
    """The script as `python docs/tutorials/<name>.py --smoke --out DIR` runs it, in this
    process (the imports and the compiled core are paid once for the three)."""
    figures, lines = EXPECT[name]
    _run_line(name)
    out = tmp_path / "figures"
    monkeypatch.chdir(ROOT)
    monkeypatch.setattr(sys, "argv", [str(TUT / f"{name}.py"), "--smoke", "--out", str(out)])
    monkeypatch.setattr(sys, "path", list(sys.path))  # the script puts its folder first
    runpy.run_path(str(TUT / f"{name}.py"), run_name="__main__")
    stdout = capsys.readouterr().out
    for pattern in lines:
        assert re.search(pattern, stdout, flags=re.M), f"{name}: no line like {pattern!r} in\n{stdout}"
    assert sorted(f.name for f in out.iterdir()) == sorted(figures)
    for f in figures:
        a = np.asarray(Image.open(out / f).convert("L"))
        assert a.shape[0] > 200 and a.shape[1] > 300 and np.mean(a < 250) > 0.01, f"{f} looks blank"
    # the page shows figures of this script, committed in docs/tutorials/img/<name>/
    page = (TUT / f"{name}.md").read_text(encoding="utf-8")
    shown = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page)
    assert shown, f"{name}.md shows no figure"
    for rel in shown:
        assert rel.startswith(f"img/{name}/") and Path(rel).name in figures, rel
        assert (TUT / rel).is_file(), f"{rel} is not in the repository: run `python docs/tutorials/{name}.py`"


def test_index_lists_every_tutorial() -> None:
    index = (TUT / "README.md").read_text(encoding="utf-8")
    scripts = sorted(p.stem for p in TUT.glob("*.py") if not p.name.startswith("_"))
    assert scripts == sorted(EXPECT)
    for s in scripts:
        assert f"({s}.md)" in index and f"`{s}.py`" in index


def test_my_seat_file_holds_the_drawing(tmp_path: Path, monkeypatch) -> None:
    """Tutorial 1's seat file, loaded, carries every number of its drawing with its unit and
    source as the drawing states them (the parameter table keeps the file's values), the
    cushion normal is 90 deg + the drawing's cushion angle, the indenter a 200 mm circle."""
    monkeypatch.setattr(sys, "path", [str(TUT), *sys.path])
    import my_seat

    import bmh

    params = {p.path: p for p in bmh.load_case("bmh50m", my_seat.write_seat(tmp_path))[1].parameters}
    where = {"recliner_pivot": "seat.bodies.seat_back.hinge", "back_mass": "seat.bodies.seat_back.mass",
             "back_face_point": "seat.surfaces.seat_back_face.point",
             "back_face_angle": "seat.surfaces.seat_back_face.normal_angle",
             "back_face_extent": "seat.surfaces.seat_back_face.extent", "cushion_point": "seat.surfaces.cushion.point",
             "cushion_extent": "seat.surfaces.cushion.extent", "hr_backset": "head_restraint.backset",
             "hr_height": "head_restraint.height", "hr_face_angle": "head_restraint.normal_angle",
             "hr_pad_height": "head_restraint.pad_height", "hr_thickness": "head_restraint.thickness"}
    for name, path in where.items():
        value, unit, source = my_seat.DRAWING[name]
        p = params[path]
        assert (p.value, p.unit, p.source) == (value, unit, source), (name, p)
    assert params["seat.surfaces.cushion.normal_angle"].value == 90.0 + my_seat.DRAWING["cushion_angle"][0]
    assert params["seat.foams.back_foam.indenter_area"].value == pytest.approx(np.pi * 100.0**2, abs=1e-3)
