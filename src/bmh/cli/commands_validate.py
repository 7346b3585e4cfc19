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
    @click.option("--suite", type=click.Choice(list(SUITES)), default="all", show_default=True,
                  help="paper: targets, paper plots, 35 km/h end stops, sources, Morris (OUT/report.md); "
                       "components: segment moment-angle and Stemper 2004 head-neck (OUT/components/); "
                       "severity: 9.3/16/24/35 km/h sweep with plausibility limits (OUT/severity/); "
                       "ensemble: JARI criteria over the shipped calibration's ensemble (OUT/ensemble/); all: every suite.")
    def validate_cmd(out, overwrite, model, env, targets, sets, high_severity_kmh, margin, no_sensitivity, trajectories, seed,
                     kind, workers, address, suite):
        """Validate a model: targets, paper plots, the 35 km/h end-stop check, parameter
        sources and a Morris sensitivity screening (OUT/report.md), the component cases
        (OUT/components/) and the severity sweep (OUT/severity/).

        Exit code 0 when every check of the chosen suites passes (paper: every target of
        the first target set and the high-severity check; components: every cervical level
        inside its physiological stiffness bounds; severity: every plausibility limit),
        1 otherwise."""
        import shutil
        import tempfile
        from pathlib import Path

        from bmh.cli.commands_run import parse_set
        from bmh.errors import InputError
        from bmh.fsutil import output_directory
        from bmh.study import make_executor
        from bmh.validation import validate

        names = [t.strip() for item in targets for t in item.split(",") if t.strip()] or list(DEFAULT_TARGETS)
        if not no_sensitivity and trajectories < 2:
            raise InputError(f"--trajectories {trajectories}: expected >= 2")
        overrides = parse_set(sets)
        if suite == "paper":
            with make_executor("serial" if no_sensitivity else kind, workers, address=address) as ex:
                rep = validate(out, model=model, environment=env, targets=names, high_severity_kmh=high_severity_kmh,
                               end_stop_margin_deg=margin, sensitivity=not no_sensitivity,
                               sensitivity_trajectories=trajectories, seed=seed, overrides=overrides, executor=ex,
                               overwrite=overwrite)
            extra: dict = {}
        else:
            # one output folder for every suite: checked now, written completely or not at all
            od = output_directory(out, overwrite=overwrite, kind="validate")
            extra = run_suites(suite, model=model, environment=env, overrides=overrides)
            with tempfile.TemporaryDirectory(prefix="bmh-validate-") as staging:
                rep = None
                if suite == "all":
                    with make_executor("serial" if no_sensitivity else kind, workers, address=address) as ex:
                        rep = validate(Path(staging) / "paper", model=model, environment=env, targets=names,
                                       high_severity_kmh=high_severity_kmh, end_stop_margin_deg=margin,
                                       sensitivity=not no_sensitivity, sensitivity_trajectories=trajectories,
                                       seed=seed, overrides=overrides, executor=ex)
                with od as tmp:
                    if rep is not None:
                        from bmh.fsutil import MANIFEST

                        shutil.copytree(Path(staging) / "paper", tmp, dirs_exist_ok=True,
                                        ignore=shutil.ignore_patterns(MANIFEST))
                    write_suites(extra, tmp)
                    if rep is not None:  # the report names the other suites' results
                        report = Path(tmp) / "report.md"
                        report.write_text(report.read_text().rstrip("\n") + "\n\n" + suites_md(extra))
            for note in od.notes():
                click.echo(f"  {note}")
            if rep is None:
                failed = echo_suites(extra, out)
                if failed:
                    raise click.ClickException(f"validation failed: {'; '.join(failed)} (see {out}/)")
                return
        if rep is None:  # pragma: no cover - every branch above sets it or returns
            raise RuntimeError("validate: no report")
        # the first target set by its name (rep.rows is keyed by the set's name, which a
        # --targets FILE does not have to share with its file name)
        first = next(iter(rep.rows))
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
            cont = f" ({f['continued']} with the balance followed from the shipped case)" if f.get("continued") else ""
            click.echo(f"  sensitivity: {rep.sensitivity['runs']} runs, {f['count']} failed{cont}")
        parts = echo_suites(extra, out)
        if not rep.all_pass or parts:
            failed = [r["name"] for r in rows if not r["pass"]]
            if not hs["pass"]:
                parts.insert(0, "the high-severity check fails")
            if failed:
                parts.insert(0, f"{len(failed)} of {len(rows)} targets of {first} fail")
            # one line on stderr and exit code 1 (bmh.cli.main prints a ClickException as "bmh: <message>")
            raise click.ClickException(f"validation failed: {'; '.join(parts)} (see {out}/report.md)")


SUITES = ("all", "paper", "components", "severity", "ensemble")


def run_suites(suite: str, *, model: str, environment: str, overrides) -> dict:
    """The component, severity and ensemble suites in memory (one public call each)."""
    from bmh.validation import components, ensemble_ranges, severity

    out: dict = {}
    if suite in ("all", "components"):
        out["components"] = components.component_suite(model, environment, overrides=overrides)
    if suite in ("all", "severity"):
        out["severity"] = severity.severity_sweep(model, environment, overrides=overrides)
    if suite in ("all", "ensemble"):
        out["ensemble"] = ensemble_ranges.shipped_ensemble_ranges(model, environment, overrides=overrides)
    return out


def write_suites(extra: dict, root) -> None:
    """Write each suite into its subfolder of ``root`` (the output folder being written)."""
    from pathlib import Path

    from bmh.validation import components, severity

    if "components" in extra:
        components.write_component_suite(extra["components"], Path(root) / "components")
    if "severity" in extra:
        severity.write_severity(extra["severity"], Path(root) / "severity")
    if "ensemble" in extra:
        from bmh.validation import ensemble_ranges

        ensemble_ranges.write_ranges(extra["ensemble"], Path(root) / "ensemble")


def echo_suites(extra: dict, out) -> list[str]:
    """One line per suite on stdout; returns the failed checks (empty: all pass)."""
    failed = []
    if "components" in extra:
        c = extra["components"]
        bad = [s["joint"] for s in c["segments"]["stiffness"] if not s["within"]]
        st = c.get("stemper")
        st_text = (f"Stemper 2004: not run ({c.get('stemper_skipped', '')})" if st is None else
                   f"Stemper 2004: ISO 18571 head-T1 angle {st['scores']['head-T1_angle']['iso18571']:.2f}, "
                   f"inside corridor {100 * st['scores']['head-T1_angle']['inside_fraction']:.0f} %")
        click.echo(f"  components: {len(bad)} of {len(c['segments']['stiffness'])} cervical levels beyond their "
                   f"stiffness bounds; {st_text} ({out}/components/components.md)")
        if bad:
            failed.append(f"cervical stiffness beyond its bounds at {', '.join(bad)}")
    if "severity" in extra:
        sw = extra["severity"]
        for r in sw["runs"]:
            if r["numerical_failure"]:
                click.echo(f"  severity {r['delta_v_kmh_requested']:g} km/h: numerical failure")
                continue
            bad = [k for k, v in r["limits"].items() if v["pass"] is False]
            click.echo(f"  severity {r['delta_v_kmh_requested']:g} km/h: {'PASS' if not bad else 'FAIL ' + ', '.join(bad)}")
        if not sw["all_pass"]:
            failed.append("severity limits fail")
    if "ensemble" in extra:
        e = extra["ensemble"]
        if e.get("skipped"):
            click.echo(f"  ensemble: not run ({e['skipped']})")
        else:
            nic = e["cases"][0]["ranges"]["NIC"]
            click.echo(f"  ensemble: {e['n_members']} calibrated parameter sets, NIC at "
                       f"{e['cases'][0]['delta_v_kmh']:.1f} km/h {nic['min']:.1f}-{nic['max']:.1f} m^2/s^2 "
                       f"({out}/ensemble/ensemble_ranges.md)")
    return failed


def suites_md(extra: dict) -> str:
    """The component and severity results as report sections (links into the subfolders)."""
    from bmh.validation import components, severity

    out = []
    if "components" in extra:
        c = extra["components"]
        seg = c["segments"]
        bad = [x["joint"] for x in seg["stiffness"] if not x["within"]]
        out += ["## Component cases (`components/`)", "",
                (f"Segment moment-angle: {len(seg['rows'])} comparisons, RMS rotation difference "
                 f"{min(r['rms_rotation_deg'] for r in seg['rows']):.1f}-"
                 f"{max(r['rms_rotation_deg'] for r in seg['rows']):.1f} deg; "
                 f"cervical levels beyond their physiological stiffness bounds: {', '.join(bad) or 'none'} "
                 "(tables: [components/components.md](components/components.md))."), "",
                "![segments](components/segments.png)", ""]
        if c.get("stemper") is not None:
            out += [components.stemper_md(c["stemper"]).replace("](stemper2004.png)", "](components/stemper2004.png)"), ""]
    if "severity" in extra:
        out += ["## Severity sweep (`severity/`)", "", severity.severity_table_md(extra["severity"]), ""]
    if "ensemble" in extra:
        from bmh.validation import ensemble_ranges

        out += ["## Calibration ensemble: criteria ranges (`ensemble/`)", "", ensemble_ranges.ranges_md(extra["ensemble"]), ""]
    return "\n".join(out)
