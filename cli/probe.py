"""`alec probe`: a controller's per-step probe over the last part of a run (`lab.probe`): the
share of steps in each behaviour, positive transitions, rule bonuses, energy releases and what
the robot does right after one starts. Bad input is one line on stderr and exit code 2."""

from __future__ import annotations

from typing import Annotated

import typer

from cli.errors import fail
from cli.run import SpecFileOption, WorldOption, build_experiment, load_controller, load_world
from sim.spec import DEFAULT_WORLD


def probe(
    controller: Annotated[
        str | None, typer.Option(help="The controller preset (see `alec presets`).")
    ] = None,
    spec: SpecFileOption = None,
    world: WorldOption = DEFAULT_WORLD,
    trials: Annotated[int, typer.Option(help="Trials.")] = 10,
    steps: Annotated[int, typer.Option(help="Steps per trial.")] = 120_000,
    last: Annotated[
        int | None, typer.Option(help="Probe the last N steps (default: the last sixth).")
    ] = None,
    seed: Annotated[int, typer.Option(help="Root seed.")] = 1,
) -> None:
    """Probe what a controller does, step by step, over the last part of a run."""
    from lab.probe import probe as run_probe

    ctrl = load_controller(controller, spec)
    exp = build_experiment(
        ctrl, load_world(world), trials=trials, steps=steps, period=steps, seed=seed
    )
    try:
        result = run_probe(exp, last)
    except ValueError as exc:
        fail(f"--{exc}")
    typer.echo("\n".join(result.report(controller or ctrl.name)))


def register(app: typer.Typer) -> None:
    """Add `probe` to the `alec` CLI."""
    app.command("probe")(probe)
