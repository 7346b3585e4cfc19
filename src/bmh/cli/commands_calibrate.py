"""`bmh calibrate`."""

from __future__ import annotations

import click


def register(cli: click.Group) -> None:
    @cli.command("calibrate")
    @click.argument("targets")
    @click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="Output folder: journal.jsonl while it runs, then the calibrated model/environment TOML and calibration.json. An unfinished calibration there is resumed.")
    @click.option("--overwrite", is_flag=True, help="Write into a folder holding other files too (bmh replaces only its own files and keeps the others).")
    @click.option("--model", default=None, help="Occupant model to start from (default: the targets file's).")
    @click.option("--env", "env", default=None, help="Environment (default: the targets file's).")
    @click.option("--executor", "kind", type=click.Choice(["process", "serial", "dask"]), default="process", show_default=True)
    @click.option("--workers", type=click.IntRange(min=1), default=None, help="Worker processes (default: all CPUs).")
    @click.option("--address", "--scheduler", "address", default=None, help="Dask scheduler address (tcp://HOST:PORT); implies --executor dask.")
    @click.option("--max-evaluations", "max_evaluations", type=click.IntRange(min=1), default=None, help="CMA-ES evaluations, exactly (default: the targets file's); the start point is evaluated once more.")
    @click.option("--seed", type=int, default=None, help="Random seed (default: the targets file's).")
    def calibrate_cmd(targets, out, overwrite, model, env, kind, workers, address, max_evaluations, seed):
        """Identify the parameters named in TARGETS (built-in name or TOML) with CMA-ES."""
        from tqdm import tqdm

        from bmh.calibration import calibrate
        from bmh.study import make_executor

        if address:
            kind = "dask"
        bar = None
        last = 0

        def progress(done, total, best, computed):
            nonlocal bar, last
            if bar is None:
                if computed == 0 and done < total:
                    return  # still replaying the journal (fast): the bar starts with the first computed run
                # the bar starts here: initial = what is done (replayed from the journal, and
                # the first computed batch, which finished before the bar's clock started), so
                # the rate counts only evaluations computed while the bar runs
                replayed = done - computed
                if replayed:
                    click.echo(f"resuming: {replayed} evaluations replayed from the journal", err=True)
                bar = tqdm(total=total, initial=done, unit="run", desc="calibrate", leave=True, smoothing=0.1)
            else:
                bar.update(computed - last)
            last = computed
            bar.set_postfix(best=f"{best:.4g}")

        with make_executor(kind, workers, address=address) as ex:
            try:
                res = calibrate(targets, out, model=model, environment=env, executor=ex,
                                max_evaluations=max_evaluations, seed=seed, progress=progress, overwrite=overwrite,
                                notify=lambda m: click.echo(f"bmh: {m}", err=True))
            finally:
                if bar is not None:
                    bar.close()
        click.echo(f"wrote {out}: {', '.join(res.files)}, calibration.json; objective {res.initial_objective:.4g} -> "
                   f"{res.objective:.4g} after {res.evaluations - 1} CMA-ES evaluations + the start point ({res.evaluated_now} computed now) "
                   f"in {res.elapsed_s:.0f} s")
        w = max(len(r["name"]) for r in res.rows)
        for r in res.rows:
            mv = "n/a" if r["model"] is None else f"{r['model']:.4g}"
            tgt = f"{r['target']:.4g} +- {r['tolerance']:.3g}" if r["kind"] == "value" else f"[{r['lower']:.4g}, {r['upper']:.4g}]"
            click.echo(f"  {'PASS' if r['pass'] else 'FAIL'}  {r['name']:<{w}}  model {mv:>9} {r['unit']:<5} target {tgt}")
