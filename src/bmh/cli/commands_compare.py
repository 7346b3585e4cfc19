"""`bmh compare SEAT_A SEAT_B [...]`: seats side by side on a protocol or one pulse."""

from __future__ import annotations

import click

from bmh.errors import InputError


def register(cli: click.Group) -> None:
    @cli.command("compare")
    @click.argument("seats", nargs=-1, required=True)
    @click.option("--out", "out", default=None, type=click.Path(file_okay=False), help="Output directory (bmh replaces only its own files).")
    @click.option("--protocol", "protocol", default=None, help="Protocol run on every seat (default euroncap-whiplash; `bmh protocol list`).")
    @click.option("--pulse", "pulse", default=None, metavar="NAME_OR_CSV", help="One sled pulse instead of a protocol: a built-in pulse (`bmh pulse list`) or a CSV file.")
    @click.option("--model", "model", default="bmh50m", show_default=True, help="Occupant model in every seat: built-in name or TOML file.")
    @click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a parameter of every seat by its TOML path. Repeatable.")
    @click.option("--label", "labels", multiple=True, help="Label of each seat, in order (default: built-in name or file stem). Repeatable.")
    @click.option("--duration", "duration", default=None, help="Simulated time of a --pulse comparison, with unit (e.g. 200ms).")
    @click.option("--test", "test", default=None, type=click.Path(file_okay=False), help="ISO-MME test folder overlaid and rated (ISO/TS 18571) against every seat.")
    @click.option("--test-pulse", "test_pulse", default=None, help="The protocol pulse the --test belongs to (e.g. mid).")
    @click.option("--overwrite", is_flag=True, help="Write into a folder holding other files too (they are kept).")
    def compare_cmd(seats, out, protocol, pulse, model, sets, labels, duration, test, test_pulse, overwrite):
        """Run a protocol (or one pulse) on each seat and write DIR/report.html (seats side by side) and
        DIR/compare.json."""
        from bmh.cli.commands_run import parse_duration, parse_set
        from bmh.compare import compare

        if out is None:
            raise InputError("--out DIR is required to compare seats")
        if pulse is not None and protocol is not None:
            raise InputError(f"--protocol {protocol} and --pulse {pulse}: expected one of them (a protocol "
                             "runs its own pulses)")
        if duration is not None and pulse is None:
            raise InputError("--duration is for a --pulse comparison; a protocol runs its own durations")
        res = compare(list(seats), out=out, protocol=protocol or "euroncap-whiplash", pulse=pulse,
                      model=model, overrides=parse_set(sets), labels=list(labels) or None,
                      duration_s=None if duration is None else parse_duration(duration, "--duration"),
                      overwrite=overwrite, test=test, test_pulse=test_pulse)
        d = res.doc
        click.echo(f"wrote {out} ({d['what']}; {len(d['labels'])} seats; occupant {d['occupant']['model']}: "
                   "the BMH human model, not a dummy)")
        for s in d["seats"]:
            parts = []
            for key, p in s["pulses"].items():
                sb = p.get("seatback_rotation_max_deg")
                txt = f"{key}: " + (f"{p['points']:.3f} / {p['max_points']:g} points" if p.get("points") is not None
                                    else "not scored")
                if sb is not None:
                    txt += f", seat back {sb:.1f} deg"
                parts.append(txt)
            if "total" in s:
                parts.append(f"total {s['total']['points']:.3f} / {s['total']['max_points']:g}")
            click.echo(f"  {s['label']}: " + "; ".join(parts))
        if "test" in d:
            for lab, rt in d["test"]["ratings"].items():
                vals = [r["overall"] for r in rt.values() if r.get("overall") is not None]
                click.echo(f"  {lab} against test {d['test']['test_number']}: ISO/TS 18571 "
                           + (f"R {min(vals):.3f}-{max(vals):.3f} over {len(vals)} channels" if vals else "not rated"))
        for note in res.output_notes:
            click.echo(f"  {note}")
        click.echo(f"  time {res.timings_s['total']:.2f} s")
