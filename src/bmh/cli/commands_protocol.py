"""`bmh protocol NAME|list` and `bmh pulse check` / `bmh pulse list`."""

from __future__ import annotations

import click

from bmh.errors import InputError


def _pulse_opts(items: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for it in items:
        if "=" not in it:
            raise InputError(f"--pulse {it!r}: expected KEY=FILE, e.g. mid=sled_mid.csv")
        k, v = it.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def register(cli: click.Group) -> None:
    @cli.command("protocol")
    @click.argument("name")
    @click.option("--env", "env", default="jari", show_default=True, help="Seat environment: built-in name or TOML file.")
    @click.option("--out", "out", default=None, type=click.Path(file_okay=False), help="Output directory (bmh replaces only its own files).")
    @click.option("--overwrite", is_flag=True, help="Write into a folder holding other files too (they are kept).")
    @click.option("--model", "model", default="bmh50m", show_default=True, help="Occupant model: built-in name or TOML file.")
    @click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a parameter by its TOML path. Repeatable.")
    @click.option("--pulse", "pulses", multiple=True, metavar="KEY=FILE", help="Measured sled pulse for one pulse of the protocol (checked against its corridor). Repeatable.")
    @click.option("--plots", is_flag=True, help="Also write each run's plots/ and animation.gif.")
    def protocol_cmd(name, env, out, overwrite, model, sets, pulses, plots):
        """Run protocol NAME on a seat and write DIR/score.json, DIR/report.html and one run
        directory per pulse. `bmh protocol list` names the protocols."""
        from bmh.cli.commands_run import parse_set
        from bmh.protocols import get_protocol, list_protocols, run_protocol

        if name == "list":
            for p in list_protocols():
                click.echo(f"{p.name:<20} {p.title}: {p.description} (pulses: "
                           f"{', '.join(f'{k}={f}' for k, f in zip(p.pulses, p.pulse_files, strict=True))})")
            return
        get_protocol(name)  # unknown name: one line before anything else
        if out is None:
            raise InputError("--out DIR is required to run a protocol")
        res = run_protocol(name, environment=env, model=model, overrides=parse_set(sets),
                           out_dir=out, pulses=_pulse_opts(pulses), plots=plots, animation=plots,
                           overwrite=overwrite)
        s = res.score
        click.echo(f"wrote {out} ({s['title']}; occupant {s['occupant']['model']}: the BMH human model, not a dummy)")
        for key, p in s["pulses"].items():
            sled = p["pulse"]["sled"]
            line = f"  {key}: {p['pulse']['name']} dV {sled['delta_v_kmh']:.2f} km/h; {p['head_restraint_contact']['message']}"
            if p.get("points") is not None:
                line += f"; {p['points']:.3f} / {p['max_points']:g} points" + (
                    f" (capped by {', '.join(p['capped_by'])})" if p["capped"] else "")
            click.echo(line)
        if "total" in s:
            geo = s["geometry"]
            click.echo("  static geometry: " + (f"{geo['points']:.3f} / {geo['max_points']:g} points"
                                                if geo["assessed"] else geo["reason"]))
            click.echo(f"  total {s['total']['points']:.3f} / {s['total']['max_points']:g} points "
                       f"(not assessed: {', '.join(s['total']['not_assessed'])})")
        for note in res.output_notes:
            click.echo(f"  {note}")
        click.echo(f"  time {res.timings_s['total']:.2f} s")

    @cli.group("pulse")
    def pulse_grp():
        """Protocol sled pulses: list them, check a measured pulse against one."""

    @pulse_grp.command("list")
    def pulse_list_cmd():
        """Name the built-in protocol pulses."""
        from bmh.protocols.pulses import BUILTIN_PULSES, load_pulse

        for name in sorted(BUILTIN_PULSES):
            b = load_pulse(name)
            click.echo(f"{name:<15} {b.meta['meta']['title']} ({b.delta_v_m_s * 3.6:g} km/h; "
                       f"shape and corridor: {b.meta['meta']['provenance']}) {b.csv_path}")

    @pulse_grp.command("check")
    @click.argument("pulse")
    @click.option("--against", "against", required=True, help="Built-in pulse, e.g. euroncap-mid (see `bmh pulse list`).")
    def pulse_check_cmd(pulse, against):
        """Check PULSE (CSV: time_s and accel_x_m_s2 or accel_x_g) against a built-in pulse:
        dV, peak, mean, duration and whether it lies in the (estimated) corridor."""
        from bmh.protocols.pulses import check_pulse_file, load_pulse

        load_pulse(against)  # unknown name: one line
        chk = check_pulse_file(pulse, against)
        click.echo(chk.report())
        if not chk.ok:
            raise InputError(f"pulse {pulse!r} fails the {against} check: " + "; ".join(
                f.split(" (")[0] for f in chk.failures))
