"""The adaptive system: one small Q-network per behaviour, Q-learning at trigger steps, and
Boltzmann–Gibbs selection (paper §3.2, spec §6.2).

`QBank` holds the networks of all N trials of a batch in one packed float64 tensor and updates
the k trials that trigger at a step in a single call. The forward pass and the gradient are
written out by hand (one hidden layer, closed-form backprop) with elementwise ops and reductions
over fixed-size trailing dims only, so a trial's numbers never depend on which other trials share
the call: **batch invariance** is what makes a trial reproducible from its seed alone.
`NaiveQAgent` is the per-trial autograd reference the tests and the benchmark compare against.

Two torch details matter for batch invariance (both checked by the tests):
- no `matmul`/`bmm`/`einsum`: their blocking, and so their summation order, depends on the batch;
- no `torch.sigmoid`: its float64 CPU kernel evaluates the vectorised body with SLEEF's `exp`
  and the loop tail with libm's, which differ in the last bit, so an element's value would depend
  on its position in the tensor. `1 / (1 + exp(−z))` through `torch.exp` (one vectorised path,
  tail included) is position independent.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import torch
from torch import Tensor, nn

from agent import q_kernels as qk
from agent.spec import QNetSpec

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

INIT_SPAWN_KEY = (0xA1EC, 0x0E7)
"""SeedSequence spawn key of the Q-net init stream: a stream of the trial seed of its own,
distinct from `sim.rng`'s `(0xA1EC,)`, so the initial weights never share draws with the
simulator or the selection streams."""

PARAM_NAMES = ("W1", "b1", "W2", "b2")
"""Keys of a trial's state: W1 (B, H, n_in), b1 (B, H), W2 (B, H), b2 (B,)."""


def initial_parameters(
    spec: QNetSpec, seed: int, n_inputs: int = 6, n_behaviours: int = 3
) -> dict[str, FloatArray]:
    """The initial nets of one trial, from its seed alone: weights U(−init_scale, init_scale)
    (W1 then W2, behaviours in order), biases 0 (spec §6.2)."""
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=INIT_SPAWN_KEY)
    rng = np.random.Generator(np.random.PCG64(ss))
    s, h = spec.init_scale, spec.hidden
    return {
        "W1": rng.uniform(-s, s, size=(n_behaviours, h, n_inputs)),
        "b1": np.zeros((n_behaviours, h)),
        "W2": rng.uniform(-s, s, size=(n_behaviours, h)),
        "b2": np.zeros(n_behaviours),
    }


@dataclass(frozen=True, slots=True)
class TriggerResult:
    """What one Q-learning step reports for the k trials that triggered."""

    td: FloatArray
    """(k,) r + γ·max_b Q_b(x_now) − Q_{a_prev}(x_prev), all before the update (Eq. 5's left)."""
    q_prev: FloatArray
    """(k,) Q_{a_prev}(x_prev) before the update."""
    q_now: FloatArray
    """(k, B) Q(x_now) after the update: the values the next selection uses."""


class QBank:
    """The Q-networks (n_inputs → hidden → 1, one per behaviour) of all trials of a batch.

    All parameters live in one contiguous tensor `packed` of shape (N, B, H + 1, n_inputs + 2),
    one (H + 1, n_inputs + 2) block per net, row j = hidden unit j: `[W1_j | b1_j | W2_j]`.
    The extra row H is a *bias unit*: input weights 0 and bias +∞, so its activation is exactly
    1 (sigmoid and tanh alike) and its output weight is b2 — the output layer is then a plain
    dot product, b1 the weight of a constant input 1, and a whole net is gathered, updated and
    scattered with one op each. Its input row gets exactly 0 gradient (σ'(+∞) = 0) and stays.
    `W1`, `b1`, `W2`, `b2` are views of the learnable part. The caller sets
    `torch.set_num_threads(1)`.
    """

    def __init__(
        self,
        spec: QNetSpec,
        seeds: Sequence[int],
        n_inputs: int = 6,
        n_behaviours: int = 3,
        compiled: bool | None = None,
    ) -> None:
        self.spec = spec
        self.n_trials = len(seeds)
        self.n_inputs = n_inputs
        self.n_behaviours = n_behaviours
        self.hidden = spec.hidden
        self._sigmoid = spec.activation == "sigmoid"
        self.packed = torch.zeros(
            (self.n_trials, n_behaviours, spec.hidden + 1, n_inputs + 2), dtype=torch.float64
        )
        self.packed[:, :, spec.hidden, n_inputs] = math.inf  # the bias unit saturates at 1
        for i, seed in enumerate(seeds):
            self.set_state(i, initial_parameters(spec, seed, n_inputs, n_behaviours))
        self._nets = self.packed.numpy()  # shares memory with `packed`
        self.compiled = (
            compiled_path_ok(spec, n_inputs, n_behaviours) if compiled is None else compiled
        )
        """Use `agent.q_kernels` (by default where checked bit-identical to the torch path)."""
        if self.compiled:
            size = 2 * max(self.n_trials, 1) * n_behaviours * (spec.hidden + 1)
            self._act = np.empty(size)
            self._act_t = torch.from_numpy(self._act)
            self._act_views: dict[tuple[int, int], tuple[FloatArray, Tensor]] = {}
            self._scratch = np.empty(max(n_inputs, spec.hidden) + 1)

    # --- parameter views -------------------------------------------------------------------

    @property
    def W1(self) -> Tensor:
        """(N, B, H, n_inputs) input-to-hidden weights (a view)."""
        return self.packed[:, :, : self.hidden, : self.n_inputs]

    @property
    def b1(self) -> Tensor:
        """(N, B, H) hidden biases (a view)."""
        return self.packed[:, :, : self.hidden, self.n_inputs]

    @property
    def W2(self) -> Tensor:
        """(N, B, H) hidden-to-output weights (a view)."""
        return self.packed[:, :, : self.hidden, self.n_inputs + 1]

    @property
    def b2(self) -> Tensor:
        """(N, B) output biases: the bias unit's output weights (a view)."""
        return self.packed[:, :, self.hidden, self.n_inputs + 1]

    # --- state -----------------------------------------------------------------------------

    def get_state(self, i: int) -> dict[str, FloatArray]:
        """A copy of trial i's parameters, keyed by `PARAM_NAMES`."""
        return {name: getattr(self, name)[i].numpy().copy() for name in PARAM_NAMES}

    def set_state(self, i: int, state: dict[str, FloatArray]) -> None:
        """Overwrite trial i's parameters; the exact inverse of `get_state`."""
        for name in PARAM_NAMES:
            target = getattr(self, name)[i]
            value = np.asarray(state[name], dtype=np.float64)
            if value.shape != tuple(target.shape):
                raise ValueError(f"{name}: shape {value.shape}, expected {tuple(target.shape)}")
            target.copy_(torch.from_numpy(value))

    # --- maths -----------------------------------------------------------------------------

    def _augment(self, *xs: FloatArray) -> Tensor:
        """(m, k, 1, 1, n_inputs + 1): m input batches of k states, each with a constant 1 for
        b1, shaped to broadcast against the (k, B, H + 1, ·) weights."""
        out = np.empty((len(xs), xs[0].shape[0], 1, 1, self.n_inputs + 1))
        for j, x in enumerate(xs):
            out[j, :, 0, 0, : self.n_inputs] = x
        out[..., self.n_inputs] = 1.0
        return torch.from_numpy(out)

    def _forward(self, nets: Tensor, x: Tensor) -> tuple[Tensor, Tensor]:
        """Q of all B nets of k trials at m inputs each.

        nets (k, B, H + 1, n_inputs + 2) packed; x (m, k, 1, 1, n_inputs + 1) from `_augment`.
        Returns q (m, k, B) and the activations h (m, k, B, H + 1) (bias unit last, = 1).
        """
        h = self._activation((nets[..., : self.n_inputs + 1] * x).sum(-1))
        return (nets[..., self.n_inputs + 1] * h).sum(-1), h

    def _activation(self, z: Tensor) -> Tensor:
        """The hidden activation, computed in place on z."""
        if self._sigmoid:
            # Not torch.sigmoid: see the module docstring (position-dependent last bit).
            return torch.exp(z.neg_()).add_(1.0).reciprocal_()
        return z.tanh_()

    def q_values(self, idx: IntArray, x: FloatArray) -> FloatArray:
        """(k, B) Q-values of trials idx (k,) at states x (k, n_inputs)."""
        if self.compiled:
            return self._q_values_compiled(np.asarray(idx, dtype=np.int64), x)
        idx_t = torch.from_numpy(np.asarray(idx, dtype=np.int64))
        q, _ = self._forward(self.packed.index_select(0, idx_t), self._augment(x))
        return q[0].numpy()

    def trigger(
        self,
        idx: IntArray,
        x_prev: FloatArray,
        a_prev: IntArray,
        reward: FloatArray,
        x_now: FloatArray,
    ) -> TriggerResult:
        """One Q-learning step for the k trials idx (distinct) that trigger now (spec §6.2).

        Target y = r + γ·max_b Q_b(x_now) with the current weights (no gradient through it);
        one SGD step of size η on ½(y − Q_{a_prev}(x_prev))² for net a_prev only. With
        `spec.learning` False the step is skipped and td, q_prev, q_now are still reported.
        """
        if self.compiled:
            return self._trigger_compiled(idx, x_prev, a_prev, reward, x_now)
        return self.trigger_torch(idx, x_prev, a_prev, reward, x_now)

    def trigger_torch(
        self,
        idx: IntArray,
        x_prev: FloatArray,
        a_prev: IntArray,
        reward: FloatArray,
        x_now: FloatArray,
    ) -> TriggerResult:
        """`trigger` in torch ops: the definition the compiled path is checked against."""
        spec = self.spec
        idx = np.asarray(idx, dtype=np.int64)
        a_prev = np.asarray(a_prev, dtype=np.int64)
        rows = np.arange(idx.shape[0])
        idx_t = torch.from_numpy(idx)
        x = self._augment(x_prev, x_now)

        # 1. Forward both inputs through all nets with the weights before the update; the
        #    (k,)-sized TD arithmetic is cheaper in numpy than as torch ops.
        nets = self.packed.index_select(0, idx_t)
        q_t, h = self._forward(nets, x)
        q = q_t.numpy()
        q_prev = q[0, rows, a_prev]
        td = (np.asarray(reward, dtype=np.float64) + spec.gamma * q[1].max(-1)) - q_prev
        if not spec.learning:
            return TriggerResult(td, q_prev, q[1])

        # 2. Closed-form gradient of Q_a(x_prev) for all nets of the k trials, scaled by η·td
        #    on net a = a_prev and by 0 elsewhere: cheaper than gathering net a's pieces, and
        #    w + (±0) = w for every finite weight (a −0.0, which no update or init produces, would
        #    become the equal +0.0). With h = 1 on the bias unit ∂Q/∂W2 = h covers b2;
        #    ∂Q/∂z = W2·σ'(z); ∂Q/∂[W1 | b1] = ∂Q/∂z·[x, 1].
        step = np.zeros((idx.shape[0], self.n_behaviours, 1))
        step[rows, a_prev, 0] = spec.learning_rate * td
        h_prev, step_t = h[0], torch.from_numpy(step)
        g_w2 = h_prev * step_t
        if self._sigmoid:
            g_z = g_w2 * nets[..., self.n_inputs + 1] * (1.0 - h_prev)  # σ' = h(1 − h)
        else:
            g_z = step_t * nets[..., self.n_inputs + 1] * (1.0 - h_prev * h_prev)  # 1 − h²
        g_w1b1 = g_z[..., None] * x[0]
        if spec.weight_decay > 0:  # θ·(1 − ηλ) on net a_prev, θ·1 (exact) on the others
            decay = np.ones((idx.shape[0], self.n_behaviours, 1, 1))
            decay[rows, a_prev] = _decay_factor(spec)
            nets.mul_(torch.from_numpy(decay))
        # Gradient descent on ½·td² (+ ½λ‖θ‖²) is θ += η·td·∂Q/∂θ (− ηλθ).
        nets.add_(torch.cat((g_w1b1, g_w2[..., None]), dim=-1))

        # 3. Scatter the updated nets back; Q(x_now) with the new weights for the next selection.
        self.packed.index_copy_(0, idx_t, nets)
        q_now, _ = self._forward(nets, x[1:])
        return TriggerResult(td, q_prev, q_now[0].numpy())

    # --- the compiled path (agent.q_kernels) ------------------------------------------------

    def _buffer(self, m: int, k: int) -> tuple[FloatArray, Tensor]:
        """The hidden activations' buffer (m, k, B, H + 1) and the torch view of it that the
        activation is applied to, shaped as the torch path's tensor."""
        views = self._act_views.get((m, k))
        if views is None:  # slicing a tensor costs microseconds: once per shape
            size = m * k * self.n_behaviours * (self.hidden + 1)
            act = self._act[:size].reshape(m, k, self.n_behaviours, self.hidden + 1)
            views = act, self._act_t[:size]
            self._act_views[(m, k)] = views
        return views

    def _apply(self, view: Tensor) -> None:
        """exp/tanh by torch, in place: the compiled kernels fill and read the buffer."""
        if self._sigmoid:
            view.exp_()
        else:
            view.tanh_()

    def _q_values_compiled(self, idx: IntArray, x: FloatArray) -> FloatArray:
        q = np.empty((idx.shape[0], self.n_behaviours))
        act, view = self._buffer(1, idx.shape[0])
        xs = np.asarray(x, dtype=np.float64)[None]
        qk.pre_activation(self._nets, idx, xs, self._sigmoid, act, self._scratch)
        self._apply(view)
        qk.q_out(self._nets, idx, act, 0, self._sigmoid, q, self._scratch)
        return q

    def _trigger_compiled(
        self,
        idx: IntArray,
        x_prev: FloatArray,
        a_prev: IntArray,
        reward: FloatArray,
        x_now: FloatArray,
    ) -> TriggerResult:
        spec = self.spec
        idx = np.asarray(idx, dtype=np.int64)
        k = idx.shape[0]
        xs = np.empty((2, k, self.n_inputs))
        xs[0], xs[1] = x_prev, x_now
        q = np.empty((2, k, self.n_behaviours))
        td, q_prev = np.empty(k), np.empty(k)
        act, view = self._buffer(2, k)
        qk.pre_activation(self._nets, idx, xs, self._sigmoid, act, self._scratch)
        self._apply(view)
        # The TD step, then the first layer at x_now with the updated weights (into the same
        # buffer, read by then), in one call.
        nxt, nxt_view = self._buffer(1, k)
        qk.td_update(
            self._nets,
            idx,
            xs,
            np.asarray(a_prev, dtype=np.int64),
            np.asarray(reward, dtype=np.float64),
            act,
            spec.gamma,
            spec.learning_rate,
            _decay_factor(spec),
            self._sigmoid,
            spec.learning,
            q,
            td,
            q_prev,
            self._scratch,
            nxt,
        )
        if not spec.learning:
            return TriggerResult(td, q_prev, q[1])
        self._apply(nxt_view)
        qk.q_out(self._nets, idx, nxt, 0, self._sigmoid, q[0], self._scratch)
        return TriggerResult(td, q_prev, q[0])


def _decay_factor(spec: QNetSpec) -> float:
    """1 − η·λ: the factor an SGD step with weight decay λ scales the updated net by."""
    return 1.0 - spec.learning_rate * spec.weight_decay


_CHECKED: dict[tuple[object, ...], bool] = {}


def compiled_path_ok(spec: QNetSpec, n_inputs: int = 6, n_behaviours: int = 3) -> bool:
    """May `QBank` use `agent.q_kernels`? Only for rows shorter than 16, where this torch's row
    sums are checked to be `q_kernels._row_sum`'s order, and where a run of both paths on random
    nets, inputs and batch sizes agrees bit for bit; checked once per process and net shape."""
    key = (
        spec.hidden,
        spec.activation,
        spec.learning,
        spec.weight_decay > 0,
        n_inputs,
        n_behaviours,
    )
    if key not in _CHECKED:
        _CHECKED[key] = (
            max(n_inputs, spec.hidden) + 1 <= qk.MAX_ROW
            and row_sums_in_kernel_order()
            and _paths_agree(spec, n_inputs, n_behaviours)
        )
    return _CHECKED[key]


@functools.cache
def row_sums_in_kernel_order(rows: int = 64) -> bool:
    """Does `Tensor.sum(-1)` over contiguous float64 rows of every length up to `MAX_ROW` add in
    `q_kernels._row_sum`'s order here? ATen's AVX2 inner sum does; torch 2.13 on an AVX512 CPU
    dispatches the same AVX2 sum kernel (an AVX512 one, 8 lanes, would add in another order and
    differ in about half the last bits), and other builds may not: checked, not assumed, on
    values spread over many magnitudes and signs so that a different order shows."""
    for n in range(1, qk.MAX_ROW + 1):
        v = order_probe_rows(n, rows)
        got = torch.from_numpy(v).sum(-1).numpy()
        want = np.array([qk.row_sum(row, n) for row in v])
        if not np.array_equal(got.view(np.uint64), want.view(np.uint64)):
            return False
    return True


def _paths_agree(spec: QNetSpec, n_inputs: int, n_behaviours: int, rounds: int = 40) -> bool:
    """Both paths of `QBank.trigger` and `q_values` on the same random trials, bit for bit."""
    rng = np.random.default_rng(16)
    n = 9
    spec = spec.model_copy(update={"init_scale": 2.0})  # weights of every magnitude
    ref, fast = (QBank(spec, range(n), n_inputs, n_behaviours, compiled=c) for c in (False, True))
    for _ in range(rounds):
        k = int(rng.integers(1, n + 1))
        idx = rng.permutation(n)[:k].astype(np.int64)
        x_prev, x_now = rng.random((k, n_inputs)), rng.random((k, n_inputs))
        a_prev = rng.integers(0, n_behaviours, k).astype(np.int64)
        reward = rng.uniform(-1.0, 1.0, k)
        a = ref.trigger(idx, x_prev, a_prev, reward, x_now)
        b = fast.trigger(idx, x_prev, a_prev, reward, x_now)
        same = all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("td", "q_prev", "q_now"))
        same = same and np.array_equal(ref.q_values(idx, x_now), fast.q_values(idx, x_now))
        if not (same and torch.equal(ref.packed, fast.packed)):
            return False
    return True


def order_probe_rows(n: int, rows: int) -> FloatArray:
    """(rows, n) values of both signs over 60 binary orders of magnitude: regrouping a sum of
    them changes its last bits often (the tests check that another order would show)."""
    rng = np.random.default_rng(1600 + n)
    return rng.standard_normal((rows, n)) * np.exp2(rng.integers(-30, 30, (rows, n)))


# --- Boltzmann–Gibbs selection -----------------------------------------------------------------


# --- naive reference -------------------------------------------------------------------------


class NaiveQAgent:
    """One trial's Q-nets as `torch.nn` modules trained with autograd and `torch.optim.SGD`.

    The reference `QBank` is tested against and the baseline of the naive benchmark: same
    initial values for the same seed, same step semantics, one trial per object.
    """

    def __init__(self, spec: QNetSpec, seed: int, n_inputs: int = 6, n_behaviours: int = 3) -> None:
        self.spec = spec
        f64 = torch.float64
        self.hidden_layers = [
            nn.Linear(n_inputs, spec.hidden, dtype=f64) for _ in range(n_behaviours)
        ]
        self.output_layers = [nn.Linear(spec.hidden, 1, dtype=f64) for _ in range(n_behaviours)]
        act: type[nn.Module] = nn.Sigmoid if spec.activation == "sigmoid" else nn.Tanh
        self.nets = nn.ModuleList(
            nn.Sequential(hidden, act(), out)
            for hidden, out in zip(self.hidden_layers, self.output_layers, strict=True)
        )
        init = initial_parameters(spec, seed, n_inputs, n_behaviours)
        with torch.no_grad():
            for b, (hidden, out) in enumerate(
                zip(self.hidden_layers, self.output_layers, strict=True)
            ):
                hidden.weight.copy_(torch.from_numpy(init["W1"][b]))
                hidden.bias.copy_(torch.from_numpy(init["b1"][b]))
                out.weight.copy_(torch.from_numpy(init["W2"][b][None, :]))
                out.bias.copy_(torch.from_numpy(init["b2"][b : b + 1]))
        # Only net a_prev gets a gradient (the others' stay None), so only it decays.
        self.optimizer = torch.optim.SGD(
            self.nets.parameters(), lr=spec.learning_rate, weight_decay=spec.weight_decay
        )

    def _q(self, x: Tensor) -> Tensor:
        return torch.cat([net(x) for net in self.nets])

    def q_values(self, x: FloatArray) -> FloatArray:
        """(B,) Q-values at state x (n_inputs,)."""
        with torch.no_grad():
            return self._q(torch.as_tensor(x, dtype=torch.float64)).numpy()

    def trigger(
        self, x_prev: FloatArray, a_prev: int, reward: float, x_now: FloatArray
    ) -> TriggerResult:
        """One Q-learning step, reported with QBank's k = 1 shapes: td (1,), q_prev (1,),
        q_now (1, B)."""
        with torch.no_grad():  # the target is a constant of the step
            q_next = self._q(torch.as_tensor(x_now, dtype=torch.float64))
            y = reward + self.spec.gamma * q_next.max()
        q_prev = self.nets[a_prev](torch.as_tensor(x_prev, dtype=torch.float64))[0]
        td = (y - q_prev).detach()
        if self.spec.learning:
            self.optimizer.zero_grad()
            (0.5 * (y - q_prev) ** 2).backward()
            self.optimizer.step()
        return TriggerResult(
            td.numpy().reshape(1), q_prev.detach().numpy().reshape(1), self.q_values(x_now)[None, :]
        )

    def get_state(self) -> dict[str, FloatArray]:
        """A copy of the parameters in `QBank.get_state`'s layout."""
        with torch.no_grad():
            return {
                "W1": np.stack([layer.weight.numpy() for layer in self.hidden_layers]),
                "b1": np.stack([layer.bias.numpy() for layer in self.hidden_layers]),
                "W2": np.stack([layer.weight[0].numpy() for layer in self.output_layers]),
                "b2": np.stack([layer.bias[0].numpy() for layer in self.output_layers]),
            }
