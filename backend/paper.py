"""The paper page's content: what `alec report` writes (lab/report.py's tables, lab/claims.py's
RANOVA comparisons and claims, lab/paper.py's values), computed from stored experiments instead
of results files. This module only turns experiments into `lab.report.Results`; every number and
verdict comes from lab/."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from backend import analysis
from backend.schemas import (
    ClaimCheckPublic,
    ClaimPublic,
    EndStatesPublic,
    PaperComparisonPublic,
    PaperExperiment,
    PaperGap,
    PaperPublic,
    PaperTableCell,
    PaperTablePublic,
    PaperTableRowPublic,
    PaperTest,
    PaperValue,
)
from backend.store import ExperimentRecord, Store
from lab import claims
from lab.indicators import INDICATORS
from lab.paper import PAPER_END_STATES, TABLES, Text, Value
from lab.report import (
    END_STATES,
    Results,
    curves_by_controller,
    differs,
    end_state_runs,
    our_cell,
    table_rows,
)
from lab.stats import format_p
from sim.spec import DEFAULT_WORLD

NOTES = Path(__file__).resolve().parent.parent / "docs" / "reproduction-notes.md"
"""The hand-written reproduction notes (`make reproduce` appends them to the report)."""


def world_of(rec: ExperimentRecord) -> str:
    world = rec.spec_json.get("world")
    return str(world.get("name", "default")) if isinstance(world, dict) else "default"


@functools.cache
def paper_presets() -> tuple[str, ...]:
    """The presets of the paper's tables in the paper's order, then footnote 2's variant
    (diagnostic probes and custom runs do not count). Imported here, not at the top:
    lab.reproduce imports the runner (numba, torch), which the server does not need to start."""
    from lab.reproduce import reproduction_controllers

    return tuple(reproduction_controllers())


PAPER_WORLDS = (DEFAULT_WORLD, "gadanho2003")
"""Where the page's default looks, newest calibration first: until a reproduction in the
current world is imported, the page shows the first one (results/gadanho2003-20x3000000).
The current world is `lab.reproduce.REPRODUCTION_WORLD`, the default world."""


def default_experiments(store: Store) -> list[ExperimentRecord]:
    """The newest completed experiment of each paper controller in the world of `PAPER_WORLDS`
    where the most paper controllers have one (the earlier world on a tie), in the paper's order
    (controllers never run there are left out). A few runs of your own in the current world do
    not hide an imported reproduction of the first."""
    done = list(store.experiments_with_status("completed"))  # oldest first: later ones win
    best: dict[str, ExperimentRecord] = {}
    for world in PAPER_WORLDS:
        newest: dict[str, ExperimentRecord] = {}
        for rec in done:
            if rec.preset and world_of(rec) == world and rec.preset in paper_presets():
                newest[rec.preset] = rec
        if len(newest) > len(best):
            best = newest
    return [best[p] for p in paper_presets() if p in best]


def results_of(store: Store, rec: ExperimentRecord) -> Results:
    """One experiment's complete trials as `lab.report.Results`, with its end states."""
    from lab.results import end_state  # lazily, as paper_presets

    spec = rec.layout()
    m = analysis.matrices(store.period_results_raw(rec.id), spec.trials, spec.n_periods)
    complete = np.isfinite(np.stack([m.values[k] for k in m.indicators])).all(axis=(0, 2))
    curves = {k: m.values[k][complete] for k in INDICATORS if k in m.values}
    ends = dict.fromkeys(END_STATES, 0)
    if "distance_mm" in m.values and "collisions" in m.values:
        for t in np.flatnonzero(complete):
            last = {k: float(m.values[k][t, -1]) for k in ("distance_mm", "collisions")}
            ends[end_state(last, spec)] += 1
    return Results(
        path=Path(f"experiment {rec.id}"),
        controller=rec.preset or str(rec.spec_json.get("controller", {}).get("name", "custom")),
        period=spec.period,
        summary_periods=spec.summary_periods(),
        curves=curves,
        steps=spec.steps,
        seed=spec.seed,
        end_states=ends,
    )


def _value(v: Any) -> PaperValue | None:
    if v is None:
        return None
    if isinstance(v, Value):
        return PaperValue(mean=v.mean, ci95=v.ci95)
    return PaperValue(mean=v.mean, ci95=v.ci95, n=v.n)


def _tables(
    runs: Sequence[Results], labels: Sequence[str], ids: Sequence[int]
) -> tuple[list[PaperTablePublic], list[PaperGap]]:
    tables, gaps = [], []
    for table in TABLES:
        rows = []
        for printed in table_rows(table, runs, labels):
            cells = {}
            for ind in table.indicators:
                ours = None if printed.run is None else our_cell(runs[printed.run], ind)
                paper = printed.row.cells.get(ind)
                gap = differs(ours, paper)
                cells[ind] = PaperTableCell(
                    ours=_value(ours),
                    paper=_value(paper) if isinstance(paper, Value) else None,
                    paper_text=paper.text if isinstance(paper, Text) else None,
                    differs=gap,
                )
                if (
                    gap
                    and ours is not None
                    and isinstance(paper, Value)
                    and printed.run is not None
                ):
                    gaps.append(
                        PaperGap(
                            experiment_id=ids[printed.run],
                            table=table.number,
                            row=printed.row.label,
                            indicator=ind,
                            ours=ours.mean,
                            paper=paper.mean,
                            text=f"{ind}: ours {ours.mean:.2f}, paper {paper.mean:.2f}",
                        )
                    )
            rows.append(
                PaperTableRowPublic(
                    label=printed.label,
                    section=printed.row.section,
                    preset=printed.row.preset,
                    experiment_id=None if printed.run is None else ids[printed.run],
                    cells=cells,
                )
            )
        if rows:
            tables.append(
                PaperTablePublic(
                    number=table.number,
                    caption=table.caption,
                    indicators=list(table.indicators),
                    sections=list(table.sections),
                    rows=rows,
                )
            )
    return tables, gaps


def _end_states(
    runs: Sequence[Results], labels: Sequence[str], ids: Sequence[int]
) -> list[EndStatesPublic]:
    out = []
    for i in end_state_runs(runs):
        ends = runs[i].end_states or {}
        out.append(
            EndStatesPublic(
                experiment_id=ids[i],
                label=labels[i],
                trials=runs[i].trials,
                moving=ends.get("moving", 0),
                bumping=ends.get("bumping", 0),
                stationary=ends.get("stationary", 0),
                paper=PAPER_END_STATES.get(runs[i].controller, "—"),
            )
        )
    return out


def _comparisons(
    runs: Sequence[Results], ids: Sequence[int], permutations: int, seed: int
) -> list[PaperComparisonPublic]:
    by_controller = curves_by_controller(runs)
    first_id: dict[str, int] = {}
    for run, i in zip(runs, ids, strict=True):
        first_id.setdefault(run.controller, i)
    out = []
    for comp in claims.available(claims.COMPARISONS, by_controller):
        tests = []
        for ind, res in claims.compare(comp, by_controller, permutations, seed).items():
            tests.append(
                PaperTest(
                    indicator=ind,
                    paper=comp.paper[ind],
                    verdict=res.verdict,
                    agrees=claims.agrees_with_paper(comp.paper[ind], res),
                    p_controller=format_p(res.p_controller, permutations),
                    p_interaction=format_p(res.p_interaction, permutations),
                    p_controller_anova=res.p_controller_anova,
                    p_interaction_anova=res.p_interaction_anova,
                    n=[res.n_a, res.n_b],
                )
            )
        out.append(
            PaperComparisonPublic(
                a=comp.a,
                b=comp.b,
                a_id=first_id[comp.a],
                b_id=first_id[comp.b],
                source=comp.source,
                tests=tests,
            )
        )
    return out


def _claims(runs: Sequence[Results]) -> list[ClaimPublic]:
    by_controller = curves_by_controller(runs)
    out = []
    for number, claim in enumerate(claims.CLAIMS, start=1):
        verdict, results = claims.judge(claim, by_controller)
        out.append(
            ClaimPublic(
                number=number,
                text=claim.text,
                source=claim.source,
                verdict=verdict,
                checks=[
                    ClaimCheckPublic(text=r.check.text(), outcome=r.outcome, detail=r.detail)
                    for r in results
                ],
            )
        )
    return out


def paper_page(
    store: Store, recs: Sequence[ExperimentRecord], chosen: str, permutations: int, seed: int = 0
) -> PaperPublic:
    """The page from these experiments (complete trials only; an experiment without any is
    left out)."""
    pairs = [(rec, results_of(store, rec)) for rec in recs]
    pairs = [(rec, run) for rec, run in pairs if run.curves and run.trials >= 1]
    runs = [run for _, run in pairs]
    ids = [rec.id for rec, _ in pairs]
    labels = [f"#{rec.id} {rec.name}" for rec, _ in pairs]
    # A row names its experiment only where two fill it; a lone run reads as the paper's row.
    counts = {r.controller: sum(1 for x in runs if x.controller == r.controller) for r in runs}
    labels = [
        lab if counts[r.controller] > 1 else r.controller
        for lab, r in zip(labels, runs, strict=True)
    ]
    tables, gaps = _tables(runs, labels, ids)
    return PaperPublic(
        world=world_of(pairs[0][0]) if pairs else PAPER_WORLDS[0],
        chosen="default" if chosen == "default" else "ids",
        experiments=[
            PaperExperiment(
                id=rec.id, name=rec.name, preset=rec.preset, world=world_of(rec), trials=run.trials
            )
            for rec, run in pairs
        ],
        tables=tables,
        end_states=_end_states(runs, labels, ids),
        comparisons=_comparisons(runs, ids, permutations, seed),
        claims=_claims(runs),
        gaps=gaps,
        permutations=permutations,
        notes="/api/paper/notes",
    )
