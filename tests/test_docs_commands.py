"""Nothing documented can rot: every command block of README.md and docs/*.md, every study
file of docs/examples/ and every benchmark runs here, in a smoke size.

The blocks are read out of the Markdown files (never copied here). ``BLOCKS`` below says,
for each block (by file and first line), how it runs: which placeholder becomes which file
the test makes, which options are appended to shrink the work (the documented command
itself is run as written), which lines are not run and why. A block that the table does not
cover fails ``test_every_block_is_in_the_table`` -- add it to the table when you add it to
the docs. Long ones (smoke size still > 30 s) carry the ``slow`` marker (.ci/run runs them).
"""

from __future__ import annotations

import csv
import os
import re
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC_FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "docs" / "tutorials").glob("*.md"))]
EXAMPLES = sorted((ROOT / "docs" / "examples").glob("*.toml"))
BENCHMARKS = sorted((ROOT / "benchmarks").glob("*.py"))
#: languages whose blocks are commands
SHELL = {"bash", "sh", "console", "shell"}
TIMEOUT_S = 900


# ------------------------------------------------------------------------------ the blocks
@dataclass(frozen=True)
class Block:
    file: str  # relative to the repository
    lang: str
    lines: tuple[str, ...]

    @property
    def key(self) -> tuple[str, str]:
        return self.file, self.lines[0] if self.lines else ""


_FENCE = re.compile(r"^(\s*)```\s*([A-Za-z0-9_+-]*)\s*$")


def read_blocks(path: Path) -> list[Block]:
    """The fenced code blocks of a Markdown file, in order."""
    out: list[Block] = []
    lang, body, indent = None, [], ""
    for line in path.read_text(encoding="utf-8").splitlines():
        m = _FENCE.match(line)
        if lang is None:
            if m:
                indent, lang, body = m.group(1), m.group(2) or "", []
        elif m and m.group(1) == indent and not m.group(2):
            name = str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)
            out.append(Block(name, lang, tuple(body)))
            lang = None
        else:
            body.append(line[len(indent):] if line.startswith(indent) else line)
    assert lang is None, f"{path}: a code block is not closed"
    return out


def all_blocks() -> list[Block]:
    return [b for f in DOC_FILES for b in read_blocks(f)]


@dataclass(frozen=True)
class Smoke:
    """How one documented block runs here."""

    #: (command prefix, options appended to every line that starts with it)
    append: tuple[tuple[str, str], ...] = ()
    #: (command prefix, why such a line is not run)
    skip: tuple[tuple[str, str], ...] = ()
    #: commands run before the block (what the block assumes exists), in the same folder
    setup: tuple[str, ...] = ()
    #: command prefixes started in the background (servers), stopped after the block
    background: tuple[str, ...] = ()
    #: for a block that is not run at all: why
    not_run: str = ""
    #: command prefixes whose exit code 1 is a verdict, not a failure (docs/validation.md: exit 1
    #: when a check fails), accepted with the documented "bmh: validation failed: ..." line
    verdict: tuple[str, ...] = ()
    #: a ```toml block that is a whole study file: run it as docs/examples/ are run
    study: bool = False
    slow: bool = False


_RUN = "--no-plots --no-animation"  # (a shorter --duration is refused: the JARI pulse lasts 146 ms)
_CAL = "--max-evaluations 30 --executor serial"  # one CMA-ES generation (popsize 30)
_DASK_WORKER = "--nworkers 1"  # one worker process instead of one per core

#: (file, first line of the block) -> how it runs. Keep it small and explicit.
BLOCKS: dict[tuple[str, str], Smoke] = {
    ("README.md", "python3 -m venv .venv && . .venv/bin/activate && pip install . && bmh run jari --out results/jari"):
        Smoke(skip=(("python3 -m venv .venv && . .venv/bin/activate && pip install '.[test]' && python -m pytest",
                     "this is what .ci/run runs (installs the test extra and runs this suite)"),)),
    ("README.md", "import bmh.run"): Smoke(not_run="run by tests/test_readme.py"),
    ("docs/scaling.md", "bmh scale bmh50m --to 05f --out my05f.toml                            # 05f, 50f, 50m, 95m"):
        Smoke(append=(("bmh run", _RUN),)),
    ("docs/scaling.md", 'source = "DERIVED: scaled from bmh50m by <law> (<ratios>); original: <source in bmh50m>"'):
        Smoke(not_run="the form of a source string, not a command"),
    ("docs/model.md", 'stiffness = { value = 565.0, unit = "N*m/rad", source = "SEED: Table 5" }'):
        Smoke(not_run="one line of a model file, not a whole file"),
    ("docs/study.md", "bmh study STUDY.toml --out DIR                 # local worker processes (all CPUs)"):
        Smoke(background=("dask scheduler --port 8786", f"dask worker tcp://HOST:8786 --nthreads 1 {_DASK_WORKER}"),
              slow=True),
    ("docs/study.md", "[study]"): Smoke(study=True),
    ("docs/study.md", "import bmh.study"): Smoke(),
    ("docs/study.md", "# on the scheduler machine"):
        Smoke(append=(("dask worker", _DASK_WORKER),), background=("dask scheduler", "dask worker"), slow=True),
    ("docs/model.md", "bmh calibrate himmetoglu2009_physio --model bmh50m_active_physio_first_estimate --out cal_active/"):
        Smoke(append=(("bmh calibrate", _CAL),), slow=True),
    ("docs/calibration.md", "bmh calibrate himmetoglu2009_physio --out calibrated/     # both cores (local processes)"):
        Smoke(append=(("bmh calibrate", _CAL), ("bmh run", _RUN)), slow=True),
    ("docs/calibration.md", "bmh ensemble cal/s1 cal/s2 cal/s3 --out ens/                  # all CPUs (local processes)"):
        Smoke(setup=tuple(f"bmh calibrate himmetoglu2009_physio --out cal/s{i} --seed {i} {_CAL}" for i in (1, 2, 3)),
              append=(("bmh ensemble", "--n-max 2 --executor serial"),), slow=True),
    ("docs/calibration.md", "bmh run jari --model bmh50m_paper --out paper_run/"):
        Smoke(append=(("bmh run", _RUN), ("bmh calibrate", _CAL)), slow=True),
    ("docs/seats.md", "bmh compare seat_yielding_1970s seat_all_belts_to_seat --protocol euroncap-whiplash --out DIR"):
        Smoke(),  # full size: four 300 ms runs and the page, ~15 s
    ("docs/seats.md", "bmh compare generic_seat seat_high_retention_1997 --pulse euroncap-mid --out DIR"):
        Smoke(append=(("bmh compare", "--duration 150ms"),)),  # and bmh export of one seat's run
    ("docs/seats.md", "from bmh.compare import compare"): Smoke(),
    ("docs/seats.md", "bmh compare generic_seat generic_seat_active_hr --pulse euroncap-mid --out DIR"):
        Smoke(append=(("bmh compare", "--duration 120ms"),)),  # fixed against active head restraint
    **{(f"docs/tutorials/{name}.md", f"python docs/tutorials/{name}.py{args}"):
       Smoke(not_run="run in its smoke size by tests/test_tutorials.py (which checks the output too)")
       for name, run_args in (("paper", " --out paper_figures"), ("python_api", " --out api_figures"),
                              ("design_study", " --out study_figures --keep my_study"),
                              ("my_seat", " --out my_seat_figures --keep my_seat"),
                              ("two_seats", " --out two_seats_figures --keep my_comparison"))
       for args in (run_args, "")},
    ("docs/workbench.md", "bmh workbench --env generic_seat --port 8786 --out saved     # serves http://127.0.0.1:8786/"):
        Smoke(append=(("bmh workbench", "--no-browser"),), background=("bmh workbench",)),  # it starts and listens
    ("docs/workbench.md", "from bmh.workbench.server import Running, Workbench"): Smoke(),
    ("docs/workbench.md", "BMH_WORKBENCH_SCREENSHOTS=docs/img python -m pytest -q tests/test_workbench.py -k pin"):
        Smoke(not_run="writes the screenshots into the repository; the test itself runs in the default suite"),
    ("docs/workbench.md", "python benchmarks/workbench_latency.py            # 40 slider moves; --smoke: 5"):
        Smoke(not_run="every benchmark runs with --smoke in test_benchmark_smoke_runs"),
    ("docs/validation.md", "bmh validate --model bmh50f --env frontiers2021_hr10 --targets frontiers2021_female_hr10 --suite paper --no-sensitivity --out female10/"):
        Smoke(verdict=("bmh validate",)),  # two validation runs of ~4 s each; exit 1 is the verdict (misses)
    ("docs/validation.md", "bmh validate --out validation/report                 # BMH 50th male, JARI rigid seat"):
        Smoke(append=(("bmh validate", "--suite paper --trajectories 2 --executor serial"),), verdict=("bmh validate",),
              slow=True),
}


# ------------------------------------------------------------------- running a command
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _env() -> dict[str, str]:
    bindir = str(Path(sys.executable).parent)  # bmh, dask, python of this environment
    return {**os.environ, "PATH": bindir + os.pathsep + os.environ.get("PATH", ""), "MPLBACKEND": "Agg"}


def _smoke_study(src: Path, dst: Path, runs: int = 4, best: int = 0) -> Path:
    """A copy of study file ``src`` with a design of ``runs`` runs and at most ``best`` best runs
    (re-simulated with plots: the docs' STUDY.toml, tests/data/docs_smoke_study.toml, has one)."""
    import tomlkit

    doc = tomlkit.parse(src.read_text(encoding="utf-8"))
    design = doc["design"]
    method = design.get("method", "lhs")
    if method == "cmaes":
        design["max_evaluations"] = runs
    elif method == "morris":
        design["trajectories"] = 2
    elif method == "saltelli":
        design["base_samples"] = 2
    elif method == "full_factorial":
        design["levels"] = 2
    else:
        design["runs"] = runs
    if "report" in doc and int(doc["report"].get("best", 0)) > best:
        doc["report"]["best"] = best
    dst.write_text(tomlkit.dumps(doc), encoding="utf-8")
    return dst


class Workdir:
    """The folder a block runs in, with the files its placeholders name."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.port = _free_port()
        study = ROOT / "tests" / "data" / "docs_smoke_study.toml"
        shutil_copy(study, path / "smoke_study.toml")
        shutil_copy(ROOT / "src" / "bmh" / "data" / "models" / "bmh50m.toml", path / "my.toml")
        shutil_copy(ROOT / "src" / "bmh" / "data" / "environments" / "jari_rigid_seat.toml", path / "my_env.toml")
        shutil_copy(ROOT / "src" / "bmh" / "data" / "targets" / "himmetoglu2009_physio.toml", path / "my_targets.toml")

    def substitute(self, line: str) -> str:
        """Documented placeholders -> the files and addresses made here."""
        line = re.sub(r"tcp://(HOST|SCHEDULER):8786", f"tcp://127.0.0.1:{self.port}", line)
        line = line.replace("--port 8786", f"--port {self.port}")
        line = re.sub(r"(?<![\w/.-])STUDY\.toml\b", "smoke_study.toml", line)
        return re.sub(r"(?<![\w/.-])DIR\b", "out_dir", line)


def shutil_copy(src: Path, dst: Path) -> None:
    dst.write_bytes(src.read_bytes())


def _run(cmd: str | list[str], cwd: Path, what: str, verdict: bool = False) -> subprocess.CompletedProcess[str]:
    args = ["bash", "-c", cmd] if isinstance(cmd, str) else cmd
    p = subprocess.run(args, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=TIMEOUT_S)
    if verdict and p.returncode == 1 and p.stderr.startswith("bmh: validation failed: ") and "wrote " in p.stdout:
        return p  # the documented verdict of a model that misses a target: the report is written
    assert p.returncode == 0, (f"{what}: `{cmd}` exited {p.returncode}\nstdout: {p.stdout[-3000:]}\n"
                               f"stderr: {p.stderr[-3000:]}")
    return p


def _wait_for_port(port: int, procs: list[subprocess.Popen[bytes]], timeout_s: float = 120.0) -> None:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        for p in procs:
            assert p.poll() is None, f"a background command ended with {p.returncode}"
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1.0):
                return
        except OSError:
            time.sleep(0.5)
    raise AssertionError(f"nothing listens on port {port} after {timeout_s} s")


def _stop(procs: list[subprocess.Popen[bytes]]) -> None:
    for p in procs:  # each was started in its own session: its group is exactly what it started
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)


def _command_lines(block: Block) -> list[str]:
    """The commands of a shell block: comment lines dropped, continuation lines joined."""
    out: list[str] = []
    cont = ""
    for raw in block.lines:
        line = raw.strip()
        if not line or (line.startswith("#") and not cont):
            continue
        if line.endswith("\\"):
            cont += line[:-1] + " "
            continue
        out.append(cont + line)
        cont = ""
    return out


def _strip_comment(line: str) -> str:
    """``cmd --x 1   # note`` -> ``cmd --x 1`` (a ``#`` inside quotes or a word is kept)."""
    quote = ""
    for i, ch in enumerate(line):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip()
    return line


def _drop_install(line: str) -> str:
    """The README's install-and-run lines: drop the venv and pip parts (CI installs bmh)."""
    parts = [p.strip() for p in line.split("&&")]
    keep = [p for p in parts if not p.startswith(("python3 -m venv", ". .venv/bin/activate", "pip install"))]
    return " && ".join(keep)


def run_shell_block(block: Block, smoke: Smoke, wd: Workdir) -> None:
    procs: list[subprocess.Popen[bytes]] = []
    try:
        for cmd in smoke.setup:
            _run(wd.substitute(cmd), wd.path, f"setup of {block.key}")
        for cmd in smoke.background:
            if not any(_strip_comment(c).startswith(cmd) for c in _command_lines(block)):
                line = wd.substitute(cmd)  # a server the block assumes (not one of its lines)
                procs.append(subprocess.Popen(["bash", "-c", line], cwd=wd.path, env=_env(),
                                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                              start_new_session=True))
                if cmd.startswith("dask scheduler"):
                    _wait_for_port(wd.port, procs)
        for raw in _command_lines(block):
            line = _strip_comment(raw)
            if any(line.startswith(p) for p, _ in smoke.skip):
                continue
            for prefix, extra in smoke.append:
                if line.startswith(prefix) or _drop_install(line).startswith(prefix):
                    line = f"{line} {extra}"
            line = wd.substitute(_drop_install(line))
            if any(_strip_comment(raw).startswith(p) for p in smoke.background):
                procs.append(subprocess.Popen(["bash", "-c", line], cwd=wd.path, env=_env(),
                                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                              start_new_session=True))
                if line.startswith(("dask scheduler", "bmh workbench")):
                    _wait_for_port(wd.port, procs)  # the server answers before the block goes on
                continue
            _run(line, wd.path, f"{block.file} block {block.key[1]!r}", verdict=line.startswith(smoke.verdict)
                 if smoke.verdict else False)
    finally:
        _stop(procs)


def _params() -> list[object]:
    out = []
    for b in all_blocks():
        smoke = BLOCKS.get(b.key)
        if smoke is None or smoke.not_run:
            continue
        marks = [pytest.mark.slow] if smoke.slow else []
        out.append(pytest.param(b, smoke, id=f"{b.file}:{b.key[1][:40]}", marks=marks))
    return out


# ----------------------------------------------------------------------------- the tests
def test_every_block_is_in_the_table():
    blocks = all_blocks()
    keys = {b.key for b in blocks}
    missing = [b.key for b in blocks if b.key not in BLOCKS and (b.lang in SHELL | {"python", ""}
                                                                or b.key[1].startswith("[study]"))]
    assert not missing, f"blocks not in tests/test_docs_commands.py BLOCKS (say how each runs): {missing}"
    stale = [k for k in BLOCKS if k not in keys]
    assert not stale, f"BLOCKS entries that match no block any more: {stale}"
    untagged = [b.key for b in blocks if not b.lang]
    assert not untagged, f"code blocks without a language (```bash, ```toml, ```text, ...): {untagged}"


def test_block_reader_and_substitutions(tmp_path):
    md = tmp_path / "x.md"
    md.write_text("text\n```bash\nbmh study STUDY.toml --out DIR  # note\n```\n- item\n  ```python\n  x = 1\n"
                  "  ```\n", encoding="utf-8")
    got = read_blocks(md)
    assert [(b.lang, b.lines) for b in got] == [("bash", ("bmh study STUDY.toml --out DIR  # note",)),
                                                ("python", ("x = 1",))]
    wd = Workdir(tmp_path)
    line = wd.substitute(_strip_comment(got[0].lines[0]))
    assert line == "bmh study smoke_study.toml --out out_dir"
    assert wd.substitute("CAL_DIR/x MY_STUDY.toml --scheduler tcp://HOST:8786") == (
        f"CAL_DIR/x MY_STUDY.toml --scheduler tcp://127.0.0.1:{wd.port}")
    assert _drop_install("python3 -m venv .venv && . .venv/bin/activate && pip install . && bmh run jari") == (
        "bmh run jari")


@pytest.mark.parametrize(("block", "smoke"), _params())
def test_documented_block_runs(block: Block, smoke: Smoke, tmp_path):
    wd = Workdir(tmp_path)
    if smoke.study:
        (tmp_path / "doc_study.toml").write_text("\n".join(block.lines) + "\n", encoding="utf-8")
        src = _smoke_study(tmp_path / "doc_study.toml", tmp_path / "doc_study_smoke.toml")
        _run(["bmh", "study", str(src), "--out", str(tmp_path / "study"), "--serial"], tmp_path, block.file)
        assert (tmp_path / "study" / "runs.csv").is_file()
    elif block.lang == "python":
        code = "\n".join(wd.substitute(line) for line in block.lines)
        _run([sys.executable, "-c", code], tmp_path, f"{block.file} python block")
    else:
        assert block.lang in SHELL, block.key
        run_shell_block(block, smoke, wd)


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_study_runs(path, tmp_path):
    src = _smoke_study(path, tmp_path / path.name)
    _run(["bmh", "study", str(src), "--out", str(tmp_path / "study"), "--serial"], tmp_path, str(path))
    with (tmp_path / "study" / "runs.csv").open(encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4  # the smoke runs
    # a variant may fail (a row with its message: docs/study.md); the example must not fail whole
    assert {r["status"] for r in rows} <= {"ok", "failed"} and any(r["status"] == "ok" for r in rows), rows


#: benchmarks whose --smoke still takes > 30 s (a full Numba compile, pools and a calibration)
SLOW_BENCHMARKS = {"startup.py", "study_throughput.py"}


@pytest.mark.parametrize("path", [pytest.param(p, id=p.name, marks=[pytest.mark.slow] if p.name in SLOW_BENCHMARKS
                                               else []) for p in BENCHMARKS])
def test_benchmark_smoke_runs(path, tmp_path):
    p = _run([sys.executable, str(path), "--smoke"], tmp_path, path.name)
    assert re.search(r"^[a-z0-9_]+=\S", p.stdout, flags=re.M), f"{path.name} printed no key=value line"
