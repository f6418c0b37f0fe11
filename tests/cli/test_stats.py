"""Tests of the `alec compare` and `alec report` commands (cli.stats)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from cli import stats as cli_stats
from lab.report import load_results
from lab.stats import PAPER_PERMUTATIONS, ranova, summary

PERIOD = 50_000


def results_doc(
    controller: str,
    *,
    trials: int = 10,
    periods: int = 8,
    shift: float = 0.0,
    reinforcement: bool = True,
    seed: int = 0,
) -> dict[str, Any]:
    """A document in the `alec run --out` format; `shift` moves energy and reinforcement (keep
    energy within 0–1: report and compare refuse indicators outside their ranges)."""
    rng = np.random.default_rng(seed)
    records = []
    for i in range(trials):
        rows = []
        for j in range(periods):
            row: dict[str, Any] = {
                "period": j,
                "energy": float(0.4 + shift * (1 + j / periods) + 0.05 * rng.standard_normal()),
                "distance": float(1.6 + 0.1 * rng.standard_normal()),
                "distance_mm": 320.0,
                "collisions": float(abs(1.0 + 0.3 * rng.standard_normal())),
            }
            if reinforcement:
                row["reinforcement"] = float(shift + 0.1 * rng.standard_normal())
            rows.append(row)
        records.append({"index": i, "seed": i, "periods": rows})
    return {
        "controller": controller,
        "seed": seed,
        "steps": periods * PERIOD,
        "period": PERIOD,
        "summary_periods": 2,
        "spec": {},
        "trials": records,
        "summary": {},
    }


def write(path: Path, doc: dict[str, Any]) -> Path:
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


@pytest.fixture
def app() -> typer.Typer:
    app = typer.Typer()
    cli_stats.register(app)
    return app


@pytest.fixture
def pair(tmp_path: Path) -> tuple[Path, Path]:
    return (
        write(tmp_path / "ebii.json", results_doc("ebii", seed=1)),
        write(tmp_path / "alec.json", results_doc("alec-ii", shift=0.2, seed=2)),
    )


def invoke(app: typer.Typer, *args: str | Path) -> Any:
    return CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "120"})


def test_compare_json_has_the_documented_shape(app: typer.Typer, pair: tuple[Path, Path]) -> None:
    a, b = pair
    result = invoke(app, "compare", a, b, "--permutations", "2000", "--seed", "5", "--json")
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert list(doc) == ["indicators"]
    assert list(doc["indicators"]) == ["reinforcement", "energy", "distance", "collisions"]
    run_a, run_b = load_results(a), load_results(b)
    for name, row in doc["indicators"].items():
        assert set(row) == {"ranova", "anova", "verdict", "a", "b"}
        assert set(row["ranova"]) == {
            "p_controller",
            "p_interaction",
            "f_controller",
            "f_interaction",
        }
        assert set(row["anova"]) == {"p_controller", "p_interaction"}
        assert row["verdict"] in {"different", "same", "inconclusive"}
        expected = ranova(run_a.curves[name], run_b.curves[name], permutations=2000, seed=5)
        assert row["ranova"]["p_controller"] == expected.p_controller
        assert row["ranova"]["f_interaction"] == pytest.approx(expected.f_interaction)
        assert row["anova"]["p_controller"] == pytest.approx(expected.p_controller_anova)
        assert row["verdict"] == expected.verdict
        assert row["a"] == summary(run_a.curves[name], 2)
        assert row["b"] == summary(run_b.curves[name], 2)
    # The planted shift in energy is found; distance and collisions come from one process.
    assert doc["indicators"]["energy"]["verdict"] == "different"
    assert doc["indicators"]["distance"]["verdict"] != "different"


def test_compare_one_indicator_and_missing_reinforcement(
    app: typer.Typer, pair: tuple[Path, Path], tmp_path: Path
) -> None:
    a, _ = pair
    eb = write(tmp_path / "eb.json", results_doc("eb", reinforcement=False, seed=3))
    result = invoke(app, "compare", a, eb, "--permutations", "200", "--json")
    assert result.exit_code == 0, result.output
    assert list(json.loads(result.stdout)["indicators"]) == ["energy", "distance", "collisions"]
    result = invoke(
        app, "compare", a, eb, "--permutations", "200", "--indicator", "energy", "--json"
    )
    assert list(json.loads(result.stdout)["indicators"]) == ["energy"]


def test_compare_prints_a_readable_table(app: typer.Typer, pair: tuple[Path, Path]) -> None:
    a, b = pair
    result = invoke(app, "compare", a, b, "--permutations", "500")
    assert result.exit_code == 0, result.output
    for text in ("energy", "collisions", "interaction", "p RANOVA", "p F-dist", "ebii", "alec-ii"):
        assert text in result.stdout
    assert "different" in result.stdout


def _one_line_error(result: Any, *fragments: str) -> None:
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for fragment in fragments:
        assert fragment in lines[0]
    assert result.stdout == ""


def test_compare_bad_inputs_exit_2_with_one_line(
    app: typer.Typer, pair: tuple[Path, Path], tmp_path: Path
) -> None:
    a, b = pair
    missing = tmp_path / "missing.json"
    _one_line_error(invoke(app, "compare", a, missing), str(missing), "cannot read")

    malformed = tmp_path / "malformed.json"
    malformed.write_text("{not json", encoding="utf-8")
    _one_line_error(invoke(app, "compare", malformed, b), str(malformed), "not valid JSON")

    no_key = tmp_path / "nokey.json"
    doc = results_doc("ebii")
    del doc["trials"][0]["periods"][3]["collisions"]
    write(no_key, doc)
    _one_line_error(
        invoke(app, "compare", a, no_key), str(no_key), "trials[0].periods[3].collisions: Field"
    )

    short = write(tmp_path / "short.json", results_doc("eb", periods=5))
    _one_line_error(invoke(app, "compare", a, short), str(short), "period counts differ (8 vs 5)")

    _one_line_error(
        invoke(app, "compare", a, b, "--indicator", "speed"), "--indicator", "unknown", "'speed'"
    )
    eb = write(tmp_path / "eb.json", results_doc("eb", reinforcement=False))
    _one_line_error(
        invoke(app, "compare", a, eb, "--indicator", "reinforcement"), str(eb), "reinforcement"
    )
    _one_line_error(invoke(app, "compare", a, b, "--permutations", "0"), "--permutations")

    lonely = write(tmp_path / "lonely.json", results_doc("eb", trials=1))
    _one_line_error(invoke(app, "compare", a, lonely), str(lonely), "at least 2 trials")


def test_report_command_writes_the_report(
    app: typer.Typer, pair: tuple[Path, Path], tmp_path: Path
) -> None:
    a, b = pair
    out = tmp_path / "report"
    result = invoke(app, "report", a, b, "--out", out)
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == str(out / "report.md")
    assert "| EBII |" in (out / "report.md").read_text(encoding="utf-8")
    assert (out / "figures" / "figure-8.png").is_file()


def test_report_command_bad_file(app: typer.Typer, pair: tuple[Path, Path], tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("[]", encoding="utf-8")
    _one_line_error(
        invoke(app, "report", pair[0], bad, "--out", tmp_path / "r"), str(bad), "JSON object"
    )


def test_cli_default_k_is_the_papers() -> None:
    assert cli_stats.PAPER_K == PAPER_PERMUTATIONS
