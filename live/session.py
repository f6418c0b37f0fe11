"""One browser client's session: its own replay, scene and GUI, driven by its own thread.

GUI callbacks only post commands; the session thread applies them between frames, advances the
replay by (speed × elapsed time) steps and redraws inside `client.atomic()`. Nothing is shared
between clients, so several browsers can watch different trials at once.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from lab.spec import ExperimentSpec
from live.panels import (
    DEFAULT_SPEED,
    SPEEDS,
    Panels,
    PlotTrace,
    behaviour_html,
    events_html,
    homeostasis_html,
    plot_window,
    rules_html,
    set_value,
    status_html,
)
from live.replay import Replay
from live.scene import ArenaScene
from live.source import CheckpointSource, ExperimentInfo, Rebuild, SourceError

log = logging.getLogger(__name__)

FPS = 25.0
"""Frames drawn per second per client."""
MAX_SPEED_BUDGET = 0.55
"""At 'as fast as possible', the share of each frame spent simulating."""
FOLLOW_POLL_S = 2.0
"""How often a following session asks for newer checkpoints."""
CHECKPOINTS_POLL_S = 5.0
"""How often the trial's list of stored checkpoints (the slider) is refreshed."""
REBUILD_POLL_S = 2.0
"""How often a session waiting for an imported trial's rebuilt checkpoints asks for progress."""
LIST_POLL_S = 30.0
"""How often the experiment list is refreshed (the Refresh button does it at once)."""
PLOT_EVERY = 5
"""Frames between plot updates (5 Hz at 25 fps)."""
RULES_EVERY = 10
"""Frames between rule-table updates."""


@dataclass(frozen=True)
class Selection:
    """What the page's address asked for (`?experiment=16&trial=5&period=3`, or `&step=S`);
    None: not asked, the defaults apply."""

    experiment: int | None = None
    trial: int | None = None
    period: int | None = None
    """Start at the first step of this period (0-based, as the API numbers periods)."""
    step: int | None = None
    """Start at this step (wins over `period`)."""

    @classmethod
    def from_query(cls, query: Mapping[str, str]) -> Selection:
        """Whole numbers ≥ 0 are taken; anything else is ignored (the proxy refuses it)."""

        def whole(name: str) -> int | None:
            raw = query.get(name, "")
            return int(raw) if raw.isdigit() else None

        return cls(whole("experiment"), whole("trial"), whole("period"), whole("step"))

    def start_step(self, exp: ExperimentSpec) -> int | None:
        """The step asked for, or None."""
        if self.step is not None:
            return self.step
        return None if self.period is None else self.period * exp.period


def start_checkpoint(periods: list[int], step: int, period_len: int) -> int:
    """The newest stored checkpoint from which `step` is still ahead (−1: step 0)."""
    before = [p for p in periods if (p + 1) * period_len <= step]
    return before[-1] if before else -1


def rebuild_note(r: Rebuild, period: int) -> str:
    """The status line while the server rebuilds an imported trial's checkpoints."""
    eta = "" if r.eta_seconds is None else f", about {math.ceil(r.eta_seconds):,} s left"
    return (
        f"rebuilding this imported trial's checkpoints: the server has re-simulated "
        f"{r.steps_done or r.periods_done * period:,} steps ({r.periods_done} of "
        f"{r.periods_total} periods{eta}); the replay jumps there when ready"
    )


def verdict_note(r: Rebuild) -> str:
    """What the re-simulation found, once it is over."""
    if r.verification == "mismatch":
        return f"mismatch: the re-simulation differs from the imported results at {r.detail}"
    if r.verification == "verified":
        return "verified: the re-simulation equals the imported results"
    return "re-simulating: the imported results are being compared as it goes"


def default_start(periods: list[int], n_periods: int) -> int:
    """Where a fresh session starts: the newest checkpoint that still has steps after it, else
    step 0 (−1)."""
    playable = [p for p in periods if p < n_periods - 1]
    return playable[-1] if playable else -1


class ClientSession:
    """The live view of one browser tab."""

    def __init__(
        self,
        client: viser.ClientHandle,
        source: CheckpointSource,
        selection: Selection | None = None,
    ) -> None:
        self.client = client
        self.source = source
        self.selection = selection or Selection()
        self.seek_to: int | None = None
        """A step the replay is fast-forwarding to (from the checkpoint before it)."""
        self.rebuild: Rebuild | None = None
        """The server re-simulating this (imported) trial to rebuild its checkpoints."""
        self.wanted: int | None = None
        """The start step asked for, kept while the checkpoints are being rebuilt."""
        self.panels = Panels(client.gui)
        self._lock = threading.Lock()
        self._pending: dict[str, Any] = {}
        self._stop = threading.Event()
        self.experiments: list[ExperimentInfo] = []
        self.exp_id: int | None = None
        self.exp: ExperimentSpec | None = None
        self.trial = 0
        self.starts: list[int] = [-1]
        """Start points of the slider: −1 (step 0) then the stored checkpoint periods."""
        self.loaded = -1
        """The period of the checkpoint the replay started from (−1: step 0)."""
        self.replay: Replay | None = None
        self.arena: ArenaScene | None = None
        self.playing = True
        self.speed = SPEEDS[DEFAULT_SPEED]
        self.follow = False
        self.note = ""
        self.error = ""
        self._carry = 0.0
        self.trace = PlotTrace(plot_window(self.speed), 0, 1)
        self._frame = 0
        self._last_t = -1
        self._last_events = -1
        self._wire()
        self.thread = threading.Thread(
            target=self._run, name=f"alec-live-client-{client.client_id}", daemon=True
        )
        self.thread.start()

    # --- commands from the GUI (any thread) ----------------------------------------------------

    def _post(self, kind: str, value: Any) -> None:
        with self._lock:
            self._pending[kind] = value

    def _wire(self) -> None:
        p = self.panels

        @p.experiment.on_update
        def _(event: viser.GuiEvent) -> None:
            if event.client is not None:
                self._post("experiment", p.experiment.value)

        @p.refresh.on_click
        def _(_: viser.GuiEvent) -> None:
            self._post("refresh", True)

        @p.trial.on_update
        def _(event: viser.GuiEvent) -> None:
            if event.client is not None:
                self._post("trial", int(p.trial.value))

        @p.start.on_update
        def _(event: viser.GuiEvent) -> None:
            if event.client is not None:
                self._post("start", int(p.start.value))

        @p.follow.on_update
        def _(event: viser.GuiEvent) -> None:
            if event.client is not None:
                self._post("follow", bool(p.follow.value))

        @p.play.on_click
        def _(_: viser.GuiEvent) -> None:
            self._post("toggle", True)

        @p.speed.on_update
        def _(event: viser.GuiEvent) -> None:
            if event.client is not None:
                self._post("speed", p.speed.value)

    def close(self) -> None:
        self._stop.set()
        if threading.current_thread() is not self.thread:
            self.thread.join(timeout=5)

    # --- the session thread --------------------------------------------------------------------

    def _run(self) -> None:
        try:
            self._guard(self._open)
            last = time.perf_counter()
            next_frame = last
            last_list = last_follow = last_checkpoints = last_rebuild = last
            while not self._stop.is_set():
                now = time.perf_counter()
                dt, last = min(now - last, 0.25), now
                self._guard(self._apply_pending)
                if self.follow and now - last_follow >= FOLLOW_POLL_S:
                    last_follow = now
                    self._guard(self._follow_newest)
                if self.rebuild is not None and now - last_rebuild >= REBUILD_POLL_S:
                    last_rebuild = now
                    self._guard(self._poll_rebuild)
                if now - last_list >= LIST_POLL_S:
                    last_list = now
                    self._guard(self._refresh_lists)
                elif now - last_checkpoints >= CHECKPOINTS_POLL_S and self.exp_id is not None:
                    last_checkpoints = now
                    self._guard(self._refresh_checkpoints)
                if self.seek_to is not None:
                    self._seek()
                elif self.replay is not None and self.playing and not self.replay.done:
                    self._step(dt)
                if self.replay is not None:
                    self._render()
                else:  # nothing to show yet: say why
                    self.panels.set_html(
                        self.panels.status, status_html(None, 0, False, self.note, self.error)
                    )
                next_frame += 1.0 / FPS
                pause = next_frame - time.perf_counter()
                if pause > 0:
                    self._stop.wait(pause)
                else:
                    next_frame = time.perf_counter()
        except Exception:  # a broken session must not take the server down
            log.exception("live session of client %s stopped", self.client.client_id)

    def _guard(self, fn: Any, *args: Any) -> None:
        """Run one command; a source failure is shown to the user, not raised."""
        try:
            fn(*args)
        except SourceError as e:
            self.error = str(e)
        except ValueError as e:  # e.g. a checkpoint of another spec
            self.error = f"cannot replay: {e}"

    def _seek(self) -> None:
        """Fast-forward toward `seek_to` for one frame's simulation budget."""
        r = self.replay
        if r is None or self.seek_to is None:
            self.seek_to = None
            return
        deadline = time.perf_counter() + MAX_SPEED_BUDGET / FPS
        while r.t < self.seek_to and time.perf_counter() < deadline:
            r.advance(min(100, self.seek_to - r.t))
        if r.t >= self.seek_to or r.done:
            self.seek_to = None
            self.note = ""
            self._new_trace()
            origin = (self.loaded + 1) * r.exp.period
            self._label_start(f"fast-forwarded from step {origin:,}")
        else:
            self.note = f"seeking to step {self.seek_to:,} ({r.t:,} reached)"

    def _new_trace(self) -> None:
        t = self.replay.t if self.replay is not None else 0
        steps = self.exp.steps if self.exp is not None else 1
        self.trace = PlotTrace(plot_window(self.speed), t, steps)

    def _step(self, dt: float) -> None:
        assert self.replay is not None
        if math.isinf(self.speed):
            deadline = time.perf_counter() + MAX_SPEED_BUDGET / FPS
            while time.perf_counter() < deadline and not self.replay.done:
                self.replay.advance(100)
            return
        self._carry += self.speed * dt
        n = int(self._carry)
        self._carry -= n
        if n:
            self.replay.advance(n)

    # --- applying commands ---------------------------------------------------------------------

    def _apply_pending(self) -> None:
        with self._lock:
            pending, self._pending = self._pending, {}
        if pending.pop("refresh", False):
            self._refresh_lists()
        if "experiment" in pending:
            exp_id = self._id_of(pending.pop("experiment"))
            if exp_id is not None and exp_id != self.exp_id:
                self._select_experiment(exp_id)
        if "trial" in pending:
            self._select_trial(pending.pop("trial"))
        if "start" in pending:
            i = min(max(pending.pop("start"), 0), len(self.starts) - 1)
            self._set_follow(False)
            self._load(self.starts[i])
        if "follow" in pending:
            self._set_follow(pending.pop("follow"))
            if self.follow:
                self._follow_newest(force=True)
        if pending.pop("toggle", False):
            self._set_playing(not self.playing)
        if "speed" in pending:
            self.speed = SPEEDS.get(pending.pop("speed"), self.speed)
            self._carry = 0.0
            self._new_trace()

    def _id_of(self, label: str) -> int | None:
        return next((e.id for e in self.experiments if e.label == label), None)

    def _open(self) -> None:
        """First load: what the address asked for, else the newest running experiment
        (followed), else the newest one."""
        self.experiments = self.source.experiments()
        if self.selection.experiment is not None and self._open_selection():
            return
        running = [e for e in self.experiments if e.status == "running"]
        pick = running[0] if running else (self.experiments[0] if self.experiments else None)
        self.panels.set_experiments(
            [e.label for e in self.experiments], pick.label if pick else None
        )
        if pick is None:
            self.note = "no experiments yet: submit one, then press Refresh"
            return
        self._select_experiment(pick.id, follow=bool(running))

    def _open_selection(self) -> bool:
        """Open the experiment, trial and start the address asked for; False (with the reason
        shown) when the experiment does not exist."""
        sel = self.selection
        assert sel.experiment is not None
        try:
            exp = self.source.experiment(sel.experiment)
        except SourceError as e:
            self.error = f"experiment {sel.experiment} cannot be opened ({e}); showing the newest"
            return False
        if all(e.id != sel.experiment for e in self.experiments):  # older than the list
            info = ExperimentInfo(sel.experiment, f"experiment {sel.experiment}", None, "?", 1)
            self.experiments.append(info)
        label = next(e.label for e in self.experiments if e.id == sel.experiment)
        self.panels.set_experiments([e.label for e in self.experiments], label)
        trial, problem = sel.trial or 0, ""
        if trial >= exp.trials:
            problem = f"trial {trial} does not exist (trials 0–{exp.trials - 1}); showing 0"
            trial = 0
        self.trial = trial
        self._select_experiment(sel.experiment)
        start = sel.start_step(exp)
        if start is not None and start >= exp.steps:
            problem = (
                f"step {start:,} is past the trial's end ({exp.steps:,} steps, periods "
                f"0–{exp.n_periods - 1})"
            )
        elif start is not None and self.rebuild is not None:
            self.wanted = start  # opened there once the rebuild has passed it
        elif start is not None:
            self._open_at(start)
        self.error = problem
        return True

    def _open_at(self, start: int | None) -> None:
        """Replay from `start` (the checkpoint before it, then fast-forward), or from the
        default start (None)."""
        assert self.exp is not None
        if start is None:
            self._load(default_start(self.starts[1:], self.exp.n_periods))
            return
        self._load(start_checkpoint(self.starts[1:], start, self.exp.period))
        assert self.replay is not None
        if start > self.replay.t:
            self.seek_to = start

    def _poll_rebuild(self) -> None:
        """Follow the server's rebuild; open the view once the checkpoint it needs exists."""
        if self.exp is None or self.exp_id is None or self.rebuild is None:
            return
        r = self.source.rebuild(self.exp_id, self.trial)
        period = self.exp.period
        passed = self.wanted is not None and r.periods_done * period > self.wanted
        if r.running and not passed:
            self.rebuild = r
            self.note = rebuild_note(r, period)
            return
        self.rebuild = None
        self._set_starts(self.source.checkpoints(self.exp_id, self.trial))
        self._open_at(self.wanted)
        self.wanted = None
        self.note = verdict_note(r)

    def _refresh_lists(self) -> None:
        self.experiments = self.source.experiments()
        current = next((e.label for e in self.experiments if e.id == self.exp_id), None)
        self.panels.set_experiments([e.label for e in self.experiments], current)
        if self.exp is None and self.experiments:
            self._select_experiment(self.experiments[0].id)
        elif self.exp_id is not None:
            self._refresh_checkpoints()

    def _refresh_checkpoints(self) -> None:
        if self.exp_id is not None:
            self._set_starts(self.source.checkpoints(self.exp_id, self.trial))

    def _select_experiment(self, exp_id: int, follow: bool = False) -> None:
        exp = self.source.experiment(exp_id)
        self.exp_id, self.exp = exp_id, exp
        if self.arena is None or self.arena.spec != exp.world:
            if self.arena is not None:
                self.arena.remove()
            self.arena = ArenaScene(self.client.scene, exp.world)
            position, look_at = self.arena.camera()
            self.client.camera.position = position
            self.client.camera.look_at = look_at
        self.panels.trial.max = exp.trials - 1
        self.trial = min(self.trial, exp.trials - 1)
        set_value(self.panels.trial, self.trial)
        self._select_trial(self.trial, follow=follow)

    def _select_trial(self, trial: int, follow: bool | None = None) -> None:
        if self.exp is None or self.exp_id is None:
            return
        self.trial = min(max(int(trial), 0), self.exp.trials - 1)
        self._set_starts(self.source.checkpoints(self.exp_id, self.trial))
        self.rebuild, self.wanted = None, None
        if len(self.starts) == 1:  # no checkpoint: maybe an imported trial the server rebuilds
            rebuild = self.source.rebuild(self.exp_id, self.trial)
            self.rebuild = rebuild if rebuild.running else None
        if follow is not None:
            self._set_follow(follow)
        if self.follow:
            self._follow_newest(force=True)
        else:
            self._load(default_start(self.starts[1:], self.exp.n_periods))

    def _set_starts(self, periods: list[int]) -> None:
        starts = [-1, *periods]
        if starts == self.starts and self.panels.start.max == max(1, len(starts) - 1):
            return
        self.starts = starts
        s = self.panels.start
        s.max = max(1, len(starts) - 1)
        s.disabled = len(starts) < 2
        if self.loaded in starts:
            set_value(s, starts.index(self.loaded))

    def _set_follow(self, follow: bool) -> None:
        self.follow = follow
        set_value(self.panels.follow, follow)

    def _set_playing(self, playing: bool) -> None:
        self.playing = playing
        self.panels.play.label = "Pause" if playing else "Play"
        self.panels.play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY

    def _follow_newest(self, force: bool = False) -> None:
        """Jump to the newest checkpoint when it lies ahead of what is being shown. The final
        checkpoint (the trial's end state, nothing left to play) is never jumped to: a trial
        that has finished keeps playing from the last checkpoint before its end."""
        if self.exp is None or self.exp_id is None:
            return
        self._set_starts(self.source.checkpoints(self.exp_id, self.trial))
        newest = default_start(self.starts[1:], self.exp.n_periods)
        ahead = self.replay is None or (newest + 1) * self.exp.period > self.replay.t
        if force or (ahead and newest != self.loaded):
            self._load(newest)

    def _load(self, period: int) -> None:
        """Start the replay from the checkpoint of `period` (−1: from step 0)."""
        assert self.exp is not None and self.exp_id is not None
        blob = None if period < 0 else self.source.checkpoint(self.exp_id, self.trial, period)
        self.replay = Replay(self.exp, self.trial, blob)
        self.loaded = period
        self.error = ""
        self.seek_to = None
        self._new_trace()
        self._carry = 0.0
        self._last_t = self._last_events = -1
        if period in self.starts:
            set_value(self.panels.start, self.starts.index(period))
        self._label_start("the trial's start" if period < 0 else "a stored checkpoint")
        self.note = "following the newest checkpoint" if self.follow else ""
        self._render(force=True)

    # --- drawing -------------------------------------------------------------------------------

    def _label_start(self, how: str) -> None:
        """Say where the replay started, in steps and periods (#alec-live-start)."""
        assert self.replay is not None and self.exp is not None
        at = self.replay.t
        self.panels.start_label.content = (
            f'<span id="alec-live-start">Replaying trial {self.trial} from step {at:,} '
            f"(period {min(at, self.exp.steps - 1) // self.exp.period}, {how}).</span> "
            f"Slider: 0 = step 0, k = the k-th of {len(self.starts) - 1} stored checkpoints."
        )

    def _render(self, force: bool = False) -> None:
        r, arena, p = self.replay, self.arena, self.panels
        if r is None or arena is None or self.exp is None:
            return
        self._frame += 1
        snap = r.snapshot()
        w = r.world
        stepped = r.stepped
        with self.client.atomic():
            arena.update(
                pose=snap.pose,
                behaviour=snap.behaviour,
                bump=snap.bump,
                prox=w.obs.prox[0] if stepped else np.zeros(8),
                light=w.obs.light[0] if stepped else np.zeros(8),
                src=w.src[0],
                trail_mm=r.trail_points(),
                energy=snap.energy,
                energy_state=snap.states[0],
                clock=time.monotonic(),
            )
            p.set_html(
                p.status, status_html(snap, self.exp.steps, self.playing, self.note, self.error)
            )
            p.set_html(p.behaviour, behaviour_html(snap, r.triggers))
            p.set_html(p.homeostasis, homeostasis_html(snap))
            if r.t != self._last_t and self.seek_to is None:
                self._last_t = r.t
                self.trace.add(r.t, snap.values, snap.phi, snap.states)
            if force or self._frame % PLOT_EVERY == 0:
                p.set_plots(self.trace, snap.states)
            if force or self._frame % RULES_EVERY == 0:
                p.set_html(p.rules, rules_html(r.rules(), snap.inputs))
            if r.triggers != self._last_events:
                self._last_events = r.triggers
                p.set_html(p.events, events_html(r.events))
