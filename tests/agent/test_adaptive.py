"""The adaptive system (agent/adaptive.py): the batched Q-net update against the autograd
reference, batch invariance, state round trip, frozen learning, seeding, Boltzmann selection and
a tiny learnability check."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from agent import q_kernels as qk
from agent.adaptive import (
    PARAM_NAMES,
    NaiveQAgent,
    QBank,
    TriggerResult,
    compiled_path_ok,
    initial_parameters,
    order_probe_rows,
    row_sums_in_kernel_order,
)
from agent.selection import boltzmann_pick, boltzmann_select
from agent.spec import QNetSpec

SPECS = {
    "sigmoid-10": QNetSpec(),
    "tanh-7": QNetSpec(activation="tanh", hidden=7, learning_rate=0.2, gamma=0.8),
    "decay": QNetSpec(learning_rate=0.1, weight_decay=0.5),
}
"""The default net, a variant exercising the other activation, width, η and γ, and one with
weight decay (ηλ = 0.05, large enough that a wrong factor or a decayed bystander net shows)."""

Trigger = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@pytest.fixture(autouse=True)
def _one_thread() -> Iterator[None]:
    """One torch thread, as in the runner's workers."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def random_trigger(rng: np.random.Generator, idx: np.ndarray) -> Trigger:
    """Random (idx, x_prev, a_prev, reward, x_now) for the trials idx; φ ∈ [−2.8, 2.8]."""
    k = len(idx)
    return (
        idx,
        rng.random((k, 6)),
        rng.integers(0, 3, k),
        rng.uniform(-2.8, 2.8, k),
        rng.random((k, 6)),
    )


def assert_bits_equal(a: np.ndarray, b: np.ndarray) -> None:
    """Bitwise equality (tells −0.0 from 0.0, and NaN payloads apart)."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    assert a.shape == b.shape
    assert a.dtype == b.dtype
    assert a.tobytes() == b.tobytes()


def assert_results_bits_equal(a: TriggerResult, b: TriggerResult) -> None:
    for name in ("td", "q_prev", "q_now"):
        assert_bits_equal(getattr(a, name), getattr(b, name))


def assert_states_bits_equal(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert set(a) == set(b) == set(PARAM_NAMES)
    for name in PARAM_NAMES:
        assert_bits_equal(a[name], b[name])


# --- against the autograd reference ---------------------------------------------------------


@pytest.mark.parametrize("spec", SPECS.values(), ids=SPECS.keys())
def test_batched_update_matches_autograd_reference(spec: QNetSpec) -> None:
    seeds = [3, 141, 59, 2653, 5]
    bank = QBank(spec, seeds)
    naive = [NaiveQAgent(spec, s) for s in seeds]
    for i, agent in enumerate(naive):
        assert_states_bits_equal(bank.get_state(i), agent.get_state())
    rng = np.random.default_rng(0)
    used = set()
    for _ in range(300):
        idx = rng.permutation(len(seeds))[: rng.integers(1, len(seeds) + 1)]
        trig = random_trigger(rng, idx)
        out = bank.trigger(*trig)
        _, x_prev, a_prev, reward, x_now = trig
        for j, i in enumerate(idx):
            ref = naive[i].trigger(x_prev[j], int(a_prev[j]), float(reward[j]), x_now[j])
            np.testing.assert_allclose(out.td[j], ref.td[0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(out.q_prev[j], ref.q_prev[0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(out.q_now[j], ref.q_now[0], rtol=0, atol=1e-12)
        used.update(a_prev.tolist())
    assert used == {0, 1, 2}
    x = rng.random((len(seeds), 6))
    ref_q = np.stack([agent.q_values(x[i]) for i, agent in enumerate(naive)])
    np.testing.assert_allclose(bank.q_values(np.arange(len(seeds)), x), ref_q, rtol=0, atol=1e-12)
    for i, agent in enumerate(naive):
        state, ref_state = bank.get_state(i), agent.get_state()
        for name in PARAM_NAMES:
            np.testing.assert_allclose(state[name], ref_state[name], rtol=0, atol=1e-12)
        # The weights really moved: the comparison above is not between two initial states.
        assert not np.allclose(state["W1"], initial_parameters(spec, seeds[i])["W1"])


@pytest.mark.parametrize("spec", SPECS.values(), ids=SPECS.keys())
def test_td_uses_values_before_the_update_and_q_now_after(spec: QNetSpec) -> None:
    bank = QBank(spec, range(6))
    rng = np.random.default_rng(1)
    for _ in range(50):
        idx, x_prev, a_prev, reward, x_now = random_trigger(rng, rng.permutation(6)[:3])
        before_prev = bank.q_values(idx, x_prev)[np.arange(3), a_prev]
        before_now = bank.q_values(idx, x_now)
        out = bank.trigger(idx, x_prev, a_prev, reward, x_now)
        assert_bits_equal(out.q_prev, before_prev)
        assert_bits_equal(out.td, (reward + spec.gamma * before_now.max(-1)) - before_prev)
        assert_bits_equal(out.q_now, bank.q_values(idx, x_now))
        assert not np.array_equal(out.q_now, before_now)


def test_weight_decay_shrinks_the_updated_net_by_eta_lambda() -> None:
    """The same step with and without decay differs by −ηλθ on net a_prev, every parameter
    (the gradient is taken at the weights before the decay), and not at all on the other nets."""
    plain, spec = QNetSpec(), QNetSpec(weight_decay=0.2)
    a, b = QBank(plain, range(4)), QBank(spec, range(4))
    rng = np.random.default_rng(3)
    theta = []
    for i in range(4):  # nonzero biases too, so that their decay shows
        state = {k: rng.uniform(-0.5, 0.5, v.shape) for k, v in a.get_state(i).items()}
        a.set_state(i, state)
        b.set_state(i, state)
        theta.append(state)
    trig = random_trigger(rng, np.array([2, 0, 3]))
    a.trigger(*trig)
    b.trigger(*trig)
    eta_lambda = spec.learning_rate * spec.weight_decay
    moved = dict(zip(trig[0].tolist(), trig[2].tolist(), strict=True))
    for i in range(4):
        for name in PARAM_NAMES:
            diff = b.get_state(i)[name] - a.get_state(i)[name]
            for net in range(3):
                if moved.get(i) == net:
                    want = -eta_lambda * theta[i][name][net]
                    np.testing.assert_allclose(diff[net], want, rtol=1e-9, atol=1e-15)
                else:
                    assert np.all(diff[net] == 0.0), (i, name, net)


def test_only_the_previous_behaviours_net_of_triggering_trials_changes() -> None:
    bank = QBank(QNetSpec(), range(8))
    before = bank.packed.clone()
    rng = np.random.default_rng(2)
    idx, a_prev = np.array([5, 2]), np.array([1, 0])
    _, x_prev, _, reward, x_now = random_trigger(rng, idx)
    bank.trigger(idx, x_prev, a_prev, reward, x_now)
    bits, bits_before = bank.packed.numpy().view(np.uint64), before.numpy().view(np.uint64)
    changed = (bits != bits_before).reshape(8, 3, -1).any(-1)  # (N, B), bitwise
    expected = np.zeros((8, 3), dtype=bool)
    expected[idx, a_prev] = True
    np.testing.assert_array_equal(changed, expected)
    # The bias unit behind b2 stays saturated.
    assert_bits_equal(
        bits[:, :, -1, :-1], np.tile([0, 0, 0, 0, 0, 0, np.inf], (8, 3, 1)).view(np.uint64)
    )


def test_a_step_without_triggering_trials_is_a_no_op() -> None:
    bank = QBank(QNetSpec(), range(3))
    before = bank.packed.clone()
    none, x = np.zeros(0, dtype=np.int64), np.zeros((0, 6))
    out = bank.trigger(none, x, none, np.zeros(0), x)
    assert (out.td.shape, out.q_prev.shape, out.q_now.shape) == ((0,), (0,), (0, 3))
    assert bank.q_values(none, x).shape == (0, 3)
    assert boltzmann_select(np.zeros((0, 3)), 0.1, np.zeros(0)).shape == (0,)
    assert torch.equal(bank.packed, before)


# --- batch invariance --------------------------------------------------------------------------


@pytest.mark.parametrize("spec", SPECS.values(), ids=SPECS.keys())
def test_batch_invariance_bitwise(spec: QNetSpec) -> None:
    """Trial 7 updated alone, with 20 others in random order, and in a bank of its own: the
    same bits at every step."""
    seeds = [1000 + i for i in range(30)]
    alone, crowd, own = QBank(spec, seeds), QBank(spec, seeds), QBank(spec, [seeds[7]])
    assert_states_bits_equal(alone.get_state(7), own.get_state(0))
    rng = np.random.default_rng(3)
    others = np.array([i for i in range(30) if i != 7])
    for _ in range(150):
        idx1, x_prev, a_prev, reward, x_now = random_trigger(rng, np.array([7]))
        out_alone = alone.trigger(idx1, x_prev, a_prev, reward, x_now)
        out_own = own.trigger(np.array([0]), x_prev, a_prev, reward, x_now)

        idx = np.concatenate([[7], rng.choice(others, 20, replace=False)])
        perm = rng.permutation(21)
        _, xp, ap, rw, xn = random_trigger(rng, idx)
        xp[0], ap[0], rw[0], xn[0] = x_prev[0], a_prev[0], reward[0], x_now[0]
        out = crowd.trigger(idx[perm], xp[perm], ap[perm], rw[perm], xn[perm])
        at = int(np.flatnonzero(perm == 0)[0])
        out_crowd = TriggerResult(
            out.td[at : at + 1], out.q_prev[at : at + 1], out.q_now[at : at + 1]
        )

        assert_results_bits_equal(out_alone, out_crowd)
        assert_results_bits_equal(out_alone, out_own)
    assert_states_bits_equal(alone.get_state(7), crowd.get_state(7))
    assert_states_bits_equal(alone.get_state(7), own.get_state(0))


@pytest.mark.parametrize("spec", SPECS.values(), ids=SPECS.keys())
def test_batch_invariance_over_every_size_and_position(spec: QNetSpec) -> None:
    """Every trial of batches of every size 1…30, in random order, against a bank of its own.

    Torch's elementwise kernels run a vectorised body and a scalar tail; an op whose two paths
    round differently (torch.sigmoid does, in the last bit of a few % of values) shows only for
    the trial whose elements fall in the tail, i.e. the last one, so many batches are tried:
    with torch.sigmoid about 8 of the 3720 rows compared here differ."""
    n = 30
    seeds = [2000 + i for i in range(n)]
    rng = np.random.default_rng(9)
    for k in range(1, n + 1):
        for _ in range(8):
            idx = rng.permutation(n)[:k]
            trig = random_trigger(rng, idx)
            crowd = QBank(spec, seeds)
            q = crowd.q_values(idx, trig[1])
            out = crowd.trigger(*trig)
            for at, i in enumerate(idx):
                own, one = QBank(spec, [seeds[i]]), tuple(v[at : at + 1] for v in trig[1:])
                assert_bits_equal(q[at], own.q_values(np.array([0]), one[0])[0])
                row = TriggerResult(
                    out.td[at : at + 1], out.q_prev[at : at + 1], out.q_now[at : at + 1]
                )
                assert_results_bits_equal(row, own.trigger(np.array([0]), *one))
                assert_states_bits_equal(crowd.get_state(i), own.get_state(0))


@pytest.mark.parametrize("learning", [True, False], ids=["learning", "frozen"])
@pytest.mark.parametrize("spec", SPECS.values(), ids=SPECS.keys())
def test_compiled_path_matches_torch_bitwise(spec: QNetSpec, learning: bool) -> None:
    """`agent.q_kernels` against the torch ops that define `QBank` (issue 16): the same bits in
    every result and every weight, step after step, for every batch size and order, with
    weights large enough to reach both tails of the activation."""
    if not compiled_path_ok(spec):
        pytest.skip("the compiled path is off here (torch sums rows in another order)")
    spec = spec.model_copy(update={"init_scale": 1.5, "learning": learning})
    n = 25
    seeds = [3000 + i for i in range(n)]
    ref, fast = QBank(spec, seeds, compiled=False), QBank(spec, seeds, compiled=True)
    rng = np.random.default_rng(16)
    for _ in range(300):
        idx = rng.permutation(n)[: int(rng.integers(1, n + 1))]
        trig = random_trigger(rng, idx)
        assert_bits_equal(ref.q_values(idx, trig[4]), fast.q_values(idx, trig[4]))
        assert_results_bits_equal(ref.trigger(*trig), fast.trigger(*trig))
        assert_bits_equal(ref.packed.numpy(), fast.packed.numpy())


def sum_in_lanes(row: np.ndarray, lanes: int) -> float:
    """ATen's inner sum with `lanes` vector lanes (4 = AVX2, 8 = AVX512), as `_row_sum` is for 4."""
    n = len(row)
    full = (n // lanes) * lanes
    acc = [row[j] for j in range(min(lanes, full))]
    for c in range(lanes, full, lanes):
        acc = [acc[j] + row[c + j] for j in range(lanes)]
    total = 0.0
    for k in range(full, n):
        total += row[k]
    for a in acc:
        total += a
    return total


def test_the_order_check_sees_another_order() -> None:
    """`row_sums_in_kernel_order` can fail: on its probe rows an 8-lane (AVX512) inner sum differs
    from the kernel's 4-lane order in many last bits, while a Python 4-lane sum agrees with it."""
    differing = 0
    for n in range(1, qk.MAX_ROW + 1):
        for row in order_probe_rows(n, 64):
            assert sum_in_lanes(row, 4) == qk.row_sum(row, n)
            differing += sum_in_lanes(row, 8) != qk.row_sum(row, n)
    assert differing > 100
    assert row_sums_in_kernel_order() == compiled_path_ok(QNetSpec())


def test_compiled_path_only_where_its_summation_order_is_known() -> None:
    """Rows of 16 or more summed elements (here 20 hidden units + the bias unit) keep torch."""
    assert not compiled_path_ok(QNetSpec(hidden=20))
    bank = QBank(QNetSpec(hidden=20), [1, 2])
    assert not bank.compiled
    out = bank.trigger(*random_trigger(np.random.default_rng(0), np.array([1, 0])))
    assert out.q_now.shape == (2, 3)


# --- state, frozen learning, seeding ------------------------------------------------------------


def test_state_round_trip_is_exact() -> None:
    spec = QNetSpec()
    bank = QBank(spec, range(5))
    rng = np.random.default_rng(4)
    for _ in range(40):
        bank.trigger(*random_trigger(rng, rng.permutation(5)[:2]))
    state = bank.get_state(3)
    copy = QBank(spec, [99, 98])
    copy.set_state(1, state)
    assert_states_bits_equal(copy.get_state(1), state)
    state["W1"][:] = 0.0  # get_state hands out copies
    assert not np.array_equal(bank.get_state(3)["W1"], state["W1"])
    for _ in range(20):  # the restored trial continues bit-for-bit
        _, x_prev, a_prev, reward, x_now = random_trigger(rng, np.array([0]))
        a = bank.trigger(np.array([3]), x_prev, a_prev, reward, x_now)
        b = copy.trigger(np.array([1]), x_prev, a_prev, reward, x_now)
        assert_results_bits_equal(a, b)
    assert_states_bits_equal(bank.get_state(3), copy.get_state(1))


def test_set_state_rejects_a_wrong_shape() -> None:
    bank = QBank(QNetSpec(hidden=4), [1])
    state = QBank(QNetSpec(hidden=5), [1]).get_state(0)
    with pytest.raises(ValueError, match="W1"):
        bank.set_state(0, state)


def test_learning_false_leaves_weights_unchanged() -> None:
    spec = QNetSpec(learning=False)
    bank, naive = QBank(spec, range(4)), NaiveQAgent(spec, 2)
    before, naive_before = bank.packed.clone(), naive.get_state()
    rng = np.random.default_rng(5)
    for _ in range(30):
        idx, x_prev, a_prev, reward, x_now = random_trigger(rng, rng.permutation(4)[:3])
        q_prev = bank.q_values(idx, x_prev)[np.arange(3), a_prev]
        out = bank.trigger(idx, x_prev, a_prev, reward, x_now)
        assert_bits_equal(out.td, (reward + spec.gamma * out.q_now.max(-1)) - q_prev)
        assert_bits_equal(out.q_now, bank.q_values(idx, x_now))
        naive.trigger(x_prev[0], int(a_prev[0]), float(reward[0]), x_now[0])
    assert torch.equal(bank.packed, before)
    assert_states_bits_equal(naive.get_state(), naive_before)


def test_init_depends_only_on_the_seed() -> None:
    spec = QNetSpec(init_scale=0.5, hidden=12)
    batch, single = QBank(spec, [5, 9, 13]), QBank(spec, [9])
    assert_states_bits_equal(batch.get_state(1), single.get_state(0))
    assert_states_bits_equal(batch.get_state(1), initial_parameters(spec, 9))
    assert_states_bits_equal(batch.get_state(1), NaiveQAgent(spec, 9).get_state())
    assert not np.array_equal(batch.get_state(0)["W1"], batch.get_state(1)["W1"])
    for name, scale in (("W1", 0.5), ("W2", 0.5), ("b1", 0.0), ("b2", 0.0)):
        values = getattr(batch, name).numpy()
        assert np.all(np.abs(values) <= scale)
        assert np.abs(values).max() >= 0.8 * scale  # U(−s, s), not a narrower range
    assert batch.W1.shape == (3, 3, 12, 6)
    assert batch.b1.shape == batch.W2.shape == (3, 3, 12)
    assert batch.b2.shape == (3, 3)


# --- Boltzmann–Gibbs selection ------------------------------------------------------------------


def softmax(q: np.ndarray, temperature: float) -> np.ndarray:
    e = np.exp((q - q.max()) / temperature)
    return e / e.sum()


@pytest.mark.parametrize(
    ("q", "temperature"),
    [([0.1, 0.25, 0.0], 0.1), ([1.0, -1.0, 0.5], 1.0), ([1000.0, 1000.2, 999.9], 0.2)],
    ids=["default-T", "T=1", "large-Q"],
)
def test_boltzmann_frequencies_match_softmax(q: list[float], temperature: float) -> None:
    n = 60_000
    p = softmax(np.array(q), temperature)
    rows = np.tile(q, (n, 1))
    # Random uniforms: a chi-square goodness of fit.
    picks = boltzmann_select(rows, temperature, np.random.default_rng(6).random(n))
    counts = np.bincount(picks, minlength=3)
    assert stats.chisquare(counts, n * p).pvalue > 1e-4
    # Evenly spread uniforms: inverse-CDF sampling gives each behaviour its mass to within 1/n.
    picks = boltzmann_select(rows, temperature, (np.arange(n) + 0.5) / n)
    np.testing.assert_allclose(np.bincount(picks, minlength=3) / n, p, rtol=0, atol=1.0 / n)


def test_boltzmann_rows_are_independent_and_follow_the_cdf() -> None:
    rng = np.random.default_rng(8)
    q, u = rng.normal(0, 1, (500, 3)), rng.random(500)
    picks = boltzmann_select(q, 0.5, u)
    cdf = [np.cumsum(softmax(row, 0.5)) for row in q]
    np.testing.assert_array_equal(
        picks, [np.searchsorted(c, ui * c[-1], side="right") for c, ui in zip(cdf, u, strict=True)]
    )
    alone = [boltzmann_select(q[i : i + 1], 0.5, u[i : i + 1])[0] for i in range(500)]
    np.testing.assert_array_equal(picks, alone)


finite_q = st.lists(
    st.floats(-20, 20, allow_nan=False, allow_subnormal=False), min_size=3, max_size=3
)
unit = st.floats(0, 1, exclude_max=True)


@given(q=finite_q, u=unit)
@settings(max_examples=200, deadline=None)
def test_boltzmann_small_temperature_picks_argmax(q: list[float], u: float) -> None:
    row = np.array(q)
    if np.sort(row)[-1] - np.sort(row)[-2] < 1e-3:
        return  # a near-tie: either leader is right
    assert boltzmann_select(row[None, :], 1e-6, np.array([u]))[0] == np.argmax(row)


@given(q=finite_q, u=st.lists(unit, min_size=2, max_size=20), temperature=st.floats(0.01, 10))
@settings(max_examples=200, deadline=None)
def test_boltzmann_is_deterministic_and_monotone_in_u(
    q: list[float], u: list[float], temperature: float
) -> None:
    rows = np.tile(q, (len(u), 1))
    us = np.sort(np.array(u))
    picks = boltzmann_select(rows, temperature, us)
    np.testing.assert_array_equal(picks, boltzmann_select(rows, temperature, us))
    assert np.all(np.diff(picks) >= 0)  # inverse CDF: a larger u never picks an earlier b
    assert np.all((picks >= 0) & (picks < 3))
    assert [boltzmann_pick(rows[i], temperature, us[i]) for i in range(len(u))] == picks.tolist()


def test_boltzmann_rejects_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match="need q"):
        boltzmann_select(np.zeros((4, 3)), 0.1, np.zeros(3))


# --- learnability ------------------------------------------------------------------------------


def test_learns_to_prefer_the_rewarded_behaviour() -> None:
    """Two states, reward 1 whenever behaviour 1 was chosen, 0 otherwise: every trial comes to
    prefer behaviour 1 in both states, and Q_1 approaches 1 / (1 − γ)."""
    spec = QNetSpec()
    states = np.array([[0.9, 0.8, 0.2, 0.1, 0.7, 0.3], [0.2, 0.3, 0.9, 0.8, 0.1, 0.6]])
    n = 4
    bank, idx, rng = QBank(spec, range(n)), np.arange(n), np.random.default_rng(7)
    s = rng.integers(0, 2, n)
    q = bank.q_values(idx, states[s])
    for _ in range(400):
        a = boltzmann_select(q, 0.5, rng.random(n))  # warmer than default: explore at first
        s_next = rng.integers(0, 2, n)
        q = bank.trigger(idx, states[s], a, (a == 1).astype(float), states[s_next]).q_now
        s = s_next
    for state in states:
        q = bank.q_values(idx, np.tile(state, (n, 1)))
        np.testing.assert_array_equal(q.argmax(-1), 1)
        assert np.all(q[:, 1] - np.delete(q, 1, axis=1).max(-1) > 1.0)
        np.testing.assert_allclose(q[:, 1], 1 / (1 - spec.gamma), rtol=0.05)
