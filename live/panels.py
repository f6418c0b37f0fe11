"""The GUI of one browser client: controls on the left, plots / rules / events on the right.

`Panels` creates every handle once; the `*_html` functions turn replay numbers into the HTML
those handles show (pure functions, unit-tested without a browser). Element ids starting with
`alec-live-` are stable hooks for tests and for people reading the page.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import viser
import viser.uplot as up

from agent.spec import BEHAVIOURS, INPUTS
from live.replay import Snapshot, TriggerEvent
from live.scene import BEHAVIOUR_RGB, STATE_RGB

SPEEDS: dict[str, float] = {
    "1× (30 steps/s)": 30.0,
    "10× (300 steps/s)": 300.0,
    "100× (3,000 steps/s)": 3000.0,
    "as fast as possible": float("inf"),
}
"""Playback speeds. Real time (1×) is defined as 30 simulator steps per second: at full speed
the Khepera moves 5 mm per step, so 1× is 150 mm/s and a corner-to-corner run (≈100 steps,
paper footnote 4) takes about 3 s."""
DEFAULT_SPEED = "10× (300 steps/s)"
PLOT_POINTS = 400
"""Points per plotted window: one per window/PLOT_POINTS steps."""
PLOT_SECONDS = 20.0
"""A window of the Plots tab spans this many seconds of playback at the chosen speed."""
PLOT_MIN_WINDOW = 1_000
"""The narrowest window (steps), so that slow speeds still show some history."""
PLOT_FAST_WINDOW = 50_000
"""The window at 'as fast as possible' (steps; one paper period)."""
PLOT_KEEP = 0.25
"""When the replay reaches a window's right edge, the next window keeps this share of it."""
STATE_NAMES = ("Target", "Recovery", "Danger")
VARIABLE_NAMES = ("energy", "welfare", "activity")
SHORT_INPUT = {
    "energy": "E",
    "welfare": "W",
    "activity": "A",
    "light": "L",
    "obstacle": "O",
    "availability": "Av",
}

_FONT = "font-family: ui-sans-serif, system-ui, sans-serif; font-size: 13px; line-height: 1.35;"
_TABLE = "border-collapse: collapse; width: 100%; font-variant-numeric: tabular-nums;"
_TD = "padding: 2px 5px; border-bottom: 1px solid #e4e4e4; text-align: right;"
_TH = "padding: 2px 5px; border-bottom: 2px solid #bbb; text-align: right; font-weight: 600;"


def _rgb(c: tuple[int, int, int]) -> str:
    return f"rgb({c[0]},{c[1]},{c[2]})"


def chip(text: str, colour: tuple[int, int, int]) -> str:
    return (
        f'<span style="background:{_rgb(colour)}; color:white; border-radius:4px; '
        f'padding:0 6px; font-weight:600; white-space:nowrap">{html.escape(text)}</span>'
    )


def behaviour_chip(name: str) -> str:
    return chip(name.replace("_", " "), BEHAVIOUR_RGB.get(name, (120, 120, 120)))


# --- HTML of the panels -----------------------------------------------------------------------


def status_html(
    snap: Snapshot | None, steps: int, playing: bool, note: str = "", error: str = ""
) -> str:
    """The pose line (`#alec-live-pose`) plus the source's last message."""
    parts = [f'<div style="{_FONT}">']
    if snap is None:
        parts.append('<div id="alec-live-pose">no trial loaded</div>')
    else:
        x, y, a = snap.pose
        state = "playing" if playing else "paused"
        if snap.t >= steps:
            state = "trial finished"
        parts.append(
            f"<div><b>step {snap.t:,}</b> / {steps:,} · period {snap.period} · {state}</div>"
            f'<div id="alec-live-pose" style="font-family: ui-monospace, monospace">'
            f"x {x:7.1f} mm · y {y:7.1f} mm · α {a:+.2f} rad</div>"
        )
    if note:
        parts.append(f'<div style="color:#555">{html.escape(note)}</div>')
    if error:
        parts.append(f'<div id="alec-live-error" style="color:#c0392b">{html.escape(error)}</div>')
    parts.append("</div>")
    return "".join(parts)


def behaviour_html(snap: Snapshot, triggers: int) -> str:
    """Current behaviour, steps since the last trigger, Q-values with the rule bonus."""
    rows = []
    current = snap.behaviour
    for i, name in enumerate(BEHAVIOURS):
        q, b = snap.q[i], snap.bonus[i]
        mark = "font-weight:700; background:#eef3ff;" if name == current else ""
        rows.append(
            f'<tr style="{mark}"><td style="{_TD} text-align:left">{behaviour_chip(name)}</td>'
            f'<td style="{_TD}">{q:+.3f}</td><td style="{_TD}">{b:+.3f}</td>'
            f'<td style="{_TD}">{q + b:+.3f}</td></tr>'
        )
    return (
        f'<div style="{_FONT}">'
        f'<div id="alec-live-behaviour">running {behaviour_chip(current)} · '
        f"{snap.since_trigger:,} steps since the last trigger · {triggers:,} triggers seen</div>"
        f'<table style="{_TABLE} margin-top:4px"><tr><th style="{_TH} text-align:left">'
        f'behaviour</th><th style="{_TH}">Q</th><th style="{_TH}">rule bonus</th>'
        f'<th style="{_TH}">Q + bonus</th></tr>{"".join(rows)}</table>'
        '<div style="color:#666; font-size:11px">Q-values and bonus at the last decision; '
        "selection is Boltzmann over Q + bonus.</div></div>"
    )


def homeostasis_html(snap: Snapshot) -> str:
    """Energy, welfare, activity as bars coloured by state, and the well-being φ."""
    rows = []
    for name, v, s in zip(VARIABLE_NAMES, snap.values, snap.states, strict=True):
        colour = STATE_RGB[s]
        width = max(0.0, min(1.0, v)) * 100
        rows.append(
            f'<tr><td style="{_TD} text-align:left; width:70px">{name}</td>'
            f'<td style="{_TD} width:52px">{v:.3f}</td>'
            f'<td style="{_TD} text-align:left"><div style="background:#e9e9e9; height:10px; '
            f'border-radius:3px"><div style="background:{_rgb(colour)}; width:{width:.1f}%; '
            f'height:10px; border-radius:3px"></div></div></td>'
            f'<td style="{_TD} width:80px">{chip(STATE_NAMES[s], colour)}</td></tr>'
        )
    ins = snap.inputs
    state = " · ".join(f"{n} {ins[n]:.2f}" for n in ("light", "obstacle", "availability"))
    return (
        f'<div style="{_FONT}"><table id="alec-live-homeostasis" style="{_TABLE}">'
        f"{''.join(rows)}</table>"
        f'<div style="margin-top:3px">well-being φ <b>{snap.phi:+.3f}</b> · {state}</div></div>'
    )


def _interval(lo: float, hi: float) -> str:
    if lo <= 0.0 and hi >= 1.0:
        return '<span style="color:#aaa">any</span>'
    return f'<span style="white-space:nowrap">{lo:.3g}–{hi:.3g}</span>'


def rules_html(rules: list[dict[str, Any]] | None, inputs: dict[str, float]) -> str:
    """The rule set as a table; rules whose condition contains the current state highlighted."""
    if rules is None:
        return (
            f'<div style="{_FONT}" id="alec-live-rules" data-rules="0">'
            "This controller has no cognitive system, so no rules.</div>"
        )
    head = "".join(f'<th style="{_TH}" title="{n}">{SHORT_INPUT.get(n, n)}</th>' for n in INPUTS)
    now = "".join(f'<td style="{_TD} color:#555">{inputs[n]:.2f}</td>' for n in INPUTS)
    rows = [
        f'<tr style="background:#f4f4f4"><td style="{_TD} text-align:left; color:#555">now</td>'
        f'{now}<td style="{_TD}"></td><td style="{_TD}"></td><td style="{_TD}"></td></tr>'
    ]
    matching = 0
    for r in rules:
        cond = r["condition"]
        cells = "".join(f'<td style="{_TD}">{_interval(*cond[n])}</td>' for n in INPUTS)
        style = ""
        if r.get("matches"):
            matching += 1
            style = "background:#fff1b8; font-weight:700;"
        rows.append(
            f'<tr class="alec-rule" data-matches="{str(bool(r.get("matches"))).lower()}" '
            f'style="{style}"><td style="{_TD} text-align:left">{r["id"]}</td>{cells}'
            f'<td style="{_TD} text-align:left">{behaviour_chip(str(r["behaviour"]))}</td>'
            f'<td style="{_TD}">{float(r["sr"]):.2f}</td>'
            f'<td style="{_TD}">{float(r["pm"]):.0f}/{float(r["nm"]):.0f}</td></tr>'
        )
    if not rules:
        rows.append(f'<tr><td colspan="10" style="{_TD} text-align:left">no rules yet</td></tr>')
    return (
        f'<div style="{_FONT}" id="alec-live-rules" data-rules="{len(rules)}">'
        f"<div>{len(rules)} rules · {matching} match the current state (highlighted)</div>"
        f'<table style="{_TABLE} font-size:12px"><tr><th style="{_TH} text-align:left">id</th>'
        f'{head}<th style="{_TH} text-align:left">behaviour</th><th style="{_TH}">SR</th>'
        f'<th style="{_TH}">PM/NM</th></tr>{"".join(rows)}</table>'
        '<div style="color:#666; font-size:11px">Condition intervals per input (E energy, '
        "W welfare, A activity, L light, O obstacle, Av availability); SR success rate, "
        "PM/NM positive/negative match counts.</div></div>"
    )


def events_html(events: Iterable[TriggerEvent]) -> str:
    """The trigger log, newest first: what fired, what was chosen."""
    rows = []
    for e in reversed(list(events)):
        what = ", ".join(e.events) if e.events else "interval"
        switch = behaviour_chip(e.behaviour)
        if e.behaviour != e.previous:
            switch = f"{behaviour_chip(e.previous)} → {switch}"
        rows.append(
            f'<tr><td style="{_TD} width:70px">{e.t:,}</td>'
            f'<td style="{_TD} text-align:left">{html.escape(what)}</td>'
            f'<td style="{_TD} text-align:left; white-space:nowrap">{switch}</td></tr>'
        )
    body = "".join(rows) or f'<tr><td style="{_TD} text-align:left">no trigger yet</td></tr>'
    return (
        f'<div style="{_FONT}" id="alec-live-events"><table style="{_TABLE} font-size:12px">'
        f'<tr><th style="{_TH}">step</th><th style="{_TH} text-align:left">events</th>'
        f'<th style="{_TH} text-align:left">selected</th></tr>{body}</table></div>'
    )


def set_value(handle: Any, value: Any) -> None:
    """Set a GUI input's value (viser's stubs type `value` as read-only on some handles)."""
    if handle.value != value:
        handle.value = value


# --- the handles ------------------------------------------------------------------------------


class Panels:
    """Every GUI handle of one client, created once."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.gui = gui
        gui.main_panel.dock_left()
        gui.main_panel.set_width(400)
        gui.add_markdown("**ALEC Lab · live view** — a deterministic replay of a stored trial")
        with gui.add_folder("Trial"):
            self.experiment = gui.add_dropdown("Experiment", ("(loading…)",))
            self.refresh = gui.add_button("Refresh experiments", icon=viser.Icon.REFRESH)
            self.trial = gui.add_number("Trial", 0, min=0, max=0, step=1)
            self.start = gui.add_slider(
                "Start at", 0, 1, 1, 0, hint="Stored checkpoints; 0 = the trial's step 0."
            )
            self.start_label = gui.add_markdown("")
            self.follow = gui.add_checkbox(
                "Follow newest", False, hint="Jump to each newer checkpoint of a running trial."
            )
            self.play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
            self.speed = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value=DEFAULT_SPEED)
        self.status = gui.add_html(status_html(None, 0, False))
        with gui.add_folder("Behaviour"):
            self.behaviour = gui.add_html("")
        with gui.add_folder("Homeostasis"):
            self.homeostasis = gui.add_html("")

        panel = gui.add_panel()
        panel.dock_right()
        panel.set_width(560)
        self.panel = panel
        x = np.array([0.0, 1.0])
        with panel.add_tab("Plots", viser.Icon.CHART_LINE):
            self.plot_h = gui.add_uplot(
                (x, x, x, x),
                (
                    up.Series(label="step"),
                    *(
                        up.Series(label=n, stroke=c, width=2)
                        for n, c in zip(VARIABLE_NAMES, VARIABLE_COLOURS, strict=True)
                    ),
                ),
                title="homeostatic variables",
                scales=_scales((0.0, 1.0), (0.0, 1.0)),
                padding=_PLOT_PADDING,
                aspect=2.2,
            )
            self.plot_states = gui.add_uplot(
                (x, x, x, x),
                (
                    up.Series(label="step"),
                    *(
                        up.Series(label=f"{n} state", stroke=c, width=2)
                        for n, c in zip(VARIABLE_NAMES, VARIABLE_COLOURS, strict=True)
                    ),
                ),
                title="their states",
                scales=_scales((0.0, 1.0), (-0.3, 2.3)),
                axes=(up.Axis(), up.Axis(splits=(0.0, 1.0, 2.0), values=STATE_NAMES, size=72)),
                padding=_PLOT_PADDING,
                aspect=3.2,
            )
            self.plot_now = gui.add_html("")
            self.plot_phi = gui.add_uplot(
                (x, x),
                (
                    up.Series(label="step"),
                    up.Series(label="well-being φ", stroke="#d84315", width=2),
                ),
                title="well-being φ (the reinforcement)",
                scales=_scales((0.0, 1.0), None),
                padding=_PLOT_PADDING,
                aspect=2.6,
            )
        self._window: tuple[float, float] = (0.0, 1.0)
        with panel.add_tab("Rules", viser.Icon.LIST_DETAILS):
            self.rules = gui.add_html(rules_html(None, dict.fromkeys(INPUTS, 0.0)))
        with panel.add_tab("Events", viser.Icon.BOLT):
            self.events = gui.add_html(events_html(()))
        self._shown: dict[int, str] = {}

    def set_html(self, handle: viser.GuiHtmlHandle, content: str) -> None:
        """Send new content only when it changed (keeps the websocket quiet)."""
        key = id(handle)
        if self._shown.get(key) != content:
            self._shown[key] = content
            handle.content = content

    def set_experiments(self, labels: Sequence[str], current: str | None) -> None:
        options = tuple(labels) or ("(no experiments)",)
        if tuple(self.experiment.options) != options:
            self.experiment.options = options
        value = current if current in options else options[0]
        set_value(self.experiment, value)

    def set_plots(self, trace: PlotTrace, states: Sequence[int]) -> None:
        """Draw the trace's rows on its window's fixed step axis."""
        buf = trace.rows()
        if len(buf) < 2:  # uPlot needs two points: hold the one we have for a step
            buf = np.zeros((1, TRACE_COLUMNS)) if len(buf) == 0 else buf
            buf = np.repeat(buf[:1], 2, axis=0)
            buf[1, 0] += 1
        cols = [np.ascontiguousarray(buf[:, k]) for k in range(TRACE_COLUMNS)]  # raw buffers
        window = trace.window
        if window != self._window:  # a new window: pin the step axis to it
            self._window = window
            self.plot_h.scales = _scales(window, (0.0, 1.0))
            self.plot_states.scales = _scales(window, (-0.3, 2.3))
            self.plot_phi.scales = _scales(window, None)
        self.plot_h.data = (cols[0], cols[1], cols[2], cols[3])
        # States are drawn a little apart so that equal states do not hide each other.
        self.plot_states.data = (cols[0], cols[5] - 0.12, cols[6], cols[7] + 0.12)
        self.plot_phi.data = (cols[0], cols[4])
        chips = " ".join(
            f"{n} {chip(STATE_NAMES[s], STATE_RGB[s])}"
            for n, s in zip(VARIABLE_NAMES, states, strict=True)
        )
        lo, hi = window
        self.set_html(
            self.plot_now,
            f'<div style="{_FONT}" id="alec-live-plot-window">states now: {chips}<br>'
            f"steps {lo:,.0f}–{hi:,.0f} of this trial, {trace.width // PLOT_POINTS:,} "
            "steps per point</div>",
        )


_PLOT_PADDING = (12, 24, 0, 0)
"""uPlot padding (top, right, bottom, left): room above the top tick's label."""
VARIABLE_COLOURS = ("#2e7d32", "#1565c0", "#8e24aa")
TRACE_COLUMNS = 8
"""step, energy, welfare, activity, φ, and the three states."""


def _scales(x: tuple[float, float], y: tuple[float, float] | None) -> dict[str, up.Scale]:
    """A fixed step axis (viser pins an x range given as a tuple, so streaming data never
    moves it; its automatic x range drifts away from the data as the window slides)."""
    scales = {"x": up.Scale(time=False, range=x)}
    if y is not None:
        scales["y"] = up.Scale(range=y)
    return scales


def plot_window(speed: float) -> int:
    """Steps one window of the Plots tab spans at `speed` steps/s."""
    if speed == float("inf"):
        return PLOT_FAST_WINDOW
    steps = int(speed * PLOT_SECONDS) // PLOT_POINTS * PLOT_POINTS
    return max(PLOT_MIN_WINDOW, steps)


class PlotTrace:
    """What the Plots tab shows: at most one row per `width / PLOT_POINTS` steps (the latest
    values in that bin) over a window [start, start + width) of the trial's steps. When the
    replay passes the right edge, the window moves on, keeping its last PLOT_KEEP share."""

    def __init__(self, width: int, t: int, steps: int) -> None:
        self.width = max(PLOT_POINTS, width // PLOT_POINTS * PLOT_POINTS)
        self.bin = self.width // PLOT_POINTS
        self.steps = steps
        """The trial's length: the axis never runs past its end."""
        self.start = t // self.bin * self.bin
        self._rows = np.zeros((PLOT_POINTS + 1, TRACE_COLUMNS))
        self._n = 0

    @property
    def window(self) -> tuple[float, float]:
        """The step axis: [start, start + width], cut at the trial's end."""
        end = min(self.start + self.width, max(self.steps, self.start + 1))
        return float(self.start), float(end)

    def add(self, t: int, values: Sequence[float], phi: float, states: Sequence[int]) -> None:
        """Record the state after `t` steps (a row replaces the last one in the same bin)."""
        if t >= self.start + self.width:
            self._move_on(t)
        row = (t, *values, phi, *states)
        if self._n and int(self._rows[self._n - 1, 0]) // self.bin == t // self.bin:
            self._rows[self._n - 1] = row
        elif self._n < len(self._rows):
            self._rows[self._n] = row
            self._n += 1

    def _move_on(self, t: int) -> None:
        keep = int(self.width * PLOT_KEEP) // self.bin * self.bin
        self.start = max(t // self.bin * self.bin - keep, 0)
        kept = self._rows[: self._n][self._rows[: self._n, 0] >= self.start]
        self._n = len(kept)
        self._rows[: self._n] = kept

    def rows(self) -> np.ndarray:
        """(k, TRACE_COLUMNS) rows in step order: step, energy, welfare, activity, φ, states."""
        return self._rows[: self._n]
