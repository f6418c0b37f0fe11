"""Tests of lab.paper and lab.report: reference values, loading results files, report output."""

from __future__ import annotations

import gzip
import json
import re
from pathlib import Path
from typing import Any

import matplotlib.image
import numpy as np
import pytest

from lab.paper import FIGURES, REFERENCE, TABLE_3, TABLE_4, TABLE_5, TABLES, Text, Value
from lab.report import PRESET_COLORS, ReportOptions, controller_color, load_results, write_report
from lab.results import ResultsFormatError
from lab.stats import summary

PRESETS = (
    "random",
    "ebii",
    "eb",
    "alec-i",
    "alec-ii",
    "alec-iii",
    "only-emotional",
    "only-cognitive",
    "no-learning",
    "lec",
    "ebii-no-state",
    "ebii-no-state-change",
    "ebii-no-prediction",
    "ebii-no-energy",
    "ebii-no-welfare",
    "ebii-no-activity",
    "ebii-switch-no-state-change",
    "ebii-switch-no-prediction",
    "ebii-switch-no-energy-prediction",
    "ebii-switch-no-activity-prediction",
)
PERIOD = 50_000


def results_doc(
    controller: str,
    *,
    trials: int = 12,
    periods: int = 12,
    level: float = 0.5,
    reinforcement: bool = True,
    seed: int = 0,
) -> dict[str, Any]:
    """A document in the `alec run --out` format with noisy curves around `level`."""
    rng = np.random.default_rng(seed)
    records = []
    for i in range(trials):
        rows = []
        for j in range(periods):
            row: dict[str, Any] = {
                "period": j,
                # a fraction: report refuses energies outside 0-1 (lab.indicators)
                "energy": float(np.clip(level + 0.02 * j + 0.05 * rng.standard_normal(), 0, 1)),
                "distance": float(1.6 + 0.1 * rng.standard_normal()),
                "distance_mm": 320.0,
                "collisions": float(abs(1.0 + 0.3 * rng.standard_normal())),
            }
            if reinforcement:
                row["reinforcement"] = float(level - 0.4 + 0.1 * rng.standard_normal())
            rows.append(row)
        records.append({"index": i, "seed": 1000 + i, "periods": rows})
    return {
        "controller": controller,
        "seed": seed,
        "steps": periods * PERIOD,
        "period": PERIOD,
        "summary_periods": 2,
        "spec": {},
        "trials": records,
        "summary": {},
    }


def write(path: Path, doc: dict[str, Any]) -> Path:
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


# --- the paper's values -------------------------------------------------------------------------


def test_every_preset_has_a_paper_row() -> None:
    assert set(REFERENCE) == set(PRESETS)


def test_transcribed_values() -> None:
    assert REFERENCE["ebii"][3].cells["energy"] == Value(0.61, 0.03)
    assert REFERENCE["random"][3].cells["collisions"] == Value(3.74, 0.16)
    assert REFERENCE["ebii-no-activity"][4].cells["distance"] == Value(0.33, 0.05)
    assert REFERENCE["lec"][5].cells["reinforcement"] == Value(-0.50, 0.04)
    assert REFERENCE["ebii-switch-no-prediction"][4].cells["collisions"] == Text("8 bumping")
    assert REFERENCE["ebii-switch-no-prediction"][4].cells["distance"] == Text("15 moving")
    assert REFERENCE["ebii-switch-no-activity-prediction"][4].cells["collisions"] == Text(
        "3 bumping"
    )
    assert REFERENCE["alec-iii"][5].cells["reinforcement"] == Text("—")
    assert "reinforcement" not in REFERENCE["ebii"][3].cells


def test_paper_tables_are_internally_consistent() -> None:
    # Spec §11.4: Table 5's "only emotional learning" row equals Table 3's EBII row, and EB is
    # identical in Tables 3 and 5.
    emotional = REFERENCE["only-emotional"][5].cells
    for ind, cell in REFERENCE["ebii"][3].cells.items():
        assert emotional[ind] == cell
    assert REFERENCE["eb"][3].cells.items() <= REFERENCE["eb"][5].cells.items()
    for table in TABLES:
        for row in table.rows:
            assert set(row.cells) == set(table.indicators), (table.number, row.label)
            assert row.section in table.sections
    assert [len(t.rows) for t in (TABLE_3, TABLE_4, TABLE_5)] == [3, 10, 8]
    assert all(set(f.presets) <= set(PRESETS) for f in FIGURES)


def test_every_preset_has_its_own_colour() -> None:
    assert set(PRESET_COLORS) == set(PRESETS)
    assert len(set(PRESET_COLORS.values())) == len(PRESETS)
    assert controller_color("my-variant") == controller_color("my-variant")
    assert re.fullmatch(r"#[0-9a-f]{6}", controller_color("my-variant"))


# --- loading --------------------------------------------------------------------------------


def test_load_results_reads_the_curves(tmp_path: Path) -> None:
    doc = results_doc("ebii", trials=3, periods=4)
    run = load_results(write(tmp_path / "r.json", doc))
    assert (run.controller, run.trials, run.periods, run.period, run.summary_periods) == (
        "ebii",
        3,
        4,
        PERIOD,
        2,
    )
    assert list(run.curves) == ["reinforcement", "energy", "distance", "collisions"]
    assert run.curves["energy"][2, 3] == doc["trials"][2]["periods"][3]["energy"]


def test_reinforcement_is_optional(tmp_path: Path) -> None:
    run = load_results(write(tmp_path / "r.json", results_doc("eb", reinforcement=False)))
    assert list(run.curves) == ["energy", "distance", "collisions"]


def _broken(kind: str) -> str:
    doc = results_doc("ebii", trials=3, periods=4)
    if kind == "no-trials":
        del doc["trials"]
    elif kind == "no-energy":
        del doc["trials"][1]["periods"][2]["energy"]
    elif kind == "partial-reinforcement":
        del doc["trials"][0]["periods"][1]["reinforcement"]
    elif kind == "ragged":
        doc["trials"][2]["periods"].pop()
    elif kind == "text-value":
        doc["trials"][0]["periods"][0]["collisions"] = "many"
    elif kind == "nan":
        doc["trials"][0]["periods"][0]["distance"] = float("nan")
    elif kind == "summary":
        doc["summary_periods"] = 9
    elif kind == "period-type":
        doc["period"] = "50k"
    return json.dumps(doc)


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("no-trials", "trials: Field required"),
        ("no-energy", "trials[1].periods[2].energy: Field required"),
        ("partial-reinforcement", "trials[0].periods[1].reinforcement: Field required"),
        ("ragged", "trials[2].periods: has 3 periods, trials[0] has 4"),
        ("text-value", "trials[0].periods[0].collisions: expected a number, got str"),
        ("nan", "trials[0].periods[0].distance: not a finite number"),
        ("summary", "summary_periods: must be in 1..4, got 9"),
        ("period-type", "period: expected an integer, got str"),
    ],
)
def test_load_results_names_file_and_key(tmp_path: Path, kind: str, message: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(_broken(kind), encoding="utf-8")
    with pytest.raises(ResultsFormatError) as info:
        load_results(path)
    assert str(info.value) == f"{path}: {message}" or str(info.value).startswith(
        f"{path}: {message}"
    )


def test_load_results_malformed_and_missing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"controller": "ebii",', encoding="utf-8")
    with pytest.raises(ResultsFormatError, match=re.escape(f"{bad}: not valid JSON")):
        load_results(bad)
    with pytest.raises(ResultsFormatError, match=re.escape(f"{tmp_path / 'no.json'}: cannot read")):
        load_results(tmp_path / "no.json")


def test_load_results_reads_gzip_compressed_files(tmp_path: Path) -> None:
    """The committed compact results (`results/…/*.json.gz`) load like the plain files."""
    doc = results_doc("ebii", trials=3, periods=4)
    packed = tmp_path / "r.json.gz"
    packed.write_bytes(gzip.compress(json.dumps(doc).encode()))
    run = load_results(packed)
    plain = load_results(write(tmp_path / "r.json", doc))
    assert (run.controller, run.trials, run.periods) == ("ebii", 3, 4)
    for name, curve in plain.curves.items():
        assert np.array_equal(run.curves[name], curve), name


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"{}", "cannot read (Not a gzipped file"),
        (gzip.compress(b'{"controller": "ebii"}' * 50)[:30], "cannot read (corrupt gzip data"),
        (gzip.compress(b"\xff\xfe"), "not UTF-8 text"),
        (gzip.compress(b"[1, 2]"), "the top level must be a JSON object"),
    ],
    ids=["not-gzip", "truncated", "not-utf8", "not-an-object"],
)
def test_load_results_names_a_bad_gzip_file(tmp_path: Path, data: bytes, message: str) -> None:
    path = tmp_path / "bad.json.gz"
    path.write_bytes(data)
    with pytest.raises(ResultsFormatError, match=re.escape(f"{path}: {message}")):
        load_results(path)


# --- the report -----------------------------------------------------------------------------


def _table_row(markdown: str, label: str, after: str = "## Tables") -> list[str]:
    """The cells of the first table row labelled `label` below the line `after`."""
    for line in markdown.split(after, 1)[1].splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0] == label:
            return cells
    raise AssertionError(f"no table row labelled {label!r}")


def _has_colour(image: np.ndarray, hex_colour: str, tolerance: float = 0.02) -> bool:
    rgb = np.array([int(hex_colour[i : i + 2], 16) / 255 for i in (1, 3, 5)])
    return bool(np.any(np.all(np.abs(image[..., :3] - rgb) < tolerance, axis=-1)))


def test_write_report_puts_paper_values_beside_ours(tmp_path: Path) -> None:
    ebii_doc = results_doc("ebii", level=0.55, seed=1)
    ebii = write(tmp_path / "ebii.json", ebii_doc)
    other = write(tmp_path / "mine.json", results_doc("my-variant", reinforcement=False, seed=2))
    report = write_report([ebii, other], tmp_path / "out")
    assert report == tmp_path / "out" / "report.md"
    text = report.read_text(encoding="utf-8")

    energy = np.array([[p["energy"] for p in t["periods"]] for t in ebii_doc["trials"]])
    ours = summary(energy, 2)
    row = _table_row(text, "EBII")
    # Controller | energy ours | energy paper | collisions ours | paper | distance ours | paper
    assert row[1] == f"{ours['mean']:.2f} ± {ours['ci95']:.2f}"
    assert row[2] == "0.61 ± 0.03"
    assert row[4] == "1.21 ± 0.39"
    assert row[6] == "1.68 ± 0.03"
    # Table 5's "only emotional learning" is EBII [PAPER Table 5 caption]: filled from the ebii run.
    emotional = _table_row(text, "Only emotional learning (ebii)")
    assert emotional[3] == row[1]  # Table 5: reinforcement, then energy
    assert emotional[2] == "0.17 ± 0.04"
    assert _table_row(text, "Random (not run)")[2] == "0.02 ± 0.01"
    assert "### Table 4" not in text  # no run fits Table 4
    mine = _table_row(text, "my-variant")
    assert mine[1] == "n/a"  # no reinforcement recorded
    assert re.fullmatch(r"\d\.\d\d ± \d\.\d\d", mine[2])

    figures = sorted((tmp_path / "out" / "figures").glob("*.png"))
    assert [f.name for f in figures] == ["overview.png"]
    for figure in figures:
        assert f"](figures/{figure.name})" in text
        assert figure.stat().st_size > 20_000
        image = matplotlib.image.imread(figure)
        assert image.shape[0] > 400
        assert image.shape[1] > 600
        assert float(np.var(image[..., :3])) > 1e-3
        assert _has_colour(image, PRESET_COLORS["ebii"])
        assert _has_colour(image, controller_color("my-variant"))


def test_write_report_draws_the_papers_figures_and_table_4(tmp_path: Path) -> None:
    paths = [
        write(tmp_path / "ebii.json", results_doc("ebii", seed=1)),
        write(tmp_path / "eb.json", results_doc("eb", reinforcement=False, level=0.6, seed=2)),
        write(tmp_path / "ab.json", results_doc("ebii-switch-no-prediction", level=0.0, seed=3)),
    ]
    text = write_report(paths, tmp_path / "out").read_text(encoding="utf-8")
    assert (tmp_path / "out" / "figures" / "figure-6.png").is_file()
    assert not (tmp_path / "out" / "figures" / "figure-7.png").exists()  # no alec-i run
    assert "![As the paper's Figure 6" in text
    row = _table_row(text, "Prediction — All")
    assert row[2] == "0.00 ± 0.00"
    assert row[4] == "8 bumping"
    assert row[6] == "15 moving"
    image = matplotlib.image.imread(tmp_path / "out" / "figures" / "figure-6.png")
    assert _has_colour(image, PRESET_COLORS["eb"])
    assert not _has_colour(image, PRESET_COLORS["ebii-switch-no-prediction"])


def test_write_report_single_trial_and_duplicate_names(tmp_path: Path) -> None:
    paths = [
        write(tmp_path / "a.json", results_doc("alec-ii", trials=1, seed=1)),
        write(tmp_path / "b.json", results_doc("alec-ii", seed=2)),
    ]
    text = write_report(paths, tmp_path / "out").read_text(encoding="utf-8")
    single = _table_row(text, "ALEC II (alec-ii (a.json))")
    assert single[1].endswith("(1 trial)")
    assert "±" in _table_row(text, "ALEC II (alec-ii (b.json))")[1]


def test_write_report_names_a_bad_file(tmp_path: Path) -> None:
    good = write(tmp_path / "ebii.json", results_doc("ebii"))
    bad = tmp_path / "bad.json"
    bad.write_text("{}", encoding="utf-8")
    with pytest.raises(ResultsFormatError, match=re.escape(f"{bad}: controller: Field required")):
        write_report([good, bad], tmp_path / "out")
    with pytest.raises(ValueError, match="no results files"):
        write_report([], tmp_path / "out")


def test_reproduction_report_has_end_states_verdicts_claims_and_notes(tmp_path: Path) -> None:
    """What `make reproduce` asks of `alec report`: a named file, its own figures directory, the
    end-state counts beside the paper's, the RANOVA verdicts, the claims and the discussion."""
    ablation = results_doc("ebii-switch-no-prediction", level=0.0, seed=3)
    ablation["end_states"] = {"moving": 4, "bumping": 1, "stationary": 7}
    paths = [
        write(tmp_path / "ebii.json", results_doc("ebii", level=0.6, seed=1)),
        write(tmp_path / "eb.json", results_doc("eb", reinforcement=False, level=0.2, seed=2)),
        write(tmp_path / "ab.json", ablation),
    ]
    options = ReportOptions(
        name="reproduction.md",
        figures="reproduction-figures",
        title="Reproduction",
        notes="Why we differ.",
        permutations=2000,
    )
    path = write_report(paths, tmp_path, options)
    text = path.read_text(encoding="utf-8")
    assert path == tmp_path / "reproduction.md" and text.startswith("# Reproduction\n")
    assert (tmp_path / "reproduction-figures" / "figure-6.png").is_file()
    assert "](reproduction-figures/figure-6.png)" in text
    ends = _table_row(text, "ebii-switch-no-prediction", after="### Table 4, end states")
    assert ends[1:] == ["12", "4", "1", "7", "8 bumping, 15 moving, 77 stationary"]
    energy = _table_row(text, "ebii vs eb", after="## Statistical comparisons")
    assert energy[1:5] == ["energy", "different (§5.4.1)", "**different**", "yes"]
    assert "1. **inconclusive** — EBII is close to EB" in text  # energy yes, the rest even
    assert "✓ ebii energy > eb" in text and "? ebii distance < eb" in text
    assert text.rstrip().endswith("## Discussion\n\nWhy we differ.")


def test_report_tabulates_trigger_rates_and_rule_counts(tmp_path: Path) -> None:
    """Issue 4 asks for the mean number of rules per trial beside Table 5."""
    alec = results_doc("alec-ii", trials=4, seed=4)
    for trial, (rate, rules) in zip(
        alec["trials"], [(18.0, 10), (20.0, 14), (19.0, 12), (23.0, 20)], strict=True
    ):
        trial["trigger_rate_per_1000"], trial["rules"] = rate, rules
    ebii = results_doc("ebii", trials=3, seed=5)
    for trial in ebii["trials"]:
        trial["trigger_rate_per_1000"] = 20.5
    old = results_doc("random", trials=3, seed=6)  # a file from before the fields existed
    paths = [write(tmp_path / f"{n}.json", d) for n, d in [("a", alec), ("e", ebii), ("r", old)]]
    loaded = load_results(paths[0])
    assert loaded.rules == (10, 14, 12, 20) and loaded.trigger_rates == (18.0, 20.0, 19.0, 23.0)
    assert load_results(paths[2]).rules is None
    text = write_report(paths, tmp_path, ReportOptions(permutations=200)).read_text("utf-8")
    after = "### Decisions and rules"
    ci = 1.96 * np.std([10, 14, 12, 20], ddof=1) / 2
    assert _table_row(text, "alec-ii", after=after)[1:] == [
        "20.0 ± 2.1",  # 1.96 · 2.16 / √4
        f"14.0 ± {ci:.1f}",
        "10–20",
    ]
    assert _table_row(text, "ebii", after=after)[1:] == ["20.5 ± 0.0", "—", "—"]
    assert "| random |" not in text.split(after)[1].split("##")[0]


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (None, "trials[2].rules: Field required"),
        ("many", "trials[1].rules: expected an integer, got str"),
        (-1, "trials[1].rules: must not be negative, got -1"),
        (3.5, "trials[1].rules: expected an integer, got float"),
    ],
)
def test_load_results_checks_rule_counts(tmp_path: Path, value: object, message: str) -> None:
    doc = results_doc("alec-ii", trials=3)
    doc["trials"][0]["rules"] = 5
    if value is not None:
        doc["trials"][1]["rules"] = value
        doc["trials"][2]["rules"] = 5
    else:
        doc["trials"][1]["rules"] = 5
    path = write(tmp_path / "bad.json", doc)
    with pytest.raises(ResultsFormatError, match=re.escape(f"{path}: {message}")):
        load_results(path)


def test_figure_bands_stay_inside_each_indicators_range() -> None:
    """Energy near 1 and collisions near 0 have CIs that reach past the range; the figure's
    band stops at the bound, while the table cell keeps the unclipped mean ± CI."""
    from matplotlib.figure import Figure

    from lab.report import Results, _ours, _plot_indicator
    from lab.stats import curve_stats

    rng = np.random.default_rng(0)
    curves = {
        "energy": np.array([[1.0] * 6] * 3 + [[0.8] * 6]),  # mean 0.95, CI ± 0.098
        "collisions": np.clip(rng.normal(0.3, 2.0, (4, 6)), 0.0, 100.0),
        "distance": np.clip(rng.normal(0.05, 0.3, (4, 6)), 0.0, None),
    }
    run = Results(Path("x.json"), "ebii", 1000, 2, curves)
    for indicator, (lo, hi) in {
        "energy": (0.0, 1.0),
        "collisions": (0.0, 100.0),
        "distance": (0.0, np.inf),
    }.items():
        stats = curve_stats(curves[indicator])
        edges = np.concatenate([stats.mean - stats.ci95, stats.mean + stats.ci95])
        assert edges.min() < lo or edges.max() > hi, indicator  # the raw band leaves the range
        ax = Figure().subplots()
        _plot_indicator(ax, [run], ["ebii"], indicator, 1.0)
        ys = np.concatenate([p.vertices[:, 1] for c in ax.collections for p in c.get_paths()])
        assert ys.min() >= lo and ys.max() <= hi, indicator
    cell = _ours(run, "energy")  # the table: unclipped
    mean, ci = (float(x) for x in cell.split(" ± "))
    assert mean + ci > 1.0
