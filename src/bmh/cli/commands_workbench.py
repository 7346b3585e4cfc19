"""`bmh workbench`: the live seat workbench in the browser (docs/workbench.md)."""

from __future__ import annotations

import click


def register(cli: click.Group) -> None:
    @cli.command("workbench")
    @click.option("--env", "env", default="generic_seat", show_default=True,
                  help="Environment (built-in name or TOML) whose seat the page varies.")
    @click.option("--model", "model", default="bmh50m", show_default=True, help="Occupant (built-in name or TOML).")
    @click.option("--port", "port", default=0, type=int, show_default=True, help="TCP port (0: a free one).")
    @click.option("--host", "host", default="127.0.0.1", show_default=True,
                  help="Address to bind; other than loopback it needs --token.")
    @click.option("--token", "token", default=None, help="Token every request must carry (needed off loopback).")
    @click.option("--out", "out", default=None, type=click.Path(file_okay=False),
                  help="Folder the page's 'save' writes into (nothing is written without it).")
    @click.option("--no-browser", "no_browser", is_flag=True, help="Do not open a browser tab.")
    def workbench_cmd(env, model, port, host, token, out, no_browser):
        """Serve the live seat workbench: sliders, curves, criteria and the occupant outline of a case."""
        from bmh.errors import InputError
        try:
            from bmh.workbench.server import Workbench, is_loopback, serve
        except ModuleNotFoundError as exc:  # the server's packages are an extra
            if exc.name not in ("fastapi", "uvicorn", "starlette", "pydantic"):
                raise
            raise InputError(f"bmh workbench needs {exc.name}, which is not installed; expected "
                             "pip install 'bmh[workbench]'") from None

        if not is_loopback(host) and not token:
            raise InputError(f"--host {host}: not a loopback address, expected --token TOKEN to serve on a network")
        if not 0 <= port <= 65535:
            raise InputError(f"--port {port}: expected 0-65535")
        click.echo("bmh workbench: preparing the case (the first start compiles the model, about a minute)")
        bench = Workbench(model, env, out)
        bench.case("env")  # built and equilibrated before the page asks: a bad --env fails here

        def ready(url: str) -> None:
            click.echo(f"bmh workbench: serving {url} (Ctrl+C stops)", err=False)
            if not no_browser:
                import webbrowser

                webbrowser.open(url)

        serve(bench, host=host, port=port, token=token, ready=ready)
