"""The paper's reference values: Tables 3, 4 and 5 of Gadanho (2003), keyed by preset name.

Every cell is the paper's mean ± 95 % CI half-width over 100 trials of each trial's mean over its
last 500,000 steps [PAPER §5.4], or the paper's text where it printed text (Table 4's trial counts
"8 bumping", "15 moving"; Table 5's "—" for reinforcement that is not comparable). An indicator
missing from a row was not reported (Tables 3 and 4 have no reinforcement column). Values are
transcribed from the paper text (/work/shared/paper, spec §11).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType


@dataclass(frozen=True)
class Value:
    """A numeric cell: mean ± 95 % CI half-width."""

    mean: float
    ci95: float


@dataclass(frozen=True)
class Text:
    """A cell the paper printed as text."""

    text: str


Cell = Value | Text


@dataclass(frozen=True)
class PaperRow:
    """One row of a paper table."""

    preset: str
    """The preset that reproduces the row."""
    label: str
    """The row label as printed in the paper."""
    cells: Mapping[str, Cell]
    """Indicator name → cell; indicators the table has no column for are absent."""
    section: str = ""
    """The sub-heading the row sits under (Table 4 has two)."""
    equivalent: tuple[str, ...] = ()
    """Other presets the paper states are the same controller (used when `preset` was not run)."""


@dataclass(frozen=True)
class PaperTable:
    """One of the paper's summary tables."""

    number: int
    caption: str
    indicators: tuple[str, ...]
    """Columns, in the paper's order."""
    rows: tuple[PaperRow, ...]
    sections: tuple[str, ...] = field(default=("",))
    """Row sub-headings in order ("" = none)."""


@dataclass(frozen=True)
class PaperFigure:
    """One of the paper's learning-curve figures: which controllers it overlays."""

    number: int
    caption: str
    presets: tuple[str, ...]


def _row(
    preset: str, label: str, section: str = "", equivalent: tuple[str, ...] = (), **cells: Cell
) -> PaperRow:
    return PaperRow(preset, label, MappingProxyType(dict(cells)), section, equivalent)


V = Value
NOT_COMPARABLE = Text("—")
"""[PAPER Table 5] "—": reinforcement of ALEC III and EB is not comparable (another reward)."""

TABLE_3 = PaperTable(
    number=3,
    caption="EBII compared with EB and a random controller",
    indicators=("energy", "collisions", "distance"),
    rows=(
        # [PAPER Table 3, row EBII]
        _row(
            "ebii", "EBII", energy=V(0.61, 0.03), collisions=V(1.21, 0.39), distance=V(1.68, 0.03)
        ),
        # [PAPER Table 3, row EB]
        _row("eb", "EB", energy=V(0.54, 0.01), collisions=V(2.14, 0.58), distance=V(1.98, 0.02)),
        # [PAPER Table 3, row Random] (35-step switching, fn 6)
        _row(
            "random",
            "Random",
            energy=V(0.02, 0.01),
            collisions=V(3.74, 0.16),
            distance=V(0.83, 0.01),
        ),
    ),
)

_REWARD = "Reinforcement independent of"
_SWITCH = "Behavior-switching independent of"

TABLE_4 = PaperTable(
    number=4,
    caption="Modifications of EBII",
    indicators=("energy", "collisions", "distance"),
    sections=(_REWARD, _SWITCH),
    rows=(
        # [PAPER Table 4, "Reinforcement independent of": State (c_s = 0)]
        _row(
            "ebii-no-state",
            "State (c_s = 0)",
            _REWARD,
            energy=V(0.42, 0.04),
            collisions=V(0.56, 0.12),
            distance=V(2.17, 0.01),
        ),
        # [PAPER Table 4, "Reinforcement independent of": State change (c_t(s_h) = 0)]
        _row(
            "ebii-no-state-change",
            "State change (c_t(s_h) = 0)",
            _REWARD,
            energy=V(0.57, 0.03),
            collisions=V(1.07, 0.29),
            distance=V(1.67, 0.03),
        ),
        # [PAPER Table 4, "Reinforcement independent of": Prediction (c_p = 0)]
        _row(
            "ebii-no-prediction",
            "Prediction (c_p = 0)",
            _REWARD,
            energy=V(0.62, 0.02),
            collisions=V(1.09, 0.39),
            distance=V(1.67, 0.03),
        ),
        # [PAPER Table 4, "Reinforcement independent of": Energy (H = {welfare, activity})]
        _row(
            "ebii-no-energy",
            "Energy (H = {welfare, activity})",
            _REWARD,
            energy=V(0.03, 0.01),
            collisions=V(0.30, 0.28),
            distance=V(2.08, 0.05),
        ),
        # [PAPER Table 4, "Reinforcement independent of": Welfare (H = {energy, activity})]
        _row(
            "ebii-no-welfare",
            "Welfare (H = {energy, activity})",
            _REWARD,
            energy=V(0.64, 0.02),
            collisions=V(2.89, 0.40),
            distance=V(2.01, 0.03),
        ),
        # [PAPER Table 4, "Reinforcement independent of": Activity (H = {energy, welfare})]
        _row(
            "ebii-no-activity",
            "Activity (H = {energy, welfare})",
            _REWARD,
            energy=V(0.68, 0.02),
            collisions=V(0.50, 0.24),
            distance=V(0.33, 0.05),
        ),
        # [PAPER Table 4, "Behavior-switching independent of": State change]
        _row(
            "ebii-switch-no-state-change",
            "State change",
            _SWITCH,
            energy=V(0.52, 0.04),
            collisions=V(2.67, 0.37),
            distance=V(2.03, 0.03),
        ),
        # [PAPER Table 4, "Behavior-switching independent of": Prediction, All] — text cells are
        # trial counts of end states (spec §11.2): 8 trials ended against a wall, 15 moving.
        _row(
            "ebii-switch-no-prediction",
            "Prediction — All",
            _SWITCH,
            energy=V(0.00, 0.00),
            collisions=Text("8 bumping"),
            distance=Text("15 moving"),
        ),
        # [PAPER Table 4, "Behavior-switching independent of": Prediction, Energy]
        _row(
            "ebii-switch-no-energy-prediction",
            "Prediction — Energy",
            _SWITCH,
            energy=V(0.00, 0.00),
            collisions=V(0.00, 0.00),
            distance=V(2.37, 0.00),
        ),
        # [PAPER Table 4, "Behavior-switching independent of": Prediction, Activity] — 3 trials
        # ended against a wall (spec §11.2).
        _row(
            "ebii-switch-no-activity-prediction",
            "Prediction — Activity",
            _SWITCH,
            energy=V(0.00, 0.00),
            collisions=Text("3 bumping"),
            distance=V(0.00, 0.00),
        ),
    ),
)

TABLE_5 = PaperTable(
    number=5,
    caption="ALEC versions, partial learning, EB and LEC",
    indicators=("reinforcement", "energy", "collisions", "distance"),
    rows=(
        # [PAPER Table 5, row ALEC I]
        _row(
            "alec-i",
            "ALEC I",
            reinforcement=V(0.22, 0.04),
            energy=V(0.63, 0.03),
            collisions=V(0.74, 0.20),
            distance=V(2.00, 0.03),
        ),
        # [PAPER Table 5, row ALEC II]
        _row(
            "alec-ii",
            "ALEC II",
            reinforcement=V(0.31, 0.02),
            energy=V(0.69, 0.01),
            collisions=V(0.74, 0.35),
            distance=V(1.78, 0.02),
        ),
        # [PAPER Table 5, row Only emotional learning] — the caption: "equivalent to the EBII
        # presented earlier"; its values equal Table 3's EBII row.
        _row(
            "only-emotional",
            "Only emotional learning",
            equivalent=("ebii",),
            reinforcement=V(0.17, 0.04),
            energy=V(0.61, 0.03),
            collisions=V(1.21, 0.39),
            distance=V(1.68, 0.03),
        ),
        # [PAPER Table 5, row Only cognitive learning] (printed "-0.00")
        _row(
            "only-cognitive",
            "Only cognitive learning",
            reinforcement=V(-0.00, 0.05),
            energy=V(0.48, 0.03),
            collisions=V(0.83, 0.38),
            distance=V(2.08, 0.02),
        ),
        # [PAPER Table 5, row No learning]
        _row(
            "no-learning",
            "No learning",
            reinforcement=V(-0.33, 0.04),
            energy=V(0.25, 0.03),
            collisions=V(1.20, 0.16),
            distance=V(1.84, 0.04),
        ),
        # [PAPER Table 5, row ALEC III]
        _row(
            "alec-iii",
            "ALEC III",
            reinforcement=NOT_COMPARABLE,
            energy=V(0.69, 0.01),
            collisions=V(0.55, 0.20),
            distance=V(1.75, 0.02),
        ),
        # [PAPER Table 5, row EB] (same values as Table 3)
        _row(
            "eb",
            "EB",
            reinforcement=NOT_COMPARABLE,
            energy=V(0.54, 0.01),
            collisions=V(2.14, 0.58),
            distance=V(1.98, 0.02),
        ),
        # [PAPER Table 5, row LEC]
        _row(
            "lec",
            "LEC",
            reinforcement=V(-0.50, 0.04),
            energy=V(0.09, 0.03),
            collisions=V(4.36, 0.57),
            distance=V(0.78, 0.03),
        ),
    ),
)

TABLES: tuple[PaperTable, ...] = (TABLE_3, TABLE_4, TABLE_5)
"""The paper's summary tables in order."""

FIGURES: tuple[PaperFigure, ...] = (
    # [PAPER §5.4.1, Figure 6 caption]
    PaperFigure(
        6, "EBII compared with EB; a random controller as baseline", ("ebii", "eb", "random")
    ),
    # [PAPER §5.4.2, Figure 7 caption]
    PaperFigure(7, "ALEC version I compared with EBII", ("alec-i", "ebii")),
    # [PAPER §5.4.2, Figure 8 caption]
    PaperFigure(8, "ALEC version II compared with EBII", ("alec-ii", "ebii")),
    # [PAPER §5.4.2, Figure 9 caption and the text above Table 5: the three partial variants]
    PaperFigure(
        9,
        "ALEC version II with different learning abilities on and off",
        ("alec-ii", "only-emotional", "only-cognitive", "no-learning"),
    ),
    # [PAPER §5.4.2, Figure 10 caption]
    PaperFigure(10, "ALEC version II compared with EB and LEC", ("alec-ii", "eb", "lec")),
    # [PAPER §5.4.2, Figure 11 caption]
    PaperFigure(11, "ALEC version II compared with version III", ("alec-ii", "alec-iii")),
)
"""The paper's learning-curve figures and the presets each one overlays."""


def _by_preset() -> Mapping[str, Mapping[int, PaperRow]]:
    index: dict[str, dict[int, PaperRow]] = {}
    for table in TABLES:
        for row in table.rows:
            index.setdefault(row.preset, {})[table.number] = row
    return MappingProxyType({k: MappingProxyType(v) for k, v in index.items()})


REFERENCE: Mapping[str, Mapping[int, PaperRow]] = _by_preset()
"""Preset name → {table number → the paper's row}. EB has rows in Tables 3 and 5."""


PAPER_END_STATES: Mapping[str, str] = MappingProxyType(
    {
        # [PAPER Table 4] read as trial counts per spec §11.2 [INFERRED from the caption]: most
        # trials stop in an isolated spot; "8 bumping" in the collisions column and "15 moving"
        # in the distance column.
        "ebii-switch-no-prediction": "8 bumping, 15 moving, 77 stationary",
        # [PAPER Table 4] "3 bumping" collisions, distance 0.00 ± 0.00: nobody moves at the end.
        "ebii-switch-no-activity-prediction": "3 bumping, 0 moving, 97 stationary",
        # [PAPER Table 4] collisions 0.00 ± 0.00, distance 2.37 ± 0.00: every trial keeps moving.
        "ebii-switch-no-energy-prediction": "100 moving",
    }
)
"""How the paper's trigger ablations ended, where Table 4 lets one tell (spec §11.2)."""
