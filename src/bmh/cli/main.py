"""Command-line interface of bmh: a thin layer over the public API.

Every command maps to one public function; any :class:`bmh.errors.BmhError` (or a bad
option) ends the program with one line on stderr and exit code 1 -- no traceback.
"""

from __future__ import annotations

import os
import sys

import click

from bmh.errors import BmhError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="bmh")
def cli() -> None:
    """bmh -- biofidelic multi-body human model for rear-impact simulation."""


def _register() -> None:
    # Subcommands live in their own modules; each module exposes `register(cli)`.
    from bmh.cli import commands_run

    commands_run.register(cli)
    # -- other command modules register below this line --
    from bmh.cli import commands_analysis
    commands_analysis.register(cli)
    from bmh.cli import commands_calibrate

    commands_calibrate.register(cli)
    from bmh.cli import commands_validate
    commands_validate.register(cli)
    from bmh.cli import commands_study; commands_study.register(cli)


def main(argv: list[str] | None = None) -> int:
    _register()
    try:
        cli.main(args=argv, prog_name="bmh", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("bmh: aborted", err=True)
        return 1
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
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        click.echo(f"bmh: internal error: {type(exc).__name__}: {msg} (set BMH_DEBUG=1 for a traceback)", err=True)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
