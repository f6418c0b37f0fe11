"""The `alec compare` and `alec report` commands (the lead's CLI calls `register(app)`).

Bad input — a missing file, malformed JSON, a missing key, mismatched periods, an unknown
indicator — prints one line on stderr naming the file or field and exits with code 2.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Final

import typer

from cli.errors import fail
from lab.indicators import INDICATORS

if TYPE_CHECKING:
    from lab.report import Results
    from lab.stats import PValueRule

PAPER_K: Final = 100_000
"""[PAPER §5.3] RANOVA's 100,000-element sampling distribution (= lab.stats.PAPER_PERMUTATIONS;
repeated here so that `alec --help` does not import scipy)."""


def _load(path: Path) -> Results:
    from lab.report import load_results

    try:
        return load_results(path)
    except ValueError as exc:
        fail(str(exc))


def _finite(x: float) -> float | None:
    """JSON has no inf or NaN: an infinite F (groups separated without error) becomes null."""
    return x if math.isfinite(x) else None


def _pick_indicators(a: Results, b: Results, indicator: str | None) -> list[str]:
    if indicator is None:
        return [i for i in INDICATORS if i in a.curves and i in b.curves]
    if indicator not in INDICATORS:
        fail(f"--indicator: unknown indicator '{indicator}' (choose from {', '.join(INDICATORS)})")
    for run in (a, b):
        if indicator not in run.curves:
            fail(f"{run.path}: no '{indicator}' values in this results file")
    return [indicator]


def compare_runs(
    a: Results, b: Results, indicators: list[str], permutations: int, seed: int, p_rule: PValueRule
) -> dict[str, Any]:
    """The `--json` document: per indicator RANOVA, ANOVA, the verdict and both summaries."""
    from lab.stats import ranova, summary

    labels = (str(a.path), str(b.path))
    doc: dict[str, Any] = {}
    for name in indicators:
        result = ranova(
            a.curves[name],
            b.curves[name],
            permutations=permutations,
            seed=seed,
            p_rule=p_rule,
            labels=labels,
        )
        doc[name] = {
            "ranova": {
                "p_controller": result.p_controller,
                "p_interaction": result.p_interaction,
                "f_controller": _finite(result.f_controller),
                "f_interaction": _finite(result.f_interaction),
            },
            "anova": {
                "p_controller": result.p_controller_anova,
                "p_interaction": result.p_interaction_anova,
            },
            "verdict": result.verdict,
            "a": dict(summary(a.curves[name], a.summary_periods)),
            "b": dict(summary(b.curves[name], b.summary_periods)),
        }
    return {"indicators": doc}


def _p_text(p: float, permutations: int | None) -> str:
    if p == 0.0 and permutations is not None:
        return f"< {1 / permutations:.0e}"
    return f"{p:.3g}"


def _print_tables(doc: dict[str, Any], a: Results, b: Results, k: int, seed: int) -> None:
    """Two narrow tables (they fit 80 columns): the summaries with the verdict, then the tests."""
    from rich.console import Console
    from rich.table import Table

    def cell(s: dict[str, Any]) -> str:
        return f"{s['mean']:.3g} ± {s['ci95']:.2g}"

    def f_text(f: float | None) -> str:
        return "inf" if f is None else f"{f:.4g}"

    rows = doc["indicators"]
    first = next(iter(rows.values()))
    summaries = Table(title="Last-periods summary (mean ± 95 % CI) and verdict")
    summaries.add_column("indicator")
    summaries.add_column(f"A: {a.controller} (n={first['a']['n']})")
    summaries.add_column(f"B: {b.controller} (n={first['b']['n']})")
    summaries.add_column("verdict")
    for name, row in rows.items():
        summaries.add_row(name, cell(row["a"]), cell(row["b"]), row["verdict"])

    tests = Table(
        title=f"RANOVA (K = {k:,}, seed {seed}) and two-way ANOVA",
        caption="different: both p < 0.0001; same: both p ≥ 0.05 [PAPER §5.3]",
    )
    for column in ("indicator", "effect", "F", "p RANOVA", "p F-dist"):
        tests.add_column(column, justify="left" if column in ("indicator", "effect") else "right")
    for name, row in rows.items():
        r, f = row["ranova"], row["anova"]
        for effect, key in (("controller", "controller"), ("interaction", "interaction")):
            tests.add_row(
                name if effect == "controller" else "",
                effect,
                f_text(r[f"f_{key}"]),
                _p_text(r[f"p_{key}"], k),
                _p_text(f[f"p_{key}"], None),
                end_section=effect == "interaction",
            )
    console = Console()
    console.print(f"A = {a.path}\nB = {b.path}")
    console.print(summaries)
    console.print(tests)


def compare(
    a: Annotated[Path, typer.Argument(help="Results file of controller A (`alec run --out`).")],
    b: Annotated[Path, typer.Argument(help="Results file of controller B.")],
    indicator: Annotated[
        str | None, typer.Option(help=f"Compare only this indicator ({', '.join(INDICATORS)}).")
    ] = None,
    permutations: Annotated[
        int, typer.Option(help="RANOVA permutations K (the paper used 100,000).")
    ] = PAPER_K,
    seed: Annotated[int, typer.Option(help="Seed of the permutation generator.")] = 0,
    plus_one: Annotated[
        bool, typer.Option("--plus-one", help="p = (1 + #)/(1 + K) instead of #/K.")
    ] = False,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print JSON instead of a table.")
    ] = False,
) -> None:
    """Compare two controllers per indicator: RANOVA, two-way ANOVA and the paper's verdict."""
    # Checked here rather than by click's min=, whose error spans several lines.
    if permutations < 1:
        fail(f"--permutations: must be at least 1, got {permutations}")
    if seed < 0:
        fail(f"--seed: must be non-negative, got {seed}")
    run_a, run_b = _load(a), _load(b)
    names = _pick_indicators(run_a, run_b, indicator)
    if not names:
        fail(f"{a}, {b}: no indicator recorded in both files")
    if run_a.periods != run_b.periods:
        fail(f"{a}, {b}: period counts differ ({run_a.periods} vs {run_b.periods})")
    if run_a.period != run_b.period:
        fail(f"{a}, {b}: 'period' differs ({run_a.period} vs {run_b.period} steps)")
    try:
        doc = compare_runs(
            run_a, run_b, names, permutations, seed, "plus-one" if plus_one else "count"
        )
    except ValueError as exc:
        fail(str(exc))
    if json_out:
        typer.echo(json.dumps(doc, allow_nan=False))
    else:
        _print_tables(doc, run_a, run_b, permutations, seed)


def _expand_studies(paths: list[Path]) -> list[Path]:
    """Each study document (`alec sweep --out`) replaced by the results files it lists."""
    from lab.results import ResultsFormatError, read_json
    from lab.study import results_paths

    out: list[Path] = []
    for path in paths:
        try:
            listed = results_paths(path, read_json(path)) if path.suffix == ".json" else None
        except ResultsFormatError:
            listed = None  # load_results says what is wrong with it
        except ValueError as exc:
            fail(str(exc))
        out += listed if listed is not None else [path]
    return out


def report(
    results: Annotated[
        list[Path],
        typer.Argument(help="Results files (`alec run --out`) or study documents (`alec sweep`)."),
    ],
    out: Annotated[Path, typer.Option("--out", help="Directory for the report and figures.")],
    name: Annotated[str, typer.Option(help="File name of the Markdown report.")] = "report.md",
    figures: Annotated[str, typer.Option(help="Figures directory, relative to --out.")] = "figures",
    title: Annotated[str, typer.Option(help="The report's heading.")] = "ALEC Lab report",
    notes: Annotated[
        Path | None, typer.Option(help="Markdown file appended as the Discussion.")
    ] = None,
    permutations: Annotated[
        int, typer.Option(help="RANOVA permutations (paper: 100,000).")
    ] = 100_000,
    seed: Annotated[int, typer.Option(help="Seed of the RANOVA permutations.")] = 0,
) -> None:
    """Write a Markdown report: tables beside the paper's, RANOVA verdicts, the paper's claims
    judged, PNG learning curves."""
    from lab.report import ReportOptions, write_report

    if permutations < 1:
        fail("--permutations: must be at least 1")
    if "/" in name or not name.endswith(".md"):
        fail(f"--name: expected a file name ending in .md, got {name!r}")
    try:
        text = notes.read_text(encoding="utf-8") if notes is not None else None
    except OSError as exc:
        fail(f"--notes: cannot read {notes} ({exc.strerror or exc})")
    options = ReportOptions(name, figures, title, text, permutations, seed)
    try:
        path = write_report(_expand_studies(results), out, options)
    except ValueError as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"{out}: cannot write the report ({exc.strerror or exc})")
    typer.echo(str(path))


def register(app: typer.Typer) -> None:
    """Add `compare` and `report` to the `alec` CLI."""
    app.command("compare")(compare)
    app.command("report")(report)
