"""docs/calibration.md's tables are generated: every `<!-- study: NAME -->` block is exactly what
its committed results render (`alec calibration`), names an existing study file, and the results
are of that study file as it is now; the renderer on a tiny real sweep; `alec calibration`
rerunning, adopting and checking a log of its own."""

from __future__ import annotations

import gzip
import json
import re
from pathlib import Path
from typing import Any

from typer.testing import CliRunner

from cli.calibration import render_doc, results_file, study_file
from cli.main import app
from lab.results import read_json
from lab.study_table import blocks, render_table, replace_blocks

runner = CliRunner()
DOC = Path(__file__).parents[2] / "docs" / "calibration.md"
TINY: dict[str, Any] = {
    "name": "tiny",
    "preset": "scripted",
    "world": "gadanho2003",
    "trials": 2,
    "steps": 2000,
    "period": 1000,
    "seed": 4,
    "mode": "zip",
    "summary_periods": 1,
    "permutations": 200,
    "baselines": ["random"],
    "axes": [
        {"path": "world.energy.gain", "values": [0.05, 0.2]},
        {"path": "world.energy.release_window", "values": [40, 40]},
    ],
}


def test_calibration_doc_is_what_its_committed_results_render() -> None:
    text = DOC.read_text(encoding="utf-8")
    assert render_doc(DOC) == text, "a table was edited by hand: run `alec calibration`"


def test_every_block_names_a_study_file_and_every_study_file_has_a_block() -> None:
    found = blocks(DOC.read_text(encoding="utf-8"))
    names = [b.name for b in found]
    assert len(names) == len(set(names)), "a study has two blocks"
    for b in found:
        assert study_file(DOC, b.name).is_file(), b.name
        if "pending" not in b.options:
            assert results_file(DOC, b.name).is_file(), b.name
    files = {p.name.removesuffix(".study.json") for p in study_file(DOC, "x").parent.glob("*")}
    assert files - {"results", "x"} <= set(names)


def _sweep(study: Path, out: Path) -> dict[str, Any]:
    res = runner.invoke(app, ["sweep", "--study", str(study), "--jobs", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    doc: dict[str, Any] = json.loads(out.read_text(encoding="utf-8"))
    return doc


def test_render_table_of_a_tiny_sweep(tmp_path: Path) -> None:
    study = tmp_path / "tiny.study.json"
    study.write_text(json.dumps(TINY), encoding="utf-8")
    doc = _sweep(study, tmp_path / "tiny.json")
    text = render_table(doc, indicators=["energy", "reinforcement"], source="here")
    lines = text.splitlines()
    assert lines[1].startswith("_here: 2 trials × 2,000 steps (seed 4), ")
    assert "last 1 period(s) of 1,000 steps" in lines[1] and "against random" in lines[1]
    # the varied axis is a column, the constant one is not
    assert lines[3] == "| controller | gain | energy | reinforcement |"
    rows = [line.split(" | ") for line in lines[5:]]
    assert len(rows) == 3 and rows[2][0] == "| random (baseline)" and rows[2][1] == "—"
    assert [r[1] for r in rows[:2]] == ["0.05", "0.2"]
    for row, setting in zip(rows, doc["settings"], strict=True):
        for text_cell, name in zip(row[2:], ["energy", "reinforcement"], strict=True):
            cell = setting["indicators"][name]
            want = f"{cell['mean']:.3f} ± {cell['ci95']:.3f}".replace("-", "−")
            verdict = setting["verdicts"].get(name)
            want += f" ({verdict})" if verdict else ""
            assert text_cell.removesuffix(" |") == want
    assert render_table(doc).count(" | ") > text.count(" | ")  # all four indicators by default


def test_replace_blocks_keeps_markers_and_pending_blocks() -> None:
    text = (
        "intro\n<!-- study: a indicators=energy -->\nold a\n<!-- /study -->\n"
        "<!-- study: b pending -->\nhand table\n<!-- /study -->\nend\n"
    )
    seen: list[tuple[str, dict[str, str]]] = []

    def render(name: str, options: Any) -> str:
        seen.append((name, dict(options)))
        return f"new {name}"

    out = replace_blocks(text, render)
    assert out == text.replace("old a", "new a")
    assert seen == [("a", {"indicators": "energy"})]
    assert replace_blocks(out, render) == out
    assert [(b.name, b.body) for b in blocks(out)] == [("a", "new a\n"), ("b", "hand table\n")]


def test_alec_calibration_reruns_adopts_and_checks(tmp_path: Path) -> None:
    log = tmp_path / "log.md"
    (tmp_path / "log").mkdir()
    study = tmp_path / "log" / "tiny.study.json"
    study.write_text(json.dumps(TINY), encoding="utf-8")
    log.write_text(
        "# log\n\n<!-- study: tiny pending indicators=energy -->\nhand\n<!-- /study -->\n"
    )

    res = runner.invoke(app, ["calibration", "--doc", str(log), "--check"])
    assert res.exit_code == 0, res.output  # a pending block keeps its text
    study.unlink()
    res = runner.invoke(app, ["calibration", "--doc", str(log), "--check"])
    assert res.exit_code == 2 and "no study file" in res.stderr  # but must name a study file
    study.write_text(json.dumps(TINY), encoding="utf-8")
    pending = log.read_text(encoding="utf-8")
    log.write_text(pending.replace(" pending", ""), encoding="utf-8")
    res = runner.invoke(app, ["calibration", "--doc", str(log), "--check"])
    assert res.exit_code == 2 and "no results" in res.stderr  # not run yet
    log.write_text(pending, encoding="utf-8")
    res = runner.invoke(app, ["calibration", "tiny", "--doc", str(log)])
    assert res.exit_code == 0, res.output
    results = tmp_path / "log" / "results" / "tiny.json"
    doc = json.loads(results.read_text(encoding="utf-8"))
    assert all(s["results"].endswith(".json.gz") for s in doc["settings"])
    text = log.read_text(encoding="utf-8")
    assert "<!-- study: tiny indicators=energy -->" in text and "hand" not in text  # not pending
    assert render_table(doc, indicators=["energy"], source="").splitlines()[3] in text
    assert "(log/tiny.study.json)" in text and "(log/results/tiny.json)" in text
    assert runner.invoke(app, ["calibration", "--doc", str(log), "--check"]).exit_code == 0

    # a table edited by hand fails the check, and `alec calibration` puts it back
    edited = re.sub(r"\| 0\.\d{3} ", "| 0.999 ", text, count=1)
    assert edited != text
    log.write_text(edited, encoding="utf-8")
    assert runner.invoke(app, ["calibration", "--doc", str(log), "--check"]).exit_code == 1
    assert runner.invoke(app, ["calibration", "--doc", str(log)]).exit_code == 0
    assert log.read_text(encoding="utf-8") == text

    # adopting an `alec sweep --out` run of the same study stores the same results
    def stored() -> dict[str, Any]:  # every number but the speed (steps per second)
        out = {}
        for p in sorted(results.with_suffix("").iterdir()):
            out[p.name] = {**read_json(p), "trial_steps_per_s": None}
        return out

    before = stored()
    swept = tmp_path / "swept.json"
    _sweep(study, swept)
    res = runner.invoke(app, ["calibration", "tiny", "--from", str(swept), "--doc", str(log)])
    assert res.exit_code == 0, res.output
    assert stored() == before
    assert json.loads(results.read_text(encoding="utf-8")) == doc

    # a baseline names a preset: results run with another version of it are stale too
    baseline = results.with_suffix("") / doc["settings"][-1]["results"].split("/")[-1]
    data = read_json(baseline)
    data["spec"]["controller"]["triggers"]["interval"] += 1  # as if the preset had changed
    original = baseline.read_bytes()
    baseline.write_bytes(gzip.compress(json.dumps(data).encode()))
    res = runner.invoke(app, ["calibration", "--doc", str(log), "--check"])
    assert res.exit_code == 2 and "a default it relies on: random" in res.stderr
    baseline.write_bytes(original)
    assert runner.invoke(app, ["calibration", "--doc", str(log), "--check"]).exit_code == 0

    # results of another version of the study file fail, naming the study
    study.write_text(json.dumps({**TINY, "seed": 5}), encoding="utf-8")
    res = runner.invoke(app, ["calibration", "--doc", str(log), "--check"])
    assert res.exit_code == 2 and "another version" in res.stderr
    res = runner.invoke(app, ["calibration", "tiny", "--from", str(swept), "--doc", str(log)])
    assert res.exit_code == 2 and "not a run of" in res.stderr


def test_a_field_added_since_keeps_results_fresh_a_changed_value_does_not() -> None:
    """Committed results stay valid when a field is added later with a default that keeps the
    old meaning (its key is simply missing from the stored study); a changed value is stale."""
    from cli.calibration import _load_study, _same_study

    doc = Path("docs/calibration.md")
    study, _ = _load_study(doc, "random-energy")
    stored = json.loads(results_file(doc, "random-energy").read_text(encoding="utf-8"))["study"]
    assert _same_study(stored, study)
    older = json.loads(json.dumps(stored))
    older["base"]["world"]["physics"].pop("side_push_mm", None)  # as before the field existed
    assert _same_study(older, study)
    older["base"]["world"]["physics"]["skin_mm"] += 0.5
    assert not _same_study(older, study)
