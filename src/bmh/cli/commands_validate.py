"""`bmh validate`: the validation report (:func:`bmh.validation.validate`)."""

from __future__ import annotations

import click


def register(cli: click.Group) -> None:
    """Add the ``validate`` command to ``cli``."""
    from bmh.validation.report import DEFAULT_END_STOP_MARGIN_DEG, DEFAULT_TARGETS

    @cli.command("validate")
    @click.option("--out", "out", required=True, type=click.Path(file_okay=False),
                  help="Report folder (report.md, validation.json, PNGs): new, empty or written by bmh validate.")
    @click.option("--overwrite", is_flag=True,
                  help="Write into a folder holding other files too (bmh replaces only its own files).")
    @click.option("--model", default="bmh50m", show_default=True, help="Occupant model (built-in name or TOML).")
    @click.option("--env", "env", default="jari", show_default=True, help="Environment (built-in name or TOML).")
    @click.option("--targets", "targets", multiple=True, metavar="T",
                  help=f"Target set (built-in name or TOML); repeatable, the first counts for the verdict "
                       f"[default: {' '.join(DEFAULT_TARGETS)}].")
    @click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
                  help="Override a parameter by its TOML path (value in the file's unit). Repeatable.")
    @click.option("--high-severity-kmh", type=float, default=35.0, show_default=True,
                  help="Delta-V of the high-severity run [km/h].")
    @click.option("--end-stop-margin", "margin", type=float, default=DEFAULT_END_STOP_MARGIN_DEG, show_default=True,
                  help="Allowed rotation beyond a joint's ROM limit in the high-severity run [deg].")
    @click.option("--no-sensitivity", is_flag=True, help="Skip the Morris screening.")
    @click.option("--trajectories", type=int, default=10, show_default=True, help="Morris trajectories.")
    @click.option("--seed", type=int, default=1, show_default=True, help="Seed of the Morris design.")
    @click.option("--executor", "kind", type=click.Choice(["process", "serial", "dask"]), default="process",
                  show_default=True, help="Where the sensitivity runs go.")
    @click.option("--workers", type=int, default=None, help="Worker processes (default: all CPUs).")
    @click.option("--address", default=None, help="Dask scheduler address for --executor dask.")
    def validate_cmd(out, overwrite, model, env, targets, sets, high_severity_kmh, margin, no_sensitivity, trajectories, seed,
                     kind, workers, address):
        """Validate a model: targets, paper plots, the 35 km/h end-stop check, parameter
        sources and a Morris sensitivity screening, written to OUT/report.md.

        Exit code 0 when every target of the first target set and the high-severity
        check pass, 1 otherwise."""
        from bmh.cli.commands_run import parse_set
        from bmh.errors import InputError
        from bmh.study import make_executor
        from bmh.validation import validate

        names = [t.strip() for item in targets for t in item.split(",") if t.strip()] or list(DEFAULT_TARGETS)
        if not no_sensitivity and trajectories < 2:
            raise InputError(f"--trajectories {trajectories}: expected >= 2")
        overrides = parse_set(sets)
        with make_executor("serial" if no_sensitivity else kind, workers, address=address) as ex:
            rep = validate(out, model=model, environment=env, targets=names, high_severity_kmh=high_severity_kmh,
                           end_stop_margin_deg=margin, sensitivity=not no_sensitivity,
                           sensitivity_trajectories=trajectories, seed=seed, overrides=overrides, executor=ex,
                           overwrite=overwrite)
        first = names[0]
        rows = rep.rows[first]
        hs = rep.high_severity
        click.echo(f"wrote {out}/report.md in {rep.elapsed_s:.1f} s")
        for name, rs in rep.rows.items():
            click.echo(f"  targets {name}: {sum(r['pass'] for r in rs)}/{len(rs)} pass")
        if hs["numerical_failure"]:
            hs_text = f"FAIL (numerical failure: {hs['error']})"
        else:
            hs_text = (f"{'PASS' if hs['pass'] else 'FAIL'} (largest excursion beyond a ROM limit "
                       f"{hs['max_excursion_deg']:.1f} deg at {hs['worst_joint']}, margin {hs['end_stop_margin_deg']:g} deg)")
        click.echo(f"  high-severity {hs['delta_v_kmh_requested']:g} km/h: {hs_text}")
        if rep.sensitivity is not None:
            f = rep.sensitivity["failed"]
            click.echo(f"  sensitivity: {rep.sensitivity['runs']} runs, {f['count']} failed")
        if not rep.all_pass:
            failed = [r["name"] for r in rows if not r["pass"]]
            parts = []
            if failed:
                parts.append(f"{len(failed)} of {len(rows)} targets of {first} fail")
            if not hs["pass"]:
                parts.append("the high-severity check fails")
            # one line on stderr and exit code 1 (bmh.cli.main prints a ClickException as "bmh: <message>")
            raise click.ClickException(f"validation failed: {'; '.join(parts)} (see {out}/report.md)")
