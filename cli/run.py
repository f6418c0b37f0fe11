"""`alec run`: an experiment headless, its per-period indicators and the summary."""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from pydantic import ValidationError
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from agent.presets import get_preset
from agent.spec import ControllerSpec
from cli.errors import fail
from lab.errors import validation_message
from lab.indicators import INDICATORS
from lab.spec import ExperimentSpec
from sim.spec import DEFAULT_WORLD, WorldSpec, world_preset

if TYPE_CHECKING:
    from lab.bundle import Bundle

err = Console(stderr=True)
out = Console()


def _read_json(path: Path, what: str) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        fail(f"{what}: no such file {path}")
    except UnicodeDecodeError as e:
        fail(f"{what}: {path} is not UTF-8 text ({e.reason} at byte {e.start})")
    except json.JSONDecodeError as e:
        fail(f"{what}: {path} is not valid JSON ({e.msg} at line {e.lineno})")
    except RecursionError:
        fail(f"{what}: {path} is JSON nested too deeply")


def load_controller(controller: str | None, spec: Path | None) -> ControllerSpec:
    if (controller is None) == (spec is None):
        fail("give exactly one of --controller NAME or --spec FILE")
    if spec is not None:
        try:
            return ControllerSpec.model_validate(_read_json(spec, "--spec"))
        except ValidationError as e:
            fail(f"--spec {spec}: {validation_message(e)}")
    try:
        return get_preset(str(controller))
    except KeyError as e:
        fail(f"--controller: {e.args[0]}")


def load_world(world: str) -> WorldSpec:
    path = Path(world)
    if path.suffix == ".json":
        try:
            return WorldSpec.model_validate(_read_json(path, "--world"))
        except ValidationError as e:
            fail(f"--world {path}: {validation_message(e)}")
    try:
        return world_preset(world)
    except KeyError as e:
        fail(f"--world: {e.args[0]}")


def build_experiment(ctrl: ControllerSpec, world: WorldSpec, **fields: Any) -> ExperimentSpec:
    try:
        return ExperimentSpec(controller=ctrl, world=world, **fields)
    except ValidationError as e:
        fail(validation_message(e))


def _load_bundle(path: Path) -> Bundle:
    from lab.bundle import BundleError, load_bundle

    try:
        return load_bundle(path)
    except FileNotFoundError:
        fail(f"--resume: no such file {path}")
    except (BundleError, OSError) as e:
        fail(f"--resume: {path} is not an alec checkpoint ({e})")


SpecFileOption = Annotated[
    Path | None, typer.Option("--spec", help="A ControllerSpec JSON file instead of a preset.")
]
WorldOption = Annotated[
    str, typer.Option("--world", help="World preset name or WorldSpec JSON file.")
]


def run(
    controller: Annotated[
        str | None, typer.Option(help="A preset name (see `alec presets`).")
    ] = None,
    spec: SpecFileOption = None,
    world: WorldOption = DEFAULT_WORLD,
    trials: Annotated[int, typer.Option(help="Trials (paper: 100).")] = 100,
    steps: Annotated[int, typer.Option(help="Steps per trial (paper: 3,000,000).")] = 3_000_000,
    period: Annotated[int, typer.Option(help="Steps per period (paper: 50,000).")] = 50_000,
    seed: Annotated[
        int, typer.Option(help="Root seed; trial i's seed derives from (seed, i).")
    ] = 0,
    only_trial: Annotated[
        int | None, typer.Option(help="Run trial I of the experiment alone.")
    ] = None,
    batch_size: Annotated[int, typer.Option(help="Trials advanced in lockstep.")] = 100,
    json_out: Annotated[bool, typer.Option("--json", help="Print the results as JSON.")] = False,
    out_file: Annotated[
        Path | None, typer.Option("--out", help="Write the results JSON here.")
    ] = None,
    stop_after_period: Annotated[
        int | None, typer.Option(help="Stop after this period (0-based).")
    ] = None,
    save_checkpoint: Annotated[
        Path | None, typer.Option(help="Save all trials' state here.")
    ] = None,
    resume: Annotated[
        Path | None, typer.Option(help="Continue a run saved with --save-checkpoint.")
    ] = None,
    dump_rules: Annotated[
        Path | None, typer.Option(help="Write the final rule sets as JSON here.")
    ] = None,
) -> None:
    """Run an experiment headless: per-period indicators and the summary (last 500,000 steps)."""
    from lab.bundle import save_bundle
    from lab.results import ResultsDocument, run_experiment

    if batch_size < 1:
        fail("--batch-size: must be at least 1")
    resume_state = None
    if resume is not None:
        bundle = _load_bundle(resume)
        name, exp = bundle.controller, bundle.spec
        indices = sorted(bundle.checkpoints)
        resume_state = (bundle.checkpoints, bundle.periods)
    else:
        ctrl = load_controller(controller, spec)
        name = controller or ctrl.name
        exp = build_experiment(
            ctrl, load_world(world), trials=trials, steps=steps, period=period, seed=seed
        )
        indices = list(range(exp.trials))
    if only_trial is not None:
        if not 0 <= only_trial < exp.trials:
            fail(f"--only-trial: must be in 0…{exp.trials - 1}")
        indices = [only_trial]
    if stop_after_period is not None and not 0 <= stop_after_period < exp.n_periods:
        fail(f"--stop-after-period: must be in 0…{exp.n_periods - 1}")
    done_periods = len(next(iter(resume_state[1].values()))) if resume_state else 0
    last = exp.n_periods if stop_after_period is None else stop_after_period + 1
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:.0f}/{task.total:.0f} trial-periods"),
        TimeRemainingColumn(),
        console=err,
        transient=True,
    ) as bar:
        task = bar.add_task(name, total=len(indices) * (last - done_periods))
        logs, cps, sps = run_experiment(
            exp,
            indices,
            batch_size=batch_size,
            on_period=lambda n: bar.advance(task, n),
            stop_after_period=stop_after_period,
            resume=resume_state,
        )
    if save_checkpoint is not None:
        save_bundle(save_checkpoint, exp, name, [(t.index, t.periods) for t in logs], cps)
    if dump_rules is not None:
        rules = {"trials": [{"index": t.index, "rules": t.rules or []} for t in logs]}
        dump_rules.write_text(json.dumps(rules, indent=1))
    doc = ResultsDocument.from_run(exp, logs, sps, name)
    if out_file is not None:
        doc.write(out_file)
    if json_out:
        sys.stdout.write(doc.to_json() + "\n")
    else:
        print_results(doc.dump())


def print_results(doc: dict[str, Any]) -> None:
    trials = doc["trials"]
    names = [n for n in INDICATORS if n in trials[0]["periods"][0]]
    table = Table(title=f"{doc['controller']}: mean over {len(trials)} trials per period")
    table.add_column("period", justify="right")
    for n in names:
        table.add_column(n, justify="right")
    for p in range(len(trials[0]["periods"])):
        row = [statistics.fmean(t["periods"][p][n] for t in trials) for n in names]
        table.add_row(str(p), *(f"{v:.3f}" for v in row))
    out.print(table)
    summ = Table(title=f"summary over the last {doc['summary_periods']} period(s) (mean ± 95 % CI)")
    for col in ("indicator", "mean", "± ci95", "n"):
        summ.add_column(col, justify="right")
    for n, s in doc["summary"].items():
        ci = "—" if s["ci95"] is None else f"{s['ci95']:.3f}"
        summ.add_row(n, f"{s['mean']:.3f}", ci, str(s["n"]))
    out.print(summ)
    ends = doc["end_states"]
    out.print(
        f"end states: {ends['moving']} moving, {ends['bumping']} bumping, "
        f"{ends['stationary']} stationary; {doc['trial_steps_per_s']:,.0f} trial-steps/s"
    )


def register(app: typer.Typer) -> None:
    """Add `run` to the `alec` CLI."""
    app.command("run")(run)
