"""GET /api/paper over a small subset of the committed reproduction, imported through the API:
the same numbers as `alec report` (lab/report.py) from the same files, the gaps flagged, the
end states, the claims, the default choice of experiments and the cache."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from backend.paper import PAPER_WORLDS, paper_presets
from lab.paper import TABLE_3
from lab.report import differs, load_results, our_cell
from lab.reproduce import REPRODUCTION_WORLD, paper_controllers
from lab.results import read_json
from tests.backend.helpers import Api

RESULTS = Path(__file__).resolve().parents[2] / "results" / "gadanho2003-20x3000000"
SUBSET = ("ebii", "eb", "random", "ebii-switch-no-prediction")


CURRENT = RESULTS.with_name(f"{REPRODUCTION_WORLD}-100x3000000")
"""The reproduction in the current world (`make reproduce`)."""


def _import(api: Api, controller: str, results: Path = RESULTS) -> dict[str, Any]:
    doc = read_json(results / f"{controller}.json.gz")
    r = api.client.post("/api/experiments/import", json=doc, headers=api.submit)
    assert r.status_code == 201, r.text
    out: dict[str, Any] = r.json()
    return out


@pytest.fixture
def imported(paused_api: Api) -> dict[str, dict[str, Any]]:
    if not RESULTS.is_dir():
        pytest.skip("no committed reproduction")
    return {c: _import(paused_api, c) for c in SUBSET}


def test_paper_page_is_alec_reports_content(paused_api: Api, imported: dict[str, Any]) -> None:
    t0 = time.perf_counter()
    r = paused_api.client.get("/api/paper", params={"permutations": 1000})
    cold = time.perf_counter() - t0
    assert r.status_code == 200, r.text
    page = r.json()
    # Nothing is imported in the current reproduction world, so the default shows the first one.
    assert REPRODUCTION_WORLD == "gadanho2003v3" == PAPER_WORLDS[0]
    assert paper_presets() == (*paper_controllers(), "alec-i-two-criteria")
    assert page["world"] == "gadanho2003" and page["chosen"] == "default"
    assert [e["preset"] for e in page["experiments"]] == list(SUBSET)
    assert [t["number"] for t in page["tables"]] == [3, 4, 5]

    table3 = page["tables"][0]
    assert [row["label"] for row in table3["rows"]] == ["EBII", "EB", "Random"]
    for row, paper_row in zip(table3["rows"], TABLE_3.rows, strict=True):
        run = load_results(RESULTS / f"{paper_row.preset}.json.gz")
        assert row["experiment_id"] == imported[paper_row.preset]["id"]
        for ind in TABLE_3.indicators:
            cell, want = row["cells"][ind], our_cell(run, ind)
            assert want is not None
            assert cell["ours"]["mean"] == pytest.approx(want.mean, rel=1e-12)
            assert cell["ours"]["ci95"] == pytest.approx(want.ci95, rel=1e-12)
            assert cell["differs"] == differs(want, paper_row.cells[ind])
    ebii_energy = table3["rows"][0]["cells"]["energy"]
    assert ebii_energy["differs"] and ebii_energy["paper"]["mean"] == 0.61
    assert any(
        g["text"].startswith("energy: ours 0.1") and g["paper"] == 0.61 for g in page["gaps"]
    )

    ends = {e["label"]: e for e in page["end_states"]}["ebii-switch-no-prediction"]
    doc_ends = read_json(RESULTS / "ebii-switch-no-prediction.json.gz")["end_states"]
    assert {k: ends[k] for k in ("moving", "bumping", "stationary")} == doc_ends
    assert ends["paper"].startswith("8 bumping")

    pairs = [(c["a"], c["b"]) for c in page["comparisons"]]
    assert pairs == [("ebii", "eb")]  # the only one of the paper's pairs in the subset
    assert {t["indicator"] for t in page["comparisons"][0]["tests"]} == {
        "energy",
        "distance",
        "collisions",
    }
    assert len(page["claims"]) == 9 and page["claims"][0]["verdict"] != "not run"
    assert page["claims"][4]["verdict"] == "not run"  # ALEC I was not imported

    t0 = time.perf_counter()
    again = paused_api.client.get("/api/paper", params={"permutations": 1000})
    warm = time.perf_counter() - t0
    assert again.content == r.content and warm < 0.5 and warm < cold


def test_paper_page_of_chosen_experiments_and_the_notes(
    paused_api: Api, imported: dict[str, Any]
) -> None:
    ebii = imported["ebii"]["id"]
    page = paused_api.client.get("/api/paper", params={"ids": str(ebii)}).json()
    assert page["chosen"] == "ids" and [e["id"] for e in page["experiments"]] == [ebii]
    assert {g["experiment_id"] for g in page["gaps"]} == {ebii}
    assert paused_api.client.get("/api/paper", params={"ids": "999"}).status_code == 404
    assert paused_api.client.get("/api/paper", params={"ids": "1,x"}).status_code == 422
    notes = paused_api.client.get("/api/paper/notes").json()
    assert notes["path"] == "docs/reproduction-notes.md" and "Where we differ" in notes["markdown"]


def test_a_reproduction_in_the_current_world_is_the_default(
    paused_api: Api, imported: dict[str, Any]
) -> None:
    """With both committed reproductions imported (as `make run` does), the page shows the one
    in the current world: more of its paper controllers (here as many) are there."""
    current = {c: _import(paused_api, c, CURRENT)["id"] for c in SUBSET}
    page = paused_api.client.get("/api/paper", params={"permutations": 1000}).json()
    assert page["world"] == REPRODUCTION_WORLD and page["chosen"] == "default"
    assert [e["id"] for e in page["experiments"]] == [current[c] for c in SUBSET]
    ebii = page["tables"][0]["rows"][0]
    want = our_cell(load_results(CURRENT / "ebii.json.gz"), "energy")
    assert want is not None and ebii["experiment_id"] == current["ebii"]
    assert ebii["cells"]["energy"]["ours"]["mean"] == pytest.approx(want.mean, rel=1e-12)
