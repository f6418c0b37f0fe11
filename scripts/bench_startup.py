"""Start-up benchmarks (run: `.venv/bin/python scripts/bench_startup.py`; `make bench` does).

1. Commands that do not simulate: wall time of `alec --help`, `alec presets` and
   `alec serve --help` (fresh processes, median of a few). Target: < 1 s each.
2. `alec serve` from an empty data directory, without and with the committed reproduction
   (`--import results/gadanho2003*-*`, as `make run` does): time from spawning the process to
   the first 200 of /healthz and of /live/, and, with imports, until GET /api/experiments
   lists every imported experiment. Targets: /healthz < 2 s, /live/ < 5 s.
3. The first trial: `alec run` of one short ALEC II trial, wall time with numba's on-disk
   cache warm (the run before it fills the cache). Target: < 2 s.

Everything runs on this machine, against 127.0.0.1 only. No project module is imported here:
each measurement is a fresh process, as a user starts it.
"""

from __future__ import annotations

import argparse
import os
import resource
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
ALEC = [sys.executable, "-m", "cli.main"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def verdict(value: float, limit: float) -> str:
    return f"{'PASS' if value < limit else 'FAIL'} < {limit:g} s"


def wall(cmd: list[str]) -> float:
    return timed(cmd)[0]


def timed(cmd: list[str]) -> tuple[float, float]:
    """Wall time and CPU time (user + system, its children included) of running `cmd`. On a
    busy machine the CPU time is what the wall time would be on a quiet one."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    elapsed = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return elapsed, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process `pid` so far (not its children), from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


# -- 1. commands that do not simulate -------------------------------------------------------------


def bench_commands(reps: int) -> None:
    print(f"## commands that do not simulate (median of {reps} fresh processes)")
    for args in (["--help"], ["presets"], ["serve", "--help"]):
        runs = [timed([*ALEC, *args]) for _ in range(reps)]
        med = statistics.median(r[0] for r in runs)
        cpu = statistics.median(r[1] for r in runs)
        print(f"alec {' '.join(args):<12} {med:5.2f} s  (CPU {cpu:.2f} s)  {verdict(med, 1)}")


# -- 2. alec serve --------------------------------------------------------------------------------


def _first_ok(client: httpx.Client, url: str) -> bool:
    try:
        return client.get(url, timeout=1.0).status_code == 200
    except httpx.HTTPError:
        return False


def bench_serve(imports: list[Path], timeout: float = 180.0) -> dict[str, float]:
    """Seconds from spawning `alec serve` to each milestone (inf if it was not reached)."""
    with tempfile.TemporaryDirectory() as tmp:
        port, live_port = free_port(), free_port()
        env = {
            **os.environ,
            "ALEC_DATA_DIR": tmp,
            "ALEC_PORT": str(port),
            "ALEC_LIVE_PORT": str(live_port),
            "ALEC_WORKERS": "1",
        }
        env.pop("ALEC_DATABASE_URL", None)
        cmd = [*ALEC, "serve", *(a for d in imports for a in ("--import", str(d)))]
        expected = sum(len(list(d.glob("*.json.gz"))) if d.is_dir() else 1 for d in imports)
        base = f"http://127.0.0.1:{port}"
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            cmd,
            cwd=ROOT,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        found: dict[str, float] = {}
        try:
            with httpx.Client(base_url=base, trust_env=False) as client:
                while time.perf_counter() - t0 < timeout:
                    now = time.perf_counter() - t0
                    if "healthz" not in found and _first_ok(client, "/healthz"):
                        found["healthz"] = now
                        found["healthz_cpu"] = cpu_seconds(proc.pid)
                    if "healthz" in found and "live" not in found and _first_ok(client, "/live/"):
                        found["live"] = now
                    if "healthz" in found and expected and "imported" not in found:
                        try:
                            count = client.get("/api/experiments?limit=1").json()["count"]
                        except (httpx.HTTPError, ValueError, KeyError):
                            count = 0
                        if count >= expected:
                            found["imported"] = now
                    if "live" in found and (not expected or "imported" in found):
                        break
                    if proc.poll() is not None:
                        break
                    time.sleep(0.02)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=30)
    return {k: found.get(k, float("inf")) for k in ("healthz", "healthz_cpu", "live", "imported")}


def report_serve(label: str, runs: list[dict[str, float]], imported: int) -> None:
    h = statistics.median(r["healthz"] for r in runs)
    cpu = statistics.median(r["healthz_cpu"] for r in runs)
    lv = statistics.median(r["live"] for r in runs)
    print(
        f"alec serve {label}: /healthz {h:5.2f} s (server CPU {cpu:.2f} s)  {verdict(h, 2)};  "
        f"/live/ {lv:5.2f} s  {verdict(lv, 5)}",
        end="",
    )
    if imported:
        im = statistics.median(r["imported"] for r in runs)
        print(f";  all {imported} imported experiments listed after {im:.2f} s", end="")
    print()


# -- 3. the first trial ---------------------------------------------------------------------------


def bench_first_trial() -> None:
    cmd = [
        *ALEC,
        "run",
        "--controller",
        "alec-ii",
        "--trials",
        "1",
        "--steps",
        "2000",
        "--period",
        "1000",
        "--json",
    ]
    wall(cmd)  # fills numba's cache (if it was cold)
    runs = [timed(cmd) for _ in range(3)]
    med = statistics.median(r[0] for r in runs)
    cpu = statistics.median(r[1] for r in runs)
    print(
        f"first trial (alec run alec-ii, 1 × 2,000 steps, numba cache warm): {med:.2f} s "
        f"(CPU {cpu:.2f} s)  {verdict(med, 2)}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3, help="runs of each measurement")
    ap.add_argument("--skip-serve", action="store_true")
    ap.add_argument("--skip-trial", action="store_true")
    args = ap.parse_args()
    bench_commands(args.reps)
    if not args.skip_serve:
        dirs = sorted(ROOT.glob("results/gadanho2003*-*"))
        n = sum(len(list(d.glob("*.json.gz"))) for d in dirs)
        print(f"## alec serve from an empty data directory (median of {args.reps})")
        report_serve("(nothing to import)", [bench_serve([]) for _ in range(args.reps)], 0)
        report_serve(
            f"--import {' '.join(d.name for d in dirs)}",
            [bench_serve(dirs) for _ in range(args.reps)],
            n,
        )
    if not args.skip_trial:
        print("## first trial")
        bench_first_trial()


if __name__ == "__main__":
    main()
