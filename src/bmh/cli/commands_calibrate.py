"""`bmh calibrate`."""

from __future__ import annotations

import click


def register(cli: click.Group) -> None:
    @cli.command("calibrate")
    @click.argument("targets")
    @click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="Output folder: calibrated model/environment TOML and calibration.json.")
    @click.option("--model", default=None, help="Occupant model to start from (default: the targets file's).")
    @click.option("--env", "env", default=None, help="Environment (default: the targets file's).")
    @click.option("--journal", default=None, type=click.Path(dir_okay=False), help="Evaluation journal (default OUT.journal.jsonl); an existing one is resumed.")
    @click.option("--executor", "kind", type=click.Choice(["process", "serial", "dask"]), default="process", show_default=True)
    @click.option("--workers", type=int, default=None, help="Worker processes (default: all CPUs).")
    @click.option("--address", default=None, help="Dask scheduler address for --executor dask.")
    @click.option("--max-evaluations", "max_evaluations", type=int, default=None, help="Budget (default: the targets file's).")
    @click.option("--seed", type=int, default=None, help="Random seed (default: the targets file's).")
    def calibrate_cmd(targets, out, model, env, journal, kind, workers, address, max_evaluations, seed):
        """Identify the parameters named in TARGETS (built-in name or TOML) with CMA-ES."""
        from bmh.calibration import calibrate
        from bmh.study import make_executor

        try:
            from tqdm import tqdm
        except ImportError:  # pragma: no cover - tqdm is a dependency
            tqdm = None
        bar = None

        def progress(done, total, best):
            nonlocal bar
            if tqdm is None:
                click.echo(f"  {done}/{total} evaluations, best objective {best:.4g}", err=True)
                return
            if bar is None:
                bar = tqdm(total=total, unit="run", desc="calibrate", leave=True)
            bar.n = min(done, total)
            bar.set_postfix(best=f"{best:.4g}")
            bar.refresh()

        with make_executor(kind, workers, address=address) as ex:
            try:
                res = calibrate(targets, out, model=model, environment=env, journal=journal, executor=ex,
                                max_evaluations=max_evaluations, seed=seed, progress=progress)
            finally:
                if bar is not None:
                    bar.close()
        click.echo(f"wrote {out}: objective {res.initial_objective:.4g} -> {res.objective:.4g} after "
                   f"{res.evaluations} evaluations ({res.evaluated_now} run now) in {res.elapsed_s:.0f} s")
        w = max(len(r["name"]) for r in res.rows)
        for r in res.rows:
            mv = "n/a" if r["model"] is None else f"{r['model']:.4g}"
            tgt = f"{r['target']:.4g} +- {r['tolerance']:.3g}" if r["kind"] == "value" else f"[{r['lower']:.4g}, {r['upper']:.4g}]"
            click.echo(f"  {'PASS' if r['pass'] else 'FAIL'}  {r['name']:<{w}}  model {mv:>9} {r['unit']:<5} target {tgt}")
