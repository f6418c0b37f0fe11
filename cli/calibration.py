"""`alec calibration`: the tables of docs/calibration.md, generated from its committed studies.

Each table of the log sits between `<!-- study: NAME -->` and `<!-- /study -->`. NAME's study
file is `docs/calibration/NAME.study.json` (what `POST /api/studies` takes) and its committed
results `docs/calibration/results/NAME.json`: the `alec sweep --out` document, with its
experiments' results files gzip-compressed in `docs/calibration/results/NAME/` (`alec report`
and `alec compare` read them). `lab.study_table` renders a block from the results alone, so
the log re-renders without a run; `--check` fails when a block differs from its results (a
table edited by hand) or the results are not of the study file as it is now.

    alec calibration                     # re-render every block from the committed results
    alec calibration NAME [NAME …]       # rerun those studies at full size, then re-render
    alec calibration --all               # rerun every study file
    alec calibration NAME --from F.json  # adopt `alec sweep --study … --out F.json` of NAME
"""

from __future__ import annotations

import json
import shutil
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Final, NoReturn

import typer

from cli.errors import fail

DOC: Final = Path("docs/calibration.md")
STUDY_SUFFIX: Final = ".study.json"


def studies_dir(doc: Path) -> Path:
    """The study files of a log: `docs/calibration.md` → `docs/calibration/`."""
    return doc.with_suffix("")


def study_file(doc: Path, name: str) -> Path:
    return studies_dir(doc) / f"{name}{STUDY_SUFFIX}"


def results_file(doc: Path, name: str) -> Path:
    return studies_dir(doc) / "results" / f"{name}.json"


def _load_study(doc: Path, name: str) -> tuple[Any, list[Any]]:
    from cli.sweep import load_study_file

    path = study_file(doc, name)
    if not path.is_file():
        fail(f"study {name!r}: no study file {path}")
    _, study, members = load_study_file(path, smoke=False)
    return study, members


def _same_study(stored: Any, study: Any) -> bool:
    """The stored study means the study file as it is now: read by today's code (a field added
    since, with a default that keeps the old meaning, takes that default), it dumps the same."""
    from pydantic import ValidationError

    try:
        then = type(study).model_validate(stored)
    except ValidationError:
        return False
    return bool(then.model_dump(mode="json") == study.model_dump(mode="json"))


def _results(doc: Path, name: str) -> dict[str, Any]:
    """NAME's committed results, checked to be of its study file as it is now."""
    study, members = _load_study(doc, name)
    path = results_file(doc, name)
    try:
        results: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except OSError:
        fail(f"study {name!r}: no results {path}; run `alec calibration {name}`")
    if not _same_study(results.get("study"), study):
        _refuse_stale(doc, name, "")
    stale = _stale_member(path.parent, results, members)
    if stale is not None:
        _refuse_stale(doc, name, f": {stale}")
    return results


def _refuse_stale(doc: Path, name: str, relied_on: str) -> NoReturn:
    fail(
        f"study {name!r}: {results_file(doc, name)} is of another version of "
        f"{study_file(doc, name)} (or of a default it relies on{relied_on}); rerun it: "
        f"`alec calibration {name}`"
    )


def _stale_member(folder: Path, results: dict[str, Any], members: list[Any]) -> str | None:
    """The label of the first experiment whose stored spec is not the one the study file gives
    today: a baseline or an axis names a preset, so a changed preset or world default changes
    what the study runs without changing the study file. (A search's trials are its own; only
    the members a study file fixes are compared.)"""
    from lab.results import ResultsDocument

    wanted = {m.label: m.spec for m in members}
    for setting in results.get("settings", []):
        label, file = setting.get("label"), setting.get("results")
        spec = wanted.get(label) if file else None
        if spec is not None and ResultsDocument.read(folder / file, level="spec").spec != spec:
            return str(label)
    return None


def render_doc(doc: Path) -> str:
    """The log with every block rendered from its committed results (pending blocks kept, but
    their study file must exist)."""
    from lab.study_table import PENDING, BlockError, blocks, render_table, replace_blocks

    text = doc.read_text(encoding="utf-8")
    for block in blocks(text):
        if PENDING in block.options:
            _load_study(doc, block.name)

    def render(name: str, options: Mapping[str, str]) -> str:
        folder = studies_dir(doc).name
        source = (
            f"[`{name}{STUDY_SUFFIX}`]({folder}/{name}{STUDY_SUFFIX}), results "
            f"[`results/{name}.json`]({folder}/results/{name}.json)"
        )
        wanted = [n for n in options.get("indicators", "").split(",") if n]
        try:
            return render_table(_results(doc, name), indicators=wanted or None, source=source)
        except BlockError as exc:
            fail(str(exc))

    return replace_blocks(text, render)


def _store(doc: Path, name: str, study: Any, members: list[Any], docs: list[Any]) -> None:
    from lab.study import write_study

    out = results_file(doc, name)
    shutil.rmtree(out.with_suffix(""), ignore_errors=True)
    write_study(out, study, members, docs, compress=True)


def _adopt(doc: Path, name: str, source: Path) -> None:
    """Store an `alec sweep --out` document of NAME's study (its study must be the file's)."""
    from lab.results import read_json
    from lab.study import results_paths

    study, members = _load_study(doc, name)
    found = read_json(source)
    paths = results_paths(source, found)
    if paths is None or found.get("study") != study.model_dump(mode="json"):
        fail(f"--from: {source} is not a run of {study_file(doc, name)} as it is now")
    _store(doc, name, study, members, [read_json(p) for p in paths])


def _rerun(doc: Path, name: str, jobs: int) -> None:
    from cli.sweep import run_study

    study, members = _load_study(doc, name)
    out = results_file(doc, name)
    shutil.rmtree(out.with_suffix(""), ignore_errors=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    run_study(study, members, jobs, out, json_out=False, compress=True)


def calibration(
    names: Annotated[
        list[str] | None,
        typer.Argument(
            help="Studies to rerun at full size (their file names without .study.json); "
            "none: only re-render the tables from the committed results.",
            show_default=False,
        ),
    ] = None,
    all_studies: Annotated[
        bool, typer.Option("--all", help="Rerun every study file of the log.")
    ] = False,
    from_file: Annotated[
        Path | None,
        typer.Option(
            "--from",
            help="With one NAME: adopt this `alec sweep --study … --out` document instead of "
            "running.",
        ),
    ] = None,
    jobs: Annotated[
        int, typer.Option(help="Processes per rerun (1 keeps the machine's other core free).")
    ] = 1,
    check: Annotated[
        bool,
        typer.Option(
            help="Change nothing: exit 1 when a block differs from its committed results."
        ),
    ] = False,
    doc: Annotated[Path, typer.Option(help="The calibration log.")] = DOC,
) -> None:
    """Regenerate the tables of docs/calibration.md from its committed study files (rerun
    the studies named, then rewrite every generated block)."""
    from lab.study_table import settle

    if not doc.is_file():
        fail(f"--doc: no file {doc}")
    if jobs < 1:
        fail(f"--jobs: must be 1 or more, got {jobs}")
    todo = list(names or [])
    if all_studies:
        todo = sorted(
            p.name.removesuffix(STUDY_SUFFIX) for p in studies_dir(doc).glob("*.study.json")
        )
    if check and (todo or from_file):
        fail("--check changes nothing: give it alone")
    if from_file is not None and len(todo) != 1:
        fail("--from goes with exactly one study NAME")
    for name in todo:
        if from_file is not None:
            _adopt(doc, name, from_file)
        else:
            _rerun(doc, name, jobs)
    if todo:  # their blocks are no longer pending
        text = doc.read_text(encoding="utf-8")
        for name in todo:
            text = settle(text, name)
        doc.write_text(text, encoding="utf-8")
    text = render_doc(doc)
    if check:
        if text != doc.read_text(encoding="utf-8"):
            sys.stderr.write(f"{doc}: a table differs from its results; run `alec calibration`\n")
            raise typer.Exit(1)
        return
    doc.write_text(text, encoding="utf-8")
    done = "adopted" if from_file is not None else "rerun"
    typer.echo(
        f"{doc}: {len(todo)} stud{'y' if len(todo) == 1 else 'ies'} {done}, tables rewritten"
    )


def register(app: typer.Typer) -> None:
    """Add `calibration` to the `alec` CLI."""
    app.command("calibration")(calibration)
