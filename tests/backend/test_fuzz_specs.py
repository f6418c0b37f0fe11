"""Property-based fuzzing of every spec model (issue 19): mutated presets with non-finite floats,
huge numbers, wrong types, NUL, surrogates, long strings and lists, missing and unknown keys.

Validation either refuses with a message naming a field, or the spec round-trips unchanged:
through its JSON, through the API into the database and back (SQLite and PostgreSQL), through
a worker and the results file it leads to.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel, ValidationError

from agent.presets import PRESETS
from agent.spec import ControllerSpec
from backend.executors import LocalExecutor
from backend.validation import message
from lab.errors import validation_message
from lab.spec import ExperimentSpec
from sim.spec import WORLD_PRESETS, WorldSpec
from tests.backend.helpers import Api, make_settings, start_api

Json = Any
CONTROLLERS = [p.spec.model_dump(mode="json") for p in PRESETS.values()]
WORLDS = [f().model_dump(mode="json") for f in WORLD_PRESETS.values()]

NASTY_TEXT = st.one_of(
    st.text(max_size=8),
    st.sampled_from(["\x00", "a\x00b", "\ud800", "x" * 201, "x" * 200, "🤖 robot", "", "I"]),
)
NASTY = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, 0.0, -0.0]),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 1, -1, 2**31, 2**63, 10**7]),
    st.booleans(),
    st.none(),
    NASTY_TEXT,
    st.lists(st.integers(min_value=-5, max_value=5), max_size=4),
    st.dictionaries(st.sampled_from(["x", "y", "bogus"]), st.integers(), max_size=2),
)


def _paths(node: Json, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path into a JSON value (containers and leaves)."""
    out = [path] if path else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*path, i))
    return out


def _near(value: Any) -> st.SearchStrategy[Any]:
    """Values close to a number's own (the bounds live there), else a nasty one."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return NASTY
    scale = st.sampled_from([-1.0, 0.0, 0.5, 0.999, 1.001, 2.0, 10.0, 1e3, 1e9])
    return st.one_of(scale.map(lambda f: value * f), NASTY)


@st.composite
def mutated(draw: st.DrawFn, bases: list[Json]) -> Json:
    """A base document with a few values replaced, deleted, grown or added."""
    data = copy.deepcopy(draw(st.sampled_from(bases)))
    if draw(st.booleans()):  # the one free text of a spec: its name
        data["name"] = draw(NASTY_TEXT)
    for _ in range(draw(st.integers(min_value=0, max_value=4))):
        paths = _paths(data)
        if not paths:
            break
        *parent_path, key = draw(st.sampled_from(paths))
        parent = data
        for p in parent_path:
            parent = parent[p]
        op = draw(st.sampled_from(["set", "set", "delete", "grow", "add"]))
        if op == "delete" and isinstance(parent, dict):
            del parent[key]
        elif op == "grow" and isinstance(parent[key], list) and parent[key]:
            parent[key] = parent[key] * draw(st.sampled_from([2, 50, 300]))
        elif op == "add" and isinstance(parent, dict):
            parent[draw(st.sampled_from(["bogus", "x", "name", "steps"]))] = draw(NASTY)
        else:
            parent[key] = draw(_near(parent[key]))
    return data


def experiment_bodies() -> st.SearchStrategy[Json]:
    return st.fixed_dictionaries(
        {
            "controller": mutated(CONTROLLERS),
            "world": mutated(WORLDS),
            "trials": st.sampled_from([1, 2, 0, True, 1.0]),
            "steps": st.sampled_from([1000, 2000, 0, 10**9]),
            "period": st.sampled_from([500, 1000, 300]),
        }
    )


MODELS: dict[str, tuple[type[BaseModel], st.SearchStrategy[Json]]] = {
    "controller": (ControllerSpec, mutated(CONTROLLERS)),
    "world": (WorldSpec, mutated(WORLDS)),
    "experiment": (ExperimentSpec, experiment_bodies()),
}


def _finite_json(value: Json) -> bool:
    try:
        json.dumps(value, allow_nan=False)
    except ValueError:
        return False
    return True


def _texts(value: Json) -> Iterator[str]:
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for v in value.values():
            yield from _texts(v)
    elif isinstance(value, list):
        for v in value:
            yield from _texts(v)


def _storable(text: str) -> bool:
    """What SQLite and PostgreSQL both store: no NUL, no lone surrogate, at most 200 chars."""
    return (
        len(text) <= 200 and "\x00" not in text and not any("\ud800" <= c <= "\udfff" for c in text)
    )


@pytest.mark.parametrize("model", list(MODELS))
def test_every_spec_model_refuses_naming_a_field_or_round_trips(model: str) -> None:
    cls, strategy = MODELS[model]

    @given(data=strategy)
    @settings(max_examples=250, deadline=None, derandomize=True, database=None)
    def check(data: Json) -> None:
        try:
            spec = cls.model_validate(data)
        except ValidationError as exc:
            for part in validation_message(exc).split("; "):
                assert not part.startswith("spec:"), part  # every problem names its field
            return
        dumped = spec.model_dump(mode="json")
        assert _finite_json(dumped)
        assert cls.model_validate_json(json.dumps(dumped)) == spec
        assert all(_storable(t) for t in _texts(dumped)), dumped

    check()


# -- through the API and the database (both) -------------------------------------------------------


@pytest.fixture
def paused(db_url: str, tmp_path: Path, executor: LocalExecutor) -> Iterator[Api]:
    yield from start_api(make_settings(db_url, tmp_path), executor, paused=True)


def test_accepted_bodies_round_trip_through_the_api_and_the_database(paused: Api) -> None:
    @given(body=experiment_bodies())
    @settings(
        max_examples=40,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )
    def check(body: Json) -> None:
        text = json.dumps(body)  # NaN and Infinity as Python writes them
        r = paused.client.post(
            "/api/experiments",
            content=text.encode("utf-8", "surrogatepass"),
            headers={**paused.submit, "Content-Type": "application/json"},
        )
        assert r.status_code in (201, 422), r.text
        if r.status_code == 422:
            problem = r.json()
            assert problem["message"] == message(problem["detail"])
            for e in problem["detail"]:
                assert len(e["loc"]) > 1 or e["loc"][0] != "body" or "JSON" in e["msg"], e
            return
        spec = ExperimentSpec.model_validate(body).model_dump(mode="json")
        exp = r.json()
        assert exp["spec"] == spec and exp["spec_problem"] is None
        stored = paused.services.store.get_experiment(exp["id"])
        assert stored is not None and stored.spec_json == spec
        got = paused.client.get(f"/api/experiments/{exp['id']}").json()
        assert got["spec"] == spec

    check()


# -- through a worker and the results file ---------------------------------------------------------


def test_accepted_specs_round_trip_through_a_worker_and_the_results_file() -> None:
    from backend.worker import run_job
    from lab.results import ResultsDocument, run_experiment

    @given(controller=mutated(CONTROLLERS), world=mutated(WORLDS))
    @settings(max_examples=12, deadline=None, derandomize=True, database=None)
    def check(controller: Json, world: Json) -> None:
        try:
            ctrl, w = ControllerSpec.model_validate(controller), WorldSpec.model_validate(world)
        except ValidationError:
            return
        assume(w.distance_window <= 500)
        steps = w.distance_window * 2
        spec = ExperimentSpec(controller=ctrl, world=w, trials=1, steps=steps, period=steps // 2)
        spec_json = json.loads(json.dumps(spec.model_dump(mode="json")))
        events = list(run_job(spec_json, [0], None, 1))
        assert events and events[-1].done
        logs, _, sps = run_experiment(spec)
        doc = json.loads(json.dumps(ResultsDocument.from_run(spec, logs, sps, ctrl.name).dump()))
        assert ExperimentSpec.model_validate(doc["spec"]) == spec
        assert doc["spec"] == spec_json

    check()
