"""Migration 0003 (period results' indicators as a JSON column) on SQLite and PostgreSQL: a
database made at the previous head, with data in it, upgrades in place and every stored float
reads back bit for bit."""

from __future__ import annotations

import json

from alembic import command
from alembic.config import Config
from sqlalchemy import text

from agent.presets import get_preset
from backend.store import MIGRATIONS, PeriodRow, Store
from lab.spec import ExperimentSpec

SPEC = ExperimentSpec(controller=get_preset("ebii"), trials=2, steps=3000, period=1000, seed=3)
AWKWARD = [0.1, 2 / 3, 1e-300, 5e-324, -0.0, 1.7976931348623157e308, 123456.789e-5, 0.0]
"""Floats whose text has to survive exactly (shortest repr, subnormal, signed zero, extremes)."""


def _at(store: Store, revision: str) -> None:
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    with store.engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, revision)


def _values(trial: int, period: int) -> dict[str, float]:
    x = AWKWARD[(trial * 3 + period) % len(AWKWARD)]
    return {"reinforcement": x, "energy": abs(x) % 1, "distance": 1 / (period + 3), "extra": -x}


def test_0003_keeps_the_period_results_of_a_database_at_0002(db_url: str) -> None:
    store = Store(db_url)
    try:
        _at(store, "0002")
        rec = store.create_experiment(SPEC, name="old", preset="ebii", code_version="0002")
        with store.engine.begin() as conn:  # as 0002's store wrote them: JSON text
            for t in range(SPEC.trials):
                for p in range(SPEC.n_periods):
                    conn.execute(
                        text(
                            "INSERT INTO period_results (experiment_id, trial_index, period, "
                            '"values") VALUES (:e, :t, :p, :v)'
                        ),
                        {"e": rec.id, "t": t, "p": p, "v": json.dumps(_values(t, p))},
                    )
        store.migrate()
        want = [(t, p, _values(t, p)) for t in range(SPEC.trials) for p in range(SPEC.n_periods)]
        got = store.period_results_raw(rec.id)
        assert [(t, p) for t, p, _ in got] == [(t, p) for t, p, _ in want]
        for (_, _, g), (_, _, w) in zip(got, want, strict=True):
            assert {k: float(v).hex() for k, v in g.items()} == {k: v.hex() for k, v in w.items()}
        assert store.trial_periods(rec.id, 1) == [(p, _values(1, p)) for p in range(3)]

        # and the new column takes new rows the same way
        new = store.create_experiment(SPEC, name="new", preset="ebii", code_version="0003")
        rows = [PeriodRow(t, 0, _values(t, 5)) for t in range(SPEC.trials)]
        store.record_event(new.id, rows, {}, (), 10)
        assert store.period_results_raw(new.id) == [(t, 0, _values(t, 5)) for t in range(2)]
        store.migrate()  # at head: nothing to do
    finally:
        store.dispose()
