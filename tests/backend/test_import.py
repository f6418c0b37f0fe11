"""`POST /api/experiments/import` and `alec import`: a finished results document (`alec run
--out`, plain or gzip-compressed) becomes a completed experiment that every dashboard read
serves as it serves one run by the service; a bad document is a 422 naming the field and
stores nothing; the same document twice is one experiment. The CLI is driven against a real
uvicorn server on a free port."""

from __future__ import annotations

import copy
import gzip
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from backend.executors import LocalExecutor
from backend.services import Services
from lab.spec import ExperimentSpec
from tests.backend.helpers import Api, add_token, free_port, live_service

Doc = dict[str, Any]
TRIALS, STEPS, PERIOD, SEED = 3, 2000, 1000, 11


@pytest.fixture(scope="module")
def doc() -> Doc:
    """A real results document: `random` (no Q-nets, fast), 3 trials × 2 periods."""
    from agent.presets import get_preset
    from lab.results import ResultsDocument, run_experiment

    spec = ExperimentSpec(
        controller=get_preset("random"), trials=TRIALS, steps=STEPS, period=PERIOD, seed=SEED
    )
    logs, _, sps = run_experiment(spec)
    return ResultsDocument.from_run(spec, logs, sps, "random").dump()


def post(api: Api, body: Doc, **params: str) -> Any:
    """POST a document as JSON text (NaN allowed, as Python's json writes it)."""
    return api.client.post(
        "/api/experiments/import",
        content=json.dumps(body),
        params=params,
        headers={**api.submit, "Content-Type": "application/json"},
    )


def count(api: Api) -> int:
    return int(api.client.get("/api/experiments").json()["count"])


# --- the route ----------------------------------------------------------------------------------


def test_import_stores_a_completed_experiment_the_dashboard_reads(api: Api, doc: Doc) -> None:
    r = post(api, doc)
    assert r.status_code == 201, r.text
    exp = r.json()
    assert exp["status"] == "completed" and exp["progress"] == 1.0
    assert (exp["trials_done"], exp["trials_total"]) == (TRIALS, TRIALS)
    assert (exp["periods_done"], exp["periods_total"]) == (TRIALS * 2, TRIALS * 2)
    assert (exp["name"], exp["preset"], exp["code_version"]) == (
        "random (imported)",
        "random",
        "imported",
    )
    assert exp["spec"] == doc["spec"]
    listed = api.client.get("/api/experiments", params={"status": "completed"}).json()
    assert [e["id"] for e in listed["data"]] == [exp["id"]]
    base = f"/api/experiments/{exp['id']}"

    trials = api.client.get(f"{base}/trials").json()["data"]
    assert [(t["index"], t["seed"], t["status"], t["periods_done"]) for t in trials] == [
        (t["index"], str(t["seed"]), "completed", 2) for t in doc["trials"]
    ]
    for t in doc["trials"]:  # exactly what a worker stores: the document's values, same keys
        stored = api.client.get(f"{base}/trials/{t['index']}/periods").json()["data"]
        assert stored == [
            {"period": p["period"], "values": {k: v for k, v in p.items() if k != "period"}}
            for p in t["periods"]
        ]

    curves = api.client.get(f"{base}/curves", params={"trials": "true"}).json()
    assert curves["periods"] == [0, 1] and curves["period_steps"] == PERIOD
    for name, curve in curves["indicators"].items():
        per_trial = np.array([[p[name] for p in t["periods"]] for t in doc["trials"]])
        assert curve["mean"] == pytest.approx(per_trial.mean(axis=0).tolist(), rel=1e-12), name
        assert curve["n"] == [TRIALS, TRIALS]

    summary = api.client.get(f"{base}/summary").json()
    assert summary["last_periods"] == doc["summary_periods"]
    for name, ours in doc["summary"].items():
        theirs = summary["indicators"][name]
        assert theirs["mean"] == pytest.approx(ours["mean"], rel=1e-12), name
        assert theirs["ci95"] == pytest.approx(ours["ci95"], rel=1e-12), name
        assert theirs["n"] == ours["n"] == TRIALS

    compared = api.client.post(
        "/api/compare", json={"experiments": [exp["id"], exp["id"]], "permutations": 50}
    )
    assert compared.status_code == 200, compared.text
    assert compared.json()["indicators"]["energy"]["n"] == [TRIALS, TRIALS]

    time.sleep(1.5)  # a few dispatcher turns: it never schedules an imported experiment
    assert api.client.get(base).json()["status"] == "completed"
    trials = api.client.get(f"{base}/trials").json()["data"]
    assert {(t["status"], t["attempts"], t["heartbeat"]) for t in trials} == {
        ("completed", 0, None)
    }


def test_the_same_document_twice_is_one_experiment(paused_api: Api, doc: Doc) -> None:
    first = post(paused_api, doc, name="Table 3: Random")
    assert first.status_code == 201, first.text
    assert first.json()["name"] == "Table 3: Random"
    again = post(paused_api, doc)
    assert again.status_code == 200, again.text
    assert again.json() == first.json()
    assert post(paused_api, doc, name="another label").json()["id"] == first.json()["id"]
    assert count(paused_api) == 1
    relabelled = {**doc, "controller": "my-random", "code_version": "0.1.0+abc1234"}
    other = post(paused_api, relabelled)
    assert other.status_code == 201, other.text
    assert (other.json()["name"], other.json()["preset"], other.json()["code_version"]) == (
        "my-random (imported)",
        None,
        "0.1.0+abc1234",
    )
    assert count(paused_api) == 2


def _corrupt(doc: Doc, how: Callable[[Doc], object]) -> Doc:
    bad = copy.deepcopy(doc)
    how(bad)
    return bad


CORRUPTIONS: list[tuple[str, Callable[[Doc], object], list[str | int], str]] = [
    (
        "bad-seed",
        lambda d: d["trials"][1].update(seed=d["trials"][1]["seed"] + 1),
        ["trials", 1, "seed"],
        "is not trial 1's seed",
    ),
    (
        "missing-period",
        lambda d: d["trials"][2]["periods"].pop(),
        ["trials", 2, "periods"],
        "expected 2 periods",
    ),
    (
        "nan",
        lambda d: d["trials"][0]["periods"][1].update(energy=float("nan")),
        ["trials", 0, "periods", 1, "energy"],
        "not a finite number",
    ),
    (
        "infinity",
        lambda d: d["trials"][0]["periods"][0].update(collisions=float("inf")),
        ["trials", 0, "periods", 0, "collisions"],
        "not a finite number",
    ),
    (
        "text-value",
        lambda d: d["trials"][0]["periods"][0].update(distance="far"),
        ["trials", 0, "periods", 0, "distance"],
        "expected a number, got str",
    ),
    (
        "missing-value",
        lambda d: d["trials"][1]["periods"][0].pop("distance_mm"),
        ["trials", 1, "periods", 0, "distance_mm"],
        "Field required",
    ),
    (
        "partial-reinforcement",
        lambda d: d["trials"][2]["periods"][1].pop("reinforcement"),
        ["trials", 2, "periods", 1, "reinforcement"],
        "Field required",
    ),
    ("wrong-trial-count", lambda d: d["trials"].pop(), ["trials"], "expected 3 trials"),
    (
        "repeated-index",
        lambda d: d["trials"][2].update(index=0),
        ["trials", 2, "index"],
        "0 repeats trials[0].index",
    ),
    (
        "index-out-of-range",
        lambda d: d["trials"][2].update(index=3),
        ["trials", 2, "index"],
        "not a trial index 0…2",
    ),
    (
        "period-numbering",
        lambda d: d["trials"][0]["periods"][1].update(period=2),
        ["trials", 0, "periods", 1, "period"],
        "expected period 1 here",
    ),
    (
        "header-mismatch",
        lambda d: d.update(steps=4000),
        ["steps"],
        "does not match spec.steps = 2000",
    ),
    ("bad-spec", lambda d: d["spec"].update(period=300), ["spec", "period"], "must divide steps"),
    (
        "bad-controller-spec",
        lambda d: d["spec"]["controller"].update(selector="greedy"),
        ["spec", "controller", "selector"],
        "",
    ),
    ("no-spec", lambda d: d.pop("spec"), ["spec"], "Field required"),
    ("no-controller", lambda d: d.pop("controller"), ["controller"], "Field required"),
    ("trials-not-a-list", lambda d: d.update(trials={}), ["trials"], "expected a list"),
]


@pytest.mark.parametrize(
    ("how", "loc", "words"), [c[1:] for c in CORRUPTIONS], ids=[c[0] for c in CORRUPTIONS]
)
def test_a_bad_document_is_422_naming_the_field_and_stores_nothing(
    paused_api: Api, doc: Doc, how: Callable[[Doc], object], loc: list[str | int], words: str
) -> None:
    r = post(paused_api, _corrupt(doc, how))
    assert r.status_code == 422, r.text
    problem = r.json()
    assert any(d["loc"] == ["body", *loc] and words in d["msg"] for d in problem["detail"]), problem
    path = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc).lstrip(".")
    assert f"{path}: " in problem["message"]
    assert count(paused_api) == 0
    store = paused_api.services.store
    with store.engine.connect() as conn:  # not a trial or period row either
        for table in ("trials", "period_results"):
            assert conn.exec_driver_sql(f"select count(*) from {table}").scalar() == 0


def test_many_problems_are_reported_together_up_to_a_limit(paused_api: Api, doc: Doc) -> None:
    bad = copy.deepcopy(doc)
    for t in bad["trials"]:
        for p in t["periods"]:
            p.update(energy=None, collisions=None, distance=None, distance_mm="far")
    r = post(paused_api, bad)
    assert r.status_code == 422
    assert len(r.json()["detail"]) == 20  # lab.results.MAX_PROBLEMS
    assert r.json()["message"].startswith("trials[0].periods[0].energy: expected a number")


def test_import_needs_a_submit_token(paused_api: Api, doc: Doc) -> None:
    r = paused_api.client.post("/api/experiments/import", json=doc)
    assert r.status_code == 401
    assert count(paused_api) == 0


def test_the_documented_example_imports(paused_api: Api) -> None:
    schema = paused_api.client.get("/openapi.json").json()
    body = schema["paths"]["/api/experiments/import"]["post"]["requestBody"]
    example = body["content"]["application/json"]["schema"]["examples"][0]
    r = post(paused_api, example)
    assert r.status_code == 201, r.text
    assert r.json()["preset"] == "ebii"


# --- alec import against a live server ----------------------------------------------------------


@dataclass(frozen=True)
class Live:
    url: str
    token: str
    services: Services


@pytest.fixture
def live(tmp_path: Path, executor: LocalExecutor) -> Iterator[Live]:
    """The real app under uvicorn on a free port (dispatcher paused: nothing to run)."""
    with live_service(tmp_path, executor) as (services, port):
        yield Live(f"http://127.0.0.1:{port}", add_token(services.store, "submit"), services)


def alec(*args: str | Path, env: dict[str, str] | None = None) -> Any:
    from cli.main import app

    return CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "200", **(env or {})})


def one_line_error(result: Any, *fragments: str) -> str:
    assert result.exit_code == 2, (result.exit_code, result.output)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def write(path: Path, doc: Doc) -> Path:
    data = json.dumps(doc).encode()
    path.write_bytes(gzip.compress(data) if path.suffix == ".gz" else data)
    return path


def test_alec_import_loads_plain_and_gzip_files(live: Live, doc: Doc, tmp_path: Path) -> None:
    plain = write(tmp_path / "random.json", doc)
    packed = write(tmp_path / "mine.json.gz", {**doc, "controller": "my-random"})
    result = alec("import", plain, packed, "--server", live.url, "--token", live.token)
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines() == [
        f"imported {plain} as experiment 1 (3 trials)",
        f"imported {packed} as experiment 2 (3 trials)",
    ]
    # the same document compressed is the same document; the token may come from ALEC_TOKEN
    again = write(tmp_path / "random.json.gz", doc)
    result = alec("import", again, "--server", f"{live.url}/", env={"ALEC_TOKEN": live.token})
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == f"already imported {again} as experiment 1"
    rows, total = live.services.store.list_experiments(limit=10, offset=0)
    assert total == 2
    assert {(r.name, r.preset, r.status) for r in rows} == {
        ("random (imported)", "random", "completed"),
        ("my-random (imported)", None, "completed"),
    }
    labelled = write(tmp_path / "third.json", {**doc, "controller": "third"})
    result = alec("import", labelled, "--name", "paper run", "--server", live.url)
    one_line_error(result, str(labelled), "refused it (401", "--token or ALEC_TOKEN")
    result = alec(
        "import", labelled, "--name", "paper run", "--server", live.url, "--token", live.token
    )
    assert result.exit_code == 0, result.output
    assert live.services.store.get_experiment(3).name == "paper run"  # type: ignore[union-attr]


def test_alec_import_bad_input_exits_2_with_one_line(live: Live, doc: Doc, tmp_path: Path) -> None:
    server = ["--server", live.url, "--token", live.token]
    missing = tmp_path / "missing.json.gz"
    one_line_error(alec("import", missing, *server), str(missing), "cannot read")
    malformed = tmp_path / "malformed.json"
    malformed.write_text("{not json")
    one_line_error(alec("import", malformed, *server), str(malformed), "not valid JSON")
    squashed = tmp_path / "squashed.json.gz"
    squashed.write_bytes(gzip.compress(json.dumps(doc).encode())[:100])
    one_line_error(alec("import", squashed, *server), str(squashed), "corrupt gzip")
    bad = copy.deepcopy(doc)
    bad["trials"][1]["periods"][0]["energy"] = float("nan")
    rejected = write(tmp_path / "rejected.json.gz", bad)
    one_line_error(
        alec("import", rejected, *server),
        str(rejected),  # checked here, as the server would check it
        "trials[1].periods[0].energy: not a finite number",
    )
    assert live.services.store.list_experiments(limit=1, offset=0)[1] == 0

    good = write(tmp_path / "good.json", doc)
    nobody = f"http://127.0.0.1:{free_port()}"
    one_line_error(
        alec("import", good, "--server", nobody, "--token", live.token),
        f"cannot reach the ALEC Lab server at {nobody}",
    )
    one_line_error(
        alec("import", good, "--server", "nonsense", "--token", live.token),
        "cannot reach the ALEC Lab server at nonsense",
    )


def test_the_alec_command_imports_a_gzip_file(live: Live, doc: Doc, tmp_path: Path) -> None:
    """The installed entry point in its own process, token from the environment."""
    packed = write(tmp_path / "random.json.gz", doc)
    run = subprocess.run(
        [sys.executable, "-m", "cli.main", "import", str(packed)],
        env={**os.environ, "ALEC_API_URL": live.url, "ALEC_TOKEN": live.token},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"imported {packed} as experiment 1 (3 trials)"


# --- alec serve --import ---------------------------------------------------------------------


def test_serve_imports_results_at_start_once(paused_api: Api, doc: Doc, tmp_path: Path) -> None:
    """`alec serve --import DIR` (as `make run` loads the committed reproduction) stores each
    file once; a second start finds them imported; a bad file names itself (`alec serve`
    prints it and exits 2)."""
    from backend.server import StartupImportError, import_results

    said: list[str] = []

    results = tmp_path / "gadanho2003-3x2000"
    results.mkdir()
    path = results / "random.json.gz"
    path.write_bytes(gzip.compress(json.dumps(doc).encode()))
    before = count(paused_api)
    import_results(paused_api.services, [path], said.append)
    import_results(paused_api.services, [path], said.append)
    assert said == [f"imported {path} as experiment {before + 1}"]
    assert count(paused_api) == before + 1
    listed = paused_api.client.get("/api/experiments").json()["data"][0]
    assert listed["name"] == "random (gadanho2003-3x2000)"
    assert listed["status"] == "completed"

    bad = results / "bad.json.gz"
    bad.write_bytes(gzip.compress(json.dumps({**doc, "trials": doc["trials"][:1]}).encode()))
    with pytest.raises(StartupImportError, match=r"^--import .*bad\.json\.gz: trials: expected"):
        import_results(paused_api.services, [bad], said.append)
    assert count(paused_api) == before + 1
