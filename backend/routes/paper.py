"""/api/paper: the paper's Tables 3–5, RANOVA verdicts and claims from stored experiments (the
content of `alec report`), and the hand-written reproduction notes."""

from __future__ import annotations

from typing import Annotated

import anyio
from fastapi import APIRouter, HTTPException, Query, Response, status

from backend import paper
from backend.deps import CacheDep, ReadAccess, StoreDep
from backend.routes.common import R401, R404, R422, revision
from backend.schemas import NotesPublic, PaperPublic
from backend.store import ExperimentRecord, Store

router = APIRouter(prefix="/api/paper", tags=["paper"])

PAGE_PERMUTATIONS = 10_000
"""[DEFAULT] RANOVA permutations of the page's comparisons: p down to 1e-4, the paper's
"different" threshold, in about a second for 20 × 20 trials (`alec report` uses the paper's
100,000)."""


def _chosen(store: Store, ids: str | None) -> list[ExperimentRecord]:
    if not ids:
        return paper.default_experiments(store)
    recs = []
    for part in dict.fromkeys(ids.split(",")):
        rec = store.get_experiment(int(part))
        if rec is None:
            raise HTTPException(status.HTTP_404_NOT_FOUND, f"experiment {part} not found")
        recs.append(rec)
    return recs


@router.get("", response_model=PaperPublic, responses={**R401, **R404, **R422})
async def get_paper(
    store: StoreDep,
    cache: CacheDep,
    _read: ReadAccess,
    ids: Annotated[
        str | None,
        Query(
            pattern=r"^[0-9]{1,9}(,[0-9]{1,9}){0,39}$",
            description="Comma-separated experiment ids (default: the newest completed "
            "experiment of each paper controller in the reproduction world).",
        ),
    ] = None,
    permutations: Annotated[
        int, Query(ge=100, le=100_000, description="RANOVA permutations of the comparisons.")
    ] = PAGE_PERMUTATIONS,
) -> Response:
    """Tables 3, 4 (with the end-state counts) and 5 with ours ± CI beside the paper's (cells
    where the two intervals do not touch are flagged), the paper's RANOVA comparisons with our
    verdicts, and its qualitative claims judged — what `alec report` writes. Cached while the
    experiments do not change (a completed experiment never does)."""
    recs = await anyio.to_thread.run_sync(_chosen, store, ids)
    key = ("paper", tuple(r.id for r in recs), permutations)
    revisions = tuple(revision(r) for r in recs)
    body = cache.get(key, revisions)
    if body is None:
        page = await anyio.to_thread.run_sync(
            lambda: paper.paper_page(store, recs, "ids" if ids else "default", permutations)
        )
        body = page.model_dump_json().encode()
        cache.put(key, revisions, body)
    return Response(body, media_type="application/json")


@router.get("/notes", response_model=NotesPublic, responses={**R401, **R404})
def get_notes(_read: ReadAccess) -> NotesPublic:
    """The hand-written reproduction notes: where and why our results differ from the paper."""
    if not paper.NOTES.is_file():
        raise HTTPException(
            status.HTTP_404_NOT_FOUND, "this installation has no reproduction notes"
        )
    return NotesPublic(
        path="docs/reproduction-notes.md", markdown=paper.NOTES.read_text(encoding="utf-8")
    )
