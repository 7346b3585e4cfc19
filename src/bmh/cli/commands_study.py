"""`bmh study`."""

from __future__ import annotations

import click


def register(cli: click.Group) -> None:
    @cli.command("study")
    @click.argument("study_file", metavar="STUDY.toml", type=click.Path(dir_okay=False))
    @click.option("--out", "out", required=True, type=click.Path(file_okay=False),
                  help="Output folder: runs.parquet/csv, journal.jsonl, report.html, best/. An unfinished "
                       "study there is resumed.")
    @click.option("--overwrite", is_flag=True,
                  help="Write into a folder holding other files too (bmh replaces only its own files and keeps the others).")
    @click.option("--workers", type=click.IntRange(min=1), default=None,
                  help="Local worker processes (default: all CPUs).")
    @click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
                  help="Run on the Dask cluster of this scheduler instead of local processes.")
    @click.option("--serial", is_flag=True, help="Run in this process (debugging).")
    @click.option("--no-report", is_flag=True, help="Write the table only (no report.html, no best/ runs).")
    def study_cmd(study_file, out, overwrite, workers, scheduler, serial, no_report):
        """Run the design study STUDY.toml (factors, design, responses) into --out."""
        from bmh.study import make_executor
        from bmh.study.study import load_study, run_study

        if scheduler and (workers or serial):
            raise click.UsageError("--scheduler runs on the Dask cluster: do not combine it with --workers/--serial")
        if serial and workers:
            raise click.UsageError("--serial runs in this process: do not combine it with --workers")
        spec = load_study(study_file)
        kind = "dask" if scheduler else ("serial" if serial else "process")
        from tqdm import tqdm

        bar = None
        last = 0

        def progress(now, replayed, total):
            nonlocal bar, last
            if bar is None:
                # initial = replayed runs: the rate counts only runs computed now
                bar = tqdm(total=total, initial=replayed, unit="run", desc="study", leave=True, smoothing=0.1)
                if replayed:
                    click.echo(f"resuming: {replayed} of {total} runs are in the journal", err=True)
            bar.update(now - last)
            last = now

        # connect (and fail on an unreachable scheduler) before any run
        with make_executor(kind, workers, address=scheduler) as ex:
            try:
                df = run_study(spec, out, executor=ex, progress=progress, report=not no_report, overwrite=overwrite,
                               notify=lambda m: click.echo(f"bmh: {m}", err=True))
            finally:
                if bar is not None:
                    bar.close()
        n_fail = int((df["status"] != "ok").sum())
        click.echo(f"wrote {out}: {len(df)} runs ({n_fail} failed) -> runs.parquet, runs.csv, report.html")
