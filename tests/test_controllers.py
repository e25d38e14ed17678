"""Genome layout, the batched sigmoid ANN and the policies that pick a network."""

import numpy as np
import pytest
from reference import advance_command, sigmoid, to_delta

from locustjump import controllers as C
from locustjump.creature import N_OBS

MAX_DELTA = np.deg2rad([2.0, 2.0, 2.0, 10.0, 10.0])


def genomes(layout, n, seed=0, bound=1.0, t=(0.5, 2.0)):
    rng = np.random.default_rng(seed)
    g = rng.uniform(-bound, bound, size=(n, layout.size))
    g[:, -1] = rng.uniform(*t, size=n)
    return g


def by_hand(genome, x, layout):
    """One individual, written out: sigmoid(x @ W1 / T), then sigmoid((h @ W2 + b2) / T)."""
    i, h, o = layout.n_in, layout.n_hidden, layout.n_out
    w1 = genome[: i * h].reshape(i, h)
    w2 = genome[i * h : i * h + h * o].reshape(h, o)
    b2 = genome[i * h + h * o : i * h + h * o + o]
    t = genome[-1]
    assert genome.size == i * h + h * o + o + 1
    hid = 1.0 / (1.0 + np.exp(-(x @ w1) / t))
    return 1.0 / (1.0 + np.exp(-(hid @ w2 + b2) / t))


# ----- layout ------------------------------------------------------------------------------


def test_layout_sizes():
    assert N_OBS == 12
    lo, up = C.lower_layout(), C.upper_layout()
    assert (lo.n_in, lo.n_hidden, lo.n_out) == (12, 15, 5)
    assert (up.n_in, up.n_hidden, up.n_out) == (12, 15, 2)
    assert lo.size == 12 * 15 + 15 * 5 + 5 + 1 == 261
    assert up.size == 12 * 15 + 15 * 2 + 2 + 1 == 213
    assert C.lower_layout(4).size == 12 * 4 + 4 * 5 + 5 + 1


def test_layout_bounds():
    low, high = C.lower_layout().bounds(5.0, (0.2, 5.0))
    assert low.shape == high.shape == (261,)
    assert np.all(low[:-1] == -5.0) and np.all(high[:-1] == 5.0)
    assert (low[-1], high[-1]) == (0.2, 5.0)
    ilow, ihigh = C.lower_layout().init_bounds(1.0, (0.2, 5.0))
    assert np.all(ilow[:-1] == -1.0) and np.all(ihigh[:-1] == 1.0)
    assert (ilow[-1], ihigh[-1]) == (0.5, 2.0)
    ilow, ihigh = C.lower_layout().init_bounds(1.0, (1.0, 1.5))  # kept inside the allowed range
    assert (ilow[-1], ihigh[-1]) == (1.0, 1.5)


def test_check_accepts_and_promotes():
    lay = C.lower_layout()
    g = genomes(lay, 1)[0]
    out = lay.check(g)
    assert out.shape == (1, 261)
    assert lay.check(genomes(lay, 3)).shape == (3, 261)


@pytest.mark.parametrize("shape", [(260,), (3, 262), (2, 3, 261), (261, 3)])
def test_check_rejects_wrong_shapes_naming_the_expected_one(shape):
    lay = C.lower_layout()
    with pytest.raises(ValueError) as err:
        lay.check(np.zeros(shape), what="take-off genome")
    msg = str(err.value)
    assert "(N, 261)" in msg
    assert "12-15-5" in msg
    assert "take-off genome" in msg
    assert str(shape) in msg


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_check_rejects_non_finite(bad):
    lay = C.upper_layout()
    g = genomes(lay, 2)
    g[1, 7] = bad
    with pytest.raises(ValueError, match="non-finite"):
        lay.check(g)
    with pytest.raises(ValueError, match="non-finite"):
        C.MLP.from_genomes(g, lay)


# ----- the network ---------------------------------------------------------------------------


def test_from_genomes_shapes_and_unpacking():
    lay = C.lower_layout()
    g = genomes(lay, 4)
    net = C.MLP.from_genomes(g, lay)
    assert len(net) == 4
    assert net.w1.shape == (4, 12, 15)
    assert net.w2.shape == (4, 15, 5)
    assert net.b2.shape == (4, 5)
    assert net.inv_t.shape == (4, 1)
    np.testing.assert_array_equal(net.w1[2], g[2, :180].reshape(12, 15))
    np.testing.assert_array_equal(net.w2[2], g[2, 180:255].reshape(15, 5))
    np.testing.assert_array_equal(net.b2[2], g[2, 255:260])
    assert net.inv_t[2, 0] == 1.0 / g[2, 260]
    # a copy, not a view of the genomes
    g[2, 0] += 1.0
    assert net.w1[2, 0, 0] != g[2, 0]


@pytest.mark.parametrize(
    "layout", [C.lower_layout(), C.upper_layout(), C.lower_layout(3)], ids=["lower", "upper", "h3"]
)
def test_forward_matches_hand_computation(layout):
    n = 6
    g = genomes(layout, n, seed=1, bound=2.0, t=(0.3, 3.0))
    x = np.random.default_rng(2).normal(size=(n, layout.n_in))
    y = C.MLP.from_genomes(g, layout)(x)
    assert y.shape == (n, layout.n_out)
    for i in range(n):
        np.testing.assert_allclose(y[i], by_hand(g[i], x[i], layout), rtol=0, atol=1e-12)


def test_temperature_scales_both_layers():
    lay = C.upper_layout()
    g = genomes(lay, 1, seed=3)
    x = np.random.default_rng(4).normal(size=(1, 12))
    g_hot = g.copy()
    g_hot[:, -1] *= 4.0
    y, y_hot = C.MLP.from_genomes(g, lay)(x), C.MLP.from_genomes(g_hot, lay)(x)
    assert not np.allclose(y, y_hot)
    np.testing.assert_allclose(y_hot[0], by_hand(g_hot[0], x[0], lay), atol=1e-12)


@pytest.mark.parametrize("n", [2, 7, 50])
def test_batch_slice_is_bit_identical_to_running_alone(n):
    lay = C.lower_layout()
    g = genomes(lay, n, seed=n, bound=5.0, t=(0.2, 5.0))
    x = np.random.default_rng(n + 1).normal(size=(n, 12)) * 3.0
    net = C.MLP.from_genomes(g, lay)
    y = net(x)
    for i in range(n):
        alone = C.MLP.from_genomes(g[i], lay)(x[i : i + 1])
        assert np.array_equal(alone, y[i : i + 1]), i
        assert np.array_equal(net.take([i])(x[i : i + 1]), y[i : i + 1]), i
    sub = [n - 1, 0]
    assert np.array_equal(net.take(sub)(x[sub]), y[sub])


@pytest.mark.parametrize("n", [1, 25, 50])
def test_forward_is_the_broadcast_sum_bit_for_bit(n):
    """The compiled forward pass equals numpy's broadcast sum (products added one
    by one in input order) bit for bit: the arithmetic the shipped genomes were
    evolved with."""
    rng = np.random.default_rng(n)
    for layout in (C.lower_layout(), C.upper_layout(), C.lower_layout(3)):
        for scale in (1e-3, 1.0, 100.0):
            g = genomes(layout, n, seed=int(scale * 7) + n, bound=5.0, t=(0.2, 5.0))
            x = rng.normal(size=(n, layout.n_in)) * scale
            net = C.MLP.from_genomes(g, layout)
            h = sigmoid((x[:, :, None] * net.w1).sum(axis=1) * net.inv_t)
            want = sigmoid(((h[:, :, None] * net.w2).sum(axis=1) + net.b2) * net.inv_t)
            assert np.array_equal(net(x), want)


def test_forward_rejects_an_input_of_the_wrong_shape():
    net = C.MLP.from_genomes(genomes(C.lower_layout(), 3, seed=1), C.lower_layout())
    with pytest.raises(ValueError, match="ANN input"):
        net(np.zeros((2, 12)))
    with pytest.raises(ValueError, match="ANN input"):
        net(np.zeros((3, 11)))


def test_to_delta_writes_in_place_when_asked():
    mx = np.deg2rad([2.0, 2.0, 2.0, 10.0, 10.0])
    y = np.random.default_rng(1).uniform(size=(4, 5))
    want = (2.0 * y - 1.0) * mx
    assert np.array_equal(to_delta(y, mx), want)
    out = to_delta(y, mx, out=y)
    assert out is y and np.array_equal(y, want)


def test_outputs_lie_in_the_open_unit_interval():
    lay = C.lower_layout()
    g = genomes(lay, 200, seed=5)  # generation-0 genomes
    x = np.random.default_rng(6).uniform(-2, 2, size=(200, 12))
    y = C.MLP.from_genomes(g, lay)(x)
    assert np.all(y > 0.0) and np.all(y < 1.0)
    # extreme genomes and inputs saturate but never overflow or go outside [0, 1]
    g = genomes(lay, 50, seed=7, bound=5.0, t=(0.2, 0.2))
    y = C.MLP.from_genomes(g, lay)(np.full((50, 12), 1e6))
    assert np.all(np.isfinite(y)) and np.all(y >= 0.0) and np.all(y <= 1.0)


def test_sigmoid():
    a = np.array([-1e4, -3.0, 0.0, 2.0, 1e4])
    with np.errstate(over="raise"):
        s = sigmoid(a)
    np.testing.assert_allclose(s[1:4], 1.0 / (1.0 + np.exp(-a[1:4])), rtol=1e-14)
    assert s[2] == 0.5
    assert s[0] == 0.0 and s[-1] == 1.0


# ----- commands ------------------------------------------------------------------------------


def test_to_delta():
    mx = np.deg2rad([2.0, 2.0, 2.0, 10.0, 10.0])
    y = np.array([[0.0] * 5, [0.5] * 5, [1.0] * 5, [0.75] * 5])
    d = to_delta(y, mx)
    np.testing.assert_array_equal(d[0], -mx)
    np.testing.assert_array_equal(d[1], 0.0)
    np.testing.assert_array_equal(d[2], mx)
    np.testing.assert_allclose(d[3], 0.5 * mx, rtol=1e-15)


def test_advance_command_accumulates_and_clips_in_place():
    low = np.array([-1.0, -0.5])
    high = np.array([1.0, 0.2])
    cmd = np.zeros((1, 2))
    out = advance_command(cmd, np.array([[0.3, 0.1]]), low, high)
    assert out is cmd
    np.testing.assert_allclose(cmd, [[0.3, 0.1]])
    advance_command(cmd, np.array([[0.3, 0.1]]), low, high)
    np.testing.assert_allclose(cmd, [[0.6, 0.2]])
    advance_command(cmd, np.array([[0.6, 0.1]]), low, high)
    np.testing.assert_allclose(cmd, [[1.0, 0.2]])  # held at the range
    advance_command(cmd, np.array([[-0.25, -0.1]]), low, high)
    np.testing.assert_allclose(cmd, [[0.75, 0.1]])  # and comes back from the limit at once
    for _ in range(20):
        advance_command(cmd, np.array([[-0.3, -0.3]]), low, high)
    np.testing.assert_array_equal(cmd, [low])


# ----- policies ------------------------------------------------------------------------------


def constant_upper(b0, b1):
    """Upper nets whose outputs are sigmoid(b0), sigmoid(b1) whatever the input."""
    lay = C.upper_layout()
    g = np.zeros((len(b0), lay.size))
    g[:, -3] = b0
    g[:, -2] = b1
    g[:, -1] = 1.0
    return C.MLP.from_genomes(g, lay)


def lower_nets(n, seed):
    lay = C.lower_layout()
    return C.MLP.from_genomes(genomes(lay, n, seed=seed), lay)


def test_composed_picks_the_larger_output_and_take_off_on_ties():
    n = 4
    up = constant_upper([0.0, 1.0, 0.3, -2.0], [1.0, 0.0, 0.3, -1.0])
    pol = C.Composed(lower_nets(n, 1), lower_nets(n, 2), up, switch_every=10, max_delta=MAX_DELTA)
    obs = np.random.default_rng(0).normal(size=(n, 12))
    c = pol.choose(0, obs, np.zeros(n, dtype=np.int8))
    np.testing.assert_array_equal(c, [1, 0, 0, 1])
    assert c.dtype == np.int8


def test_composed_changes_choice_only_at_multiples_of_every():
    n, every, steps = 30, 10, 80
    lay = C.upper_layout()
    up = C.MLP.from_genomes(genomes(lay, n, seed=8, bound=3.0), lay)
    pol = C.Composed(lower_nets(n, 1), lower_nets(n, 2), up, switch_every=every, max_delta=MAX_DELTA)
    rng = np.random.default_rng(9)
    prev = np.zeros(n, dtype=np.int8)
    changes_at_multiples = 0
    for step in range(steps):
        obs = rng.normal(size=(n, 12)) * 3.0
        c = pol.choose(step, obs, prev)
        if step % every:
            assert c is prev
        else:
            out = up(obs)
            np.testing.assert_array_equal(c, (out[:, 1] > out[:, 0]).astype(np.int8))
            changes_at_multiples += np.count_nonzero(c != prev)
        prev = c
    assert changes_at_multiples > 0  # the test saw the upper net change its mind


def test_composed_every_one_decides_at_each_step():
    up = constant_upper([0.0], [1.0])
    pol = C.Composed(lower_nets(1, 1), lower_nets(1, 2), up, switch_every=1, max_delta=MAX_DELTA)
    obs = np.zeros((1, 12))
    for step in range(5):
        assert pol.choose(step, obs, np.zeros(1, dtype=np.int8))[0] == 1


def test_sequence_switches_at_handover_step():
    pol = C.Sequence(lower_nets(3, 1), lower_nets(3, 2), handover_step=100, max_delta=MAX_DELTA)
    obs = np.zeros((3, 12))
    prev = np.zeros(3, dtype=np.int8)
    for step, want in [(0, 0), (50, 0), (99, 0), (100, 1), (101, 1), (299, 1)]:
        np.testing.assert_array_equal(pol.choose(step, obs, prev), [want] * 3)


def test_single_always_chooses_zero():
    pol = C.Single(lower_nets(3, 1), MAX_DELTA)
    obs = np.zeros((3, 12))
    for step in (0, 1, 10, 1000):
        np.testing.assert_array_equal(pol.choose(step, obs, np.ones(3, dtype=np.int8)), [0, 0, 0])
    assert len(pol.take([1]).nets[0]) == 1


def test_active_net_picks_each_individuals_network():
    n = 5
    t, land = lower_nets(n, 1), lower_nets(n, 2)
    pol = C.Sequence(t, land, handover_step=10, max_delta=MAX_DELTA)
    obs = np.random.default_rng(3).normal(size=(n, 12))
    yt, yl = t(obs), land(obs)
    assert not np.allclose(yt, yl)
    mixed = np.array([0, 1, 1, 0, 1], dtype=np.int8)
    y = C.active_net(pol, mixed)(obs)
    assert y.shape == (n, 5)
    for i in range(n):
        assert np.array_equal(y[i], (yl if mixed[i] else yt)[i])
    assert np.array_equal(C.active_net(pol, np.zeros(n, dtype=np.int8))(obs), yt)
    assert np.array_equal(C.active_net(pol, np.ones(n, dtype=np.int8))(obs), yl)
    single = C.Single(t, MAX_DELTA)
    assert np.array_equal(C.active_net(single, np.zeros(n, dtype=np.int8))(obs), yt)


def test_policy_take_slices_every_network():
    n = 6
    lay = C.upper_layout()
    up = C.MLP.from_genomes(genomes(lay, n, seed=4, bound=3.0), lay)
    pol = C.Composed(lower_nets(n, 1), lower_nets(n, 2), up, switch_every=5, max_delta=MAX_DELTA)
    obs = np.random.default_rng(5).normal(size=(n, 12)) * 3.0
    full = pol.choose(0, obs, np.zeros(n, dtype=np.int8))
    for i in range(n):
        sub = pol.take([i])
        assert sub.switch_every == 5
        assert np.array_equal(sub.choose(0, obs[[i]], np.zeros(1, dtype=np.int8)), full[[i]])
        assert np.array_equal(C.active_net(sub, full[[i]])(obs[[i]]), C.active_net(pol, full)(obs)[[i]])
    seq = C.Sequence(lower_nets(n, 1), lower_nets(n, 2), 42, MAX_DELTA).take([2, 3])
    assert seq.handover_step == 42 and len(seq.nets[0]) == len(seq.nets[1]) == 2


# ----- the stand-up between a landing and a take-off (controller.restore_steps) --------------


def sign_upper(n):
    """Upper nets that pick the landing where the first input is positive, the take-off
    elsewhere: one hidden unit reads x0, and the outputs are sigmoid(+-(10 h - 5))."""
    lay = C.upper_layout()
    a, h, o = lay.n_in * lay.n_hidden, lay.n_hidden, lay.n_out
    g = np.zeros((n, lay.size))
    g[:, 0] = 5.0  # input 0 -> hidden 0
    g[:, a + 0 * o + 0], g[:, a + 0 * o + 1] = -10.0, 10.0  # hidden 0 -> take-off, landing
    g[:, a + h * o + 0], g[:, a + h * o + 1] = 5.0, -5.0
    g[:, -1] = 1.0
    return C.MLP.from_genomes(g, lay)


def test_restore_moves_each_target_toward_the_crouch_by_its_joints_angle_at_most_the_rate_limit():
    restore = C.Restore(MAX_DELTA)
    obs = np.zeros((2, 12))
    obs[0, :5] = np.deg2rad([1.0, -3.0, 0.0, -20.0, 4.0])
    obs[1, :5] = np.deg2rad([-0.5, 2.0, 2.0, 25.0, -10.0])
    out = restore.output_tanh(obs, None, np.empty((2, 5)))
    # -angle / max_delta, clipped: degrees over (2, 2, 2, 10, 10)
    np.testing.assert_allclose(out, [[-0.5, 1.0, 0.0, 1.0, -0.4], [0.25, -1.0, -1.0, -1.0, 1.0]])
    assert np.array_equal(obs[0, :5], np.deg2rad([1.0, -3.0, 0.0, -20.0, 4.0]))  # its input unchanged


def test_restore_of_the_steerable_locust_reads_each_sides_angle():
    """Channels theta1-3, phi1 left, right, phi2 left, right (creature.drive_channels);
    a side's angle is the joint's mean plus (left) or minus (right) its asymmetry,
    inputs 11 and 12 (kernels.observe_steering)."""
    max_delta = C.channel_limits([2.0, 2.0, 2.0, 10.0, 10.0], "split")
    restore = C.Restore(max_delta)
    obs = np.zeros((1, 15))
    obs[0, :5] = np.deg2rad([0.0, 0.0, 1.0, -15.0, 6.0])
    obs[0, 11], obs[0, 12] = np.deg2rad(-5.0), np.deg2rad(2.0)  # phi1 left -20, right -10; phi2 left 8, right 4
    obs[0, 13] = 1.0  # a turn command, which the stand-up ignores
    out = restore.output_tanh(obs, None, np.empty((1, 7)))
    np.testing.assert_allclose(out, [[0.0, 0.0, -0.5, 1.0, 1.0, -0.8, -0.4]], atol=1e-12)
    # mirror-symmetric: the mirror image of the posture gets the mirror image of the action
    mirrored = obs.copy()
    mirrored[:, C.MIRROR_OBS] *= -1.0
    out_m = restore.output_tanh(mirrored, None, np.empty((1, 7)))
    np.testing.assert_allclose(out_m[:, C.MIRROR_OUT], out, atol=1e-12)


def test_restore_refuses_a_drive_it_does_not_know():
    with pytest.raises(ValueError, match="6 rate limits"):
        C.Restore(np.ones(6))
    with pytest.raises(ValueError, match="expected 12 inputs"):
        C.Restore(MAX_DELTA).output_tanh(np.zeros((1, 15)), None, np.empty((1, 5)))


def test_the_restore_schedule_stands_up_between_a_landing_and_the_take_off():
    T, L, R = C.TAKEOFF, C.LANDING, C.RESTORE
    picks = [T, T, L, L, T, T, T, T, T, L, T, L, L]
    left = np.zeros(1, dtype=np.int64)
    prev, got = np.zeros(1, dtype=np.int8), []
    for p in picks:
        prev = C.restore_schedule(np.array([p], dtype=np.int8), prev, left, 3)
        got.append(int(prev[0]))
    # after each landing, 3 steps of stand-up, then the take-off; a landing cuts it short
    assert got == [T, T, L, L, R, R, R, T, T, L, R, L, L]


def test_composed_stands_up_for_restore_steps_when_it_hands_over_to_the_take_off():
    n, steps = 2, 30
    pol = C.Composed(lower_nets(n, 1), lower_nets(n, 2), sign_upper(n), 5, MAX_DELTA, restore_steps=7)
    assert len(pol.nets) == 3 and isinstance(pol.nets[C.RESTORE], C.Restore)
    obs = np.zeros((n, 12))
    prev, got = np.zeros(n, dtype=np.int8), []
    for k in range(steps):
        obs[:, 0] = [1.0 if 5 <= k < 15 else -1.0, -1.0]  # individual 0 lands for steps 5-14
        prev = pol.choose(k, obs, prev)
        got.append(prev.copy())
    got = np.array(got)
    assert list(got[:, 0]) == [0] * 5 + [1] * 10 + [2] * 7 + [0] * 8
    assert not got[:, 1].any()  # never landed: no stand-up
    again = pol.choose(0, obs, np.full(n, C.LANDING, dtype=np.int8))  # a new trial starts afresh
    assert list(again) == [0, 0]
    plain = C.Composed(lower_nets(n, 1), lower_nets(n, 2), sign_upper(n), 5, MAX_DELTA)
    assert len(plain.nets) == 2 and plain.restore_steps == 0
    sub = pol.take([0])
    assert sub.restore_steps == 7 and len(sub.nets) == 3 and len(sub.nets[0]) == 1
    pooled = C.concat([pol, pol])
    assert pooled.restore_steps == 7 and len(pooled.nets[0]) == 2 * n
    with pytest.raises(ValueError, match="restore_steps"):
        C.concat([pol, plain])


def test_active_net_runs_the_restore_on_the_rows_that_stand_up():
    n = 4
    t, land = lower_nets(n, 1), lower_nets(n, 2)
    pol = C.Composed(t, land, sign_upper(n), 5, MAX_DELTA, restore_steps=3)
    obs = np.random.default_rng(3).normal(size=(n, 12)) * 0.05
    choice = np.array([0, 2, 1, 2], dtype=np.int8)
    out = C.active_net(pol, choice).output_tanh(obs, np.empty((n, 15)), np.empty((n, 5)))
    want_t, want_l = t.output_tanh(obs, np.empty((n, 15)), np.empty((n, 5))), land(obs) * 2.0 - 1.0
    assert np.array_equal(out[0], want_t[0])
    np.testing.assert_allclose(out[2], want_l[2], atol=1e-12)
    np.testing.assert_array_equal(out[[1, 3]], np.clip(-obs[[1, 3], :5] / MAX_DELTA, -1.0, 1.0))


def test_seeking_stands_up_between_a_landing_and_the_take_off_as_composed_does():
    """The goal-directed upper ANN's choice goes through the same schedule; its turn
    command is still set at every choice."""
    lay = C.seeking_layout()
    a, h, o = lay.n_in * lay.n_hidden, lay.n_hidden, lay.n_out
    g = np.zeros((1, lay.size))
    g[0, C.n_inputs("split") * h] = 5.0  # the target's first input (sin bearing) -> hidden 0
    g[0, a + 0], g[0, a + 1] = -10.0, 10.0  # hidden 0 -> take-off, landing
    g[0, a + h * o + 0], g[0, a + h * o + 1] = 5.0, -5.0
    g[0, -1] = 1.0
    upper = C.MLP.from_genomes(g, lay)
    split = C.lower_layout(steering="split")
    lower = [C.MLP.from_genomes(genomes(split, 1, seed=s), split) for s in (1, 2)]
    max_delta = C.channel_limits([2.0, 2.0, 2.0, 10.0, 10.0], "split")
    pol = C.Seeking(*lower, upper, 2, max_delta, restore_steps=3)
    obs, prev, got = np.zeros((1, 15)), np.zeros(1, dtype=np.int8), []
    for k in range(12):
        pol.sensed = np.array([[1.0 if 2 <= k < 4 else -1.0, 0.0, 0.5]])  # wants the landing at steps 2-3
        prev = pol.choose(k, obs, prev)
        got.append(int(prev[0]))
    assert got == [0, 0, 1, 1, 2, 2, 2, 0, 0, 0, 0, 0]
    assert pol.command.shape == (1,) and pol.take([0]).restore_steps == 3
