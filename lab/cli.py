"""The `alec` command line: run experiments headless, list presets, benchmark, compare, report,
import results into the service.

Bad input exits with code 2 and one line on stderr naming the field and the problem.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from pydantic import ValidationError
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from agent.presets import PRESETS, get_preset
from agent.spec import ControllerSpec
from lab import cli_import, cli_reproduce, cli_stats, cli_verify
from lab.cli_errors import fail, validation_message
from lab.results import document, run_experiment
from lab.runner import pack_arrays, unpack_arrays
from lab.spec import INDICATORS, ExperimentSpec
from sim.spec import DEFAULT_WORLD, WorldSpec, world_preset

app = typer.Typer(
    help="ALEC Lab: reproduce and extend Gadanho's ALEC (JMLR 2003) robot-learning experiments.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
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


# --- checkpoint bundles (all trials of a run, plus what they recorded) -------------------------


def save_bundle(
    path: Path, exp: ExperimentSpec, name: str, logs: list[Any], cps: dict[int, bytes]
) -> None:
    meta = {
        "controller": name,
        "spec": exp.model_dump(mode="json"),
        "periods": {str(t.index): t.periods for t in logs},
    }
    path.write_bytes(
        pack_arrays(meta, {f"t{i}": np.frombuffer(b, dtype=np.uint8) for i, b in cps.items()})
    )


def load_bundle(
    path: Path,
) -> tuple[str, ExperimentSpec, dict[int, bytes], dict[int, list[dict[str, float]]]]:
    try:
        meta, arrays = unpack_arrays(path.read_bytes())
    except FileNotFoundError:
        fail(f"--resume: no such file {path}")
    except (ValueError, KeyError, OSError) as e:
        fail(f"--resume: {path} is not an alec checkpoint ({e})")
    cps = {int(n[1:]): a.tobytes() for n, a in arrays.items() if n.startswith("t")}
    exp = ExperimentSpec.model_validate(meta["spec"])
    periods = {int(k): v for k, v in meta["periods"].items()}
    return meta["controller"], exp, cps, periods


# --- commands ----------------------------------------------------------------------------------


@app.command()
def run(
    controller: Annotated[
        str | None, typer.Option(help="A preset name (see `alec presets`).")
    ] = None,
    spec: Annotated[
        Path | None, typer.Option(help="A ControllerSpec JSON file instead of a preset.")
    ] = None,
    world: Annotated[
        str, typer.Option(help="World preset name or WorldSpec JSON file.")
    ] = DEFAULT_WORLD,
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
    if batch_size < 1:
        fail("--batch-size: must be at least 1")
    resume_state = None
    if resume is not None:
        name, exp, cps, periods = load_bundle(resume)
        indices = sorted(cps)
        resume_state = (cps, periods)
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
        save_bundle(save_checkpoint, exp, name, logs, cps)
    if dump_rules is not None:
        rules = {"trials": [{"index": t.index, "rules": t.rules or []} for t in logs]}
        dump_rules.write_text(json.dumps(rules, indent=1))
    doc = document(exp, logs, sps, name)
    if out_file is not None:
        out_file.write_text(json.dumps(doc))
    if json_out:
        sys.stdout.write(json.dumps(doc) + "\n")
    else:
        print_results(doc)


def print_results(doc: dict[str, Any]) -> None:
    trials = doc["trials"]
    names = [n for n in INDICATORS if n in trials[0]["periods"][0]]
    table = Table(title=f"{doc['controller']}: mean over {len(trials)} trials per period")
    table.add_column("period", justify="right")
    for n in names:
        table.add_column(n, justify="right")
    for p in range(len(trials[0]["periods"])):
        row = [np.mean([t["periods"][p][n] for t in trials]) for n in names]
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


@app.command()
def presets(
    json_out: Annotated[bool, typer.Option("--json", help="Print as JSON.")] = False,
) -> None:
    """List the controller presets with the paper table and row each reproduces (diagnostic
    presets probe the world and are not controllers of the paper)."""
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
    """Trial-steps per second on one core: batched at N = 1 and N = 100, and the naive reference."""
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
    for col in ("mode", "trials", "trial-steps/s", "× naive"):
        table.add_column(col, justify="right")
    naive = next(r["trial_steps_per_s"] for r in results if r["mode"] == "naive")
    for r in results:
        table.add_row(
            r["mode"],
            str(r["trials"]),
            f"{r['trial_steps_per_s']:,.0f}",
            f"{r['trial_steps_per_s'] / naive:.1f}",
        )
    out.print(table)


cli_stats.register(app)
cli_import.register(app)
cli_reproduce.register(app)
cli_verify.register(app)


def _register_optional() -> None:
    """Commands whose code lives above `lab` in the import direction (imported lazily)."""
    import importlib.util

    for mod in ("lab.cli_serve", "lab.cli_live"):
        if importlib.util.find_spec(mod) is not None:
            importlib.import_module(mod).register(app)


_register_optional()


if __name__ == "__main__":  # `python -m lab.cli …` (the Makefile) as well as the `alec` script
    app()
