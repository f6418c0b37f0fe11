"""What Ray processes of ours are alive and where they listen, read from /proc (Linux)."""

from __future__ import annotations

import contextlib
import ipaddress
import os
import signal
import time
from pathlib import Path

from backend.ray_node import session_members

Listener = tuple[str, int, int]  # (address, port, pid)


def _address(hex_addr: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address:
    raw = bytes.fromhex(hex_addr)  # 32-bit words in host (little-endian) order
    return ipaddress.ip_address(b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4)))


def is_loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped  # [::ffff:127.0.0.1] is an IPv4 socket on a dual-stack one
    return ip.is_loopback


def listeners(pids: set[int]) -> list[Listener]:
    """Every TCP socket in LISTEN state held by one of `pids`."""
    inodes: dict[int, int] = {}
    for pid in pids:
        fd_dir = Path(f"/proc/{pid}/fd")
        try:
            fds = list(fd_dir.iterdir())
        except OSError:
            continue
        for fd in fds:
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes[int(target[8:-1])] = pid
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            cols = line.split()
            local, state, inode = cols[1], cols[3], int(cols[9])
            if state == "0A" and inode in inodes:  # 0A: LISTEN
                host, port = local.split(":")
                out.append((str(_address(host)), int(port, 16), inodes[inode]))
    return out


def command_line(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def wait_gone(sid: int, timeout: float) -> float:
    """Seconds until session `sid` has no live process left (AssertionError after `timeout`)."""
    start = time.monotonic()
    while session_members(sid):
        if time.monotonic() - start > timeout:
            left = {p: command_line(p)[:80] for p in session_members(sid)}
            raise AssertionError(f"still alive after {timeout} s: {left}")
        time.sleep(0.2)
    return time.monotonic() - start


def kill_session(sid: int) -> None:
    """SIGKILL whatever is left of session `sid` (test clean-up)."""
    for pid in session_members(sid):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
