"""Command-line interface of bmh: a thin layer over the public API.

Every command maps to one public function; any :class:`bmh.errors.BmhError` (or a bad
option) ends the program with one line on stderr and exit code 1 -- no traceback.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import click

from bmh.errors import BmhError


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


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--version", is_flag=True, expose_value=False, is_eager=True, callback=_print_version,
              help="Show the version (from the installed package's metadata) and exit.")
def cli() -> None:
    """bmh -- biofidelic multi-body human model for rear-impact simulation."""


def _register() -> None:
    # Subcommands live in their own modules; each module exposes `register(cli)`.
    from bmh.cli import commands_run

    commands_run.register(cli)
    # -- other command modules register below this line --
    from bmh.cli import (
        commands_analysis,
        commands_calibrate,
        commands_ensemble,
        commands_protocol,
        commands_scale,
        commands_study,
        commands_validate,
    )

    for mod in (commands_analysis, commands_calibrate, commands_validate, commands_protocol, commands_scale,
                commands_study, commands_ensemble):
        mod.register(cli)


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
            f"the *.nbi and *.nbc files in {where} (they are rebuilt on the next run, 15-30 s) or set "
            "NUMBA_CACHE_DIR to an empty folder")


def main(argv: list[str] | None = None) -> int:
    for stream in (sys.stdout, sys.stderr):  # an ASCII locale (LC_ALL=C) must not end a run
        if hasattr(stream, "reconfigure"):
            try:
                stream.reconfigure(errors="backslashreplace")
            except (ValueError, OSError):  # pragma: no cover - a replaced or closed stream
                pass
    _register()
    try:
        cli.main(args=argv, prog_name="bmh", standalone_mode=False)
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
