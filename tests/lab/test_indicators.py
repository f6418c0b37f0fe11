"""One definition of the indicators (`lab.indicators`): what the kernel writes is what it lists,
and every range, heading and label is read from it."""

from __future__ import annotations

import math

import numpy as np

from lab import accumulators
from lab.indicators import (
    INDICATOR_DEFS,
    INDICATORS,
    OPTIONAL_INDICATORS,
    RANGE_TOLERANCE,
    REQUIRED_INDICATORS,
    STORED_INDICATORS,
    indicator_ranges,
)
from lab.report import INDICATOR_AXES, TABLE_HEADINGS
from lab.results import ResultsPeriod


def test_the_kernel_writes_the_stored_indicators_in_their_order() -> None:
    acc = accumulators.new_accumulators(1)
    one = np.ones(1)
    accumulators.record_step(acc, one * 0.5, one * 0.25, np.zeros(1, bool), one, one, True)
    assert tuple(accumulators.period_values(acc, 0, 200.0)) == STORED_INDICATORS


def test_a_results_period_holds_the_stored_indicators_in_their_order() -> None:
    """`lab.results.ResultsPeriod` (the results file's period) has a field per stored indicator,
    in the worker's order, after its number; the optional ones may be absent."""
    assert tuple(ResultsPeriod.model_fields) == ("period", *STORED_INDICATORS)
    for name, f in ResultsPeriod.model_fields.items():
        assert f.is_required() == (name == "period" or name in REQUIRED_INDICATORS), name


def test_the_papers_indicators_and_what_every_file_has() -> None:
    assert INDICATORS == ("reinforcement", "energy", "distance", "collisions")
    assert REQUIRED_INDICATORS == ("energy", "distance", "collisions")
    assert set(OPTIONAL_INDICATORS) == {"reinforcement"}
    assert TABLE_HEADINGS["collisions"] == "Collisions (%)"
    assert INDICATOR_AXES["energy"] == "energy (mean level, 0–1)"


def test_the_checked_ranges_are_the_defined_ones() -> None:
    ranges = indicator_ranges(None)
    assert tuple(ranges) == STORED_INDICATORS
    for ind in INDICATOR_DEFS:
        lo, hi = ranges[ind.name]
        if ind.low is not None:
            assert lo == ind.low
        if ind.high is not None:
            assert hi == ind.high + RANGE_TOLERANCE  # a period mean's rounding
        elif ind.name != "reinforcement":
            assert hi == math.inf
