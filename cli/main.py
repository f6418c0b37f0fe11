"""The `alec` command line: run experiments headless, list presets, benchmark, compare, report,
import results into the service, serve it, watch trials live.

The one layer that may import every other (`sim <- agent <- lab <- {backend, live} <- cli`).
Each command family is a module here that adds its commands to `app`; what a command needs
from `lab`'s runner, `backend` or `live` (torch, numba, the web stack, viser) is imported inside
the command, so that `alec --help` and `alec presets` start fast.

Bad input exits with code 2 and one line on stderr naming the field and the problem
(`cli.errors.fail`).
"""

from __future__ import annotations

import json
import sys
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from cli import calibration, import_, live, probe, reproduce, run, serve, stats, sweep, verify
from cli.errors import fail

app = typer.Typer(
    help="ALEC Lab: reproduce and extend Gadanho's ALEC (JMLR 2003) robot-learning experiments.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
out = Console()
run.register(app)  # first, as `alec --help` lists it


@app.command()
def presets(
    json_out: Annotated[bool, typer.Option("--json", help="Print as JSON.")] = False,
) -> None:
    """List the controller presets with the paper table and row each reproduces (diagnostic
    presets probe the world and are not controllers of the paper)."""
    from agent.presets import PRESETS

    if json_out:
        rows = [
            {
                "name": p.name,
                "description": p.description,
                "paper_ref": p.paper_ref,
                "diagnostic": p.diagnostic,
                "spec": p.spec.model_dump(mode="json"),
            }
            for p in PRESETS.values()
        ]
        sys.stdout.write(json.dumps(rows, indent=1) + "\n")
        return
    table = Table(title="controller presets")
    for col in ("name", "paper", "description"):
        table.add_column(col)
    for p in PRESETS.values():
        table.add_row(p.name, p.paper_ref, p.description)
    out.print(table)


@app.command()
def bench(
    controller: Annotated[str, typer.Option(help="Preset to benchmark.")] = "random",
    json_out: Annotated[bool, typer.Option("--json", help="Print as JSON.")] = False,
    seconds: Annotated[float, typer.Option(help="Time budget per measurement.")] = 6.0,
) -> None:
    """Trial-steps per second on one core: batched at N = 1, 100 and 1,000, and naive."""
    from agent.presets import get_preset
    from lab.bench import run_bench

    try:
        get_preset(controller)
    except KeyError as e:
        fail(f"--controller: {e.args[0]}")
    results = run_bench(controller, seconds)
    if json_out:
        sys.stdout.write(json.dumps({"results": results}) + "\n")
        return
    table = Table(title=f"alec bench --controller {controller}")
    for col in ("mode", "trials", "trial-steps/s", "× naive", "× batched N=1", "peak RSS MB"):
        table.add_column(col, justify="right")
    naive = next(r["trial_steps_per_s"] for r in results if r["mode"] == "naive")
    one = next(
        r["trial_steps_per_s"] for r in results if r["mode"] == "batched" and r["trials"] == 1
    )
    for r in results:
        table.add_row(
            r["mode"],
            str(r["trials"]),
            f"{r['trial_steps_per_s']:,.0f}",
            f"{r['trial_steps_per_s'] / naive:.1f}",
            f"{r['trial_steps_per_s'] / one:.1f}" if r["mode"] == "batched" else "",
            f"{r['peak_rss_mb']:,.0f}",
        )
    out.print(table)


for family in (stats, import_, reproduce, verify, serve, live, sweep, calibration, probe):
    family.register(app)


if __name__ == "__main__":  # `python -m cli.main …` as well as the `alec` script
    app()
