"""The per-period indicators: one definition that the runner's output, results files, the
report, the API's range checks and the dashboard's labels all read (§5.3, spec §9).

Reinforcement: mean φ over the steps of the period. Energy: mean energy level. Collisions: % of
steps with BUMP. Distance: the mean diagonal of the bounding box of the positions of each
`distance_window` steps, in the paper's unit and in mm (spec §3.2-3, D2). The kernel that
accumulates them in the hot loop is `lab.accumulators`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Final

if TYPE_CHECKING:
    import numpy as np

    from agent.spec import ControllerSpec


@dataclass(frozen=True)
class Indicator:
    """One per-period indicator."""

    name: str
    """Its key in a period's values (results files, the API, the database)."""
    unit: str
    """What its number measures, in words."""
    low: float | None
    """The smallest value a period can have (None: unbounded, or, for reinforcement, set by the
    controller: `indicator_ranges`)."""
    high: float | None
    """The largest value a period can have (None as for `low`)."""
    paper: str | None = None
    """Its column heading in the paper's Tables 3–5; None for an indicator the paper does not
    report."""
    title: str | None = None
    """The title of its figure (the paper's indicators only)."""
    optional: bool = False
    """Absent from every period of a controller without well-being φ (EB-less runs may omit it);
    every other indicator is in every period."""

    @property
    def axis(self) -> str:
        """The y-axis label of its figure: name and unit."""
        return f"{self.name} ({self.unit})"


INDICATOR_DEFS: Final = (
    Indicator(
        "reinforcement",
        "mean well-being φ per step",
        None,
        None,
        paper="Reinforcement",
        title="Reinforcement",
        optional=True,
    ),
    # [PAPER §5.3] the mean energy level, 0–1
    Indicator("energy", "mean level, 0–1", 0.0, 1.0, paper="Energy", title="Energy"),
    # a mean bounding-box diagonal: never negative
    Indicator("distance", "paper unit ≈ 200 mm", 0.0, None, paper="Distance", title="Distance"),
    Indicator("distance_mm", "mm", 0.0, None),
    Indicator("collisions", "% of steps", 0.0, 100.0, paper="Collisions (%)", title="Collisions"),
)
"""Every indicator a period stores, in the order a worker writes them."""
BY_NAME: Final = MappingProxyType({i.name: i for i in INDICATOR_DEFS})
STORED_INDICATORS: Final = tuple(i.name for i in INDICATOR_DEFS)
"""What a worker stores per trial × period and a results file's periods carry."""
INDICATORS: Final = tuple(i.name for i in INDICATOR_DEFS if i.paper is not None)
"""The paper's four per-period indicators (§5.3), in report order."""
REQUIRED_INDICATORS: Final = tuple(n for n in INDICATORS if not BY_NAME[n].optional)
"""The paper's indicators every results file has."""
OPTIONAL_INDICATORS: Final = frozenset(i.name for i in INDICATOR_DEFS if i.optional)
INDICATOR_RANGES: Final = MappingProxyType(
    {i.name: (i.low, i.high) for i in INDICATOR_DEFS if (i.low, i.high) != (None, None)}
)
"""The values each indicator can take (None: unbounded; reinforcement has no fixed range). A
CI band drawn past them (energy above 1, negative collisions) shows values no trial can have,
so figures clip their bands here; tables keep the unclipped mean ± CI."""


def clip_to_range(indicator: str, values: np.ndarray) -> np.ndarray:
    """`values` (band edges) clipped to the indicator's range; unchanged if it has none."""
    import numpy as np

    lo, hi = INDICATOR_RANGES.get(indicator, (None, None))
    return np.clip(values, lo, hi) if lo is not None or hi is not None else values


RANGE_TOLERANCE = 1e-9
"""Slack on the bounds below for the rounding of a period mean."""


def reinforcement_bound(controller: ControllerSpec | None) -> float:
    """The largest |φ| of Eq. 1 under a controller's goal system, so the largest |mean φ| of a
    period: |r_s| ≤ 1, each variable of H adds at most max|c_t|·w_h and c_p·|r_p|·w_h with
    |r_p| ≤ 1; EB's φ is ± the dominant emotion's intensity, in [−1, 1]. Without a controller,
    the bound the spec's field limits allow."""
    if controller is None:
        return 10.0 + 3 * (10.0 + 10.0)  # c_s ≤ 10, |c_t| ≤ 10, c_p ≤ 10, three w_h ≤ 1
    g = controller.goal
    if g.model == "eb":
        return 1.0
    c_t = max(
        abs(g.c_t_to_target),
        abs(g.c_t_to_danger),
        abs(g.c_t_target_to_recovery),
        abs(g.c_t_danger_to_recovery),
    )
    return g.c_s + (c_t + g.c_p) * sum(g.weights())


def indicator_ranges(controller: ControllerSpec | None) -> dict[str, tuple[float, float]]:
    """The closed range of each stored indicator: what import, `alec report` and `alec compare`
    accept (energy is a fraction, collisions a percentage of steps, distances are lengths)."""
    phi = reinforcement_bound(controller) + RANGE_TOLERANCE
    ranges = {"reinforcement": (-phi, phi)}
    for i in INDICATOR_DEFS:
        if i.name not in ranges:
            lo = -math.inf if i.low is None else i.low
            hi = math.inf if i.high is None else i.high + RANGE_TOLERANCE
            ranges[i.name] = (lo, hi)
    return ranges


def out_of_range(name: str, value: float, ranges: dict[str, tuple[float, float]]) -> str | None:
    """Why `value` cannot be indicator `name`, or None (unknown indicators are not checked)."""
    lo, hi = ranges.get(name, (-math.inf, math.inf))
    if lo <= value <= hi:
        return None
    low = lo + RANGE_TOLERANCE if lo < 0 else lo
    upper = "" if math.isinf(hi) else f" to {hi - RANGE_TOLERANCE:g}"
    return f"{value:g} is outside the range of {name} ({low:g}{upper or ' or more'})"
