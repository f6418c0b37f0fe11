"""`alec reproduce`: chunked, parallel, resumable — and the same numbers however it is cut."""

from __future__ import annotations

import gzip
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from cli.main import app
from lab.reproduce import REPRODUCTION_WORLD, Plan, ReproductionError, paper_controllers, reproduce
from lab.results import ResultsDocument, read_json, run_experiment

CONTROLLERS = ("random", "alec-ii")


def plan(out: Path, **kw: Any) -> Plan:
    fields: dict[str, Any] = {"trials": 4, "steps": 2000, "period": 500, "seed": 9, "chunk": 2}
    fields.update(kw)
    return Plan(out, CONTROLLERS, **fields)


def trials_of(doc: dict[str, Any]) -> list[dict[str, Any]]:
    return doc["trials"]


def test_paper_controllers_cover_tables_3_to_5_once() -> None:
    names = paper_controllers()
    assert len(names) == len(set(names)) == 20
    assert names[:3] == ["ebii", "eb", "random"]
    assert {"alec-i", "alec-ii", "alec-iii", "lec", "ebii-no-activity"} <= set(names)


def test_chunked_parallel_run_equals_one_batch(tmp_path: Path) -> None:
    p = plan(tmp_path)
    lines: list[str] = []
    paths = reproduce(p, jobs=2, echo=lines.append)
    assert lines[0] == "4 chunk(s) to run of 2 controller(s)"
    assert [x.name for x in paths] == ["random.json.gz", "alec-ii.json.gz"]
    for name, path in zip(CONTROLLERS, paths, strict=True):
        exp = p.experiment(name)
        logs, _, sps = run_experiment(exp)  # all four trials in one batch, in this process
        whole = ResultsDocument.from_run(exp, logs, sps, name).dump()
        merged = read_json(path)
        assert merged["spec"]["world"]["name"] == REPRODUCTION_WORLD == "gadanho2003v3"
        assert trials_of(merged) == trials_of(whole)
        assert merged["summary"] == whole["summary"]
        assert merged["end_states"] == whole["end_states"]


def rerun(p: Plan) -> list[str]:
    """What a second `reproduce` of `p` says it does."""
    lines: list[str] = []
    reproduce(p, jobs=1, echo=lines.append)
    return lines


def assert_same_numbers(before: dict[str, Any], path: Path) -> None:
    """The results file at `path` says what `before` said (all but the throughput)."""
    after = read_json(path)
    assert after.pop("trial_steps_per_s") > 0 and before.pop("trial_steps_per_s") > 0
    assert after == before


def test_resume_runs_only_what_is_missing(tmp_path: Path) -> None:
    p = plan(tmp_path)
    reproduce(p, jobs=1, echo=lambda _: None)
    before = read_json(p.final_path("alec-ii"))
    p.final_path("alec-ii").unlink()
    p.part_path("alec-ii", 2, 4).unlink()
    lines = rerun(p)
    assert lines[0] == "1 chunk(s) to run of 2 controller(s)"
    assert lines[1].startswith("alec-ii: trials 2-3 done")
    assert_same_numbers(before, p.final_path("alec-ii"))

    p.final_path("random").unlink()  # parts complete, merge lost: merged again, nothing run
    assert rerun(p) == ["0 chunk(s) to run of 2 controller(s)"]
    assert p.final_path("random").exists()


def test_another_chunk_leaves_finished_results_and_reruns_the_rest_alike(tmp_path: Path) -> None:
    """`make reproduce` with another REPRO_CHUNK: finished controllers stay done; an unfinished
    one runs again in the new chunks (the old chunking's parts are not reused), same numbers."""
    p = plan(tmp_path)
    reproduce(p, jobs=1, echo=lambda _: None)
    before = read_json(p.final_path("alec-ii"))
    bigger = replace(p, chunk=4)
    assert rerun(bigger) == ["0 chunk(s) to run of 2 controller(s)"]
    p.final_path("alec-ii").unlink()
    lines = rerun(bigger)
    assert lines[0] == "1 chunk(s) to run of 2 controller(s)"
    assert lines[1].startswith("alec-ii: trials 0-3 done")
    assert_same_numbers(before, p.final_path("alec-ii"))


def test_results_of_another_spec_are_refused_not_mixed(tmp_path: Path) -> None:
    reproduce(plan(tmp_path), jobs=1, echo=lambda _: None)
    stored = plan(tmp_path).final_path("random").read_bytes()
    with pytest.raises(ReproductionError, match=r"random\.json\.gz: made with a different"):
        reproduce(plan(tmp_path, steps=3000), jobs=1, echo=lambda _: None)
    assert plan(tmp_path).final_path("random").read_bytes() == stored


def test_a_file_from_before_a_field_is_read_as_what_it_ran(tmp_path: Path) -> None:
    """A stored spec is compared as a spec: a key it lacks (written before the field existed)
    takes the field's default, the setting it ran with. So a missing neutral field is still the
    same experiment, and a file of plain-SGD nets (no `weight_decay`, the default 0) is not the
    presets' λ 0.003 experiment and is refused, never mixed."""
    p = plan(tmp_path)
    reproduce(p, jobs=1, echo=lambda _: None)
    path = p.final_path("alec-ii")
    doc = read_json(path)
    assert doc["spec"]["controller"]["cognitive"].pop("t_modify") is None
    path.write_bytes(gzip.compress(json.dumps(doc).encode()))
    assert rerun(p) == ["0 chunk(s) to run of 2 controller(s)"]
    assert doc["spec"]["controller"]["qnet"].pop("weight_decay") == 0.003
    path.write_bytes(gzip.compress(json.dumps(doc).encode()))
    with pytest.raises(ReproductionError, match=r"alec-ii\.json\.gz: made with a different"):
        rerun(p)


def test_a_truncated_file_is_reported(tmp_path: Path) -> None:
    p = plan(tmp_path)
    path = p.final_path("random")
    path.write_bytes(gzip.compress(b'{"spec": ')[:-4])
    with pytest.raises(ReproductionError, match="unreadable"):
        reproduce(p, jobs=1, echo=lambda _: None)


runner = CliRunner()


def test_cli_reproduce_writes_and_lists_the_files(tmp_path: Path) -> None:
    args = ["reproduce", "--out", str(tmp_path), "--only", "random", "--trials", "2"]
    res = runner.invoke(app, [*args, "--steps", "1000", "--period", "500", "--jobs", "1"])
    assert res.exit_code == 0, res.output
    assert res.stdout.strip() == str(tmp_path / "random.json.gz")
    doc = json.loads(gzip.decompress((tmp_path / "random.json.gz").read_bytes()))
    assert len(doc["trials"]) == 2 and doc["seed"] == 2003


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--only", "ebii,nosuch"], "--only: unknown preset(s) nosuch"),
        (["--trials", "0"], "trials: Input should be greater than or equal to 1"),
        (["--steps", "1000", "--period", "300"], "period: must divide steps"),
        (["--jobs", "0"], "--jobs: must be at least 1"),
    ],
)
def test_cli_reproduce_bad_input_exits_2(tmp_path: Path, args: list[str], message: str) -> None:
    res = runner.invoke(app, ["reproduce", "--out", str(tmp_path), *args])
    assert res.exit_code == 2
    assert message in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())
