"""Compiled twins of `QBank`'s torch maths (issue 16): the same float64 operations in the same
order, without the ~30 torch calls (and their per-call overhead) of one Q-learning step.

`agent.adaptive.QBank` stays the definition: its torch path is the reference and these kernels
reproduce it bit for bit, op for op, on the packed layout (N, B, H + 1, n_inputs + 2):

- elementwise products, sums and differences are single IEEE operations, rounded as torch
  rounds them (numba compiles without fast-math, so nothing is fused or reassociated);
- every `Tensor.sum(-1)` over a contiguous row of n < 16 float64 is ATen's AVX2 inner sum
  (`vectorized_inner_sum` in SumKernel.cpp, dispatched on AVX512 CPUs too): four lanes over the
  first 4·⌊n/4⌋ elements, the tail summed from 0, then the four lanes added to it (`_row_sum`);
- the activation's `exp`/`tanh` is still torch's own kernel, applied by the caller to the
  buffer these kernels fill, laid out exactly as the torch path's tensor.

Whether this holds is checked, not assumed: `QBank` runs both paths on random nets once per
process and shape (`agent.adaptive.compiled_path_ok`) and uses these kernels only when they agree
bit for bit; otherwise (a torch that sums in another order, a wider net) it keeps the torch path.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

MAX_ROW = 15
"""Longest summed row (n_inputs + 1, hidden + 1) whose order `_row_sum` is known to match."""


@njit(cache=True, inline="always")
def _row_sum(v: FloatArray, n: int) -> float:
    """Σ v[:n] in ATen's AVX2 inner-sum order (n < 16)."""
    nv = n // 4
    tail = 0.0
    if nv == 0:
        for k in range(n):
            tail += v[k]
        return tail
    l0, l1, l2, l3 = v[0], v[1], v[2], v[3]
    for c in range(1, nv):
        l0 += v[4 * c]
        l1 += v[4 * c + 1]
        l2 += v[4 * c + 2]
        l3 += v[4 * c + 3]
    for k in range(4 * nv, n):
        tail += v[k]
    return (((tail + l0) + l1) + l2) + l3


@njit(cache=True)
def row_sum(v: FloatArray, n: int) -> float:
    """`_row_sum` callable from Python (`agent.adaptive.row_sums_in_kernel_order` checks it)."""
    return _row_sum(v, n)


@njit(cache=True)
def pre_activation(
    nets: FloatArray,
    idx: IntArray,
    xs: FloatArray,
    negate: bool,
    z: FloatArray,
    scratch: FloatArray,
) -> None:
    """z[j, k, b, u] = ±Σ_d nets[idx[k], b, u, d]·[xs[j, k], 1][d] (the first layer of every net of
    trials idx at inputs xs (m, k, n_inputs)); negated for the sigmoid's exp(−z)."""
    n_in = xs.shape[2]
    for j in range(xs.shape[0]):
        for k in range(idx.shape[0]):
            i = idx[k]
            for b in range(nets.shape[1]):
                for u in range(nets.shape[2]):
                    for d in range(n_in):
                        scratch[d] = nets[i, b, u, d] * xs[j, k, d]
                    scratch[n_in] = nets[i, b, u, n_in] * 1.0
                    s = _row_sum(scratch, n_in + 1)
                    z[j, k, b, u] = -s if negate else s


@njit(cache=True, inline="always")
def _hidden(a: float, sigmoid: bool) -> float:
    """The activation from torch's exp(−z) (sigmoid: 1 / (exp(−z) + 1)) or tanh(z)."""
    return 1.0 / (a + 1.0) if sigmoid else a


@njit(cache=True)
def q_out(
    nets: FloatArray,
    idx: IntArray,
    act: FloatArray,
    j: int,
    sigmoid: bool,
    q: FloatArray,
    scratch: FloatArray,
) -> None:
    """q[k, b] = Σ_u W2[u]·h[u] of every net of trials idx, h from act[j] (`pre_activation`'s
    buffer after torch's exp/tanh)."""
    n_w2 = nets.shape[3] - 1
    for k in range(idx.shape[0]):
        i = idx[k]
        for b in range(nets.shape[1]):
            for u in range(nets.shape[2]):
                scratch[u] = nets[i, b, u, n_w2] * _hidden(act[j, k, b, u], sigmoid)
            q[k, b] = _row_sum(scratch, nets.shape[2])


@njit(cache=True)
def td_update(
    nets: FloatArray,
    idx: IntArray,
    xs: FloatArray,
    a_prev: IntArray,
    reward: FloatArray,
    act: FloatArray,
    gamma: float,
    learning_rate: float,
    decay: float,
    sigmoid: bool,
    learning: bool,
    q: FloatArray,
    td: FloatArray,
    q_prev: FloatArray,
    scratch: FloatArray,
    z_next: FloatArray,
) -> None:
    """`QBank.trigger` steps 1–2 in place on `nets`: Q at x_prev and x_now (xs (2, k, ·), act[0],
    act[1]) with the weights before the update, the TD error, and one SGD step on every net of
    trials idx (the gradient scaled by η·td on net a_prev, by 0 elsewhere, exactly as the torch
    path); then, if learning, step 3's first layer at x_now with the new weights into z_next
    (`pre_activation`; z_next may share act's memory, which is read by then). decay = 1 − η·λ
    scales net a_prev before the step is added (weight decay; 1.0 skips it, as the torch path)."""
    x_prev = xs[0]
    n_in = x_prev.shape[1]
    n_w2 = n_in + 1
    n_b = nets.shape[1]
    n_u = nets.shape[2]
    for j in range(2):
        q_out(nets, idx, act, j, sigmoid, q[j], scratch)
    for k in range(idx.shape[0]):
        top = q[1, k, 0]
        for b in range(1, n_b):
            top = max(top, q[1, k, b])
        q_prev[k] = q[0, k, a_prev[k]]
        td[k] = (reward[k] + gamma * top) - q_prev[k]
    if not learning:
        return
    for k in range(idx.shape[0]):
        i = idx[k]
        step_a = learning_rate * td[k]
        for b in range(n_b):
            step = step_a if b == a_prev[k] else 0.0
            f = decay if b == a_prev[k] else 1.0
            for u in range(n_u):
                h = _hidden(act[0, k, b, u], sigmoid)
                w2 = nets[i, b, u, n_w2]
                g_w2 = h * step
                # σ' = h(1 − h); tanh' = 1 − h²
                g_z = (g_w2 * w2) * (1.0 - h) if sigmoid else (step * w2) * (1.0 - h * h)
                if f != 1.0:  # the gradient above is at the weights before the decay
                    for d in range(n_w2 + 1):
                        nets[i, b, u, d] = nets[i, b, u, d] * f
                for d in range(n_in):
                    nets[i, b, u, d] = nets[i, b, u, d] + g_z * x_prev[k, d]
                nets[i, b, u, n_in] = nets[i, b, u, n_in] + g_z * 1.0
                nets[i, b, u, n_w2] = nets[i, b, u, n_w2] + g_w2
    pre_activation(nets, idx, xs[1:], sigmoid, z_next, scratch)
