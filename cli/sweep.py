"""`alec sweep`: a study — one experiment varied along axes (`--vary PATH=V1,V2,…`), as a grid or
zipped, plus baselines — run on this machine's cores, or submitted to a running service.

Locally, `--out study.json` writes the study document (the per-setting table) and, in the
directory beside it (`study/`), every experiment's results file in the `alec run --out` format:
`alec report study.json` (or `alec report study/*.json`) and `alec compare study/A.json
study/B.json` read them. Bad input is one line on stderr and exit code 2.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from pydantic import ValidationError
from rich.console import Console
from rich.table import Table

from cli.errors import fail
from cli.import_ import DEFAULT_SERVER, SERVER_ENV, TIMEOUT_S, TOKEN_ENV, check_answer
from cli.run import SpecFileOption, WorldOption, build_experiment, load_controller, load_world
from lab.errors import validation_message
from sim.spec import DEFAULT_WORLD

if TYPE_CHECKING:
    from lab.search import SearchSpec
    from lab.study import Axis, StudySpec

err = Console(stderr=True)
out = Console()


def _value(text: str) -> Any:
    """A JSON value (number, true, null, "…", [..]) or else the text itself."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_vary(items: list[str]) -> list[Axis]:
    from lab.study import Axis

    axes = []
    for item in items:
        path, sep, values = item.partition("=")
        if not sep or not path or not values:
            fail(
                "--vary: expected PATH=V1,V2,… (e.g. controller.qnet.temperature=0.05,0.1), "
                f"got {item!r}"
            )
        try:
            axes.append(
                Axis(path=path.strip(), values=[_value(v.strip()) for v in values.split(",")])
            )
        except ValidationError as exc:
            fail(f"--vary {path}: {validation_message(exc)}")
    return axes


def _print_table(doc: dict[str, Any]) -> None:
    rows = doc["settings"]
    names = [
        n
        for n in ("reinforcement", "energy", "distance", "collisions")
        if any(n in r["indicators"] for r in rows)
    ]
    t = Table(
        title=f"{doc['study']['name']}: last {doc['summary_periods']} period(s), "
        "mean ± 95 % CI (verdict vs the baseline)"
    )
    # A long setting label folds onto more lines, so that it cannot squeeze the indicator columns
    # to nothing; each keeps at least a mean's width and wraps its "± CI" below it if need be.
    t.add_column("setting", overflow="fold")
    for n in names:
        t.add_column(n, justify="right", min_width=9)
    for r in rows:
        cells = []
        for n in names:
            c = r["indicators"].get(n)
            if c is None or c["mean"] is None:
                cells.append("—")
                continue
            text = f"{c['mean']:.3g}" + ("" if c["ci95"] is None else f" ± {c['ci95']:.2g}")
            v = r["verdicts"].get(n)
            cells.append(text + (f" ({v})" if v else ""))
        t.add_row(r["label"], *cells)
    out.print(t)


def _print_search(block: dict[str, Any], doc: dict[str, Any]) -> None:
    t = Table(title=f"search: {block['objective']} (seed {block['seed']})")
    t.add_column("#", justify="right")
    t.add_column("setting", overflow="fold")
    t.add_column("objective", justify="right", min_width=9)
    t.add_column("feasible")
    for h in block["history"]:
        value = "—" if h["objective"] is None else f"{h['objective']:.4g}"
        mark = " (best)" if h["number"] == block["best"] else ""
        t.add_row(str(h["number"]), h["label"] + mark, value, "yes" if h["feasible"] else "no")
    out.print(t)
    if block["best"] is None:
        out.print("no feasible setting")
        return
    best = doc["settings"][block["best"]]
    name = block["objective"].split(";")[0].split()[-1]
    cell = best["indicators"].get(name, {})
    ci = "" if cell.get("ci95") is None else f" ± {cell['ci95']:.2g}"
    out.print(f"best: {best['label']}: {name} {cell.get('mean', float('nan')):.4g}{ci}")


def _submit(body: dict[str, Any], server: str, token: str | None, json_out: bool) -> None:
    import httpx

    base = server.rstrip("/")
    headers = {"Content-Type": "application/json"}
    if token:
        headers["Authorization"] = f"Bearer {token}"
    try:
        with httpx.Client(headers=headers, timeout=httpx.Timeout(TIMEOUT_S, connect=10.0)) as c:
            r = c.post(f"{base}/api/studies", content=json.dumps(body))
    except (httpx.HTTPError, httpx.InvalidURL) as exc:
        fail(f"cannot reach the ALEC Lab server at {base} ({type(exc).__name__}: {exc})")
    check_answer(r, base)
    study = r.json()
    if json_out:
        sys.stdout.write(json.dumps(study) + "\n")
    else:
        typer.echo(
            f"study {study['id']} queued: experiments "
            f"{', '.join(map(str, study['experiments']))}; {base}/#/studies/{study['id']}"
        )


SMOKE_TRIALS = 2
SMOKE_PERIODS = 2
SMOKE_PERMUTATIONS = 200
PROTOCOL = ("trials", "steps", "period")


def smoke_body(body: dict[str, Any], world_window: int) -> dict[str, Any]:
    """The study `body` (as `POST /api/studies` takes it) at a tiny size: 2 trials × 2 periods
    of 10 distance windows, a summary window of at most 2 periods and few permutations. Axes
    over `trials`, `steps` or `period` keep their number of distinct values (the i-th smallest
    becomes the i-th smallest small one), so every setting stays distinct."""
    period = 10 * world_window
    small = {"trials": SMOKE_TRIALS, "steps": SMOKE_PERIODS * period, "period": period}
    out = {**body, **small, "permutations": min(body.get("permutations", 10_000), 200)}
    out.pop("summary_steps", None)
    if out.get("summary_periods") is not None:
        out["summary_periods"] = min(out["summary_periods"], SMOKE_PERIODS)
    axes = []
    for axis in body.get("axes", []):
        if isinstance(axis, dict) and axis.get("path") in PROTOCOL:
            ranks = {v: i for i, v in enumerate(sorted(set(axis["values"])))}
            unit = period if axis["path"] == "steps" else 1
            values = [small[axis["path"]] + ranks[v] * unit for v in axis["values"]]
            if axis["path"] == "period":
                values = [period] * len(values)
            axis = {**axis, "values": values}
        axes.append(axis)
    out["axes"] = axes
    return out


def load_study_file(path: Path, smoke: bool) -> tuple[dict[str, Any], StudySpec, list[Any]]:
    """A study file (the JSON `POST /api/studies` takes), validated as the API validates it:
    its body (after `--smoke`), the StudySpec and its settings; bad input exits 2."""
    from fastapi.exceptions import RequestValidationError

    from backend.routes.studies import StudyCreate, build_study
    from backend.validation import message

    try:
        body = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        fail(f"--study: cannot read {path} ({exc.strerror or exc})")
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        fail(f"--study: {path} is not JSON ({exc})")
    if not isinstance(body, dict):
        fail(f"--study: {path} must hold a JSON object")
    try:
        study, members = build_study(StudyCreate.model_validate(body))
        if smoke:
            body = smoke_body(body, study.base.world.distance_window)
            study, members = build_study(StudyCreate.model_validate(body))
    except ValidationError as exc:
        fail(f"{path}: {validation_message(exc)}")
    except RequestValidationError as exc:
        fail(f"{path}: {message(list(exc.errors()))}")
    return body, study, members


def sweep(
    vary: Annotated[
        list[str] | None,
        typer.Option(
            help="PATH=V1,V2,…: a field of the experiment spec and its values "
            "(repeat for more axes)."
        ),
    ] = None,
    study_file: Annotated[
        Path | None,
        typer.Option(
            "--study",
            help="A study as JSON (what POST /api/studies takes, e.g. "
            "docs/calibration/*.study.json) instead of --preset/--spec/--vary and the protocol.",
        ),
    ] = None,
    search: Annotated[
        int | None,
        typer.Option(
            help="Search instead of a grid: run N experiments suggested by Optuna's TPE over "
            "the --vary ranges (PATH=LOW:HIGH or PATH=LOW:HIGH:log)."
        ),
    ] = None,
    objective: Annotated[
        str | None,
        typer.Option(
            help="With --search: e.g. 'maximize energy; collisions <= 3' (the mean over seeds "
            "in the summary window)."
        ),
    ] = None,
    search_seed: Annotated[
        int, typer.Option(help="With --search: the sampler's seed (same seed, same search).")
    ] = 0,
    smoke: Annotated[
        bool,
        typer.Option(help="With --study: run it tiny (2 trials × 2 short periods) to check it."),
    ] = False,
    preset: Annotated[
        str | None, typer.Option(help="The base controller preset (see `alec presets`).")
    ] = None,
    spec: SpecFileOption = None,
    world: WorldOption = DEFAULT_WORLD,
    trials: Annotated[int, typer.Option(help="Trials per setting.")] = 20,
    steps: Annotated[int, typer.Option(help="Steps per trial.")] = 300_000,
    period: Annotated[int, typer.Option(help="Steps per period.")] = 50_000,
    seed: Annotated[int, typer.Option(help="Root seed of every setting.")] = 0,
    zip_axes: Annotated[
        bool, typer.Option("--zip", help="Zip the axes (i-th values together) instead of a grid.")
    ] = False,
    baseline: Annotated[
        list[str] | None,
        typer.Option(help="A baseline preset (e.g. random); the first is tested against."),
    ] = None,
    name: Annotated[str | None, typer.Option(help="The study's name.")] = None,
    summary_periods: Annotated[
        int | None, typer.Option(help="Summary window: the last k periods.")
    ] = None,
    permutations: Annotated[
        int, typer.Option(help="RANOVA permutations of each verdict.")
    ] = 10_000,
    jobs: Annotated[int, typer.Option(help="Processes (default: every core).")] = 0,
    out_file: Annotated[
        Path | None,
        typer.Option("--out", help="Study document; results files go in the directory beside it."),
    ] = None,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print the table (or the server's answer) as JSON.")
    ] = False,
    server: Annotated[
        str | None,
        typer.Option(
            help=f"Submit to this service instead of running here (e.g. {DEFAULT_SERVER}); "
            f"never taken from {SERVER_ENV}, so that a sweep runs where you say."
        ),
    ] = None,
    token: Annotated[
        str | None, typer.Option(envvar=TOKEN_ENV, help="A submit token, with --server.")
    ] = None,
) -> None:
    """Vary fields of an experiment over a grid (or zipped) and get each setting's indicators
    with 95 % CIs and the paper's verdict against a baseline."""
    from lab.study import StudyError, StudySpec, settings

    if jobs < 0:
        fail(f"--jobs: must be 0 (every core) or more, got {jobs}")
    if study_file is not None:
        if vary or preset is not None or spec is not None:
            fail("--study replaces --preset, --spec and --vary; give it alone")
        study_body, study, members = load_study_file(study_file, smoke)
        if server is not None:
            _submit(study_body, server, token, json_out)
            return
        run_study(study, members, jobs or os.cpu_count() or 1, out_file, json_out)
        return
    if smoke:
        fail("--smoke goes with --study")
    if not vary:
        fail("give --vary PATH=V1,V2,… (or --study FILE)")
    search_spec = None
    if search is not None:
        search_spec = _search_spec(vary, search, objective, search_seed)
        axes: list[Axis] = []
    elif objective is not None:
        fail("--objective goes with --search N")
    else:
        axes = parse_vary(vary)
    baselines = baseline or []
    if server is not None:
        if (preset is None) == (spec is None):
            fail("give exactly one of --preset NAME or --spec FILE")
        body: dict[str, Any] = {
            "name": name or f"{preset or spec} sweep",
            "trials": trials,
            "steps": steps,
            "period": period,
            "seed": seed,
            "axes": [a.model_dump() for a in axes],
            "search": search_spec.model_dump(mode="json") if search_spec else None,
            "mode": "zip" if zip_axes else "grid",
            "baselines": baselines,
            "permutations": permutations,
        }
        if preset is not None:
            body["preset"] = preset
        else:
            body["controller"] = load_controller(None, spec).model_dump(mode="json")
        body["world"] = (
            load_world(world).model_dump(mode="json") if world.endswith(".json") else world
        )
        if summary_periods is not None:
            body["summary_periods"] = summary_periods
        _submit(body, server, token, json_out)
        return

    ctrl = load_controller(preset, spec)
    base = build_experiment(
        ctrl, load_world(world), trials=trials, steps=steps, period=period, seed=seed
    )
    label = preset or ctrl.name
    try:
        study = StudySpec(
            name=name or f"{label} sweep",
            base=base,
            base_label=label,
            axes=axes,
            mode="zip" if zip_axes else "grid",
            baselines=baselines,
            summary_periods=summary_periods,
            permutations=permutations,
            search=search_spec,
        )
        members = settings(study)
    except ValidationError as exc:
        fail(validation_message(exc))
    except StudyError as exc:
        fail(str(exc))
    run_study(study, members, jobs or os.cpu_count() or 1, out_file, json_out)


def _search_spec(vary: list[str], n: int, objective: str | None, seed: int) -> SearchSpec:
    from lab.search import SearchSpec, parse_range

    if objective is None:
        fail("--search needs --objective, e.g. 'maximize energy; collisions <= 3'")
    ranges = []
    for item in vary:
        path, sep, text = item.partition("=")
        if not sep or not path or not text:
            fail(f"--vary: expected PATH=LOW:HIGH[:log] with --search, got {item!r}")
        try:
            ranges.append(parse_range(path.strip(), text.strip()))
        except ValidationError as exc:
            fail(f"--vary {path}: {validation_message(exc)}")
        except ValueError as exc:
            fail(str(exc))
    try:
        return SearchSpec(n=n, objective=objective, ranges=ranges, seed=seed)
    except ValidationError as exc:
        fail(f"--search: {validation_message(exc)}")


def run_study(
    study: StudySpec,
    members: list[Any],
    jobs: int,
    out_file: Path | None,
    json_out: bool,
    *,
    compress: bool = False,
) -> None:
    """Run a study here with a progress bar, write it to `out_file` (its results files
    gzip-compressed with `compress`) and print its table (as JSON with `json_out`)."""
    import tempfile

    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from lab.study import StudyError, run_local, write_study

    total = sum(m.spec.trials * m.spec.n_periods for m in members)
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:.0f}/{task.total:.0f} trial-periods"),
        TimeRemainingColumn(),
        console=err,
        transient=True,
    ) as bar:
        block = None
        docs: Sequence[Mapping[str, Any]]
        if study.search is not None:
            from lab.search import run_search, search_block

            total += study.search.n * study.base.trials * study.base.n_periods
            task = bar.add_task(f"{study.name} (search of {study.search.n})", total=total)
            chunks = min(jobs, -(-study.base.trials // 10))
            try:
                found = run_search(
                    study, lambda m: run_local([m], chunks, lambda n: bar.advance(task, n))[0]
                )
            except StudyError as exc:
                fail(str(exc))
            block = search_block(study, found)
            members = [*found.members, *members]
            docs = [*found.docs, *run_local(members[len(found.members) :], chunks)]
        else:
            task = bar.add_task(f"{study.name} ({len(members)} experiments)", total=total)
            docs = run_local(
                members,
                min(jobs, sum(-(-m.spec.trials // 10) for m in members)),
                lambda n: bar.advance(task, n),
            )
    if out_file is not None:
        try:
            doc = write_study(out_file, study, members, docs, block, compress)
        except OSError as exc:
            fail(f"--out: cannot write {out_file} ({exc.strerror or exc})")
    else:
        with tempfile.TemporaryDirectory() as tmp:
            doc = write_study(Path(tmp) / "study.json", study, members, docs, block)
    if json_out:
        rows = doc["settings"] if out_file else [{**r, "results": None} for r in doc["settings"]]
        if block is not None:
            sys.stdout.write(json.dumps({"settings": rows, "search": block}) + "\n")
        else:
            sys.stdout.write(json.dumps(rows, allow_nan=False) + "\n")
    else:
        _print_table(doc)
        if block is not None:
            _print_search(block, doc)


def register(app: typer.Typer) -> None:
    """Add `sweep` to the `alec` CLI."""
    app.command("sweep")(sweep)
