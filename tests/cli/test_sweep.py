"""`alec sweep`: a local study (process pool) equals `alec run` of each setting, bit for bit; its
out file is read by `alec report` and its results files by `alec compare`; bad axes exit 2 with
one line; `--server` submits it to a running service."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from backend.executors import LocalExecutor
from cli.main import app
from tests.backend.helpers import add_token, live_service

runner = CliRunner()
TINY = ["--preset", "ebii", "--world", "gadanho2003", "--trials", "2", "--steps", "4000"]
TINY += ["--period", "2000", "--seed", "4", "--permutations", "100"]
VARY = ["--vary", "controller.qnet.temperature=0.05,0.3", "--baseline", "random"]


def test_local_sweep_writes_results_that_report_and_compare_read(tmp_path: Path) -> None:
    out = tmp_path / "study.json"
    res = runner.invoke(app, ["sweep", *TINY, *VARY, "--jobs", "2", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert [r["label"] for r in rows] == ["ebii temperature=0.05", "ebii temperature=0.3", "random"]
    doc = json.loads(out.read_text())
    assert doc["format"] == "alec-study/1" and doc["settings"] == rows
    files = [out.parent / r["results"] for r in rows]
    assert [f.parent.name for f in files] == ["study"] * 3

    # Each setting's results file is what `alec run` makes of that spec, bit for bit.
    for f in files:
        results = json.loads(f.read_text())
        spec = tmp_path / "controller.json"
        spec.write_text(json.dumps(results["spec"]["controller"]))
        alone = runner.invoke(app, ["run", "--spec", str(spec), *TINY[2:12], "--json"])
        assert alone.exit_code == 0, alone.output
        assert json.loads(alone.stdout)["trials"] == results["trials"]
        assert rows[files.index(f)]["indicators"]["energy"] == results["summary"]["energy"]

    rep = runner.invoke(
        app, ["report", str(out), "--out", str(tmp_path / "rep"), "--permutations", "50"]
    )
    assert rep.exit_code == 0, rep.output
    text = (tmp_path / "rep" / "report.md").read_text()
    assert "ebii temperature=0.05" in text and "ebii temperature=0.3" in text
    cmp = runner.invoke(
        app, ["compare", str(files[0]), str(files[2]), "--permutations", "50", "--json"]
    )
    assert cmp.exit_code == 0, cmp.output
    assert {"energy", "collisions"} <= set(json.loads(cmp.stdout)["indicators"])


def test_bad_axes_exit_2_with_one_line() -> None:
    for vary, words in [
        (
            "controller.qnet.temprature=0.1",
            "axis controller.qnet.temprature: controller.qnet has no field",
        ),
        (
            "controller.qnet.temperature=0.1,-2",
            "axis controller.qnet.temperature: value -2 refused",
        ),
        ("controller.qnet.temperature", "--vary: expected PATH=V1,V2"),
    ]:
        res = runner.invoke(app, ["sweep", *TINY, "--vary", vary])
        assert res.exit_code == 2, res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], res.stderr
    res = runner.invoke(app, ["sweep", *TINY, *VARY[:2], "--baseline", "nope"])
    assert res.exit_code == 2 and "unknown preset" in res.stderr


def test_server_submits_the_study(tmp_path: Path) -> None:
    executor = LocalExecutor(workers=1)
    try:
        with live_service(tmp_path, executor) as (services, port):
            token = add_token(services.store, "submit")
            url = f"http://127.0.0.1:{port}"
            args = ["sweep", *TINY, *VARY, "--server", url, "--token", token, "--json"]
            res = runner.invoke(app, args)
            assert res.exit_code == 0, res.output
            study = json.loads(res.stdout)
            assert len(study["experiments"]) == 3 and study["status"] == "queued"
            stored = services.store.get_study(study["id"])
            assert stored is not None and [m.label for m in stored.members][-1] == "random"
            bad = runner.invoke(
                app, ["sweep", *TINY, "--vary", "period=3", "--server", url, "--token", token]
            )
            assert bad.exit_code == 2 and "axis period: value 3" in bad.stderr
            noauth = runner.invoke(app, ["sweep", *TINY, *VARY, "--server", url])
            assert noauth.exit_code == 2 and "submit token" in noauth.stderr
    finally:
        executor.shutdown()


SEARCH = [
    "--vary",
    "controller.qnet.temperature=0.02:0.5:log",
    "--vary",
    "controller.qnet.hidden=3:12",
]
SEARCH += [
    "--search",
    "3",
    "--objective",
    "maximize energy; collisions <= 50",
    "--search-seed",
    "7",
]


def test_tiny_search_end_to_end_is_deterministic_and_report_reads_it(tmp_path: Path) -> None:
    runs = []
    for name in ("a", "b"):
        out = tmp_path / name / "study.json"
        res = runner.invoke(
            app,
            [
                "sweep",
                *TINY,
                *SEARCH,
                "--baseline",
                "random",
                "--jobs",
                "1",
                "--out",
                str(out),
                "--json",
            ],
        )
        assert res.exit_code == 0, res.output
        runs.append(json.loads(res.stdout))
    a, b = runs
    assert a["search"]["history"] == b["search"]["history"] and len(a["search"]["history"]) == 3
    assert [r["label"] for r in a["settings"]][-1] == "random"
    assert [r["indicators"] for r in a["settings"]] == [r["indicators"] for r in b["settings"]]
    best = a["search"]["best"]
    assert best is not None and a["settings"][best]["indicators"]["energy"]["ci95"] is not None
    doc = json.loads((tmp_path / "a" / "study.json").read_text())
    assert doc["search"]["objective"].startswith("maximize energy") and doc["study"]["search"]
    report = runner.invoke(
        app, ["report", str(tmp_path / "a" / "study.json"), "--out", str(tmp_path / "r")]
    )
    assert report.exit_code == 0, report.output


def test_search_input_errors_exit_2_naming_the_problem(tmp_path: Path) -> None:
    cases = [
        (
            [
                "--vary",
                "controller.qnet.temperature=0.1,0.2",
                "--search",
                "2",
                "--objective",
                "maximize energy",
            ],
            "LOW:HIGH",
        ),
        (["--vary", "controller.qnet.temperature=0.1:0.2", "--search", "2"], "--objective"),
        (
            [
                "--vary",
                "controller.qnet.temperature=0.1:0.2",
                "--search",
                "2",
                "--objective",
                "maximise joy",
            ],
            "unknown indicator 'joy'",
        ),
        (
            [
                "--vary",
                "controller.qnet.temperature=0.1:0.2",
                "--search",
                "2",
                "--objective",
                "maximize energy; collisions < 3",
            ],
            "use <= or >=",
        ),
        (
            [
                "--vary",
                "controller.qnet.temperature=0.5:0.2",
                "--search",
                "2",
                "--objective",
                "maximize energy",
            ],
            "above low",
        ),
        (
            [
                "--vary",
                "controller.qnet.temprature=0.1:0.2",
                "--search",
                "2",
                "--objective",
                "maximize energy",
            ],
            "temprature",
        ),
        (
            ["--vary", "controller.qnet.temperature=0.1,0.2", "--objective", "maximize energy"],
            "--search",
        ),
    ]
    for args, words in cases:
        res = runner.invoke(app, ["sweep", *TINY, *args])
        assert res.exit_code == 2, (args, res.output)
        assert words in res.stderr, (words, res.stderr)
    study = tmp_path / "s.study.json"
    study.write_text(
        json.dumps(
            {
                "preset": "ebii",
                "search": {
                    "n": 2,
                    "objective": "max energy",
                    "ranges": [{"path": "seed", "low": 0, "high": 9}],
                },
            }
        )
    )
    res = runner.invoke(app, ["sweep", "--study", str(study)])
    assert res.exit_code == 2 and "search.objective" in res.stderr and "first clause" in res.stderr
