"""The calibration as studies (docs/calibration.md): every committed `docs/calibration/*.study.json`
validates as `POST /api/studies` validates it, and runs end to end at a tiny size (`alec sweep
--study FILE --smoke`) into a study document that `alec report` reads; `alec probe`, the per-step
probe a study cannot express, runs too."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from backend.routes.studies import StudyCreate, build_study
from cli.main import app
from cli.sweep import smoke_body

runner = CliRunner()
TINY_PROBE = ["--trials", "2", "--steps", "1200"]
STUDIES = sorted((Path(__file__).parents[2] / "docs" / "calibration").glob("*.study.json"))


def test_there_are_calibration_studies() -> None:
    assert len(STUDIES) >= 8


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: p.name.removesuffix(".study.json"))
def test_calibration_study_validates_and_runs_small(path: Path, tmp_path: Path) -> None:
    body = json.loads(path.read_text(encoding="utf-8"))
    study, members = build_study(StudyCreate.model_validate(body))  # full size: valid as is
    assert len(members) >= 1
    assert study.name == body["name"]
    small, tiny = build_study(StudyCreate.model_validate(smoke_body(body, 100)))
    assert small.base.trials == 2 and small.base.n_periods == 2 and len(tiny) == len(members)

    out = tmp_path / "study.json"
    res = runner.invoke(
        app, ["sweep", "--study", str(path), "--smoke", "--jobs", "1", "--out", str(out), "--json"]
    )
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert [r["label"] for r in rows] == [m.label for m in tiny]
    assert all(r["indicators"]["energy"]["n"] == 2 for r in rows)
    report = runner.invoke(app, ["report", str(out), "--out", str(tmp_path / "report")])
    assert report.exit_code == 0, report.output


def test_smoke_keeps_protocol_axes_distinct() -> None:
    body = {"axes": [{"path": "steps", "values": [2_000_000, 1_500_000, 2_000_000]}]}
    small = smoke_body(body, 100)
    assert small["axes"][0]["values"] == [3000, 2000, 3000]
    assert (small["trials"], small["steps"], small["period"]) == (2, 2000, 1000)


def test_bad_study_file_exits_2_naming_the_field(tmp_path: Path) -> None:
    bad = tmp_path / "bad.study.json"
    bad.write_text(json.dumps({"preset": "ebii", "axes": [{"path": "world.nope", "values": [1]}]}))
    res = runner.invoke(app, ["sweep", "--study", str(bad)])
    assert res.exit_code == 2 and "world.nope" in res.stderr and "nope" in res.stderr
    res = runner.invoke(app, ["sweep", "--study", str(bad), "--preset", "ebii"])
    assert res.exit_code == 2 and "--study" in res.stderr


def test_probe_runs_and_reports_each_trial() -> None:
    res = runner.invoke(
        app,
        [
            "probe",
            "--controller",
            "no-learning",
            "--world",
            "gadanho2003",
            "--trials",
            "2",
            "--steps",
            "1200",
        ],
    )
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[0].startswith("no-learning: trial") and len(lines) == 14
    assert lines[2].startswith("  0 ") and lines[3].startswith("  1 ")
    assert "releases per 1,000 steps" in lines[6] and "releases begin" in lines[7]
    assert [line.split(":")[0] for line in lines[-4:]] == [
        f"energy {c}" for c in ("optimal", "acceptable", "deficient", "dangerous")
    ]
    bad = runner.invoke(app, ["probe", "--controller", "ebii", "--steps", "1200", "--last", "0"])
    assert bad.exit_code == 2 and "last" in bad.stderr
