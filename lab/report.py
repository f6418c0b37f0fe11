"""Reports of finished runs: load results files, tabulate them beside the paper, plot the curves.

`write_report(paths, out_dir)` writes ``out_dir/report.md`` — the paper's Tables 3, 4 and 5 with
our value ± CI beside the paper's wherever a run's controller is a preset with a paper row, and a
table of the other controllers — and ``out_dir/figures/*.png``: the four indicators per period
with 95 % CI bands, several controllers overlaid, like the paper's Figures 6–11.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from lab.claims import Curves, claims_markdown, comparisons_markdown
from lab.indicators import BY_NAME, INDICATORS, REQUIRED_INDICATORS, clip_to_range
from lab.paper import (
    FIGURES,
    PAPER_END_STATES,
    REFERENCE,
    TABLES,
    PaperRow,
    PaperTable,
    Text,
    Value,
)
from lab.results import ResultsDocument
from lab.stats import FloatArray, across_trials_text, curve_stats, summary

if TYPE_CHECKING:
    from matplotlib.axes import Axes

INDICATOR_TITLES: Final = MappingProxyType({n: str(BY_NAME[n].title) for n in INDICATORS})
INDICATOR_AXES: Final = MappingProxyType({n: BY_NAME[n].axis for n in INDICATORS})
TABLE_HEADINGS: Final = MappingProxyType({n: str(BY_NAME[n].paper) for n in INDICATORS})
"""The paper's column heading of each indicator (`lab.indicators`)."""

PRESET_COLORS: Final = MappingProxyType(
    {
        # The controllers the paper's figures overlay get the strong tab10 hues.
        "ebii": "#1f77b4",
        "eb": "#ff7f0e",
        "random": "#7f7f7f",
        "alec-i": "#2ca02c",
        "alec-ii": "#d62728",
        "alec-iii": "#9467bd",
        "lec": "#8c564b",
        "only-emotional": "#17becf",
        "only-cognitive": "#bcbd22",
        "no-learning": "#e377c2",
        # Table 4's ablations: the dark hues of tab20b/tab20c.
        "ebii-no-state": "#393b79",
        "ebii-no-state-change": "#637939",
        "ebii-no-prediction": "#8c6d31",
        "ebii-no-energy": "#843c39",
        "ebii-no-welfare": "#7b4173",
        "ebii-no-activity": "#3182bd",
        "ebii-switch-no-state-change": "#e6550d",
        "ebii-switch-no-prediction": "#31a354",
        "ebii-switch-no-energy-prediction": "#756bb1",
        "ebii-switch-no-activity-prediction": "#636363",
    }
)
"""A fixed colour per preset, so a controller looks the same in every figure."""
_FALLBACK_COLORS: Final = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02")
_LINESTYLES: Final = ("-", "--", ":", "-.")
"""Runs of the same controller share a colour and differ in line style."""
STEP_SCALE: Final = 100_000
"""x axis in units of 10^5 steps, as the paper's 3,000,000-step curves (Figures 6–11)."""
BAND_ALPHA: Final = 0.2
FIGURE_SIZE: Final = (11.0, 7.5)
FIGURE_DPI: Final = 100


@dataclass(frozen=True)
class Results:
    """One results file: the curves of every indicator of one controller's trials."""

    path: Path
    controller: str
    """The controller (preset) name."""
    period: int
    """Steps per period."""
    summary_periods: int
    """How many final periods the table summary averages."""
    curves: Mapping[str, FloatArray]
    """Indicator → trials × periods, in `INDICATORS` order; reinforcement may be absent."""
    steps: int | None = None
    seed: int | None = None
    end_states: Mapping[str, int] | None = None
    """How many trials ended moving / bumping / stationary (spec §11.2), if the file says."""
    trigger_rates: tuple[float, ...] | None = None
    """Each trial's trigger (decision) steps per 1,000 steps, if the file says."""
    rules: tuple[int, ...] | None = None
    """Each trial's final rule count (controllers with a cognitive system), if the file says."""

    @property
    def trials(self) -> int:
        return next(iter(self.curves.values())).shape[0]

    @property
    def periods(self) -> int:
        return next(iter(self.curves.values())).shape[1]


# --- loading ------------------------------------------------------------------------------------


def load_results(path: str | Path) -> Results:
    """Read one results file written by `alec run --out` (`.json` or `.json.gz`): its curves.

    Raises ResultsFormatError (a ValueError) naming the file and each bad field
    (`lab.results.ResultsDocument`)."""
    path = Path(path)
    doc = ResultsDocument.read(path)
    assert doc.period is not None and doc.summary_periods is not None  # read checks both
    has_reinforcement = doc.trials[0].periods[0].reinforcement is not None
    names = [n for n in INDICATORS if n in REQUIRED_INDICATORS or has_reinforcement]
    curves = {
        name: np.array([[getattr(p, name) for p in t.periods] for t in doc.trials], dtype=float)
        for name in names
    }
    trials = doc.trials
    rates = trials[0].trigger_rate_per_1000 is not None
    rules = trials[0].rules is not None
    return Results(
        path=path,
        controller=doc.controller,
        period=doc.period,
        summary_periods=doc.summary_periods,
        curves=MappingProxyType(curves),
        steps=doc.steps,
        seed=doc.seed,
        end_states=None if doc.end_states is None else MappingProxyType(dict(doc.end_states)),
        trigger_rates=tuple(float(t.trigger_rate_per_1000 or 0) for t in trials) if rates else None,
        rules=tuple(int(t.rules or 0) for t in trials) if rules else None,
    )


# --- colours and labels ---------------------------------------------------------------------


def controller_color(name: str) -> str:
    """The fixed colour of a controller: its preset colour, else one picked by a stable hash."""
    if name in PRESET_COLORS:
        return PRESET_COLORS[name]
    # crc32, not hash(): Python salts str hashes per process, and colours must not change.
    return _FALLBACK_COLORS[zlib.crc32(name.encode()) % len(_FALLBACK_COLORS)]


def run_labels(runs: Sequence[Results]) -> list[str]:
    """A unique label per run: the controller name, plus the file name where names repeat."""
    counts: dict[str, int] = {}
    for run in runs:
        counts[run.controller] = counts.get(run.controller, 0) + 1
    labels = [
        r.controller if counts[r.controller] == 1 else f"{r.controller} ({r.path.name})"
        for r in runs
    ]
    seen: dict[str, int] = {}
    unique = []
    for label in labels:
        seen[label] = seen.get(label, 0) + 1
        unique.append(label if seen[label] == 1 else f"{label} #{seen[label]}")
    return unique


# --- tables ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Ours:
    """Our table cell: the mean over trials of each trial's mean over its last summary periods,
    ± the 95 % CI half-width (None from a single trial)."""

    mean: float
    ci95: float | None
    n: int


def our_cell(run: Results, indicator: str) -> Ours | None:
    """Our value for a table cell, or None when the run did not record the indicator."""
    if indicator not in run.curves:
        return None
    values = run.curves[indicator]
    if run.trials < 2:  # no CI from a single trial; still show the value
        return Ours(float(values[:, run.periods - run.summary_periods :].mean()), None, 1)
    cell = summary(values, run.summary_periods)
    return Ours(cell["mean"], cell["ci95"], cell["n"])


def differs(ours: Ours | None, paper: Value | Text | None) -> bool:
    """Ours and the paper's value differ by more than both CIs together: the two 95 %
    intervals do not even touch. (A single trial has no CI and is never called different.)"""
    if ours is None or ours.ci95 is None or not isinstance(paper, Value):
        return False
    return abs(ours.mean - paper.mean) > ours.ci95 + paper.ci95


def _ours(run: Results, indicator: str) -> str:
    """Our table cell as the paper prints it."""
    cell = our_cell(run, indicator)
    if cell is None:
        return "n/a"
    if cell.ci95 is None:
        return f"{cell.mean:.2f} (1 trial)"
    return f"{cell.mean:.2f} ± {cell.ci95:.2f}"


def _paper(row: PaperRow, indicator: str) -> str:
    cell = row.cells.get(indicator)
    if isinstance(cell, Value):
        return f"{cell.mean:.2f} ± {cell.ci95:.2f}"
    if isinstance(cell, Text):
        return cell.text
    return ""


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _md_header(cells: Sequence[str]) -> list[str]:
    return [_md_row(cells), _md_row(["---"] * len(cells))]


def _row_runs(row: PaperRow, runs: Sequence[Results]) -> tuple[list[int], bool]:
    """Indices of the runs that fill a paper row, and whether they are an equivalent preset's."""
    own = [i for i, r in enumerate(runs) if r.controller == row.preset]
    if own:
        return own, False
    return [i for i, r in enumerate(runs) if r.controller in row.equivalent], True


@dataclass(frozen=True)
class TableRow:
    """One printed row of a paper table: a paper row with the run that fills it (or none)."""

    row: PaperRow
    run: int | None
    """Index of the run in the runs given (None: the row's controller was not run)."""
    label: str
    """The row label, with the run's label where it needs naming."""


def table_rows(table: PaperTable, runs: Sequence[Results], labels: Sequence[str]) -> list[TableRow]:
    """The rows of one paper table in the paper's order (sections in turn), one per run that
    fills a paper row (its own preset's, else an equivalent preset's), a `not run` row where
    none does; [] if no run fits the table at all."""
    if not any(_row_runs(row, runs)[0] for row in table.rows):
        return []
    out: list[TableRow] = []
    for section in table.sections:
        for row in (r for r in table.rows if r.section == section):
            matches, by_equivalent = _row_runs(row, runs)
            if not matches:
                out.append(TableRow(row, None, f"{row.label} (not run)"))
            for i in matches:
                run = runs[i]
                named = by_equivalent or len(matches) > 1 or labels[i] != run.controller
                out.append(TableRow(row, i, f"{row.label} ({labels[i]})" if named else row.label))
    return out


def paper_table_markdown(
    table: PaperTable, runs: Sequence[Results], labels: Sequence[str]
) -> list[str]:
    """One paper table, our value beside the paper's in every column; [] if no run fits it."""
    printed = table_rows(table, runs, labels)
    if not printed:
        return []
    header = ["Controller"]
    for ind in table.indicators:
        header += [f"{TABLE_HEADINGS[ind]}: ours", f"{TABLE_HEADINGS[ind]}: paper"]
    lines = [f"### Table {table.number} — {table.caption}", ""]
    for section in table.sections:
        if section:
            lines += ["", f"**{section} …**", ""]
        lines += _md_header(header)
        for printed_row in (p for p in printed if p.row.section == section):
            cells = [printed_row.label]
            for ind in table.indicators:
                i = printed_row.run
                cells += ["—" if i is None else _ours(runs[i], ind), _paper(printed_row.row, ind)]
            lines.append(_md_row(cells))
    return [*lines, ""]


def other_table_markdown(runs: Sequence[Results], labels: Sequence[str]) -> list[str]:
    """The runs whose controller has no row in the paper's tables; [] if there are none."""
    others = [i for i, r in enumerate(runs) if r.controller not in REFERENCE]
    if not others:
        return []
    lines = ["### Controllers without a paper row", ""]
    lines += _md_header(["Controller", *(TABLE_HEADINGS[i] for i in INDICATORS)])
    for i in others:
        lines.append(_md_row([labels[i], *(_ours(runs[i], ind) for ind in INDICATORS)]))
    return [*lines, ""]


def runs_markdown(runs: Sequence[Results], labels: Sequence[str]) -> list[str]:
    """What was run: one line per results file."""
    lines = _md_header(
        ["Run", "Controller", "File", "Trials", "Steps", "Period (steps)", "Summary", "Seed"]
    )
    for label, run in zip(labels, runs, strict=True):
        steps = run.steps if run.steps is not None else run.period * run.periods
        lines.append(
            _md_row(
                [
                    label,
                    run.controller,
                    f"`{run.path.name}`",
                    str(run.trials),
                    f"{steps:,}",
                    f"{run.period:,}",
                    f"last {run.summary_periods} of {run.periods} periods",
                    "" if run.seed is None else str(run.seed),
                ]
            )
        )
    return [*lines, ""]


# --- figures --------------------------------------------------------------------------------


def _plot_indicator(
    ax: Axes, runs: Sequence[Results], labels: Sequence[str], indicator: str, scale: float
) -> None:
    styles: dict[str, int] = {}
    for label, run in zip(labels, runs, strict=True):
        if indicator not in run.curves:
            continue
        style = _LINESTYLES[styles.get(run.controller, 0) % len(_LINESTYLES)]
        styles[run.controller] = styles.get(run.controller, 0) + 1
        color = controller_color(run.controller)
        # A period's value is the mean over that period; plot it at the period's end.
        x = np.arange(1, run.periods + 1) * run.period / scale
        values = run.curves[indicator]
        if run.trials >= 2:
            stats = curve_stats(values)
            mean = stats.mean
            # The band stays inside the indicator's range (energy 0–1, …); tables do not clip.
            lower = clip_to_range(indicator, mean - stats.ci95)
            upper = clip_to_range(indicator, mean + stats.ci95)
            ax.fill_between(x, lower, upper, color=color, alpha=BAND_ALPHA, lw=0)
        else:
            mean = values[0]
        ax.plot(x, mean, color=color, linestyle=style, label=label)
    ax.set_title(INDICATOR_TITLES[indicator])
    ax.set_ylabel(INDICATOR_AXES[indicator])
    ax.set_xlabel("steps (×10⁵)" if scale == STEP_SCALE else "steps")
    ax.grid(True, alpha=0.3)


def plot_curves(
    runs: Sequence[Results], labels: Sequence[str], title: str, path: Path
) -> Path | None:
    """A PNG of every indicator the runs recorded, per period, mean ± 95 % CI band per run."""
    from matplotlib.figure import Figure  # lazily: keeps `alec` start-up fast; Agg, no pyplot

    indicators = [ind for ind in INDICATORS if any(ind in r.curves for r in runs)]
    if not runs or not indicators:
        return None
    longest = max(r.period * r.periods for r in runs)
    scale = float(STEP_SCALE) if longest >= STEP_SCALE else 1.0
    rows = math.ceil(len(indicators) / 2)
    fig = Figure(
        figsize=(FIGURE_SIZE[0], FIGURE_SIZE[1] * rows / 2), dpi=FIGURE_DPI, layout="constrained"
    )
    axes = fig.subplots(rows, 2, squeeze=False).ravel()
    for ax, indicator in zip(axes, indicators, strict=False):
        _plot_indicator(ax, runs, labels, indicator, scale)
    for ax in axes[len(indicators) :]:
        ax.set_visible(False)
    # One legend for the figure: a run without reinforcement is missing from that panel only.
    legend: dict[str, Any] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, handle)
    fig.legend(
        list(legend.values()), list(legend), loc="outside lower center", ncols=min(len(legend), 5)
    )
    fig.suptitle(title)
    fig.savefig(path)
    return path


def figure_sets(runs: Sequence[Results]) -> list[tuple[str, str, list[int]]]:
    """(file stem, title, run indices) of each figure to draw: all runs overlaid, then each of
    the paper's Figures 6–11 for which at least two of its controllers were run."""
    sets = [("overview", "All runs", list(range(len(runs))))]
    for figure in FIGURES:
        members = [i for i, r in enumerate(runs) if r.controller in figure.presets]
        if len({runs[i].controller for i in members}) >= 2:
            title = f"As the paper's Figure {figure.number}: {figure.caption}"
            sets.append((f"figure-{figure.number}", title, members))
    return sets


# --- the report -----------------------------------------------------------------------------


def end_state_runs(runs: Sequence[Results]) -> list[int]:
    """The runs of Table 4's trigger ablations, whose end states the paper counts."""
    return [i for i, r in enumerate(runs) if r.controller.startswith("ebii-switch-no")]


def end_states_markdown(runs: Sequence[Results], labels: Sequence[str]) -> list[str]:
    """How Table 4's trigger ablations ended, as the paper counts them ("8 bumping")."""
    rows = end_state_runs(runs)
    if not rows:
        return []
    lines = [
        "### Table 4, end states",
        "",
        'Table 4\'s text cells ("8 bumping", "15 moving") count trials by how they ended '
        "(spec §11.2): moving, bumping (pushing against a wall) or stationary, judged on the "
        "last period.",
        "",
        *_md_header(["Controller", "Trials", "Moving", "Bumping", "Stationary", "Paper (of 100)"]),
    ]
    for i in rows:
        ends = runs[i].end_states
        counts = [str(ends.get(k, 0)) if ends else "n/a" for k in END_STATES]
        paper = PAPER_END_STATES.get(runs[i].controller, "—")
        lines.append(_md_row([labels[i], str(runs[i].trials), *counts, paper]))
    return [*lines, ""]


END_STATES: Final = ("moving", "bumping", "stationary")


def decisions_markdown(runs: Sequence[Results], labels: Sequence[str]) -> list[str]:
    """How often each controller decided, and how many rules the cognitive ones ended with."""
    rows = [i for i, r in enumerate(runs) if r.trigger_rates is not None or r.rules is not None]
    if not rows:
        return []
    lines = [
        "### Decisions and rules",
        "",
        "Trigger steps (behaviour selections) per 1,000 steps over the whole trial, and the "
        "number of rules each cognitive controller's trials hold at the end (at most 100, "
        "[PAPER §5.2]); mean ± 95 % CI across trials, with the range.",
        "",
        *_md_header(["Controller", "Triggers per 1,000 steps", "Rules at the end", "Range"]),
    ]
    for i in rows:
        run = runs[i]
        rates = "n/a" if run.trigger_rates is None else across_trials_text(run.trigger_rates, 1)
        rules, spread = "—", "—"
        if run.rules is not None:
            rules, spread = across_trials_text(run.rules, 1), f"{min(run.rules)}–{max(run.rules)}"
        lines.append(_md_row([labels[i], rates, rules, spread]))
    return [*lines, ""]


@dataclass(frozen=True)
class ReportOptions:
    """How `write_report` names and fills its output."""

    name: str = "report.md"
    """The Markdown file's name inside the output directory."""
    figures: str = "figures"
    """The figures' sub-directory, relative to the Markdown file."""
    title: str = "ALEC Lab report"
    notes: str | None = None
    """Markdown appended as the report's Discussion (hand-written; e.g. where we differ)."""
    permutations: int = 100_000
    """RANOVA permutations for the paper's comparisons ([PAPER §5.3]: 100,000)."""
    seed: int = 0
    """Seed of the RANOVA permutations."""


def curves_by_controller(runs: Sequence[Results]) -> dict[str, Curves]:
    """The first run of each controller, as the claim checks take it."""
    out: dict[str, Curves] = {}
    for r in runs:
        out.setdefault(r.controller, Curves(r.curves, r.summary_periods, r.end_states))
    return out


def write_report(
    results_paths: Sequence[str | Path], out_dir: str | Path, options: ReportOptions | None = None
) -> Path:
    """Write ``out_dir/<name>`` and ``out_dir/<figures>/*.png`` for the given results files:
    the runs, the paper's tables with ours beside them, the paper's RANOVA comparisons and
    qualitative claims judged on our runs, the figures, and the notes.

    Returns the path of the Markdown file. Raises ResultsFormatError naming a bad file.
    """
    opts = options or ReportOptions()
    if not results_paths:
        raise ValueError("results_paths: no results files given")
    runs = [load_results(p) for p in results_paths]
    labels = run_labels(runs)
    out = Path(out_dir)
    figures_dir = out / opts.figures
    figures_dir.mkdir(parents=True, exist_ok=True)

    lines = [
        f"# {opts.title}",
        "",
        "Table cells: mean ± 95 % CI half-width across trials (1.96 · s/√n, [PAPER fn 5]) of each "
        "trial's mean over its last summary periods. Paper values: Gadanho (2003), Tables 3–5 "
        "(100 trials, last 500,000 of 3,000,000 steps). Distance is in the paper's unit "
        "(≈ 200 mm, spec D2); collisions in % of steps.",
        "",
        "## Runs",
        "",
        *runs_markdown(runs, labels),
        "## Tables",
        "",
    ]
    for table in TABLES:
        lines += paper_table_markdown(table, runs, labels)
    lines += end_states_markdown(runs, labels)
    lines += other_table_markdown(runs, labels)
    lines += decisions_markdown(runs, labels)

    by_controller = curves_by_controller(runs)
    lines += comparisons_markdown(by_controller, opts.permutations, opts.seed)
    lines += claims_markdown(by_controller)[0]

    lines += ["## Figures", ""]
    for stem, title, members in figure_sets(runs):
        subset = [runs[i] for i in members]
        written = plot_curves(
            subset, [labels[i] for i in members], title, figures_dir / f"{stem}.png"
        )
        if written is not None:
            lines += [f"### {title}", "", f"![{title}]({opts.figures}/{written.name})", ""]
    if opts.notes:
        lines += ["## Discussion", "", opts.notes.strip(), ""]

    report = out / opts.name
    report.write_text("\n".join(lines), encoding="utf-8")
    return report
