"""Per-trial random streams usable inside numba kernels.

Each trial owns a few SplitMix64 states (one uint64 per stream), so its draws depend only on its
own seed — never on batch size or position — and a checkpoint stores them as plain integers.
`rnd(state, i, s, x)` reproduces Michel's `Rnd(x) = ((rand() & 0x7fff) * x) / 0x8000`: an
integer uniform on {0, …, x − 1} with 15 random bits, the granularity of the original simulator.
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64

STREAM_SIM = 0
"""Sensor and motor noise."""
STREAM_AGENT = 1
"""Behaviour selection (Boltzmann draws, Random controller)."""
STREAM_START = 2
"""Start pose."""
N_STREAMS = 3

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@njit(cache=True, inline="always")
def splitmix(z: np.uint64) -> tuple[np.uint64, np.uint64]:
    """One SplitMix64 step from a stream state held in a local: (next state, 64 random bits)."""
    z = z + uint64(0x9E3779B97F4A7C15)
    r = (z ^ (z >> uint64(30))) * uint64(0xBF58476D1CE4E5B9)
    r = (r ^ (r >> uint64(27))) * uint64(0x94D049BB133111EB)
    return z, r ^ (r >> uint64(31))


@njit(cache=True, inline="always")
def next_u64(state: np.ndarray, i: int, s: int) -> np.uint64:
    """Advance stream s of trial i and return 64 random bits (SplitMix64)."""
    z, r = splitmix(state[i, s])
    state[i, s] = z
    return r


@njit(cache=True, inline="always")
def rnd_local(z: np.uint64, x: int) -> tuple[np.uint64, int]:
    """`rnd` on a stream state held in a local: (next state, Rnd(x)). A kernel that draws many
    numbers for one trial keeps the state in a register and stores it back once."""
    z, r = splitmix(z)
    return z, (int(r >> uint64(49)) * x) >> 15


@njit(cache=True, inline="always")
def rnd(state: np.ndarray, i: int, s: int, x: int) -> int:
    """Michel's Rnd(x): uniform integer in [0, x) from 15 random bits."""
    z, value = rnd_local(state[i, s], x)
    state[i, s] = z
    return value


@njit(cache=True, inline="always")
def uniform(state: np.ndarray, i: int, s: int) -> float:
    """Uniform float in [0, 1) with 53 random bits."""
    return float(next_u64(state, i, s) >> uint64(11)) * (1.0 / 9007199254740992.0)


def seed_streams(seeds: np.ndarray) -> np.ndarray:
    """The stream states of trials with the given 63-bit seeds, shape (N, N_STREAMS)."""
    out = np.empty((len(seeds), N_STREAMS), dtype=np.uint64)
    for i, seed in enumerate(seeds):
        ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(0xA1EC,))
        out[i] = ss.generate_state(N_STREAMS, dtype=np.uint64)
    return out
