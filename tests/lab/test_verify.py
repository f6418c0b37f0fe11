"""`alec verify FILE` and `lab.verify`: a results file re-simulated period by period.

The file is made here by `alec run --out` (alec-ii, 2 trials × 3,000 steps): exit 0 when it
re-simulates bit for bit, 1 with the first differing trial/period/indicator after one value is
altered, 2 with one line when the file is unusable.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from cli.main import app
from lab.results import ResultsDocument
from lab.verify import Mismatch, VerifyError, compare_period, verification_plan

runner = CliRunner()
SMALL = ["--controller", "alec-ii", "--trials", "2", "--steps", "3000", "--period", "1000"]


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("verify") / "small.json"
    res = runner.invoke(app, ["run", *SMALL, "--seed", "3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    doc: dict[str, Any] = json.loads(out.read_text())
    return doc


def _write(path: Path, doc: dict[str, Any]) -> Path:
    if path.suffix == ".gz":
        with gzip.open(path, "wt", encoding="utf-8") as f:
            json.dump(doc, f)
    else:
        path.write_text(json.dumps(doc))
    return path


def test_a_faithful_file_is_verified(results: dict[str, Any], tmp_path: Path) -> None:
    path = _write(tmp_path / "small.json.gz", results)
    res = runner.invoke(app, ["verify", str(path)])
    assert res.exit_code == 0, res.output
    assert res.stdout.strip() == f"verified: all 2 trials of {path} re-simulate bit for bit"


def test_one_altered_value_is_a_mismatch_at_that_period(
    results: dict[str, Any], tmp_path: Path
) -> None:
    doc = json.loads(json.dumps(results))
    doc["trials"][1]["periods"][2]["collisions"] += 0.5
    res = runner.invoke(app, ["verify", str(_write(tmp_path / "altered.json", doc))])
    assert res.exit_code == 1, res.output
    assert res.stdout.startswith("mismatch: 1 of 2 trials differ; first: trial 1, period 2, ")
    assert "collisions: the file has" in res.stdout


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["trials"][0].update(seed=1), "trials[0].seed: 1 is not trial 0's seed"),
        (lambda d: d["trials"][1]["periods"].pop(), "trials[1].periods: expected 3 periods"),
        (lambda d: d.pop("spec"), "spec: Field required"),
        (lambda d: d.update(trials=[]), "trials: is empty"),
    ],
)
def test_an_unusable_file_exits_2_with_one_line(
    results: dict[str, Any], tmp_path: Path, change: Any, message: str
) -> None:
    doc = json.loads(json.dumps(results))
    change(doc)
    path = _write(tmp_path / "bad.json", doc)
    res = runner.invoke(app, ["verify", str(path)])
    assert res.exit_code == 2, res.output
    [line] = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert line.startswith(f"error: {path}: {message}"), line


def test_a_file_that_is_not_results_exits_2(tmp_path: Path) -> None:
    for path, text in ((tmp_path / "x.json", "{not json"), (tmp_path / "y.json.gz", "plain")):
        path.write_text(text)
        res = runner.invoke(app, ["verify", str(path)])
        assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    res = runner.invoke(app, ["verify", str(tmp_path / "missing.json")])
    assert res.exit_code == 2 and "cannot read" in res.stderr


def test_compare_period_names_the_first_differing_indicator() -> None:
    got = {"reinforcement": 0.1, "energy": 0.5, "distance": 1.0, "collisions": 2.0}
    assert compare_period(0, 4, dict(got), got) is None
    assert compare_period(0, 4, {"energy": 0.5}, got) is None  # only what the file has
    assert compare_period(3, 4, got | {"distance": 1.5, "collisions": 0.0}, got) == Mismatch(
        3, 4, "distance", 1.5, 1.0
    )
    assert compare_period(3, 9, None, got) == Mismatch(3, 9, "period", None, None)
    doc = ResultsDocument.model_validate({"controller": "random", "spec": _spec(), "trials": []})
    with pytest.raises(VerifyError, match="trials: missing"):
        verification_plan(doc)


def _spec() -> dict[str, Any]:
    from agent.presets import get_preset
    from lab.spec import ExperimentSpec

    return ExperimentSpec(
        controller=get_preset("random"), trials=1, steps=100, period=100
    ).model_dump(mode="json")
