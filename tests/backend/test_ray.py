"""The Ray executor (a real local Ray) stores bit-identical indicators to the local one."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from backend.executors import LocalExecutor, RayExecutor
from tests.backend.helpers import Api, make_settings, start_api
from tests.backend.test_dispatch import stored

SPEC = {"preset": "alec-ii", "trials": 2, "steps": 3000, "period": 1000, "seed": 21}


@pytest.fixture(scope="module")
def ray_executor() -> Iterator[RayExecutor]:
    ex = RayExecutor(workers=1, object_store_memory=80 * 1024 * 1024)
    yield ex
    ex.shutdown()


@pytest.mark.slow
def test_ray_and_local_store_identical_indicators(
    tmp_path: Path, executor: LocalExecutor, ray_executor: RayExecutor
) -> None:
    results = []
    for name, ex in (("local", executor), ("ray", ray_executor)):
        settings = make_settings(
            f"sqlite:///{tmp_path / name}.db", tmp_path, executor=name, workers=1, batch_size=1
        )
        api: Api
        for api in start_api(settings, ex):  # type: ignore[arg-type]
            exp = api.create(SPEC)
            done = api.wait(exp["id"], timeout=180)
            assert done["status"] == "completed", done["error"]
            results.append(stored(api, done))
    assert results[0] == results[1]
    assert len(results[0]) == 2 * 3
