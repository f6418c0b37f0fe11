"""`alec reproduce`: run every controller of the paper's tables in a frozen world."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Final

import typer
from pydantic import ValidationError

from agent.presets import PRESETS
from cli.errors import fail
from lab.errors import validation_message
from sim.spec import DEFAULT_WORLD, WORLD_PRESETS

REPRODUCTION_WORLD: Final = DEFAULT_WORLD
"""= lab.reproduce.REPRODUCTION_WORLD (repeated here so that `alec --help` does not import the
runner; a test checks they agree)."""


def parse_controllers(only: str | None) -> tuple[str, ...]:
    """`--only`'s presets, or every controller of the reproduction; bad names exit 2."""
    from lab.reproduce import reproduction_controllers

    if only is None:
        return tuple(reproduction_controllers())
    names = tuple(n.strip() for n in only.split(",") if n.strip())
    unknown = [n for n in names if n not in PRESETS]
    if not names or unknown:
        fail(f"--only: unknown preset(s) {', '.join(unknown) or '(none given)'}")
    return names


def reproduce_cmd(
    out: Annotated[Path, typer.Option("--out", help="Directory for the results files.")] = Path(
        f"results/{REPRODUCTION_WORLD}"
    ),
    world: Annotated[
        str, typer.Option(help="World preset (default: the calibrated reproduction world).")
    ] = REPRODUCTION_WORLD,
    trials: Annotated[int, typer.Option(help="Trials per controller (paper: 100).")] = 100,
    steps: Annotated[int, typer.Option(help="Steps per trial (paper: 3,000,000).")] = 3_000_000,
    period: Annotated[int, typer.Option(help="Steps per period (paper: 50,000).")] = 50_000,
    seed: Annotated[int, typer.Option(help="Root seed of every controller's trials.")] = 2003,
    chunk: Annotated[
        int,
        typer.Option(
            help="Trials per resumable unit of work, the batch one process runs (make reproduce: "
            "REPRO_CHUNK, 100 for 100 trials). Parts made with another chunk are not reused."
        ),
    ] = 20,
    jobs: Annotated[int, typer.Option(help="Worker processes.")] = 2,
    only: Annotated[
        str | None,
        typer.Option(help="Comma-separated presets (default: Tables 3–5, footnote 2's variant)."),
    ] = None,
    list_only: Annotated[
        bool, typer.Option("--list", help="Print the results files' paths; run nothing.")
    ] = False,
) -> None:
    """Run what is missing of the paper's Tables 3–5 (resumable: finished work is skipped)."""
    from lab.reproduce import Plan, ReproductionError, reproduce

    if chunk < 1:
        fail("--chunk: must be at least 1")
    if jobs < 1:
        fail("--jobs: must be at least 1")
    if world not in WORLD_PRESETS:
        fail(f"--world: unknown world {world!r}; known: {', '.join(sorted(WORLD_PRESETS))}")
    plan = Plan(out, parse_controllers(only), trials, steps, period, seed, chunk, world)
    try:
        plan.experiment(plan.controllers[0])  # validates trials/steps/period once, up front
        if list_only:
            for controller in plan.controllers:
                print(plan.final_path(controller))
            return
        paths = reproduce(plan, jobs, echo=lambda line: print(line, file=sys.stderr, flush=True))
    except ValidationError as exc:
        fail(validation_message(exc))
    except ReproductionError as exc:
        fail(str(exc))
    for path in paths:
        print(path)


def register(app: typer.Typer) -> None:
    app.command("reproduce")(reproduce_cmd)
