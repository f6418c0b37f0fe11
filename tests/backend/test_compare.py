"""POST /api/compare over stored results (synthetic curves written through the store), the
summary endpoint's agreement with lab.stats, and the CLI commands."""

from __future__ import annotations

import numpy as np
from typer.testing import CliRunner

from agent.presets import get_preset
from backend.store import PeriodRow, Store
from lab import stats
from lab.spec import ExperimentSpec
from sim.spec import world_preset
from tests.backend.helpers import Api

SPEC = ExperimentSpec(controller=get_preset("ebii"), trials=8, steps=10_000, period=1000)


def _insert(store: Store, values: np.ndarray, spec: ExperimentSpec = SPEC) -> int:
    rec = store.create_experiment(spec, name="synthetic", preset="ebii", code_version="t")
    trials, periods = values.shape
    for p in range(periods):
        rows = [
            PeriodRow(t, p, {"energy": float(values[t, p]), "collisions": float(t % 3)})
            for t in range(trials)
        ]
        store.record_event(rec.id, rows, {}, range(trials) if p == periods - 1 else (), 10)
    return rec.id


def test_compare_matches_lab_stats(paused_api: Api) -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(0.5, 0.05, (8, 10))
    b = rng.normal(0.8, 0.05, (8, 10))
    store = paused_api.services.store
    ia, ib, ic = _insert(store, a), _insert(store, b), _insert(store, a + 1e-3)
    body = {"experiments": [ia, ib], "permutations": 500, "indicator": "energy"}
    r = paused_api.client.post("/api/compare", json=body)
    assert r.status_code == 200, r.text
    got = r.json()["indicators"]["energy"]
    want = stats.ranova(a, b, permutations=500, seed=0)
    assert got["ranova_p_controller"] == want.p_controller
    assert got["anova_p_controller"] == want.p_controller_anova
    assert got["verdict"] == want.verdict
    assert got["n"] == [8, 8] and got["periods"] == 10

    both = paused_api.client.post(
        "/api/compare", json={"experiments": [ia, ic], "permutations": 200}
    ).json()
    assert set(both["indicators"]) == {"energy", "collisions"}

    bad = paused_api.client.post("/api/compare", json={"experiments": [ia, ib], "indicator": "x"})
    assert bad.status_code == 422 and "indicator" in bad.json()["message"]
    missing = paused_api.client.post("/api/compare", json={"experiments": [ia, 99]})
    assert missing.status_code == 404


def test_experiments_that_cannot_be_tested_together_say_why(paused_api: Api) -> None:
    """Different trial lengths or periods are refused before any test, in words (not the
    statistics' "period counts differ"); a different world or trial count is tested, with a
    warning; the check endpoint says the same for every experiment against the first."""
    rng = np.random.default_rng(1)
    store, c = paused_api.services.store, paused_api.client
    base = _insert(store, rng.normal(0.5, 0.05, (8, 10)))
    longer = _insert(
        store, rng.normal(0.5, 0.05, (8, 20)), SPEC.model_copy(update={"steps": 20_000})
    )
    coarser = _insert(
        store, rng.normal(0.5, 0.05, (8, 5)), SPEC.model_copy(update={"period": 2000})
    )
    michel = SPEC.model_copy(update={"world": world_preset("michel"), "trials": 6})
    other_world = _insert(store, rng.normal(0.5, 0.05, (6, 10)), michel)

    r = c.post("/api/compare", json={"experiments": [base, longer], "permutations": 100})
    assert r.status_code == 422
    msg = r.json()["message"]
    assert "cannot be tested together" in msg and "different trial lengths" in msg
    assert "10,000 steps per trial" in msg and "20,000" in msg
    r = c.post("/api/compare", json={"experiments": [base, coarser], "permutations": 100})
    assert r.status_code == 422 and "different periods" in r.json()["message"]
    assert "10 periods" in r.json()["message"] and "5 periods" in r.json()["message"]

    r = c.post("/api/compare", json={"experiments": [base, other_world], "permutations": 100})
    assert r.status_code == 200, r.text
    warnings = " | ".join(r.json()["warnings"])
    assert "different worlds" in warnings and "'michel'" in warnings
    assert "different trial counts" in warnings
    assert {v["verdict"] for v in r.json()["indicators"].values()} <= {
        "different",
        "inconclusive",
        "too few trials",
    }  # 6 and 8 trials: never "same"

    check = c.post(
        "/api/compare/check", json={"experiments": [base, longer, coarser, other_world]}
    ).json()
    assert check["baseline"] == base
    assert [(p["experiment"], p["testable"]) for p in check["pairs"]] == [
        (longer, False),
        (coarser, False),
        (other_world, True),
    ]
    assert "different trial lengths" in check["pairs"][0]["problems"][0]
    assert check["pairs"][2]["problems"] == [] and check["pairs"][2]["warnings"]


def test_summary_uses_the_last_periods(paused_api: Api) -> None:
    values = np.arange(80, dtype=float).reshape(8, 10)
    exp_id = _insert(paused_api.services.store, values)
    s = paused_api.client.get(f"/api/experiments/{exp_id}/summary").json()
    last = SPEC.summary_periods()
    want = stats.summary(values, last)
    assert s["last_periods"] == last
    assert s["indicators"]["energy"]["mean"] == want["mean"]
    assert s["indicators"]["energy"]["ci95"] == want["ci95"]
    curves = paused_api.client.get(f"/api/experiments/{exp_id}/curves").json()
    cs = stats.curve_stats(values)
    assert curves["indicators"]["energy"]["mean"] == cs.mean.tolist()
    assert curves["indicators"]["energy"]["ci95"] == cs.ci95.tolist()


def test_partial_curves_of_a_running_experiment(paused_api: Api) -> None:
    store = paused_api.services.store
    rec = store.create_experiment(SPEC, name="partial", preset="ebii", code_version="t")
    store.record_event(
        rec.id, [PeriodRow(0, 0, {"energy": 1.0}), PeriodRow(1, 0, {"energy": 3.0})], {}, (), 10
    )
    store.record_event(rec.id, [PeriodRow(0, 1, {"energy": 2.0})], {}, (), 10)
    c = paused_api.client.get(f"/api/experiments/{rec.id}/curves").json()
    assert c["periods"] == [0, 1]
    e = c["indicators"]["energy"]
    assert e["mean"] == [2.0, 2.0] and e["n"] == [2, 1] and e["ci95"][1] is None


def test_token_cli_prints_the_token_alone_on_the_last_line(
    tmp_path: object, monkeypatch: object
) -> None:
    import typer

    from backend.auth import hash_token
    from cli.serve import register

    monkeypatch.setenv("ALEC_DATA_DIR", str(tmp_path))  # type: ignore[attr-defined]
    app = typer.Typer()
    register(app)
    result = CliRunner().invoke(app, ["token", "create", "--role", "admin"])
    assert result.exit_code == 0, result.output
    token = result.stdout.strip().splitlines()[-1]
    store = Store(f"sqlite:///{tmp_path}/alec.db")
    found = store.token_by_hash(hash_token(token))
    assert found is not None and found.role == "admin"
    bad = CliRunner().invoke(app, ["token", "create", "--role", "root"])
    assert bad.exit_code != 0
