"""`bmh ensemble`."""

from __future__ import annotations

import click


def register(cli: click.Group) -> None:
    @cli.command("ensemble")
    @click.argument("cal_dirs", metavar="CAL_DIR...", nargs=-1, required=True, type=click.Path(file_okay=False))
    @click.option("--out", "out", required=True, type=click.Path(file_okay=False),
                  help="Output folder: ensemble.json, ensemble.md, members.json, pareto.png.")
    @click.option("--overwrite", is_flag=True,
                  help="Write into a folder holding other files too (bmh replaces only its own files and keeps the others).")
    @click.option("--n-max", "n_max", type=click.IntRange(min=1), default=20, show_default=True,
                  help="At most this many members, taken from the seeds in turn (best objective first).")
    @click.option("--allow-miss", "allow_miss", multiple=True, metavar="NAME",
                  help="A target (its name) a member may fail; repeat for several.")
    @click.option("--pulse-scale", "pulse_scale", type=click.FloatRange(min=0, min_open=True), default=None,
                  help="Also run the members with the sled pulse scaled by this factor (e.g. 2.58 for 24 km/h).")
    @click.option("--no-propagation", is_flag=True, help="Only read the journals (front, members, spread): no runs.")
    @click.option("--executor", "kind", type=click.Choice(["process", "serial", "dask"]), default="process", show_default=True)
    @click.option("--workers", type=click.IntRange(min=1), default=None, help="Worker processes (default: all CPUs).")
    @click.option("--address", "--scheduler", "address", default=None, help="Dask scheduler address (tcp://HOST:PORT); implies --executor dask.")
    def ensemble_cmd(cal_dirs, out, overwrite, n_max, allow_miss, pulse_scale, no_propagation, kind, workers, address):
        """Ensemble of the calibrations in CAL_DIR... (bmh calibrate folders of the same targets, other
        seeds): Pareto front of paper vs physiology cost, the points meeting the targets, their
        parameter spread and the range of the injury criteria over them."""
        from bmh.calibration.ensemble import ensemble
        from bmh.study import make_executor

        if address:
            kind = "dask"
        with make_executor("serial" if no_propagation else kind, workers, address=address) as ex:
            res = ensemble(list(cal_dirs), out, overwrite=overwrite, n_max=n_max, allowed_misses=allow_miss,
                           propagation=not no_propagation, pulse_scale=pulse_scale, executor=ex,
                           notify=lambda m: click.echo(f"bmh: {m}", err=True))
        click.echo(f"wrote {out}: ensemble.json, ensemble.md, members.json, pareto.png; {res.n_evaluated} evaluations "
                   f"in {len(res.journals)} journal(s), {len(res.points)} distinct points, {res.n_meeting} meet the "
                   f"targets, {len(res.members)} members, Pareto front of {len(res.front)}")
        if not res.members:
            click.echo("bmh: no point meets the targets (see ensemble.md for the targets missed most often; "
                       "--allow-miss NAME admits a miss)", err=True)
        prop = res.propagation
        if prop:
            for case in prop["cases"]:
                click.echo(f"  criteria over the members, pulse scale {case['pulse_scale']:.4g} (min / median / max):")
                for k, r in case["ranges"].items():
                    if r["n"]:
                        click.echo(f"    {k:<24} {r['min']:>10.4g} {r['median']:>10.4g} {r['max']:>10.4g} "
                                   f"{prop['criteria'][k]['unit']}")
