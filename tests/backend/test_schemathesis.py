"""Property-based tests of the whole OpenAPI surface (schemathesis, ASGI transport, bounded
examples with a fixed seed, a submit token): no 5xx anywhere, responses conform to the
documented schemas and status codes (every status a route answers is documented)."""

from __future__ import annotations

from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error

from backend.executors import LocalExecutor
from backend.main import create_app
from backend.services import Services
from backend.store import PeriodRow
from tests.backend.helpers import add_token, make_settings

# JSON Schema cannot say "period divides steps" or "preset xor controller": such schema-valid
# bodies are rightly a 422, so 422 counts as an accepted answer to positive data.
CONFIG = schemathesis.Config.from_dict(
    {
        "checks": {
            "positive_data_acceptance": {
                "expected-statuses": ["2xx", "3xx", "401", "403", "404", "409", "422"]
            }
        }
    }
)
CALL_TIMEOUT_S = 60.0
"""A compare of experiment 1 with itself at the paper's 100,000 permutations takes ~10 s here."""
STREAMS = {"/api/events", "/api/experiments/{experiment_id}/events"}  # endless by design


def _seed(services: Services) -> None:
    """One completed experiment with results, so that reads of id 1 find data."""
    from agent.presets import get_preset
    from lab.spec import ExperimentSpec

    spec = ExperimentSpec(controller=get_preset("ebii"), trials=2, steps=2000, period=1000)
    exp = services.store.create_experiment(spec, name="seed", preset="ebii", code_version="t")
    for period in range(2):
        rows = [PeriodRow(t, period, {"energy": 0.5 + t, "reinforcement": 0.1}) for t in range(2)]
        services.store.record_event(exp.id, rows, {}, range(2) if period else (), 10)


@pytest.mark.slow
def test_no_server_errors(tmp_path: Path, executor: LocalExecutor) -> None:
    cfg = make_settings(f"sqlite:///{tmp_path / 'alec.db'}", tmp_path)
    services = Services(cfg, executor=executor, paused=True)
    services.start()
    try:
        _seed(services)
        headers = {"Authorization": f"Bearer {add_token(services.store, 'submit')}"}
        schema = schemathesis.openapi.from_asgi(
            "/openapi.json", create_app(cfg, services=services), config=CONFIG
        )
        failures: list[str] = []
        operations = 0
        for result in schema.get_all_operations():
            op = result.ok()
            if op.path in STREAMS:
                continue
            operations += 1

            @given(case=op.as_strategy())
            @settings(
                max_examples=12,
                deadline=None,
                derandomize=True,
                database=None,
                suppress_health_check=list(HealthCheck),
            )
            def run(case: schemathesis.Case) -> None:
                case.call_and_validate(
                    headers=headers, additional_checks=[not_a_server_error], timeout=CALL_TIMEOUT_S
                )

            try:
                run()
            except Exception as exc:  # collect every operation's problems, then fail once
                subs = getattr(exc, "exceptions", ())  # Hypothesis groups what it found
                detail = "\n".join(f"{type(e).__name__}: {e}" for e in subs) or str(exc)
                failures.append(f"{op.method.upper()} {op.path}: {detail}")
        assert operations >= 12
        assert not failures, "\n\n".join(failures)
    finally:
        services.stop()
