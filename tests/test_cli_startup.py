"""Fast start: `import bmh` and `bmh --help` import no heavy library and no command module;
the CLI's lazy command table agrees with the commands themselves.

(Speed itself is measured by benchmarks/startup.py, never asserted here: these tests check
what gets imported, which is what makes the start fast.)
"""

from __future__ import annotations

import json
import subprocess
import sys

import click
import pytest

from bmh.cli import main as cli_main

#: what a fast start must not import (the kernels: bmh.core, bmh.laws)
HEAVY = ("numpy", "numba", "scipy", "xarray", "pandas", "matplotlib", "bmh.core", "bmh.laws", "bmh.run",
         "bmh.model")


def _modules_after(code: str) -> list[str]:
    """sys.modules (sorted) of a fresh interpreter after running ``code``."""
    prog = code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", prog], capture_output=True, text=True, check=True, timeout=120)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _heavy(mods: list[str]) -> list[str]:
    return [m for m in mods if any(m == h or m.startswith(h + ".") for h in HEAVY)]


def test_import_bmh_pulls_no_heavy_library():
    mods = _modules_after("import bmh")
    assert _heavy(mods) == []
    assert "importlib.metadata" not in mods  # the version is read on first use only


def test_public_names_stay_one_attribute_away():
    mods = _modules_after("import bmh, bmh.run\nassert bmh.simulate is bmh.run.simulate\n"
                          "assert bmh.make_executor.__module__.startswith('bmh.study')")
    assert "bmh.run" in mods


def test_bmh_help_imports_no_command_module():
    mods = _modules_after("from bmh.cli.main import main\nimport contextlib, io\n"
                          "with contextlib.redirect_stdout(io.StringIO()):\n    assert main(['--help']) == 0")
    assert _heavy(mods) == []
    assert [m for m in mods if m.startswith("bmh.cli.commands_")] == []


def test_a_command_loads_only_its_own_module():
    mods = _modules_after("from bmh.cli.main import main\nimport contextlib, io\n"
                          "with contextlib.redirect_stdout(io.StringIO()):\n    assert main(['pulse', 'list']) == 0")
    assert [m for m in mods if m.startswith("bmh.cli.commands_")] == ["bmh.cli.commands_protocol"]


@pytest.mark.parametrize("module", sorted({m for m, _ in cli_main._COMMANDS.values()}))
def test_lazy_table_names_every_command_of_a_module_with_its_own_help(module):
    import importlib

    group = click.Group("scratch")
    importlib.import_module(module).register(group)
    listed = {name for name, (mod, _) in cli_main._COMMANDS.items() if mod == module}
    assert set(group.commands) == listed
    for name, cmd in group.commands.items():
        # the command list of `bmh --help` shows the table's text: it must be the command's own
        assert cmd.get_short_help_str(limit=10_000) == cli_main._COMMANDS[name][1], name


def test_help_lists_every_command_and_an_unknown_one_is_refused(capsys):
    assert cli_main.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in cli_main._COMMANDS:
        assert f"  {name} " in out, name
    assert cli_main.main(["no-such-command"]) == 2
    assert "No such command 'no-such-command'" in capsys.readouterr().err


def test_workbench_without_its_extra_says_what_to_install():
    """Without fastapi (the `workbench` extra) `bmh workbench` is one line naming the package."""
    import subprocess
    import sys

    code = ("import sys; sys.modules['fastapi'] = None\n"
            "from bmh.cli.main import main\n"
            "raise SystemExit(main(['workbench', '--no-browser']))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 1, p.stderr
    assert p.stderr.strip().splitlines() == [
        "bmh: error: bmh workbench needs fastapi, which is not installed; expected pip install 'bmh[workbench]'"]
