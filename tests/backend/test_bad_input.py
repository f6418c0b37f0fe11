"""The bad-input corpus (issue 19): what an attacker or a careless client sends, each case with
the status it must get and the field its error must name.

The whole corpus runs against the service on a real SQLite file and on the real PostgreSQL
server; afterwards every read endpoint still answers 200 and the stored data is unchanged. The
cases that have a command-line form run through `alec` too: exit code 2, one line naming the
field.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from backend.executors import LocalExecutor
from tests.backend.helpers import Api, add_token, live_service, make_settings, start_api

SMALL: dict[str, Any] = {"trials": 1, "steps": 1000, "period": 500}
BRICK = {"x0": 0, "y0": 0, "x1": 1, "y1": 1}


@dataclass(frozen=True)
class Case:
    """One bad request. `body` is JSON-encoded unless it is `bytes` or `str` (sent as is)."""

    id: str
    status: int
    field: str | None
    """What the error message must contain (the field it names), or None for non-422s."""
    body: Any = None
    method: str = "POST"
    path: str = "/api/experiments"
    headers: dict[str, str] = field(default_factory=dict)
    token: str | None = "submit"
    """Which of the fixture's tokens to send: 'submit', 'admin', None, or 'bogus'."""
    cli: str | None = None
    """How the CLI takes this body: 'spec' (the body's controller as --spec), 'world' (the
    body's world as --world), 'file' (the raw body as --spec), 'import' (`alec import FILE`
    to a running server)."""


def create(status: int, field: str | None, body: Any, cli: str | None = None, **kw: Any) -> Case:
    return Case("", status, field, body, cli=cli, **kw)


def controller(**fields: Any) -> dict[str, Any]:
    return {"controller": fields, **SMALL}


def world(**fields: Any) -> dict[str, Any]:
    return {"preset": "random", "world": fields, **SMALL}


def nested(depth: int) -> str:
    return '{"controller": ' + "[" * depth + "]" * depth + "}"


CREATE: dict[str, Case] = {
    # non-finite numbers, anywhere
    "nan-controller": create(422, "controller.goal.c_t_to_target",
                             '{"controller":{"goal":{"c_t_to_target":NaN}},"trials":1}', "spec"),
    "inf-qnet": create(422, "controller.qnet.learning_rate",
                       '{"controller":{"qnet":{"learning_rate":Infinity}}}', "spec"),
    "minus-inf-goal": create(422, "controller.goal.c_p",
                             '{"controller":{"goal":{"c_p":-Infinity}}}', "spec"),
    "overflow": create(422, "controller.qnet.gamma", '{"controller":{"qnet":{"gamma":1e400}}}',
                       "spec"),
    "nan-trials": create(422, "trials", '{"preset":"ebii","trials":NaN}'),
    "nan-start-pose": create(422, "world.start_pose",
                             '{"preset":"ebii","world":{"start_pose":[NaN,NaN,0]}}', "world"),
    "inf-width": create(422, "world.width_mm", '{"preset":"ebii","world":{"width_mm":Infinity}}',
                        "world"),
    "nan-emotion": create(422, "controller.goal.emotion.fear.bias",
                          '{"controller":{"goal":{"model":"eb","emotion":{"fear":{"bias":NaN}}}}}',
                          "spec"),
    # absurd worlds
    "huge-arena": create(422, "world.width_mm", world(width_mm=1e300), "world"),
    "start-outside": create(422, "world.start_pose", world(start_pose=[-1000, -1000, 0]), "world"),
    "start-in-wall": create(422, "world.start_pose", world(start_pose=[5, 5, 0]), "world"),
    "heading": create(422, "world.start_pose[2]", world(start_pose=[300, 300, 1e9]), "world"),
    "obstacle-outside": create(422, "world.obstacles[0]",
                               world(obstacles=[{"x0": 5000, "y0": 0, "x1": 5100, "y1": 10}]),
                               "world"),
    "obstacle-inverted": create(422, "world.obstacles[0]",
                                world(obstacles=[{"x0": 10, "y0": 0, "x1": 5, "y1": 10}]), "world"),
    "too-many-obstacles": create(422, "world.obstacles", world(obstacles=[BRICK] * 257), "world"),
    "source-outside": create(422, "world.sources[0]", world(sources=[{"x": 700, "y": 10}]),
                             "world"),
    "too-many-sources": create(422, "world.sources", world(sources=[{"x": 1, "y": 1}] * 17),
                               "world"),
    "tiny-arena": create(422, "world", world(width_mm=40), "world"),
    "zero-speed": create(422, "world.robot.max_speed", world(robot={"max_speed": 0}), "world"),
    "window-1": create(422, "world.distance_window", world(distance_window=1), "world"),
    "substeps": create(422, "world.physics.substeps", world(physics={"substeps": 100}), "world"),
    "light-gain": create(422, "world.sensors.light_gain", world(sensors={"light_gain": 1e200}),
                         "world"),
    "unknown-world": create(422, "world", {"preset": "ebii", "world": "mars"}),
    "world-number": create(422, "world", {"preset": "ebii", "world": 42}),
    "world-extra": create(422, "world.colour", world(colour="red"), "world"),
    # strings: length, NUL, unpaired surrogates
    "long-controller-name": create(422, "controller.name", controller(name="x" * 201), "spec"),
    "long-world-name": create(422, "world.name", world(name="w" * 201), "world"),
    "long-label": create(422, "name", {"preset": "ebii", "name": "n" * 201}),
    "nul-label": create(422, "name", {"preset": "ebii", "name": "a\u0000b"}),
    "nul-controller-name": create(422, "controller.name", controller(name="a\u0000b"), "spec"),
    "nul-world-name": create(422, "world.name", world(name="\u0000"), "world"),
    "surrogate-label": create(422, "name", '{"preset":"ebii","name":"\\ud800x"}'),
    "surrogate-controller": create(422, "controller.name", '{"controller":{"name":"\\udfff"}}',
                                   "spec"),
    "long-preset": create(422, "preset", {"preset": "p" * 101}),
    "unknown-preset": create(422, "preset", {"preset": "alec-iv"}),
    # types and integers
    "trials-true": create(422, "trials", {"preset": "ebii", "trials": True}),
    "trials-string": create(422, "trials", {"preset": "ebii", "trials": "2"}),
    "trials-float": create(422, "trials", {"preset": "ebii", "trials": 2.0}),
    "steps-list": create(422, "steps", {"preset": "ebii", "steps": [1000]}),
    "hidden-true": create(422, "controller.qnet.hidden", controller(qnet={"hidden": True}), "spec"),
    "max-rules-float": create(422, "controller.cognitive.max_rules",
                              controller(cognitive={"max_rules": 1.5}), "spec"),
    "learning-string": create(422, "controller.qnet.learning",
                              controller(qnet={"learning": "sometimes"}), "spec"),
    "controller-list": create(422, "controller", {"controller": [1, 2]}),
    "controller-string": create(422, "controller", {"controller": "ebii"}),
    # boundary numbers
    "trials-0": create(422, "trials", {"preset": "ebii", "trials": 0}),
    "trials-10001": create(422, "trials", {"preset": "ebii", "trials": 10_001}),
    "steps-negative": create(422, "steps", {"preset": "ebii", "steps": -1}),
    "seed-negative": create(422, "seed", {"preset": "ebii", "seed": -1}),
    "seed-2-63": create(422, "seed", {"preset": "ebii", "seed": 2**63}),
    "seed-huge": create(422, "seed", '{"preset":"ebii","seed":' + "9" * 5000 + "}"),
    "period-not-dividing": create(422, "period", {"preset": "ebii", "steps": 1000, "period": 300}),
    "period-over-steps": create(422, "period", {"preset": "ebii", "steps": 1000, "period": 2000}),
    "period-window": create(422, "period", {"preset": "ebii", "steps": 1050, "period": 1050}),
    "c_s-negative": create(422, "controller.goal.c_s", controller(goal={"c_s": -1}), "spec"),
    "c_t-huge": create(422, "controller.goal.c_t_to_target",
                       controller(goal={"c_t_to_target": 1e6}), "spec"),
    "gamma-1": create(422, "controller.qnet.gamma", controller(qnet={"gamma": 1.0}), "spec"),
    "hidden-0": create(422, "controller.qnet.hidden", controller(qnet={"hidden": 0}), "spec"),
    "forward-1000": create(422, "controller.behaviours.forward",
                           controller(behaviours={"forward": 1000}), "spec"),
    # incoherent controllers
    "random-with-qnet": create(422, "controller.qnet", controller(selector="random"), "spec"),
    "boltzmann-without-qnet": create(422, "controller.qnet", controller(qnet=None), "spec"),
    "no-trigger": create(422, "controller.triggers",
                         controller(triggers={"on_state_change": False,
                                              "on_energy_prediction": False,
                                              "on_activity_prediction": False}), "spec"),
    "unknown-variable": create(422, "controller.goal.variables",
                               controller(goal={"variables": ["mood"]}), "spec"),
    "repeated-variable": create(422, "controller.goal.variables",
                                controller(goal={"variables": ["energy", "energy"]}), "spec"),
    "many-variables": create(422, "controller.goal.variables",
                             controller(goal={"variables": ["energy"] * 1000}), "spec"),
    "categories": create(422, "controller.goal.energy",
                         controller(goal={"energy": {"optimal": 0.1, "acceptable": 0.5,
                                                     "deficient": 0.2}}), "spec"),
    "unknown-mode": create(422, "controller.triggers.mode",
                           controller(triggers={"mode": "sometimes"}), "spec"),
    "extra-controller-field": create(422, "controller.colour", controller(colour="red"), "spec"),
    # request shape
    "preset-and-controller": create(422, "controller", {"preset": "ebii", "controller": {}}),
    "neither": create(422, "preset", {"trials": 1}),
    "extra-field": create(422, "bogus", {"preset": "ebii", "bogus": 1}),
    "json-list": create(422, "body", "[]"),
    "json-string": create(422, "body", '"ebii"'),
    "json-null": create(422, "body", "null"),
    "empty-body": create(422, "body", ""),
    "not-json": create(422, "body", "hello", "file"),
    "truncated-json": create(422, "body", '{"preset": "eb', "file"),
    "trailing-garbage": create(422, "body", '{"preset": "ebii"} x', "file"),
    "non-utf8": create(422, "UTF-8", b'{"preset": "\xff\xfe"}', "file"),
    "deep-json": create(422, "nested", nested(100)),
    "very-deep-json": create(422, "nested", nested(100_000), "file"),
    "text-plain": create(422, "body", '{"preset": "ebii"}', headers={"Content-Type": "text/plain"}),
    "form": create(422, "body", "preset=ebii",
                   headers={"Content-Type": "application/x-www-form-urlencoded"}),
    "huge-body": create(413, None, {"preset": "ebii", "name": "x" * (2 << 20)}),
    "huge-declared": create(413, None, b"{}", headers={"Content-Length": str(2 << 20)}),
    "long-idempotency-key": create(422, "Idempotency-Key", {"preset": "ebii", **SMALL},
                                   headers={"Idempotency-Key": "k" * 201}),
    # tokens and methods
    "no-token": create(401, None, {"preset": "ebii"}, token=None),
    "bogus-token": create(401, None, {"preset": "ebii"}, token="bogus"),
    "no-token-huge": create(401, None, "x" * (3 << 20), token=None),
    "put": create(405, None, {"preset": "ebii"}, method="PUT"),
    "bad-host": create(400, "ALEC_ALLOWED_HOSTS", {"preset": "ebii"},
                       headers={"Host": "attacker.example"}),
}  # fmt: skip


def _corrupt(doc: dict[str, Any], where: str, value: Any) -> dict[str, Any]:
    out = copy.deepcopy(doc)
    *path, last = where.split(".")
    node: Any = out
    for key in path:
        node = node[int(key)] if key.isdigit() else node[key]
    node[int(last) if last.isdigit() else last] = value
    return out


IMPORT_CORRUPTIONS: dict[str, tuple[str, Any, str]] = {
    "collisions": ("trials.0.periods.0.collisions", 12345.0, "trials[0].periods[0].collisions"),
    "energy-negative": ("trials.0.periods.0.energy", -0.1, "trials[0].periods[0].energy"),
    "energy-over-1": ("trials.0.periods.1.energy", 1.5, "trials[0].periods[1].energy"),
    "distance": ("trials.0.periods.0.distance", -1.0, "trials[0].periods[0].distance"),
    "reinforcement": ("trials.0.periods.0.reinforcement", 99.0, "periods[0].reinforcement"),
    "energy-string": ("trials.0.periods.0.energy", "high", "trials[0].periods[0].energy"),
    "energy-true": ("trials.0.periods.0.energy", True, "trials[0].periods[0].energy"),
    "period-number": ("trials.0.periods.1.period", 7, "trials[0].periods[1].period"),
    "trial-index": ("trials.0.index", 5, "trials[0].index"),
    "trial-seed": ("trials.0.seed", 1, "trials[0].seed"),
    "periods-missing": ("trials.0.periods", None, "trials[0].periods"),
    "trials-not-list": ("trials", {"0": 1}, "trials"),
    "spec-not-object": ("spec", [1], "spec"),
    "spec-bad-trials": ("spec.trials", 0, "spec.trials"),
    "controller-nul": ("controller", "a\u0000b", "controller"),
    "controller-long": ("controller", "c" * 101, "controller"),
    "controller-number": ("controller", 7, "controller"),
    "seed-mismatch": ("seed", 99, "seed"),
}  # fmt: skip


def import_cases(doc: dict[str, Any]) -> dict[str, Case]:
    path = "/api/experiments/import"
    cases = {
        f"import-{name}": Case("", 422, field, _corrupt(doc, where, value), path=path, cli="import")
        for name, (where, value, field) in IMPORT_CORRUPTIONS.items()
    }
    nan = json.dumps(_corrupt(doc, "trials.0.periods.0.energy", "NAN")).replace('"NAN"', "NaN")
    cases |= {
        "import-nan": Case("", 422, "trials[0].periods[0].energy", nan, path=path, cli="import"),
        "import-no-spec": Case("", 422, "spec", {"controller": "x", "trials": []}, path=path,
                               cli="import"),
        "import-list": Case("", 422, "body", "[]", path=path),
        "import-no-token": Case("", 401, None, doc, path=path, token=None),
        "import-name-nul": Case("", 422, "name", doc, path=path + "?name=a%00b"),
        "import-name-empty": Case("", 422, "name", doc, path=path + "?name="),
        "import-name-long": Case("", 422, "name", doc, path=path + "?name=" + "n" * 201),
        "import-huge": Case("", 413, None, b"{}", path=path,
                            headers={"Content-Length": str(65 << 20)}),
    }  # fmt: skip
    return cases


def read_cases() -> dict[str, Case]:
    def get(status: int, field: str | None, path: str) -> Case:
        return Case("", status, field, method="GET", path=path, token=None)

    exp = "/api/experiments"
    return {
        "id-0": get(422, "experiment_id", f"{exp}/0"),
        "id-text": get(422, "experiment_id", f"{exp}/abc"),
        "id-huge": get(422, "experiment_id", f"{exp}/{2**63}"),
        "id-float": get(422, "experiment_id", f"{exp}/1.5"),
        "id-missing": get(404, None, f"{exp}/99999"),
        "limit-0": get(422, "limit", f"{exp}?limit=0"),
        "limit-huge": get(422, "limit", f"{exp}?limit=100000"),
        "limit-text": get(422, "limit", f"{exp}?limit=ten"),
        "offset-negative": get(422, "offset", f"{exp}?offset=-1"),
        "status-unknown": get(422, "status", f"{exp}?status=done"),
        "preset-long": get(422, "preset", f"{exp}?preset=" + "p" * 101),
        "trial-negative": get(422, "index", f"{exp}/1/trials/-1/periods"),
        "trial-missing": get(404, None, f"{exp}/1/trials/999/periods"),
        "rules-period": get(422, "period", f"{exp}/1/trials/0/rules?period=-1"),
        "curves-trials": get(422, "trials", f"{exp}/1/curves?trials=maybe"),
        "checkpoint-period": get(422, "period", f"{exp}/1/trials/0/checkpoints/-1"),
        "events-id": get(422, "experiment_id", f"{exp}/0/events"),
        "delete-as-submit": Case("", 403, None, method="DELETE", path=f"{exp}/1"),
        "delete-no-token": Case("", 401, None, method="DELETE", path=f"{exp}/1", token=None),
        "cancel-no-token": Case("", 401, None, method="POST", path=f"{exp}/1/cancel", token=None),
        "cancel-completed": Case("", 409, None, method="POST", path=f"{exp}/1/cancel"),
        "patch": Case("", 405, None, method="PATCH", path=f"{exp}/1"),
        "compare-one": Case("", 422, "experiments", {"experiments": [1]}, path="/api/compare"),
        "compare-text": Case("", 422, "experiments", {"experiments": [1, "x"]},
                             path="/api/compare"),
        "compare-missing": Case("", 404, None, {"experiments": [1, 99999]}, path="/api/compare"),
        "compare-huge-id": Case("", 404, None, {"experiments": [1, 2**70]}, path="/api/compare"),
        "compare-permutations": Case("", 422, "permutations",
                                     {"experiments": [1, 1], "permutations": 0},
                                     path="/api/compare"),
        "compare-bool": Case("", 422, "permutations", {"experiments": [1, 1], "permutations": True},
                             path="/api/compare"),
        "compare-indicator": Case("", 422, "indicator",
                                  {"experiments": [1, 1], "indicator": "mood"},
                                  path="/api/compare"),
        "compare-nan": Case("", 422, "seed", '{"experiments":[1,1],"seed":NaN}',
                            path="/api/compare"),
    }  # fmt: skip


@pytest.fixture(scope="module")
def results_doc() -> dict[str, Any]:
    """A real results document (`random`, 1 trial × 2 periods)."""
    from agent.presets import get_preset
    from lab.results import ResultsDocument, run_experiment
    from lab.spec import ExperimentSpec

    spec = ExperimentSpec(controller=get_preset("random"), trials=1, steps=2000, period=1000)
    logs, _, sps = run_experiment(spec)
    return ResultsDocument.from_run(spec, logs, sps, "random").dump()


def corpus(doc: dict[str, Any]) -> dict[str, Case]:
    return {**CREATE, **import_cases(doc), **read_cases()}


def test_the_corpus_is_large_enough(results_doc: dict[str, Any]) -> None:
    cases = corpus(results_doc)
    assert len(cases) >= 80
    assert sum(c.cli is not None for c in cases.values()) >= 40


# -- the API, on both databases -------------------------------------------------------------------


@pytest.fixture
def served(
    db_url: str, tmp_path: Path, executor: LocalExecutor, results_doc: dict[str, Any]
) -> Iterator[Api]:
    """The service with one imported (completed) experiment, id 1, and one queued, id 2."""
    for api in start_api(make_settings(db_url, tmp_path, allowed_hosts=[]), executor, paused=True):
        api.client.headers["Host"] = "127.0.0.1:8000"
        r = api.client.post("/api/experiments/import", json=results_doc, headers=api.submit)
        assert r.status_code == 201, r.text
        api.create({"preset": "ebii", **SMALL, "name": "queued"})
        yield api


def send(api: Api, case: Case) -> Any:
    headers = dict(case.headers)
    if case.token == "submit":
        headers.update(api.submit)
    elif case.token == "admin":
        headers.update(api.admin)
    elif case.token == "bogus":
        headers["Authorization"] = "Bearer not-a-token"
    if case.body is None:
        content = None
    elif isinstance(case.body, bytes | str):
        content = (
            case.body.encode("utf-8", "surrogatepass")
            if isinstance(case.body, str)
            else (case.body)
        )
        headers.setdefault("Content-Type", "application/json")
    else:
        content = json.dumps(case.body).encode()
        headers.setdefault("Content-Type", "application/json")
    return api.client.request(case.method, case.path, content=content, headers=headers)


READS = [
    "/api/experiments",
    "/api/experiments?status=completed",
    "/api/experiments?status=queued",
    "/api/experiments/1",
    "/api/experiments/2",
    "/api/experiments/1/curves",
    "/api/experiments/1/curves?trials=true",
    "/api/experiments/1/summary",
    "/api/experiments/1/trials",
    "/api/experiments/1/trials/0/periods",
    "/api/experiments/1/trials/0/checkpoints",
    "/api/experiments/2/trials",
    "/api/presets",
    "/healthz",
    "/openapi.json",
]


def snapshot(api: Api) -> dict[str, Any]:
    """What the reads show of the stored data (not `workers_ready`: workers warm up meanwhile)."""
    out = {}
    for url in READS:
        r = api.client.get(url)
        assert r.status_code == 200, (url, r.status_code, r.text)
        out[url] = r.json()
        if url == "/healthz":
            out[url].pop("workers_ready")
    return out


def test_the_corpus_against_the_api(served: Api, results_doc: dict[str, Any]) -> None:
    before = snapshot(served)
    wrong = []
    for name, case in corpus(results_doc).items():
        r = send(served, case)
        text = r.text
        if r.status_code != case.status:
            wrong.append(f"{name}: {r.status_code} (want {case.status}): {text[:200]}")
        elif case.field is not None and case.field not in text:
            wrong.append(f"{name}: the answer does not name {case.field!r}: {text[:200]}")
    assert not wrong, "\n".join(wrong)
    assert snapshot(served) == before


# -- the CLI -------------------------------------------------------------------------------------


def cli_args(case: Case, tmp_path: Path, server: str) -> list[str]:
    """The `alec` command that takes this case's body, written to a file."""
    run = ["run", "--trials", "1", "--steps", "1000", "--period", "500"]
    path = tmp_path / "input.json"

    def write(data: Any) -> None:
        if isinstance(data, bytes):
            path.write_bytes(data)
        elif isinstance(data, str):
            path.write_bytes(data.encode("utf-8", "surrogatepass"))
        else:
            path.write_text(json.dumps(data))

    body = case.body
    if case.cli == "file":
        write(body)
        return [*run, "--spec", str(path)]
    if case.cli == "import":
        write(body)
        return ["import", str(path), "--server", server]
    parsed = json.loads(body) if isinstance(body, str) else body
    if case.cli == "spec":
        write(json.dumps(parsed["controller"]) if isinstance(body, str) else parsed["controller"])
        return [*run, "--spec", str(path)]
    assert case.cli == "world"
    world = parsed["world"]
    write(json.dumps(world) if isinstance(body, str) else world)
    return [*run, "--controller", "random", "--world", str(path)]


def cli_field(case: Case) -> str:
    """The field as the CLI names it: relative to the file it read."""
    assert case.field is not None
    for prefix in ("controller.", "world."):
        if case.cli in ("spec", "world") and case.field.startswith(prefix):
            return case.field[len(prefix) :]
    if case.cli == "file" and case.field == "body":
        return "--spec"
    return case.field


def test_the_corpus_through_the_cli(
    results_doc: dict[str, Any], tmp_path: Path, executor: LocalExecutor
) -> None:
    from cli.main import app

    with live_service(tmp_path, executor) as (services, port):
        token = add_token(services.store, "submit")
        server, wrong = f"http://127.0.0.1:{port}", []
        for name, case in corpus(results_doc).items():
            if case.cli is None:
                continue
            args = cli_args(case, tmp_path, server)
            env = {"COLUMNS": "200", "ALEC_TOKEN": token}
            result = CliRunner().invoke(app, args, env=env)
            lines = result.stderr.strip().splitlines()
            want = cli_field(case)
            if result.exit_code != 2 or len(lines) != 1 or want not in lines[0]:
                wrong.append(f"{name}: exit {result.exit_code}, want 2 naming {want!r}: {lines}")
        assert not wrong, "\n".join(wrong)
        assert services.store.list_experiments(limit=1, offset=0)[1] == 0  # nothing stored
