"""The panels' HTML: what a person reads next to the arena."""

from __future__ import annotations

from live.panels import (
    PLOT_FAST_WINDOW,
    PLOT_MIN_WINDOW,
    PLOT_POINTS,
    PlotTrace,
    behaviour_html,
    events_html,
    homeostasis_html,
    plot_window,
    rules_html,
    status_html,
)
from live.replay import Replay, TriggerEvent
from live.session import Selection, start_checkpoint

from .conftest import ShortRun


def test_rule_table_highlights_the_matching_rules() -> None:
    inputs = dict.fromkeys(("energy", "welfare", "activity", "light", "obstacle"), 0.5)
    inputs["availability"] = 0.0
    cond = {n: [0.4, 0.6] for n in inputs} | {"availability": [0.0, 0.2]}
    rules = [
        {
            "id": 3,
            "condition": cond,
            "behaviour": "seek_light",
            "pm": 4.0,
            "nm": 1.0,
            "sr": 0.8,
            "matches": True,
        },
        {
            "id": 7,
            "condition": {n: [0.0, 1.0] for n in inputs} | {"energy": [0.8, 1.0]},
            "behaviour": "avoid_obstacles",
            "pm": 0.0,
            "nm": 2.0,
            "sr": 0.25,
            "matches": False,
        },
    ]
    out = rules_html(rules, inputs)
    assert 'data-rules="2"' in out
    assert out.count('class="alec-rule"') == 2
    assert out.count('data-matches="true"') == 1
    assert "1 match the current state" in out
    assert "0.4–0.6" in out and "4/1" in out and "0.80" in out
    assert "any" in out  # a full interval reads as 'any'


def test_no_cognitive_system_says_so() -> None:
    out = rules_html(None, {})
    assert 'data-rules="0"' in out and "no cognitive system" in out


def test_status_behaviour_homeostasis_events(short_run: ShortRun) -> None:
    replay = Replay(short_run.exp, 0, short_run.blobs[0][0])
    replay.advance(200)
    snap = replay.snapshot()
    status = status_html(snap, short_run.exp.steps, True, note="n", error="<bad>")
    assert 'id="alec-live-pose"' in status and "mm" in status
    assert f"step {snap.t:,}" in status and "&lt;bad&gt;" in status
    assert "playing" in status
    beh = behaviour_html(snap, replay.triggers)
    assert "rule bonus" in beh and snap.behaviour.replace("_", " ") in beh
    homeo = homeostasis_html(snap)
    assert all(n in homeo for n in ("energy", "welfare", "activity", "well-being"))
    events = events_html([TriggerEvent(12, ("energy to danger",), "seek_light", "wall_following")])
    assert "energy to danger" in events and "→" in events and "12" in events
    assert "no trigger yet" in events_html([])


def test_the_plot_trace_keeps_one_row_per_bin_on_a_fixed_window() -> None:
    trace = PlotTrace(plot_window(300.0), t=3_000, steps=10_000)
    assert trace.width == 6_000 and trace.bin == 15 and trace.window == (3_000.0, 9_000.0)
    for t in range(3_001, 9_000, 7):  # a replay drawn every 7 steps
        trace.add(t, (0.5, 1.0, 0.25), -0.2, (1, 0, 2))
    rows = trace.rows()
    assert len(rows) == PLOT_POINTS  # one row per 15-step bin
    assert list(rows[:, 0]) == sorted(rows[:, 0]) and rows[0, 0] >= 3_000
    assert list(rows[-1, 1:]) == [0.5, 1.0, 0.25, -0.2, 1, 0, 2]
    trace.add(9_004, (0.1, 0.2, 0.3), 0.0, (0, 0, 0))  # past the right edge: the window moves
    lo, hi = trace.window
    assert lo == 9_000 - 1_500 and hi == 10_000  # keeps a quarter; never past the trial's end
    assert trace.rows()[0, 0] >= lo and trace.rows()[-1, 0] == 9_004


def test_plot_windows_follow_the_speed() -> None:
    assert plot_window(30.0) == PLOT_MIN_WINDOW
    assert plot_window(3_000.0) == 60_000
    assert plot_window(float("inf")) == PLOT_FAST_WINDOW


def test_an_address_selection_and_its_start(short_run: ShortRun) -> None:
    sel = Selection.from_query({"experiment": "16", "trial": "5", "period": "2", "x": "y"})
    assert sel == Selection(16, 5, 2, None)
    assert sel.start_step(short_run.exp) == 2 * short_run.exp.period
    assert Selection.from_query({"trial": "-1", "step": "700"}) == Selection(None, None, None, 700)
    assert start_checkpoint([0, 1, 2, 3], 1000, 500) == 1  # period 1 ends at step 1000
    assert start_checkpoint([0, 1, 2, 3], 999, 500) == 0
    assert start_checkpoint([1, 3], 999, 500) == -1  # nothing before it: from step 0
