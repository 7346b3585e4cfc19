"""Output folders (bmh.fsutil.output_directory): nothing bmh did not write is lost.

The rule (docs in bmh.fsutil): new/empty folder or one bmh wrote -> written; anything else
needs overwrite, and then only bmh's own files are replaced, the others kept and listed.
"""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import pytest

from bmh.cli.main import main
from bmh.errors import InputError
from bmh.fsutil import MANIFEST, output_directory


def write(od, files: dict[str, str]):
    with od as tmp:
        for name, text in files.items():
            p = tmp / name
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text, encoding="utf-8")
    return od


def listing(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


def test_new_folder_gets_a_manifest_of_its_files(tmp_path):
    od = write(output_directory(tmp_path / "a" / "b"), {"x.txt": "1", "plots/p.png": "2"})
    out = tmp_path / "a" / "b"
    assert listing(out) == [MANIFEST, "plots/p.png", "x.txt"]
    doc = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    assert doc["files"] == ["plots/p.png", "x.txt"] and doc["kind"] == "run"
    assert doc["status"] == "complete"
    assert od.kept == [] and od.notes() == []
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b"]  # no temporary left


def test_own_folder_is_replaced_without_overwrite(tmp_path):
    out = tmp_path / "r"
    write(output_directory(out), {"x.txt": "old", "plots/p.png": "old"})
    od = write(output_directory(out), {"y.txt": "new"})
    assert listing(out) == [MANIFEST, "y.txt"]  # bmh's old files (and the emptied plots/) gone
    assert not (out / "plots").exists()
    assert sorted(od.removed) == ["plots/p.png", "x.txt"]


def test_foreign_files_refused_then_kept_with_overwrite(tmp_path):
    out = tmp_path / "r"
    write(output_directory(out), {"x.txt": "old"})
    (out / "notes.txt").write_text("mine")
    (out / "sub").mkdir()
    (out / "sub" / "test.dat").write_text("data")
    with pytest.raises(InputError, match=r"holds 2 files bmh did not write \(notes.txt, sub/test.dat\).*--overwrite"):
        output_directory(out)
    od = write(output_directory(out, overwrite=True), {"z.txt": "new"})
    assert listing(out) == [MANIFEST, "notes.txt", "sub/test.dat", "z.txt"]
    assert (out / "notes.txt").read_text() == "mine" and (out / "sub" / "test.dat").read_text() == "data"
    assert od.kept == ["notes.txt", "sub/test.dat"]
    assert od.notes() == [f"kept 2 files bmh did not write in {out}: notes.txt, sub/test.dat"]
    # the kept files are still not bmh's: the next write needs --overwrite again
    with pytest.raises(InputError, match="holds 2 files bmh did not write"):
        output_directory(out)


def test_a_foreign_file_is_never_replaced(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    (out / "summary.json").write_text("the user's")
    od = output_directory(out, overwrite=True)
    with pytest.raises(InputError, match=r"summary.json \(not written by bmh\) would be replaced"):
        write(od, {"summary.json": "bmh's", "other.txt": "x"})
    assert listing(out) == ["summary.json"]  # nothing moved in, nothing removed
    assert (out / "summary.json").read_text() == "the user's"


def test_failure_while_writing_leaves_the_folder_as_it_was(tmp_path):
    out = tmp_path / "r"
    write(output_directory(out), {"x.txt": "old"})
    before = {p: (out / p).read_bytes() for p in listing(out)}
    with pytest.raises(RuntimeError, match="boom"), output_directory(out) as tmp:
        (tmp / "x.txt").write_text("half")
        raise RuntimeError("boom")
    assert {p: (out / p).read_bytes() for p in listing(out)} == before
    assert sorted(os.listdir(out)) == [MANIFEST, "x.txt"]  # no .bmh-tmp-* left


def test_current_directory_by_dot_and_by_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    beside = sorted(os.listdir(tmp_path.parent))
    write(output_directory("."), {"a.txt": "1"})
    write(output_directory(os.getcwd()), {"b.txt": "2"})
    assert listing(tmp_path) == [MANIFEST, "b.txt"]
    assert sorted(os.listdir(tmp_path.parent)) == beside  # nothing left beside it
    assert not [p for p in tmp_path.parent.iterdir() if p.name.startswith(f".{tmp_path.name}.")]


def test_a_file_in_the_way_and_no_permission(tmp_path, monkeypatch):
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="exists and is a file"):
        output_directory(tmp_path / "f")
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == tmp_path else real(p, mode))
    with pytest.raises(InputError, match="no permission to write in"):
        output_directory(tmp_path / "new")


def test_disk_space_checked_before(tmp_path):
    with pytest.raises(InputError, match=r"MB free on its disk, the results need about .* MB"):
        output_directory(tmp_path / "big", need_bytes=10**18)
    assert not (tmp_path / "big").exists()


def test_other_command_kind_needs_overwrite(tmp_path):
    out = tmp_path / "v"
    write(output_directory(out, kind="validate"), {"report.md": "r"})
    with pytest.raises(InputError, match="holds the results of `bmh validate`"):
        output_directory(out, kind="run")
    write(output_directory(out, kind="run", overwrite=True), {"summary.json": "{}"})
    assert listing(out) == [MANIFEST, "summary.json"]


def stale(folder: Path, pid: int) -> None:
    folder.mkdir()
    (folder / "half.csv").write_text("1,2")
    (folder / MANIFEST).write_text(json.dumps({"status": "writing", "pid": pid,
                                               "host": socket.gethostname()}))


def test_stale_temporaries_of_killed_runs_are_removed(tmp_path):
    dead = 2**22 + 12345  # above the default pid_max of 4194304: no such process
    stale(tmp_path / ".r.tmp-abc123", dead)
    stale(tmp_path / ".r.tmp-alive", os.getpid())  # a run still writing: left alone
    (tmp_path / ".r.tmp-user").mkdir()  # the name alone is not enough: no manifest, not bmh's
    od = write(output_directory(tmp_path / "r"), {"x": "1"})
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [".r.tmp-alive", ".r.tmp-user", "r"]
    assert od.notes() == ["removed 1 temporary folder of an interrupted bmh run: .r.tmp-abc123"]
    # inside an existing folder too
    stale(tmp_path / "r" / ".bmh-tmp-xyz", dead)
    write(output_directory(tmp_path / "r"), {"y": "2"})
    assert sorted(os.listdir(tmp_path / "r")) == [MANIFEST, "y"]


def test_manifest_cannot_point_outside(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    out = tmp_path / "r"
    out.mkdir()
    (out / MANIFEST).write_text(json.dumps({"status": "complete", "kind": "run",
                                            "files": ["../victim.txt", str(victim), "x"]}))
    (out / "x").write_text("bmh's")
    write(output_directory(out), {"y": "1"})
    assert victim.read_text() == "keep"
    assert sorted(os.listdir(out)) == [MANIFEST, "y"]


# ------------------------------------------------------------------ the commands
@pytest.fixture(scope="module")
def short_pulse(tmp_path_factory):
    # a 30 ms triangle of 6 g: dV 3.2 km/h, plausible, and over before a 40 ms run ends
    p = tmp_path_factory.mktemp("pulse") / "short.csv"
    p.write_text("time_s,accel_x_g\n0,0\n0.015,6\n0.03,0\n0.04,0\n", encoding="utf-8")
    return p


def run_args(out, pulse, *extra):
    return ["run", "--pulse", str(pulse), "--duration", "40ms", "--out", str(out),
            "--no-plots", "--no-animation", *extra]


def test_run_keeps_user_files(tmp_path, short_pulse, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(run_args(out, short_pulse)) == 1
    err = capsys.readouterr().err
    assert "holds 1 file bmh did not write (notes.txt)" in err and "--overwrite" in err
    assert os.listdir(out) == ["notes.txt"]
    assert main(run_args(out, short_pulse, "--overwrite")) == 0
    assert f"kept 1 file bmh did not write in {out}: notes.txt" in capsys.readouterr().out
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "summary.json").is_file()
    files = json.loads((out / MANIFEST).read_text())["files"]
    assert "notes.txt" not in files and "summary.json" in files and "responses_units.csv" in files
    # a second run replaces bmh's files without --overwrite? no: notes.txt is still there
    assert main(run_args(out, short_pulse)) == 1


def test_run_out_dot(tmp_path, short_pulse, monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(run_args(".", short_pulse)) == 0
    assert main(run_args(str(work), short_pulse)) == 0  # the same folder by its path: replaced
    capsys.readouterr()
    assert (work / "summary.json").is_file()
    assert os.listdir(tmp_path) == ["work"]  # no ..old-* or .tmp-* beside it


def test_a_kill_while_moving_leaves_nothing_foreign(tmp_path, monkeypatch):
    # the commit fails after some new files moved in: everything is put back, and the
    # manifest is the old one again
    out = tmp_path / "r"
    write(output_directory(out), {"a.txt": "old a", "b.txt": "old b"})
    old_manifest = (out / MANIFEST).read_text()
    real = os.replace
    calls = {"n": 0}

    def flaky(src, dst):
        if Path(src).name == "y.txt":
            raise OSError("disk gone")
        calls["n"] += 1
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(OSError, match="disk gone"):
        write(output_directory(out), {"x.txt": "new", "y.txt": "new"})
    monkeypatch.setattr(os, "replace", real)
    assert calls["n"] > 0
    assert listing(out) == [MANIFEST, "a.txt", "b.txt"]
    assert (out / "a.txt").read_text() == "old a"
    assert (out / MANIFEST).read_text() == old_manifest
    write(output_directory(out), {"z.txt": "1"})  # and it is still bmh's folder
    assert listing(out) == [MANIFEST, "z.txt"]
