"""`alec verify FILE`: re-simulate every trial of a results file and compare each period.

Exit codes: 0 every trial verified (bit for bit), 1 a mismatch (the first differing trial,
period and indicator is printed), 2 bad input (one line naming the problem).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Final

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from cli.errors import fail

if TYPE_CHECKING:
    from lab.verify import Mismatch

MISMATCH: Final = 1
"""The exit code of a file whose re-simulation differs."""


def verify(
    file: Annotated[Path, typer.Argument(help="A results file (.json or .json.gz).")],
) -> None:
    """Re-simulate every trial of FILE and compare every period's indicators with the file's."""
    from lab.results import ResultsDocument, ResultsFormatError
    from lab.verify import VerifyError, verification_plan, verify_trials

    try:
        plan = verification_plan(ResultsDocument.read(file, level="spec"))
    except (ResultsFormatError, VerifyError) as e:
        fail(f"{file}: {e}" if isinstance(e, VerifyError) else str(e))
    first: dict[int, Mismatch] = {}
    err = Console(stderr=True)
    columns = (
        TextColumn("verifying"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("trial-periods"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=err, transient=True) as bar:
        task = bar.add_task("verify", total=plan.total_periods)
        for trial, _, mismatch in verify_trials(plan):
            if mismatch is not None and trial not in first:
                first[trial] = mismatch
            bar.advance(task)
    n = len(plan.periods)
    if first:
        worst = first[min(first)]
        typer.echo(f"mismatch: {len(first)} of {n} trials differ; first: {worst.describe()}")
        raise typer.Exit(MISMATCH)
    typer.echo(f"verified: all {n} trials of {file} re-simulate bit for bit")


def register(app: typer.Typer) -> None:
    """Add `verify` to the `alec` CLI."""
    app.command("verify")(verify)
