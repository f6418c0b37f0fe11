"""Scale-out under faults: a real two-node Ray cluster on this machine (`ray start --head`, then
`ray start --address`, one CPU each), the service on it through `ALEC_EXECUTOR=ray` and
`RAY_ADDRESS`, and the worker node's raylet killed with SIGKILL while it runs a batch. The
experiment completes, the lost batch's trial retried once, with every stored indicator
bit-identical to the local executor's, and the cluster leaves no process and no directory behind.

The kill is made to land mid-batch: two batches of one trial and one CPU a node put one batch on
each node; once both trials have stored a period, the worker node's batch (its Ray worker, found
in the node's session by its title `ray::_ray_run_batch`) is frozen with SIGSTOP, so it cannot end
before its raylet is killed however fast or loaded the machine is. Ray kills a node's workers with
its raylet; the GCS declares the node dead within about 1.5 s (the health checks below), the
batch's generator raises `NodeDiedError`, and the dispatcher retries the batch from its last
checkpoint on the head, once the head's own batch has freed its CPU.

The nodes' addresses are 127.0.0.2 (head) and 127.0.0.3 (worker), loopback addresses that Ray
2.60.1 leaves alone: it rewrites 127.0.0.1 in `ray start --address` to the machine's outward
address, unless its local-only switch is on, and with the switch on `ray start --address` refuses
to start a worker node (`backend/ray_node.py`). All traffic stays on loopback, but on such nodes
Ray's C++ gRPC servers (GCS, raylet, workers) listen on `::`, every interface: a multi-node Ray
2.60.1 cannot be kept on loopback, only the one-node head on 127.0.0.1 can.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from backend.executors import LocalExecutor
from backend.ray_node import RayNode, session_members
from backend.settings import Settings
from tests.backend.helpers import Api, make_settings, start_api
from tests.backend.ray_procs import command_line, is_loopback, kill_session, listeners
from tests.backend.test_dispatch import stored

SPEC = {"preset": "alec-ii", "trials": 2, "steps": 200_000, "period": 10_000, "seed": 13}
"""20 periods a trial, long enough (about 1.5 s of a batch at today's speed) that the worker
node's batch is still running when the test looks for it after both trials stored a period: at
40,000 steps it once ended first, in 0.3 s, and the test waited for it in vain."""
HEAD_IP, WORKER_IP = "127.0.0.2", "127.0.0.3"
CLUSTER_ENV = {
    "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "1",  # a worker node may join (tests/conftest.py: "0")
    # The GCS declares a silent node dead after 3 missed 0.5 s health checks, not 5 of 3 s.
    "RAY_health_check_initial_delay_ms": "0",
    "RAY_health_check_period_ms": "500",
    "RAY_health_check_timeout_ms": "1000",
    "RAY_health_check_failure_threshold": "3",
}
NODE_ARGS = ["--num-cpus=1", "--object-store-memory=80000000", "--include-log-monitor=false"]


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _name(pid: int) -> str:
    return command_line(pid).split(" ")[0].rsplit("/", 1)[-1]


def _running_batch(node: RayNode) -> int | None:
    """The pid of a Ray worker on `node` that is running one of our batches."""
    return next((p for p in node.pids() if _name(p) == "ray::_ray_run_batch"), None)


def _until(what: str, timeout: float, check: Callable[[], object]) -> object:
    deadline = time.monotonic() + timeout
    while not (value := check()):
        assert time.monotonic() < deadline, f"{what}: not within {timeout} s"
        time.sleep(0.05)
    return value


@pytest.mark.slow
def test_two_node_cluster_survives_a_killed_worker_node(
    tmp_path: Path, executor: LocalExecutor, monkeypatch: pytest.MonkeyPatch
) -> None:
    # 1. The reference: the same spec on the local executor, while the cluster starts.
    def run_locally() -> dict[tuple[int, int], dict[str, float]]:
        settings = make_settings(
            f"sqlite:///{tmp_path / 'local.db'}", tmp_path, workers=1, batch_size=1
        )
        api: Api
        for api in start_api(settings, executor):
            done = api.wait(api.create(SPEC)["id"], timeout=300)
            assert done["status"] == "completed", done["error"]
            return stored(api, done)
        raise AssertionError("the service did not start")

    reference = ThreadPoolExecutor(1).submit(run_locally)
    nodes: list[RayNode] = []
    try:
        # 2. The cluster: a head, then a worker node joining it.
        port = _free_port(HEAD_IP)
        head_args = [
            *("--head", f"--node-ip-address={HEAD_IP}", f"--port={port}"),
            "--include-dashboard=false",
        ]
        nodes.append(RayNode([*head_args, *NODE_ARGS], env=CLUSTER_ENV))
        worker_args = [f"--address={HEAD_IP}:{port}", f"--node-ip-address={WORKER_IP}"]
        nodes.append(RayNode([*worker_args, *NODE_ARGS], env=CLUSTER_ENV))
        head, worker = nodes
        local = reference.result(timeout=300)
        assert len(local) == 2 * 20
        raylet = next(p for p in worker.pids() if _name(p) == "raylet")

        # 3. The service on it, configured as an operator would: by environment.
        monkeypatch.setenv("ALEC_EXECUTOR", "ray")
        monkeypatch.setenv("RAY_ADDRESS", f"{HEAD_IP}:{port}")
        monkeypatch.setenv("ALEC_DATABASE_URL", f"sqlite:///{tmp_path / 'ray.db'}")
        monkeypatch.setenv("ALEC_WORKERS", "2")
        monkeypatch.setenv("ALEC_BATCH_SIZE", "1")
        settings = Settings(data_dir=tmp_path)
        api: Api
        for api in start_api(settings, None):  # the service makes its own RayExecutor
            import ray

            alive = {n["NodeManagerAddress"] for n in ray.nodes() if n["Alive"]}
            assert alive == {HEAD_IP, WORKER_IP}
            exp = api.create(SPEC)

            # 4. Mid-run: both trials have stored a period (one batch a node: one CPU each).
            def both_started(api: Api = api, exp_id: object = exp["id"]) -> bool:
                trials = api.client.get(f"/api/experiments/{exp_id}/trials").json()["data"]
                return all(t["periods_done"] >= 1 for t in trials)

            _until("a period of both trials", 120, both_started)
            batch = _until("a batch on the worker node", 30, lambda: _running_batch(worker))
            assert isinstance(batch, int)
            # Frozen, the batch cannot end before its node is lost, however fast or loaded this
            # machine is: the kill lands mid-batch. Its title is still the task's, so it had not.
            os.kill(batch, signal.SIGSTOP)
            assert _name(batch) == "ray::_ray_run_batch", "the worker node's batch had ended"
            cluster = listeners({*head.pids(), *worker.pids()})
            assert {"gcs_server", "raylet"} <= {_name(pid) for _, _, pid in cluster}
            # The known residual of Ray 2.60.1 (README, Security): on a node whose address is not
            # 127.0.0.1 the C++ gRPC servers listen on every interface. Pinned, so that a Ray
            # that stops doing it (or anything else that starts to) shows up here.
            wide = {(a, _name(pid)) for a, _, pid in cluster if not is_loopback(a)}
            ray_grpc = {"gcs_server", "raylet", "ray::_ray_run_batch", "ray::IDLE"}
            assert {a for a, _ in wide} <= {"::"} and {n for _, n in wide} <= ray_grpc, wide
            os.kill(raylet, signal.SIGKILL)

            # 5. The GCS declares the node dead (health checks), the batch fails with it and is
            # retried on the head from its checkpoint; what is left of the node exits by itself.
            def worker_node_dead() -> bool:
                return {n["NodeManagerAddress"] for n in ray.nodes() if n["Alive"]} == {HEAD_IP}

            _until("the worker node declared dead", 30, worker_node_dead)
            with contextlib.suppress(ProcessLookupError):  # if it outlived its raylet
                os.kill(batch, signal.SIGCONT)
            _until("the worker node's processes gone", 30, lambda: not worker.pids())
            done = api.wait(exp["id"], timeout=300)
            assert done["status"] == "completed", done["error"]
            trials = api.client.get(f"/api/experiments/{exp['id']}/trials").json()["data"]
            assert sorted(t["attempts"] for t in trials) == [0, 1], trials
            got = stored(api, done)
    finally:
        for node in reversed(nodes):
            node.stop()
            kill_session(node.sid)  # only if stop() could not; asserted below
    assert got == local

    # 6. Nothing of the cluster is left: no process of either node, no directory.
    for node in nodes:
        assert session_members(node.sid) == [], [command_line(p) for p in node.pids()]
        assert not node.temp_dir.exists()
    ours = [p for p in Path("/proc").iterdir() if p.name.isdigit()]
    leftovers = [
        command_line(int(p.name))
        for p in ours
        if any(str(n.temp_dir) in command_line(int(p.name)) for n in nodes)
    ]
    assert leftovers == []
