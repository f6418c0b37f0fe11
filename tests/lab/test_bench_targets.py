"""Issue 16's targets read off `alec bench` rows (no timing is asserted: the rows are made up)."""

from __future__ import annotations

from typing import Any

from lab.bench_targets import CONTROLLERS, targets


def rows(n1: float, n100: float, n1000: float, naive: float, rss: float) -> list[dict[str, Any]]:
    modes = [("batched", 1, n1), ("batched", 100, n100), ("batched", 1000, n1000)]
    out = [
        {"mode": m, "trials": t, "trial_steps_per_s": v, "peak_rss_mb": rss} for m, t, v in modes
    ]
    return [*out, {"mode": "naive", "trials": 1, "trial_steps_per_s": naive, "peak_rss_mb": rss}]


def test_each_target_compares_its_measurement_with_its_bound() -> None:
    results = {
        "random": rows(60e3, 950e3, 900e3, 5e3, 200.0),  # 190× naive, 15.8× N = 1
        "ebii": rows(50e3, 590e3, 800e3, 4e3, 400.0),  # 590k < 600k
        "alec-ii": rows(50e3, 520e3, 700e3, 4e3, 2100.0),  # 520/950 = 0.547; RSS over 2 GB
    }
    got = {t.name: t for t in targets(results)}
    assert set(CONTROLLERS) == {name.split()[0] for name in got}
    assert got["random at N = 100"].met and got["random × naive"].measured == 190.0
    assert not got["ebii at N = 100"].met
    assert got["ebii × naive"].met and got["ebii × batched N = 1"].measured == 11.8
    assert got["alec-ii ÷ random at N = 100"].met
    assert round(got["alec-ii ÷ random at N = 100"].measured, 3) == 0.547
    assert not got["alec-ii peak RSS at N = 1,000"].met  # memory is an upper bound
