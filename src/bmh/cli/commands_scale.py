"""`bmh scale`: a scaled occupant file (family member or body mass + stature)."""

from __future__ import annotations

import click


def register(cli: click.Group) -> None:
    @cli.command("scale")
    @click.argument("source")
    @click.option("--to", "to", default=None, help="Family member: 05f, 50f, 50m, 95m.")
    @click.option("--mass-kg", "mass_kg", type=float, default=None, help="Target body mass [kg] (with --stature-m).")
    @click.option("--stature-m", "stature_m", type=float, default=None, help="Target stature [m] (with --mass-kg).")
    @click.option("--sex", type=click.Choice(["male", "female"]), default="male", show_default=True,
                  help="With --mass-kg/--stature-m: segment mass fractions and neck scale.")
    @click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Occupant TOML to write.")
    @click.option("--name", default=None, help="meta.name of the new occupant (default: bmh<member> or the file stem).")
    @click.option("--overwrite", is_flag=True, help="Replace an existing --out file that bmh scale wrote.")
    def scale_cmd(source, to, mass_kg, stature_m, sex, out, name, overwrite):
        """Scale the occupant SOURCE (built-in name or TOML) to a family member or a size.

        Every scaled parameter's source names its law and ratios (docs/scaling.md).
        """
        from bmh.errors import InputError
        from bmh.model.scale import (
            custom_target,
            target_from_name,
            write_scaled_occupant,
        )

        if to is not None and (mass_kg is not None or stature_m is not None):
            raise InputError("--to and --mass-kg/--stature-m: give one or the other")
        if to is None:
            if mass_kg is None or stature_m is None:
                raise InputError("give --to MEMBER (05f, 50f, 50m, 95m) or both --mass-kg and --stature-m")
            target = custom_target(mass_kg, stature_m, sex)
        else:
            target = target_from_name(to)
        rep = write_scaled_occupant(out, source, target, name=name, overwrite=overwrite)
        t = rep["target"]
        click.echo(f"wrote {out}: {rep['name']} ({t['sex']}) from {rep['source']}, "
                   f"lambda_L {rep['lambda_L']:.4f}, neck lambda_N {rep['lambda_N']:.4f}")
        click.echo(f"  mass    {rep['mass_kg']:.3f} kg (target {t['mass_kg']:.3f} kg)")
        click.echo(f"  stature {rep['stature_m']:.4f} m  (target {t['stature_m']:.4f} m; bmh definition, docs/scaling.md)")
        click.echo(f"  sitting height {rep['sitting_height_m']:.3f} m; lower legs turned {rep['knee_refit_deg']:+.2f} deg "
                   "about the knee to reach the reference floor")
