"""Command-line interface of bmh: a thin layer over the public API.

Every command maps to one public function; any :class:`bmh.errors.BmhError` (or a bad
option) ends the program with one line on stderr and exit code 1 -- no traceback.
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path
from typing import Any

import click

from bmh.errors import BmhError

#: command name -> (module that defines it with ``register(cli)``, its one-line help).
#: The modules are imported only when their command runs (or its --help is asked for), so that
#: ``bmh --help`` does not pull NumPy, Numba, xarray or the model; the one-line help is kept here
#: for the command list (tests/test_cli_startup.py checks it against each command's own help).
_COMMANDS: dict[str, tuple[str, str]] = {
    "calibrate": ("bmh.cli.commands_calibrate",
                  "Identify the parameters named in TARGETS (built-in name or TOML) with CMA-ES."),
    "compare": ("bmh.cli.commands_compare",
                "Run a protocol (or one pulse) on each seat and write DIR/report.html (seats side by side) and "
                "DIR/compare.json."),
    "criteria": ("bmh.cli.commands_analysis", "Whiplash injury criteria of a run (RUN_DIR/responses.nc)."),
    "ensemble": ("bmh.cli.commands_ensemble", "Ensemble of the calibrations in CAL_DIR..."),
    "export": ("bmh.cli.commands_analysis", "Export a run (RUN_DIR/responses.nc) to an exchange format."),
    "model": ("bmh.cli.commands_run", "Inspect the model definition."),
    "protocol": ("bmh.cli.commands_protocol",
                 "Run protocol NAME on a seat and write DIR/score.json, DIR/report.html and one run directory "
                 "per pulse."),
    "pulse": ("bmh.cli.commands_protocol", "Protocol sled pulses: list them, check a measured pulse against one."),
    "rate": ("bmh.cli.commands_analysis", "ISO/TS 18571 rating of SIM_CSV against the reference REF_CSV."),
    "run": ("bmh.cli.commands_run",
            "Simulate a case and write DIR: responses.csv/.nc, summary.json, plots, animation."),
    "scale": ("bmh.cli.commands_scale",
              "Scale the occupant SOURCE (built-in name or TOML) to a family member or a size."),
    "study": ("bmh.cli.commands_study", "Run the design study STUDY.toml (factors, design, responses) into --out."),
    "validate": ("bmh.cli.commands_validate",
                 "Validate a model: targets, paper plots, the 35 km/h end-stop check, parameter sources and a "
                 "Morris sensitivity screening (OUT/report.md), the component cases (OUT/components/) and the "
                 "severity sweep (OUT/severity/)."),
    "workbench": ("bmh.cli.commands_workbench",
                  "Serve the live seat workbench: sliders, curves, criteria and the occupant outline of a case."),
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use (click's lazy-group pattern:
    ``list_commands`` names them from a table, ``get_command`` imports the defining module)."""

    def __init__(self, *args: Any, lazy: dict[str, tuple[str, str]], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.lazy = lazy
        self._loaded: set[str] = set()

    def load_module(self, module: str) -> None:
        """Import ``module`` and add its commands (once)."""
        if module not in self._loaded:
            importlib.import_module(module).register(self)
            self._loaded.add(module)

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except BrokenPipeError:
            # `bmh ... | head`: the reader closed the pipe, it has what it wanted -- not an
            # error (click would turn it into exit status 1); stdout is pointed at devnull
            # so that the flush at exit is quiet (the recipe of the Python docs, signal module)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return None

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(super().list_commands(ctx)) | set(self.lazy))

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.commands and cmd_name in self.lazy:
            self.load_module(self.lazy[cmd_name][0])
        return super().get_command(ctx, cmd_name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        # as click.Group.format_commands, but a command not loaded yet is listed with its
        # one-line help from the table instead of being imported
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = []
        for name in names:
            cmd = self.commands.get(name)
            if cmd is None:
                # shortened as click shortens a command's own help
                rows.append((name, click.Command(name, help=self.lazy[name][1]).get_short_help_str(limit)))
            elif not cmd.hidden:
                rows.append((name, cmd.get_short_help_str(limit)))
        with formatter.section("Commands"):
            formatter.write_dl(rows)


def _print_version(ctx: click.Context, _param: click.Parameter, value: bool) -> None:
    """``bmh --version``: the installed distribution's version (importlib.metadata, the number
    pyproject.toml declares); nothing heavier is imported."""
    if not value or ctx.resilient_parsing:
        return
    from importlib import metadata

    try:
        version = metadata.version("bmh")
    except metadata.PackageNotFoundError:  # a source tree on sys.path, never installed
        version = "0+unknown (not installed; pip install -e . gives the version)"
    click.echo(f"bmh {version}")
    ctx.exit(0)


@click.group(cls=LazyGroup, lazy=_COMMANDS, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--version", is_flag=True, expose_value=False, is_eager=True, callback=_print_version,
              help="Show the version (from the installed package's metadata) and exit.")
def cli() -> None:
    """bmh -- biofidelic multi-body human model for rear-impact simulation."""


def load_all_commands() -> None:
    """Import every command module (for tools that walk the whole command tree)."""
    assert isinstance(cli, LazyGroup)
    for module, _help in _COMMANDS.values():
        cli.load_module(module)


def _numba_cache_hint(exc: BaseException) -> str | None:
    """A damaged Numba cache file (a killed compile, a disk full) fails on every later
    start with an unpickling error; say which folder to delete."""
    import pickle

    chain: list[BaseException] = []
    e: BaseException | None = exc
    while e is not None and len(chain) < 10:
        chain.append(e)
        e = e.__cause__ or e.__context__
    if not any(isinstance(x, (pickle.UnpicklingError, EOFError)) or "numba" in type(x).__module__
               or "pickle" in str(x).lower() for x in chain):
        return None
    import traceback

    frames = [f.filename for x in chain for f in traceback.extract_tb(x.__traceback__)]
    if not any("numba" in f and "caching" in f for f in frames) and not isinstance(exc, pickle.UnpicklingError):
        return None
    env = os.environ.get("NUMBA_CACHE_DIR")
    where = env if env else f"the __pycache__ folders under {Path(__file__).resolve().parents[1]}"
    return (f"the compiled-code cache of Numba is damaged ({type(exc).__name__}: {str(exc)[:80]}); delete "
            f"the *.nbi and *.nbc files in {where} (they are rebuilt on the next run: about 40 s of compiling) or set "
            "NUMBA_CACHE_DIR to an empty folder")


def main(argv: list[str] | None = None) -> int:
    for stream in (sys.stdout, sys.stderr):  # an ASCII locale (LC_ALL=C) must not end a run
        if hasattr(stream, "reconfigure"):
            try:
                stream.reconfigure(errors="backslashreplace")
            except (ValueError, OSError):  # pragma: no cover - a replaced or closed stream
                pass
    try:
        cli.main(args=argv, prog_name="bmh", standalone_mode=False)
        sys.stdout.flush()  # a reader that closed the pipe early shows here, not at exit
    except BrokenPipeError:  # the same as in LazyGroup.invoke, for output still buffered
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except click.exceptions.Abort:  # click turns Ctrl-C (KeyboardInterrupt) into Abort
        click.echo("bmh: interrupted", err=True)
        return 130
    except click.ClickException as exc:
        click.echo(f"bmh: {exc.format_message()}", err=True)
        return exc.exit_code or 2
    except BmhError as exc:
        click.echo(f"bmh: error: {exc}", err=True)
        return 1
    except KeyboardInterrupt:
        click.echo("bmh: interrupted", err=True)
        return 130
    except Exception as exc:  # an unexpected failure: still one line, no traceback
        if os.environ.get("BMH_DEBUG"):
            raise
        hint = _numba_cache_hint(exc)
        if hint:
            click.echo(f"bmh: error: {hint}", err=True)
            return 1
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        click.echo(f"bmh: internal error: {type(exc).__name__}: {msg} (set BMH_DEBUG=1 for a traceback)", err=True)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
