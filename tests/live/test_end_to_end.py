"""Against a real service: `alec serve` with a temp SQLite database, one short
ALEC II experiment run by a real worker, and the live view behind `/live/`.

- a replay of each period from the checkpoint before it reproduces the stored indicators of
  that period bit for bit (the live session's own replay engine, fed through the REST API);
- headless Chromium opens `/live/`, sees the robot's pose change and the rule panel list rules;
- it follows the experiment page's "Live view ↗" link of trial 1 of an older experiment and
  reads what the live view shows: that experiment and trial, the step counter, the Plots tab's
  drawn series on a step axis that covers the replayed steps; `period=` and `step=` start there;
- an imported trial (no checkpoints) opened at a period is rebuilt by the server, then replayed
  from that period, and marked verified.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

from live.replay import Replay
from live.source import HttpSource
from tests.backend.test_server_restart import submit

from .conftest import free_port

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
BIN = Path(sys.executable).parent
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
PLAYWRIGHT = ROOT / "frontend" / "node_modules" / "playwright-core"
EXPERIMENT = {"preset": "alec-ii", "trials": 1, "steps": 8000, "period": 4000, "seed": 11}
"""Two periods: the live view opens at the checkpoint of period 0, 4,000 steps from the end
(13 s at its default 10× speed)."""
WATCHED = {"preset": "alec-ii", "trials": 2, "steps": 8000, "period": 2000, "seed": 5}
"""An older experiment with two trials, submitted first: the one the link test opens."""
SCREENSHOTS = ROOT / "artifacts" / "screenshots"


@dataclass
class Service:
    base: str
    token: str
    experiment: int
    log: Path
    watched: int
    """WATCHED's id (older than `experiment`, so not what the live view opens by default)."""


def _wait(what: str, check: object, timeout: float, log: Path) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if check():  # type: ignore[operator]
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.3)
    pytest.fail(f"timed out waiting for {what}; server log:\n{log.read_text()[-3000:]}")


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    tmp = tmp_path_factory.mktemp("live-service")
    port, live_port = free_port(), free_port()
    env = dict(
        os.environ,
        ALEC_DATABASE_URL=f"sqlite:///{tmp / 'alec.db'}",
        ALEC_DATA_DIR=str(tmp),
        ALEC_WORKERS="1",
        ALEC_CHECKPOINT_EVERY="1",
        ALEC_KEEP_CHECKPOINT_EVERY="1",
        ALEC_LIVE_PORT=str(live_port),
    )
    env.pop("ALEC_LIVE_TOKEN", None)
    cmd = [str(BIN / "alec"), "serve", "--host", "127.0.0.1", "--port", str(port)]
    log = tmp / "serve.log"
    with log.open("wb") as out:
        proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, cwd=tmp)
    base = f"http://127.0.0.1:{port}"
    try:
        _wait("the API", lambda: httpx.get(f"{base}/healthz").status_code == 200, 90, log)
        made = subprocess.run(
            [str(BIN / "alec"), "token", "create", "--role", "submit"],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        token = made.stdout.strip().splitlines()[-1]
        watched, exp_id = (submit(base, token, spec) for spec in (WATCHED, EXPERIMENT))
        for i in (watched, exp_id):
            _wait("the experiments", lambda i=i: _completed(base, i), 180, log)
        _wait("the live view", lambda: httpx.get(f"{base}/live/").status_code == 200, 90, log)
        yield Service(base, token, exp_id, log, watched)
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _completed(base: str, exp_id: int) -> bool:
    status = httpx.get(f"{base}/api/experiments/{exp_id}").json()["status"]
    assert status not in ("failed", "cancelled"), status
    return bool(status == "completed")


def test_replaying_a_period_reproduces_its_stored_indicators(service: Service) -> None:
    source = HttpSource(service.base)  # the service is on loopback: reads need no token
    exp = source.experiment(service.experiment)
    stored = source.periods(service.experiment, 0)
    checkpoints = source.checkpoints(service.experiment, 0)
    assert checkpoints == list(range(exp.n_periods))
    for p in range(exp.n_periods):
        blob = None if p == 0 else source.checkpoint(service.experiment, 0, p - 1)
        replay = Replay(exp, 0, blob)
        replay.advance(exp.period)
        [record] = replay.completed
        assert record.period == p
        for name in ("energy", "collisions", "distance", "distance_mm", "reinforcement"):
            assert record.values[name] == stored[p][name], (p, name)  # bit-identical


def _browser_ready() -> None:
    problems = []
    if not Path(CHROMIUM).exists():
        problems.append(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    if shutil.which("node") is None:
        problems.append("no node")
    if not PLAYWRIGHT.exists():
        problems.append(f"no {PLAYWRIGHT} (make setup-frontend)")
    if problems:
        message = "; ".join(problems)
        if os.environ.get("CI") == "true":
            pytest.fail(f"browser test under CI: {message}")
        pytest.skip(message)


@pytest.mark.browser
def test_a_browser_watches_the_robot_move_and_sees_the_rules(
    service: Service, tmp_path: Path
) -> None:
    _browser_ready()
    shot = tmp_path / "live.png"
    proc = subprocess.run(
        ["node", str(HERE / "browser.mjs"), f"{service.base}/live/", "--screenshot", str(shot)],
        capture_output=True,
        text=True,
        timeout=150,
    )
    assert proc.returncode == 0, proc.stderr
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "failure" not in seen, seen
    assert seen["status"] == 200
    assert "mm" in seen["pose1"] and seen["pose1"] != seen["pose2"], seen  # the robot moves
    assert seen["rules"] > 0 and seen["ruleRows"] == seen["rules"], seen  # ALEC II has rules
    # The table's visible caption agrees with the rows drawn under it (one rendering).
    caption = f"{seen['rules']} rules · {seen['matching']} match the current state (highlighted)"
    assert seen["header"] == caption, seen
    assert "running" in seen["behaviour"]
    assert shot.stat().st_size > 10_000
    if os.environ.get("ALEC_LIVE_SCREENSHOT"):
        shutil.copy(shot, os.environ["ALEC_LIVE_SCREENSHOT"])
        shutil.copy(tmp_path / "live-rules.png", os.environ["ALEC_LIVE_SCREENSHOT"] + ".rules.png")


def _watch(service: Service, shot: Path, *args: str) -> dict[str, object]:
    """What the live view shows (tests/live/follow_link.mjs), paused after a few seconds."""
    _browser_ready()
    proc = subprocess.run(
        ["node", str(HERE / "follow_link.mjs"), service.base, *args, "--screenshot", str(shot)],
        capture_output=True,
        text=True,
        timeout=200,
    )
    assert proc.returncode == 0, proc.stderr
    seen: dict[str, object] = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "failure" not in seen and not seen["errors"], seen
    return seen


def _shown_step(seen: dict[str, object]) -> int:
    m = re.match(
        r"step ([\d,]+) / ([\d,]+) · period \d+ · (?:paused|trial finished)", str(seen["status"])
    )
    assert m, seen["status"]
    return int(m.group(1).replace(",", ""))


def _legend(plot: dict[str, object]) -> dict[str, float]:
    """The plot's legend under the cursor ("step2,512", "energy0.273", …) as numbers."""
    out = {}
    for text in plot["legend"]:  # type: ignore[attr-defined]
        m = re.match(r"(.*?)(-?[\d,]+(?:\.\d+)?)$", text)
        assert m, plot["legend"]  # "--" means the cursor found no drawn point
        out[m.group(1)] = float(m.group(2).replace(",", ""))
    return out


def _check_plots(seen: dict[str, object], step: int) -> None:
    """Each plot drew its series, and the step under the cursor at the plot's left edge lies
    in the window the tab names, at or before the step counter."""
    m = re.search(r"steps ([\d,]+)–([\d,]+) of this trial", str(seen["window"]))
    assert m, seen["window"]
    lo, hi = (int(g.replace(",", "")) for g in m.groups())
    assert 0 <= lo <= step <= hi, (lo, step, hi)
    plots = seen["plots"]
    assert isinstance(plots, dict) and len(plots) == 3, plots
    for title, plot in plots.items():
        assert lo <= _legend(plot)["step"] <= step, (title, lo, plot, step)
        assert sum(plot["pixels"].values()) > 300, (title, plot)
    homeo = plots["homeostatic variables"]
    assert homeo["pixels"]["energy"] > 50, homeo  # energy changes in every trial
    assert 0.0 <= _legend(homeo)["energy"] <= 1.0, homeo


@pytest.mark.browser
def test_following_the_experiment_pages_live_link_shows_that_trial(
    service: Service, tmp_path: Path
) -> None:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    shot = SCREENSHOTS / "live-followed-link.png"
    seen = _watch(service, shot, "--experiment", str(service.watched), "--trial", "1")
    assert seen["linkText"] == "Live view ↗"
    assert str(seen["experiment"]).startswith(f"#{service.watched} "), seen["experiment"]
    assert seen["trial"] == "1"
    step = _shown_step(seen)
    assert 0 < step <= int(WATCHED["steps"])  # type: ignore[call-overload]
    _check_plots(seen, step)


@pytest.mark.browser
@pytest.mark.parametrize(("query", "first"), [("period=2", 4000), ("step=4500", 4500)])
def test_the_live_view_starts_at_the_period_or_step_asked_for(
    service: Service, tmp_path: Path, query: str, first: int
) -> None:
    shot = tmp_path / "live.png"
    url = f"/live/?experiment={service.watched}&trial=1&{query}"
    seen = _watch(service, shot, "--url", url, "--wait-ms", "1500")
    assert str(seen["experiment"]).startswith(f"#{service.watched} ") and seen["trial"] == "1"
    assert str(seen["start"]).startswith(f"Replaying trial 1 from step {first:,} "), seen
    step = _shown_step(seen)
    assert first <= step <= int(WATCHED["steps"]), (query, step)  # type: ignore[call-overload]
    _check_plots(seen, step)


@pytest.fixture(scope="module")
def imported(service: Service) -> int:
    """A small results document (alec-ii, 2 trials × 3 periods) imported: no checkpoints."""
    from agent.presets import get_preset
    from lab.results import ResultsDocument, run_experiment
    from lab.spec import ExperimentSpec

    spec = ExperimentSpec(controller=get_preset("alec-ii"), trials=2, steps=6000, period=2000)
    logs, _, sps = run_experiment(spec)
    r = httpx.post(
        f"{service.base}/api/experiments/import",
        json=ResultsDocument.from_run(spec, logs, sps, "alec-ii").dump(),
        headers={"Authorization": f"Bearer {service.token}"},
        timeout=60,
    )
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


@pytest.mark.browser
def test_an_imported_trial_is_rebuilt_then_replayed_from_the_period_asked_for(
    service: Service, imported: int
) -> None:
    base = f"{service.base}/api/experiments/{imported}/trials"
    assert httpx.get(f"{base}/1/checkpoints").json()["periods"] == []
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    shot = SCREENSHOTS / "live-imported-rebuilt.png"
    seen = _watch(service, shot, "--url", f"/live/?experiment={imported}&trial=1&period=1")
    assert str(seen["experiment"]).startswith(f"#{imported} ") and seen["trial"] == "1"
    assert str(seen["start"]).startswith("Replaying trial 1 from step 2,000 "), seen
    assert re.search(r"(verified|re-simulating): the", str(seen["status"])), seen["status"]
    step = _shown_step(seen)
    assert 2000 <= step <= 6000
    _check_plots(seen, step)
    deadline = time.monotonic() + 60
    while (t := httpx.get(base).json()["data"][1])["verification"] != "verified":
        assert time.monotonic() < deadline and t["verification"] == "resimulating", t
        time.sleep(0.5)
    assert httpx.get(f"{base}/1/checkpoints").json()["periods"][-1] == 2
    # the experiment page's trials table says so; trial 0 was not asked for, but the page's
    # rule set card may be asking for its rules right now (which starts its re-simulation)
    table = _watch(
        service,
        SCREENSHOTS / "experiment-imported-verified.png",
        "--experiment",
        str(imported),
        "--trials-table",
    )
    column = table["headers"].index("Verified")  # type: ignore[attr-defined]
    shown = [row[column] for row in table["rows"]]  # type: ignore[attr-defined]
    assert shown[1] == "verified" and re.fullmatch(r"—|re-simulating.*|verified", shown[0]), shown
