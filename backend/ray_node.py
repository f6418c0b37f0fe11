"""A Ray node that this process starts, bound to loopback, and that goes when this process goes.

`RayNode` runs `ray start` (without `--block`) under a small watchdog, this module run as
`python -m backend.ray_node`. The watchdog leads a new session, so `ray start` and everything it
spawns (GCS, raylet, their agents, every Ray worker) are in its session and nothing else is (the
raylet puts each worker in a process group of its own, but not in a session of its own). Its
stdin is a pipe whose only write end this process holds: when the pipe closes — a clean `stop()`,
or this process killed with SIGKILL — the watchdog sends SIGTERM to every other process of the
session, SIGKILL to what is left after a grace period, and removes the node's temporary
directory. Ray's own
parent-death handling is not enough here: after a SIGKILL of the process that called `ray.init()`
its dashboard and runtime-env agents outlive it by about a minute.

`start_local_head` is the service's own head (`ALEC_EXECUTOR=ray` without `RAY_ADDRESS`). Ray
2.60.1 rewrites the address `127.0.0.1` — `ray start --node-ip-address`, `ray.init(address=)` and
`ray.init(_node_ip_address=)` alike — to the machine's outward IP unless
`RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0` (`ray._private.services.resolve_ip_for_localhost`), and its
servers bind the node address. With the switch, in the head's environment and in the process that
connects to it (`LocalHead.client_env`), every listener is on 127.0.0.1 — and the cluster is one
node, since `ray start --address` refuses to join a worker node in that mode. The head also
requires Ray's token authentication, with a token of its own (a 0600 file in its directory) unless
`RAY_AUTH_TOKEN_PATH` names one: another local user cannot submit code to it.

Both settings are read by Ray once, when it is imported: the connecting process must take
`client_env` into its environment before `import ray`.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

LOOPBACK = "127.0.0.1"
LOOPBACK_ONLY_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
"""Ray's local-only switch (its default on macOS and Windows): `127.0.0.1` stays `127.0.0.1`."""

_READY = "ready"
_GRACE_S = 5.0


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def session_members(sid: int) -> list[int]:
    """Live (not zombie) processes of session `sid`, read from /proc."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        # pid (comm) state ppid pgrp session ...: comm may hold spaces, so split after its ")".
        fields = stat[stat.rindex(")") + 2 :].split()
        if fields[0] != "Z" and int(fields[3]) == sid:
            pids.append(int(entry.name))
    return pids


class RayNode:
    """`ray start ARGS` in a session of its own, stopped with this object or this process."""

    def __init__(
        self,
        args: Sequence[str],
        *,
        env: dict[str, str] | None = None,
        temp_dir: Path | None = None,
        timeout: float = 180.0,
    ) -> None:
        self.temp_dir = temp_dir or Path(tempfile.mkdtemp(prefix="alec-ray-"))
        """Ray's `--temp-dir` (sessions, logs, sockets); removed when the node stops."""
        self.log = self.temp_dir / "ray-start.log"
        command = [
            sys.executable,
            "-c",
            "from ray.scripts.scripts import main; main()",
            "start",
            *args,
            f"--temp-dir={self.temp_dir}",
            "--disable-usage-stats",
        ]
        with self.log.open("ab") as log:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "backend.ray_node", str(self.temp_dir), *command],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=log,
                env={**os.environ, **(env or {})},
                start_new_session=True,
            )
        self.sid = self._proc.pid
        """The watchdog's pid, which is the node's session (and the process group of all but
        the Ray workers, which the raylet puts in groups of their own)."""
        assert self._proc.stdout is not None
        ready, _, _ = select.select([self._proc.stdout], [], [], timeout)
        line = self._proc.stdout.readline().decode().strip() if ready else "timed out"
        if line != _READY:
            tail = self._log_tail()  # before stop() removes the directory
            self.stop()
            raise RuntimeError(f"ray start failed ({line}); its log:\n{tail}")

    def _log_tail(self) -> str:
        with contextlib.suppress(OSError):
            return "\n".join(self.log.read_text(errors="replace").splitlines()[-30:])
        return "(no log)"

    def pids(self) -> list[int]:
        """The node's live processes (the watchdog excluded)."""
        return [p for p in session_members(self.sid) if p != self.sid]

    def stop(self, timeout: float = 30.0) -> None:
        """Close the watchdog's pipe and wait until it has taken the node down."""
        if self._proc.stdin is not None and not self._proc.stdin.closed:
            with contextlib.suppress(OSError):
                self._proc.stdin.close()
        try:
            self._proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:  # the watchdog is stuck: take the session down here
            for pid in session_members(self.sid):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            self._proc.wait(timeout=timeout)
        if self._proc.stdout is not None:
            self._proc.stdout.close()


@dataclass(frozen=True)
class LocalHead:
    node: RayNode
    address: str
    """The GCS address, `127.0.0.1:PORT`."""
    client_env: dict[str, str]
    """What a process that connects to this head needs in its environment before `import ray`."""


def local_head_settings_missed() -> bool:
    """Whether Ray is already imported without the settings a local head's client needs."""
    return "ray" in sys.modules and not (
        all(os.environ.get(k) == v for k, v in LOOPBACK_ONLY_ENV.items())
        and os.environ.get("RAY_AUTH_MODE") == "token"
        and os.environ.get("RAY_AUTH_TOKEN_PATH")
    )


def start_local_head(
    cpus: int, *, object_store_memory: int | None = None, timeout: float = 180.0
) -> LocalHead:
    """A one-node Ray head on 127.0.0.1 only, with token authentication."""
    temp_dir = Path(tempfile.mkdtemp(prefix="alec-ray-"))
    token_path = os.environ.get("RAY_AUTH_TOKEN_PATH")
    if not token_path:
        token_path = str(temp_dir / "auth_token")
        fd = os.open(token_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(secrets.token_hex(32))
    env = {**LOOPBACK_ONLY_ENV, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": token_path}
    port = _free_port(LOOPBACK)
    args = [
        "--head",
        f"--node-ip-address={LOOPBACK}",
        f"--port={port}",
        f"--num-cpus={cpus}",
        "--include-dashboard=false",
        "--include-log-monitor=false",
    ]
    if object_store_memory is not None:
        args.append(f"--object-store-memory={object_store_memory}")
    node = RayNode(args, env=env, temp_dir=temp_dir, timeout=timeout)
    return LocalHead(node, f"{LOOPBACK}:{port}", env)


# -- the watchdog --------------------------------------------------------------------------------


def _reap(temp_dir: str) -> None:
    """SIGTERM the rest of this session, SIGKILL what is left after the grace period."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    me = os.getpid()
    for sig in (signal.SIGTERM, signal.SIGKILL):
        others = [p for p in session_members(me) if p != me]
        for pid in others:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)
        deadline = time.monotonic() + _GRACE_S
        while others and time.monotonic() < deadline:
            time.sleep(0.1)
            others = [p for p in session_members(me) if p != me]
    shutil.rmtree(temp_dir, ignore_errors=True)


def _watch(temp_dir: str, command: list[str]) -> int:
    # A SIGTERM to the watchdog takes the node down too.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        code = subprocess.call(command, stdin=subprocess.DEVNULL, stdout=sys.stderr)
        print(_READY if code == 0 else f"ray start exited with {code}", flush=True)
        if code == 0:
            while os.read(0, 65536):  # until the parent closes the pipe or dies
                pass
        return code
    finally:
        _reap(temp_dir)


if __name__ == "__main__":
    sys.exit(_watch(sys.argv[1], sys.argv[2:]))
