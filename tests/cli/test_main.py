"""`alec run`, `alec presets`, `alec bench`: output contract; bad input exits 2 with one line."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from cli.main import app
from lab.bench_protocol import PROTOCOL_JOBS, estimate, protocol_plan

runner = CliRunner()
SMALL = ["--trials", "3", "--steps", "2000", "--period", "500", "--seed", "5"]


def run_json(*args: str) -> dict[str, Any]:
    res = runner.invoke(app, ["run", *args, "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_run_json_has_the_contract_keys() -> None:
    doc = run_json("--controller", "random", *SMALL)
    assert doc["controller"] == "random"
    assert doc["seed"] == 5
    assert len(doc["trials"]) == 3
    period = doc["trials"][0]["periods"][0]
    assert {"period", "energy", "distance", "distance_mm", "collisions", "reinforcement"} <= set(
        period
    )
    assert len(doc["trials"][0]["periods"]) == 4
    for name in ("energy", "distance", "collisions", "reinforcement"):
        assert set(doc["summary"][name]) == {"mean", "ci95", "n"}
        assert doc["summary"][name]["n"] == 3
    assert sum(doc["end_states"].values()) == 3


def test_only_trial_reproduces_that_trial_of_the_full_run() -> None:
    full = run_json("--controller", "ebii", *SMALL)
    one = run_json("--controller", "ebii", *SMALL, "--only-trial", "2")
    assert one["trials"][0] == full["trials"][2]


def test_stop_save_resume_equals_the_uninterrupted_run(tmp_path: Path) -> None:
    full = run_json("--controller", "alec-ii", *SMALL)
    cp = tmp_path / "run.ckpt"
    res = runner.invoke(
        app,
        [
            "run",
            "--controller",
            "alec-ii",
            *SMALL,
            "--stop-after-period",
            "1",
            "--save-checkpoint",
            str(cp),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    resumed = run_json("--resume", str(cp))
    assert resumed["trials"] == full["trials"]
    assert resumed["summary"] == full["summary"]


def test_spec_file_and_out_file_and_rule_dump(tmp_path: Path) -> None:
    from agent.presets import get_preset

    spec = tmp_path / "c.json"
    spec.write_text(get_preset("alec-ii").model_dump_json())
    out, rules = tmp_path / "r.json", tmp_path / "rules.json"
    res = runner.invoke(
        app, ["run", "--spec", str(spec), *SMALL, "--out", str(out), "--dump-rules", str(rules)]
    )
    assert res.exit_code == 0, res.output
    assert json.loads(out.read_text())["trials"][0]["index"] == 0
    dumped = json.loads(rules.read_text())["trials"]
    assert [t["index"] for t in dumped] == [0, 1, 2]
    rule = dumped[0]["rules"][0]
    assert set(rule["condition"]) == {
        "energy",
        "welfare",
        "activity",
        "light",
        "obstacle",
        "availability",
    }
    assert {"behaviour", "pm", "nm", "sr"} <= set(rule)


def test_presets_json_lists_every_preset_with_its_paper_row() -> None:
    res = runner.invoke(app, ["presets", "--json"])
    assert res.exit_code == 0
    rows = json.loads(res.stdout)
    names = {r["name"] for r in rows}
    assert {"random", "ebii", "alec-i", "alec-ii", "alec-iii", "lec", "no-learning"} <= names
    assert all(set(r) == {"name", "description", "paper_ref", "diagnostic", "spec"} for r in rows)
    paper = [r for r in rows if not r["diagnostic"]]
    # a table's row, or (footnote 2's variant) the section that describes it
    assert all(r["paper_ref"].startswith(("Table", "§")) for r in paper)
    assert {r["name"] for r in paper if r["paper_ref"].startswith("§")} == {"alec-i-two-criteria"}
    diagnostic = [r for r in rows if r["diagnostic"]]
    assert {r["name"] for r in diagnostic} == {"scripted", "scripted-search"}
    assert all(r["description"].startswith("DIAGNOSTIC, not from the paper") for r in diagnostic)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--controller", "nope"], "--controller"),
        (["--controller", "random", "--trials", "0"], "trials"),
        (["--controller", "random", "--steps", "1000", "--period", "300"], "period"),
        (["--controller", "random", "--only-trial", "9", *SMALL], "--only-trial"),
        (["--spec", "/nonexistent.json"], "--spec"),
        (["--controller", "random", "--spec", "x.json"], "exactly one"),
        (["--resume", "/nonexistent.ckpt"], "--resume"),
    ],
    ids=[
        "unknown-preset",
        "zero-trials",
        "period-not-dividing",
        "only-trial-range",
        "missing-spec",
        "both-sources",
        "missing-checkpoint",
    ],
)
def test_bad_input_exits_2_with_one_line_naming_the_field(args: list[str], needle: str) -> None:
    res = runner.invoke(app, ["run", *args])
    assert res.exit_code == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    assert needle in lines[0]


def test_malformed_spec_file_names_the_nested_field(tmp_path: Path) -> None:
    spec = tmp_path / "bad.json"
    spec.write_text(json.dumps({"goal": {"c_s": -1}}))
    res = runner.invoke(app, ["run", "--spec", str(spec), *SMALL])
    assert res.exit_code == 2
    assert "goal.c_s" in res.stderr


@pytest.mark.parametrize("controller", ["random", "ebii", "alec-ii", "eb"])
def test_bench_json_reports_batched_and_naive(controller: str) -> None:
    res = runner.invoke(app, ["bench", "--controller", controller, "--json", "--seconds", "0.3"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)["results"]
    assert {(r["mode"], r["trials"]) for r in rows} == {
        ("batched", 1),
        ("batched", 100),
        ("batched", 1000),
        ("naive", 1),
    }
    assert all(r["trial_steps_per_s"] > 0 for r in rows)


def test_bench_targets_judge_the_rates_of_the_same_run() -> None:
    """--targets measures the three controllers in one process; each target's value is the one
    its rows give (made up for no timing: read back from the same JSON)."""
    res = runner.invoke(app, ["bench", "--targets", "--json", "--seconds", "0.1"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert set(doc["results"]) == {"random", "ebii", "alec-ii"}
    rate = {
        (c, r["mode"], r["trials"]): r["trial_steps_per_s"]
        for c, rows in doc["results"].items()
        for r in rows
    }
    got = {t["name"]: t for t in doc["targets"]}
    ebii = got["ebii × naive"]
    assert ebii["measured"] == pytest.approx(
        rate[("ebii", "batched", 100)] / rate[("ebii", "naive", 1)]
    )
    assert ebii["met"] == (ebii["measured"] >= 100.0)
    share = rate[("alec-ii", "batched", 100)] / rate[("random", "batched", 100)]
    assert got["alec-ii ÷ random at N = 100"]["measured"] == pytest.approx(share)


def test_bench_protocol_extrapolates_from_the_rates_it_prints() -> None:
    """A tiny slice: the rows, then the estimate line recomputed from the printed rates."""
    controllers = ("random", "ebii")
    chunk, slice_steps = 2, 200
    sizes = ["--chunk", str(chunk), "--slice-steps", str(slice_steps)]
    res = runner.invoke(app, ["bench", "--protocol", "--only", ",".join(controllers), *sizes])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    rows = {w[0]: w for ln in lines if (w := ln.split()) and w[0] in controllers}
    assert list(rows) == list(controllers)  # one row each, in the reproduction's order
    rates = {c: float(rows[c][1].replace(",", "")) for c in controllers}
    assert sum(float(rows[c][-1].rstrip("%")) for c in controllers) == pytest.approx(100, abs=0.2)
    est = estimate(protocol_plan(controllers, chunk), rates, PROTOCOL_JOBS, slice_steps)
    last = re.fullmatch(
        r"paper protocol: (\d+) h (\d\d) min on this machine \(2 cores\)", lines[-1]
    )
    assert last, lines[-1]
    assert abs(int(last[1]) * 60 + int(last[2]) - est.wall_s / 60) <= 1


def test_bench_protocol_refuses_a_zero_chunk() -> None:
    res = runner.invoke(app, ["bench", "--protocol", "--chunk", "0"])
    assert res.exit_code == 2
    assert "--chunk" in res.stderr


def test_module_entry_point_runs_the_cli() -> None:
    """`python -m cli.main` must run the app (an import alone would silently do nothing)."""
    import subprocess
    import sys

    res = subprocess.run(
        [sys.executable, "-m", "cli.main", "presets", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    assert any(p["name"] == "alec-ii" for p in json.loads(res.stdout))


def test_help_and_presets_start_without_the_heavy_stack() -> None:
    """`alec --help` and `alec presets` import neither torch, numba nor the web stack or viser:
    what the other commands need is imported inside them."""
    import subprocess
    import sys

    heavy = ("torch", "numba", "pymunk", "scipy", "matplotlib", "backend", "live", "fastapi")
    code = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from cli.main import app\n"
        "for args in (['--help'], ['presets', '--json']):\n"
        "    assert CliRunner().invoke(app, args).exit_code == 0, args\n"
        f"print(' '.join(m for m in {heavy!r} if m in sys.modules))\n"
    )
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == ""


def test_the_cli_default_world_is_the_reproductions() -> None:
    from cli.reproduce import REPRODUCTION_WORLD
    from lab import reproduce

    assert REPRODUCTION_WORLD == reproduce.REPRODUCTION_WORLD


def test_serve_names_a_bad_import_file_in_one_line_and_exits_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The service's startup error (a results file it cannot import) becomes `alec serve`'s
    one line and exit code 2."""
    from backend import server

    bad = tmp_path / "bad.json"
    bad.write_text("{}")

    def refuse(**kwargs: Any) -> None:
        raise server.StartupImportError(f"--import {kwargs['imports'][0]}: spec: Field required")

    monkeypatch.setattr(server, "run_server", refuse)
    res = runner.invoke(app, ["serve", "--import", str(bad)])
    assert res.exit_code == 2
    assert res.stderr == f"error: --import {bad}: spec: Field required\n"
