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

import atexit
import gc
import json
import sys
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from cli import calibration, import_, live, probe, reproduce, run, serve, stats, sweep, verify
from cli.errors import fail

# Registered first, so it runs after every other exit handler: the collections of interpreter
# shutdown then skip the objects alive at exit. With torch imported they walk millions of them,
# 0.25-0.4 s of every command that simulates (`import torch` alone: 1.2 s, 0.95 s with this).
# Nothing is lost: exit handlers have run, and refcounting still closes files and connections.
atexit.register(gc.freeze)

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
    protocol: Annotated[
        bool,
        typer.Option(
            "--protocol",
            help="Instead: extrapolate the paper's protocol (make reproduce REPRO_TRIALS=100) "
            "from a slice of every controller (lab/bench_protocol.py).",
        ),
    ] = False,
    only: Annotated[
        str | None,
        typer.Option(help="With --protocol: comma-separated presets (default: all reproduced)."),
    ] = None,
    chunk: Annotated[
        int | None,
        typer.Option(help="With --protocol: trials per chunk (default: PROTOCOL_CHUNK)."),
    ] = None,
    slice_steps: Annotated[
        int | None,
        typer.Option(help="With --protocol: timed steps per controller (default: SLICE_STEPS)."),
    ] = None,
    jobs: Annotated[
        int | None, typer.Option(help="With --protocol: worker processes (default: PROTOCOL_JOBS).")
    ] = None,
    targets: Annotated[
        bool,
        typer.Option(
            "--targets",
            help="Instead: random, ebii and alec-ii in one process, then each throughput target "
            "of issue 16 with its measured value (lab/bench_targets.py).",
        ),
    ] = False,
) -> None:
    """Trial-steps per second on one core: batched at N = 1, 100 and 1,000, and naive; with
    --protocol, the paper's whole protocol extrapolated to this machine."""
    from agent.presets import get_preset
    from lab.bench import run_bench

    if protocol:
        _bench_protocol(reproduce.parse_controllers(only), chunk, slice_steps, jobs, json_out)
        return
    if targets:
        _bench_targets(seconds, json_out)
        return
    try:
        get_preset(controller)
    except KeyError as e:
        fail(f"--controller: {e.args[0]}")
    results = run_bench(controller, seconds)
    if json_out:
        sys.stdout.write(json.dumps({"results": results}) + "\n")
        return
    out.print(_bench_table(controller, results))


def _bench_targets(seconds: float, json_out: bool) -> None:
    from lab.bench import run_bench
    from lab.bench_targets import CONTROLLERS
    from lab.bench_targets import targets as check

    results = {}
    for c in CONTROLLERS:
        results[c] = run_bench(c, seconds)
        if not json_out:
            out.print(_bench_table(c, results[c]))
    found = check(results)
    if json_out:
        rows = [{**vars(t), "met": t.met} for t in found]
        sys.stdout.write(json.dumps({"results": results, "targets": rows}) + "\n")
        return
    table = Table(title="issue 16's throughput targets (one process, ratios from this run)")
    for col in ("target", "measured", "bound", "met"):
        table.add_column(col, justify="right")
    for t in found:
        bound = "<" if t.unit == "MB" else "≥"
        value = f"{t.measured:,.0f}" if t.measured >= 1000 else f"{t.measured:.2f}"
        table.add_row(t.name, value, f"{bound} {t.bound:,.6g} {t.unit}", "yes" if t.met else "NO")
    out.print(table)


def _bench_table(controller: str, results: list[dict[str, Any]]) -> Table:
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
    return table


def _bench_protocol(
    controllers: tuple[str, ...],
    chunk: int | None,
    slice_steps: int | None,
    jobs: int | None,
    json_out: bool,
) -> None:
    from lab import bench_protocol as bp

    given = {"--chunk": chunk, "--slice-steps": slice_steps, "--jobs": jobs}
    for name, value in given.items():
        if value is not None and value < 1:
            fail(f"{name}: must be at least 1")
    est = bp.run_protocol_bench(
        controllers,
        chunk or bp.PROTOCOL_CHUNK,
        slice_steps or bp.SLICE_STEPS,
        jobs or bp.PROTOCOL_JOBS,
        on_rate=lambda c, r: print(f"{c}: {r:,.0f} trial-steps/s", file=sys.stderr, flush=True),
    )
    if json_out:
        sys.stdout.write(json.dumps(est.as_json()) + "\n")
        return
    for line in bp.report_lines(est):
        print(line)


for family in (stats, import_, reproduce, verify, serve, live, sweep, calibration, probe):
    family.register(app)


if __name__ == "__main__":  # `python -m cli.main …` as well as the `alec` script
    app()
