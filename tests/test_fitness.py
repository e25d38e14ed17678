"""Fitness functions and jump metrics on hand-made trajectories with hand-computed answers."""

import numpy as np
import pytest

from locustjump import fitness
from locustjump.metrics import MIN_FLIGHT_S, Trajectory, flights, jump_metrics, min_flight_steps

DT = 1.0 / 120.0
EXACT = dict(rel=1e-12, abs=1e-15)


def grounded(n, steps, dt=DT):
    """A trajectory at rest on the ground (contacts everywhere), upright."""
    tr = Trajectory.empty(n, steps, dt)
    tr.contacts[:] = 4
    tr.up[:] = 1.0
    return tr


# ----- metrics.flights ---------------------------------------------------------------------


def b(s):
    return np.array([c == "1" for c in s])


@pytest.mark.parametrize(
    "seq, k, expected",
    [
        ("001110", 3, [(2, 5)]),
        ("001110", 4, []),  # shorter than the minimum
        ("0011110011100", 4, [(2, 6)]),  # the 3-run is ignored
        ("0011110011100", 3, [(2, 6), (8, 11)]),
        ("111000", 1, []),  # at the very start: no take-off was seen
        ("000111", 1, []),  # not ended by a touchdown
        ("1110011100111", 2, [(5, 8)]),  # only the middle one counts
        ("0101010", 1, [(1, 2), (3, 4), (5, 6)]),
        ("000000", 1, []),
        ("111111", 1, []),
        ("", 1, []),
    ],
)
def test_flights(seq, k, expected):
    got = flights(b(seq), k)
    assert [(int(s), int(e)) for s, e in got] == expected
    a = b(seq)
    for s, e in got:  # the documented property
        assert a[s:e].all() and not a[s - 1] and not a[e]


def test_min_flight_steps():
    assert MIN_FLIGHT_S == 0.050
    assert min_flight_steps(1.0 / 120.0) == 6
    assert min_flight_steps(1.0 / 100.0) == 5
    assert min_flight_steps(1.0 / 240.0) == 12
    assert min_flight_steps(0.03) == 2  # rounds up


# ----- metrics.jump_metrics --------------------------------------------------------------------


def one_jump_trajectory():
    """Contact on samples 0..9, airborne 10..19, touchdown at 20, at rest to 30."""
    tr = grounded(2, 30)
    tr.contacts[0, 10:20] = 0
    tr.pos[0, :, 2] = 0.02
    tr.pos[0, :, :2] = [0.01, -0.02]  # the start, and the take-off point (sample 9)
    tr.pos[0, 10:20, 0] = np.linspace(0.01, 0.07, 10)
    tr.pos[0, 10:20, 2] = [0.05, 0.1, 0.2, 0.25, 0.3, 0.28, 0.2, 0.15, 0.1, 0.05]
    tr.pos[0, 20:, :2] = [0.07, 0.06]  # lands 0.06 forward and 0.08 sideways: 0.1 away
    tr.up[0, 15] = -0.2
    tr.up[0, 25:] = 0.9
    return tr


def test_jump_metrics_one_jump():
    tr = one_jump_trajectory()
    m = jump_metrics(tr, body_length=0.05)
    assert m["n_jumps"] == 1
    (j,) = m["jumps"]
    assert j["takeoff_s"] == round(9 / 120, 6)
    assert j["distance_m"] == pytest.approx(0.1, **EXACT)
    assert j["distance_bl"] == pytest.approx(2.0, **EXACT)
    assert j["apex_m"] == 0.3
    assert j["apex_bl"] == pytest.approx(6.0, **EXACT)
    assert j["flight_s"] == pytest.approx(10 / 120, **EXACT)
    assert m["distance_m"] == pytest.approx(0.1, **EXACT)
    assert m["forward_m"] == pytest.approx(0.06, **EXACT)
    assert m["steps"] == 30
    assert m["duration_s"] == pytest.approx(0.25, **EXACT)
    assert m["failed"] is False
    assert m["min_up"] == -0.2
    assert m["final_up"] == 0.9
    assert m["overturned"] is True
    assert m["overturned_at_s"] == round(15 / 120, 6)  # the first sample with S_y < 0
    assert m["last3_over_first3"] is None  # fewer than six jumps
    assert m["body_length_m"] == 0.05


def test_jump_metrics_of_the_other_individual():
    tr = one_jump_trajectory()
    tr.failed[1] = True
    m = jump_metrics(tr, body_length=0.05, i=1)
    assert m["n_jumps"] == 0 and m["jumps"] == []
    assert m["failed"] is True
    assert m["overturned"] is False and m["min_up"] == 1.0
    assert m["overturned_at_s"] is None
    assert m["distance_m"] == 0.0
    # take() keeps the individual
    m0 = jump_metrics(tr.take(0), body_length=0.05)
    assert m0["n_jumps"] == 1 and m0["jumps"][0]["apex_m"] == 0.3


def seven_jumps_trajectory(dists, extra_hop=True, rests=None):
    """Each jump: rests[k] (default 4) contact samples, then 8 airborne; x moves by the jump's distance."""
    rests = [4] * len(dists) if rests is None else rests
    steps = sum(rests) + 8 * len(dists) + 12
    tr = grounded(1, steps)
    tr.pos[0, :, 2] = 0.02
    x, t = 0.0, 0
    for d, rest in zip(dists, rests, strict=True):
        tr.pos[0, t:, 0] = x
        t += rest
        tr.contacts[0, t : t + 8] = 0
        tr.pos[0, t : t + 8, 0] = x + d * np.arange(1, 9) / 9
        tr.pos[0, t : t + 8, 2] = 0.2
        x += d
        t += 8
        tr.pos[0, t:, 0] = x
    if extra_hop:  # a hop too short to be a jump (3 samples < 6)
        tr.contacts[0, t + 2 : t + 5] = 0
        tr.pos[0, t + 2 : t + 5, 2] = 0.03
    # and a final run that never touches down
    tr.contacts[0, -3:] = 0
    tr.pos[0, -3:, 2] = 5.0
    return tr


def test_jump_metrics_counts_jumps_and_the_fade():
    dists = [0.3, 0.2, 0.1, 0.2, 0.05, 0.05, 0.05]
    tr = seven_jumps_trajectory(dists)
    m = jump_metrics(tr, body_length=0.1)
    assert m["n_jumps"] == 7
    np.testing.assert_allclose([j["distance_m"] for j in m["jumps"]], dists, rtol=1e-12)
    assert all(j["apex_m"] == 0.2 for j in m["jumps"])  # the un-landed run's 5 m is not an apex
    assert all(j["flight_s"] == pytest.approx(8 / 120) for j in m["jumps"])
    np.testing.assert_allclose([j["takeoff_s"] for j in m["jumps"]], [round((12 * k + 3) / 120, 6) for k in range(7)])
    assert m["last3_over_first3"] == pytest.approx(0.05 / 0.2, rel=1e-12)
    assert m["distance_m"] == pytest.approx(sum(dists), rel=1e-12)
    assert m["overturned"] is False


def test_jump_metrics_fade_needs_six_jumps():
    m = jump_metrics(seven_jumps_trajectory([0.1] * 5), body_length=0.1)
    assert m["n_jumps"] == 5 and m["last3_over_first3"] is None
    m = jump_metrics(seven_jumps_trajectory([0.1] * 6), body_length=0.1)
    assert m["n_jumps"] == 6 and m["last3_over_first3"] == pytest.approx(1.0, rel=1e-12)


def test_smoothness_of_an_even_gait_and_of_an_uneven_one():
    # even: every take-off 12 samples after the last, every jump 1 BL
    m = jump_metrics(seven_jumps_trajectory([0.1] * 4), body_length=0.1)
    assert m["mean_jump_bl"] == pytest.approx(1.0, rel=1e-12)
    assert m["interval_cv"] == pytest.approx(0.0, abs=1e-9)
    assert m["bounces"] == 0
    # uneven: rests of 4, 4, 16 and 28 samples give take-off gaps of 12, 24 and 36 samples,
    # whose population std / mean is sqrt(96) / 24; two jumps under 0.25 BL are bounces
    dists = [0.1, 0.02, 0.024, 0.2]
    m = jump_metrics(seven_jumps_trajectory(dists, rests=[4, 4, 16, 28]), body_length=0.1)
    np.testing.assert_allclose([j["takeoff_s"] for j in m["jumps"]], np.array([3, 15, 39, 75]) / 120, atol=1e-6)
    assert m["interval_cv"] == pytest.approx(np.sqrt(96) / 24, rel=1e-4)
    assert m["mean_jump_bl"] == pytest.approx(np.mean(dists) / 0.1, rel=1e-12)
    assert m["bounces"] == 2


def test_smoothness_needs_two_intervals_for_a_cv():
    assert jump_metrics(seven_jumps_trajectory([0.1, 0.1]), body_length=0.1)["interval_cv"] is None
    m = jump_metrics(grounded(1, 20), body_length=0.1)
    assert (m["mean_jump_bl"], m["interval_cv"], m["bounces"]) == (0.0, None, 0)


# ----- take-off ----------------------------------------------------------------------------


def test_takeoff_paper_is_distance_times_height_times_up():
    tr = grounded(3, 4)
    tr.pos[0, 0] = [1.0, 2.0, 0.1]
    tr.pos[0, 1:4] = [[1.5, 2.0, 0.5], [2.0, 3.0, 0.9], [3.0, 5.0, 0.4]]
    tr.pos[0, 4] = [4.0, 6.0, 0.2]  # D = |(3, 4)| = 5, H = 0.9
    tr.up[0, -1] = 0.8
    tr.up[0, 2] = -1.0  # only the last S_y counts
    tr.pos[1] = tr.pos[0]
    tr.up[1, -1] = -0.5  # landed on its back: negative in the paper's formula
    tr.pos[2, :, 2] = 0.3  # did not move: D = 0
    e = fitness.takeoff_paper(tr)
    assert e[0] == pytest.approx(5.0 * 0.9 * 0.8, **EXACT)
    assert e[1] == pytest.approx(5.0 * 0.9 * -0.5, **EXACT)
    assert e[2] == 0.0
    # a jump backwards scores as much as forwards
    tr.pos[1, -1, :2] = [-2.0, -2.0]
    tr.up[1, -1] = 0.8
    assert fitness.takeoff_paper(tr)[1] == pytest.approx(5.0 * 0.9 * 0.8, **EXACT)


def flight_trajectory(n=1, steps=30):
    """Contact 0..4, flight 5..12 (8 samples), touchdown at 13; x = 0.01 t; start z 0.05."""
    tr = grounded(n, steps)
    t = np.arange(steps + 1)
    tr.pos[:, :, 0] = 0.01 * t
    tr.pos[:, :, 2] = 0.05
    tr.contacts[:, 5:13] = 0
    tr.pos[:, 5:13, 2] = [0.1, 0.15, 0.2, 0.25, 0.22, 0.18, 0.1, 0.07]
    tr.up[:, -1] = 0.9
    return tr


def test_takeoff_robust_first_flight():
    tr = flight_trajectory(2)
    # individual 1 also makes a second, bigger jump later: it must be ignored
    tr.contacts[1, 17:25] = 0
    tr.pos[1, 17:25, 2] = 1.0
    tr.pos[1, 25:, 0] += 1.0
    e = fitness.takeoff_robust(tr)
    expect = (0.13 - 0.04) * (0.25 - 0.05) * 0.9  # D: x[13] - x[4]; H: apex - start height
    assert e[0] == pytest.approx(expect, **EXACT)
    assert e[1] == pytest.approx(expect, **EXACT)
    # the paper's version does count the later jump
    assert fitness.takeoff_paper(tr)[1] > fitness.takeoff_paper(tr)[0]


def test_takeoff_robust_clips_backwards_jumps_and_upside_down_landings():
    tr = flight_trajectory(3)
    tr.pos[0, :, 0] *= -1.0  # backwards
    tr.up[1, -1] = -0.7  # on its back
    tr.pos[2, 5:13, 2] = 0.01  # "flight" below the start height: H < 0
    e = fitness.takeoff_robust(tr)
    np.testing.assert_array_equal(e, [0.0, 0.0, 0.0])


def test_takeoff_robust_without_a_flight_counts_a_tenth():
    tr = flight_trajectory(3)
    tr.contacts[0, :] = 1  # never airborne
    tr.contacts[1, :] = 1
    tr.contacts[1, 5:10] = 0  # 5 samples < 6: not a flight
    tr.contacts[2, :] = 1
    tr.contacts[2, 20:] = 0  # airborne at the end, never touched down
    e = fitness.takeoff_robust(tr)
    no_flight = 0.1 * (0.30 - 0.0) * (0.25 - 0.05) * 0.9  # last-step x minus first; max z minus start
    np.testing.assert_allclose(e, [no_flight] * 3, rtol=1e-12)
    assert e[0] < fitness.takeoff_robust(flight_trajectory(1))[0]


# ----- landing -----------------------------------------------------------------------------


def test_landing_paper_reads_the_last_step():
    tr = grounded(2, 5)
    a0 = np.array([0.1, 0.2, 0.3, -0.4, 0.5])
    tr.angles[:] = a0
    tr.angles[0, -1] = a0 + [0.1, -0.2, 0.0, 0.0, 0.05]  # posture cost 0.35
    tr.vel[0, -1] = [0.3, 9.0, -0.2]  # |vx| + |vz| = 0.5; v_y is not counted
    tr.up[0, -1] = 0.5
    tr.vel[0, 1:-1] = 100.0  # earlier steps do not count
    tr.angles[0, 1:-1] += 3.0
    e = fitness.landing_paper(tr)
    assert e[0] == pytest.approx(-(0.5 + 0.35) / 0.5, **EXACT)
    assert e[1] == 0.0  # perfectly at rest in its initial posture
    tr.up[0, -1] = -0.5  # |S_y|
    assert fitness.landing_paper(tr)[0] == pytest.approx(-(0.5 + 0.35) / 0.5, **EXACT)


def test_landing_upside_down_at_rest_paper_vs_robust():
    tr = grounded(2, 10)
    tr.angles[:, -3:, 3] = 0.1  # at rest, 0.1 rad off the initial posture
    tr.up[1, -3:] = -1.0  # individual 1 rests on its back
    paper = fitness.landing_paper(tr)
    assert paper[0] == pytest.approx(-0.1, **EXACT)
    assert paper[1] == paper[0]
    robust = fitness.landing_robust(tr, rest_window=3)
    assert robust[0] == pytest.approx(-0.1, **EXACT)
    assert robust[1] == pytest.approx(-(0.1 + 2.0) / 0.05, **EXACT)  # tilt term, then 20x
    assert robust[1] < robust[0]
    tr.angles[:] = 0.0  # perfectly still in the start posture: upside down still costs 40
    robust = fitness.landing_robust(tr, rest_window=3)
    assert robust[0] == pytest.approx(0.0, abs=1e-15)
    assert robust[1] == pytest.approx(-40.0, **EXACT)


def test_landing_robust_posture_weight_prices_ending_away_from_the_crouch():
    """Two landings at rest and upright: one back in the crouch but still sliding
    0.2 m/s, one still with phi1 at the -20-degree limit (0.349 rad). At weight 1 the
    raised femur costs more than the slide only by its own 0.349; at 4, four times it."""
    tr = grounded(2, 10)
    tr.vel[0, -3:, 0] = 0.2
    tr.angles[1, -3:, 3] = np.deg2rad(-20.0)
    one = fitness.landing_robust(tr, 3)
    assert one[0] == pytest.approx(-0.2, **EXACT) and one[1] == pytest.approx(-np.deg2rad(20.0), **EXACT)
    np.testing.assert_array_equal(fitness.landing_robust(tr, 3, posture_weight=1.0), one)  # the default, bit for bit
    four = fitness.landing_robust(tr, 3, posture_weight=4.0)
    assert four[0] == one[0] and four[1] == pytest.approx(-4 * np.deg2rad(20.0), **EXACT)
    assert fitness.landing_robust(tr, 3, posture_weight=0.0)[1] == pytest.approx(0.0, abs=1e-15)


def test_landing_robust_averages_the_rest_window():
    tr = grounded(1, 10)
    tr.vel[0, -3:, 0] = [0.3, 0.2, 0.1]
    tr.vel[0, -3:, 2] = [0.1, -0.1, 0.0]
    tr.angles[0, -3:, 0] = [0.0, 0.0, 0.2]
    tr.up[0, -3:] = [0.5, 1.0, 0.01]  # the last one is floored at 0.05
    tr.vel[0, :-3] = 50.0  # outside the window
    costs = np.array([(0.4 + 0.5) / 0.5, 0.3 / 1.0, (0.1 + 0.2 + 0.99) / 0.05])
    assert fitness.landing_robust(tr, 3)[0] == pytest.approx(-costs.mean(), **EXACT)
    assert fitness.landing_robust(tr, 1)[0] == pytest.approx(-costs[-1], **EXACT)


# ----- continuous jumping ------------------------------------------------------------------


def test_compose_paper_is_the_mean_over_steps_one_to_t():
    tr = grounded(1, 4)
    tr.vel[0, 0] = [100.0, 0.0, 100.0]  # sample 0 is the initial state: not a step
    tr.up[0, 0] = 1.0
    tr.vel[0, 1:, 0] = [1.0, -2.0, 0.5, 1.0]
    tr.vel[0, 1:, 2] = [0.5, 1.0, -2.0, 0.0]
    tr.vel[0, 1:, 1] = 7.0  # v_y does not count
    tr.up[0, 1:] = [1.0, -0.5, 1.0, 1.0]
    e = fitness.compose_paper(tr)
    assert e[0] == pytest.approx((0.5 + 1.0 + 1.0 + 0.0) / 4, **EXACT)


def test_compose_robust_counts_airborne_forward_upright_steps():
    tr = grounded(1, 4)
    tr.vel[0, 0] = [100.0, 0.0, 100.0]
    tr.contacts[0, 0] = 0
    tr.vel[0, 1:, 0] = [1.0, -2.0, 0.5, 1.0]
    tr.vel[0, 1:, 2] = [0.5, 1.0, -2.0, 3.0]
    tr.up[0, 1:] = [1.0, 1.0, 0.8, 1.0]
    tr.contacts[0, 1:] = [0, 0, 0, 2]  # the last step is on the ground
    r = np.array([0.5, 0.0, 0.5 * 2.0 * 0.8, 0.0])
    e = fitness.compose_robust(tr, segments=1)
    assert e[0] == pytest.approx(r.mean(), **EXACT)
    # two segments: means 0.25 and 0.4; the worst is 0.25
    e2 = fitness.compose_robust(tr, segments=2)
    assert e2[0] == pytest.approx(0.5 * r.mean() + 0.5 * 0.25, **EXACT)
    # upside down does not count
    tr.up[0, 3] = -0.8
    assert fitness.compose_robust(tr, segments=1)[0] == pytest.approx(0.5 / 4, **EXACT)


def test_compose_robust_punishes_stopping_late():
    steps, seg = 100, 5
    tr = grounded(2, steps)
    tr.vel[:, 1:, 0] = 1.0
    tr.vel[:, 1:, 2] = 1.0
    t = np.arange(1, steps + 1)
    # even: airborne on 8 of every 20 steps, throughout
    tr.contacts[0, 1:] = np.where((t - 1) % 20 < 8, 0, 3)
    # the same 40 airborne steps, none in the last segment
    tr.contacts[1, 1:] = np.where((t - 1) % 20 < 10, 0, 3)
    tr.contacts[1, 81:] = 3
    assert np.count_nonzero(tr.contacts[0, 1:] == 0) == np.count_nonzero(tr.contacts[1, 1:] == 0) == 40
    paper = fitness.compose_paper(tr)
    assert paper[0] == paper[1]  # the paper's formula cannot tell them apart (nor airborne from not)
    e = fitness.compose_robust(tr, segments=seg)
    assert e[0] == pytest.approx(0.4, **EXACT)  # overall and worst segment both 8/20
    assert e[1] == pytest.approx(0.5 * 0.4, **EXACT)  # worst segment is 0
    assert e[1] < e[0]


# ----- failures ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "fn",
    [
        fitness.takeoff_paper,
        fitness.takeoff_robust,
        fitness.landing_paper,
        lambda tr: fitness.landing_robust(tr, 3),
        fitness.compose_paper,
        lambda tr: fitness.compose_robust(tr, 2),
    ],
    ids=["takeoff_paper", "takeoff_robust", "landing_paper", "landing_robust", "compose_paper", "compose_robust"],
)
def test_failed_individuals_score_nan(fn):
    tr = flight_trajectory(3)
    tr.vel[:, 1:] = [0.5, 0.0, 0.5]
    tr.failed[1] = True
    e = fn(tr)
    assert e.shape == (3,)
    assert np.isnan(e[1])
    assert np.all(np.isfinite(e[[0, 2]]))
    assert e[0] == e[2]


# ----- robust fitness: a somersault is not a jump ---------------------------------------------


def somersault(tr, i, start, end):
    """Individual i's S_y dips through -1 and back to 1 over samples [start, end)."""
    tr.up[i, start:end] = np.cos(np.linspace(0.0, 2 * np.pi, end - start))


def test_takeoff_robust_pays_nothing_for_a_somersault_that_lands_upright():
    tr = flight_trajectory(3)
    somersault(tr, 1, 6, 12)  # a full turn in the air; upright (0.9) again at the end
    tr.up[2, 8] = 0.49  # tips just past the bar once
    assert tr.up[1, -1] == 0.9 and tr.up[1].min() < -0.8
    e = fitness.takeoff_robust(tr)
    assert e[0] > 0 and e[1] == 0.0 and e[2] == 0.0
    tr.up[2, 8] = 0.5  # at the bar: credited
    assert fitness.takeoff_robust(tr)[2] == e[0]
    assert fitness.takeoff_paper(tr)[1] == fitness.takeoff_paper(tr)[0]  # the paper's formula cannot tell


def test_upright_credit_ramps_from_the_bar_to_the_margin():
    min_up = np.array([-1.0, 0.49, 0.5, 0.6, 0.75, 0.9])
    np.testing.assert_allclose(fitness.upright_credit(min_up, 0.25), [0, 0, 0, 0.4, 1, 1], atol=1e-12)
    np.testing.assert_array_equal(fitness.upright_credit(min_up, 0.0), [0, 0, 1, 1, 1, 1])


def test_takeoff_robust_pays_less_for_a_jump_that_grazes_the_upright_bar():
    """A take-off whose S_y dips to 0.51 flips to an overturn at a finer timestep
    (docs/model.md, knife edges): with a margin it earns a small share of the same jump."""
    tr = flight_trajectory(3)
    tr.up[:, :-1] = 0.95
    tr.up[1, 9] = 0.51  # grazes the bar mid-flight
    tr.up[2, 9] = 0.70  # clears it by 0.20
    step = fitness.takeoff_robust(tr)
    assert step[0] == step[1] == step[2] > 0  # the step bar cannot tell them apart
    e = fitness.takeoff_robust(tr, upright_margin=0.25)
    assert e[0] == step[0]  # S_y never below 0.75: full credit
    np.testing.assert_allclose(e[1:], step[1:] * [0.04, 0.8], rtol=1e-12)


def ballistic(angles_deg, speed=1.2, dt=1.0 / 960.0, z0=0.05):
    """One trial per launch angle: at rest at the origin for 10 samples, then a
    projectile at `speed` from (0, z0) back down to z0, then at rest where it landed."""
    g, rest = 9.81, 10
    a = np.deg2rad(np.asarray(angles_deg, float))
    air = np.ceil(2.0 * speed * np.sin(a) / g / dt).astype(int)
    tr = grounded(len(a), rest + int(air.max()) + rest, dt)
    tr.pos[:, :, 2] = z0
    for i in range(len(a)):
        t = dt * np.arange(1, air[i])
        x = speed * np.cos(a[i]) * t
        sl = slice(rest, rest + air[i] - 1)
        tr.pos[i, sl, 0] = x
        tr.pos[i, sl, 2] = z0 + speed * np.sin(a[i]) * t - 0.5 * g * t**2
        tr.pos[i, sl.stop :, 0] = speed**2 * np.sin(2 * a[i]) / g
        tr.contacts[i, sl] = 0
    return tr


def test_takeoff_robust_height_exponent_weighs_the_apex():
    tr = flight_trajectory(1)
    d, h = 0.13 - 0.04, 0.25 - 0.05
    assert fitness.takeoff_robust(tr, height_exponent=1.0)[0] == fitness.takeoff_robust(tr)[0]
    assert fitness.takeoff_robust(tr, height_exponent=0.5)[0] == pytest.approx(d * h**0.5 * 0.9, **EXACT)
    assert fitness.takeoff_robust(tr, height_exponent=0.0)[0] == pytest.approx(d * 0.9, **EXACT)
    tr.pos[:, 5:13, 2] = 0.04  # a skim that never rises above the start: nothing, distance alone or not
    assert fitness.takeoff_robust(tr, height_exponent=0.0)[0] == fitness.takeoff_robust(tr)[0] == 0.0


@pytest.mark.parametrize("exponent, best_deg", [(1.0, 60.0), (0.5, 54.7), (0.0, 45.0)])
def test_takeoff_robust_height_exponent_sets_the_best_launch_angle(exponent, best_deg):
    """At one launch speed, D * H**p is largest where tan(a)**2 = 2p + 1."""
    angles = np.arange(30.0, 76.0, 1.0)
    e = fitness.takeoff_robust(ballistic(angles), height_exponent=exponent)
    assert abs(angles[np.argmax(e)] - best_deg) <= 1.0
    assert np.rad2deg(np.arctan(np.sqrt(2 * exponent + 1))) == pytest.approx(best_deg, abs=0.05)


def test_takeoff_turn_height_exponent_weighs_the_apex_as_the_straight_take_off():
    tr = ballistic([45.0, 60.0])
    tr.command[:] = 0.0
    for p in (1.0, 0.5, 0.0):
        straight = fitness.takeoff_robust(tr, height_exponent=p)
        turned = fitness.takeoff_turn(tr, turn_deg=30.0, tolerance_deg=60.0, height_exponent=p)
        np.testing.assert_allclose(turned, straight, rtol=1e-12)


def test_landing_robust_costs_every_step_after_an_overturn_as_lying_on_the_back():
    tr = grounded(2, 20)
    somersault(tr, 1, 3, 9)  # flips early, then rests upright and still
    assert tr.up[1, -5:].min() == 1.0
    robust = fitness.landing_robust(tr, rest_window=5)
    assert robust[0] == pytest.approx(0.0, abs=1e-15)
    assert robust[1] == pytest.approx(-fitness.UPSIDE_DOWN_TILT / 0.05, **EXACT)  # -40, as if on its back
    assert fitness.landing_paper(tr)[1] == fitness.landing_paper(tr)[0]


def test_compose_robust_pays_nothing_after_an_overturn():
    tr = grounded(2, 40)
    tr.vel[:, 1:] = [1.0, 0.0, 1.0]
    tr.contacts[:, 1:] = 0  # airborne and moving the whole time
    somersault(tr, 1, 10, 16)  # individual 1 flips once, at samples 10..15
    e = fitness.compose_robust(tr, segments=1)
    assert e[0] == pytest.approx(1.0, **EXACT)
    first = int(np.flatnonzero(tr.up[1] < 0)[0])  # sample 12: S_y = cos(0.8 pi) < 0
    assert first == 12
    # steps before it earn S_y each (|v_x| |v_z| = 1); from it on nothing, upright again or not
    assert e[1] == pytest.approx(tr.up[1, 1:first].sum() / 40, **EXACT)
    assert e[1] < 0.3 * e[0]


def hops(n, steps, every, length_m, flight=8):
    """Grounded, upright trajectories hopping `length_m` forward every `every` samples,
    each flight `flight` samples long (longer than MIN_FLIGHT_S at 120 Hz)."""
    tr = grounded(n, steps)
    x = 0.0
    for start in range(every, steps - flight, every):
        tr.contacts[:, start : start + flight] = 0
        tr.pos[:, start : start + flight, 0] = x + np.linspace(0, length_m, flight + 2)[1:-1]
        x += length_m
        tr.pos[:, start + flight :, 0] = x
    return tr


def test_compose_jumps_pays_each_jump_up_to_the_cap_so_only_more_jumps_pay_more():
    cap = 0.15
    short, capped, long_ = hops(1, 240, 40, 0.10), hops(1, 240, 40, 0.15), hops(1, 240, 40, 0.40)
    assert len(flights(short.contacts[0] == 0, min_flight_steps(DT))) == 5  # at samples 40, 80, ..., 200
    e = [fitness.compose_jumps(t, segments=1, jump_cap_m=cap)[0] for t in (short, capped, long_)]
    assert e == pytest.approx([5 * 0.10, 5 * 0.15, 5 * 0.15], **EXACT)  # the 0.40 m leaps earn what 0.15 m ones do
    often = hops(1, 240, 20, 0.15)  # twice as often: 11 jumps
    assert fitness.compose_jumps(often, segments=1, jump_cap_m=cap)[0] == pytest.approx(11 * 0.15, **EXACT)
    # a hop backwards earns nothing
    backwards = hops(1, 240, 40, -0.2)
    assert fitness.compose_jumps(backwards, segments=1, jump_cap_m=cap)[0] == 0.0


def test_compose_jumps_floor_pays_nothing_for_a_bounce():
    floor = 0.038  # a quarter of the packaged locust's 0.152 m
    bounces, strides = hops(1, 240, 40, 0.03), hops(1, 240, 40, 0.05)
    assert fitness.compose_jumps(bounces, segments=1, jump_cap_m=0.15)[0] == pytest.approx(5 * 0.03, **EXACT)
    assert fitness.compose_jumps(bounces, segments=1, jump_cap_m=0.15, jump_floor_m=floor)[0] == 0.0
    assert fitness.compose_jumps(strides, segments=1, jump_cap_m=0.15, jump_floor_m=floor)[0] == pytest.approx(
        5 * 0.05, **EXACT
    )
    # twice as many hops, every other one a bounce: only the strides earn
    mixed = hops(1, 240, 20, 0.05)
    for start in range(20, 240 - 8, 40):  # hops at 20, 60, ...: shorten each to 0.03 m
        x0 = mixed.pos[0, start - 1, 0]
        mixed.pos[0, start:, 0] -= 0.02
        mixed.pos[0, start : start + 8, 0] = x0 + np.linspace(0, 0.03, 10)[1:-1]
    e = fitness.compose_jumps(mixed, segments=1, jump_cap_m=0.15, jump_floor_m=floor)[0]
    assert e == pytest.approx(5 * 0.05, **EXACT)


def test_compose_jumps_pays_nothing_from_the_first_overturn_and_counts_the_worst_segment():
    tr = hops(3, 240, 40, 0.15)  # jumps at samples 40, 80, 120, 160, 200 (flights end at +8)
    somersault(tr, 1, 120, 130)  # overturns in the third flight; upright again after it
    assert tr.up[1, 130:].min() == 1.0
    e = fitness.compose_jumps(tr, segments=1, jump_cap_m=0.15)
    assert e[0] == pytest.approx(5 * 0.15, **EXACT)
    assert e[1] == pytest.approx(2 * 0.15, **EXACT)  # the two flights before it, nothing after
    # five segments of 48.2 samples: one jump begins in each
    tr.contacts[2, 200:208] = 4  # individual 2 stops jumping in the last segment
    e5 = fitness.compose_jumps(tr, segments=5, jump_cap_m=0.15)
    assert e5[0] == pytest.approx(0.5 * (5 * 0.15 / 5) + 0.5 * 0.15, **EXACT)
    assert e5[2] == pytest.approx(0.5 * (4 * 0.15 / 5) + 0.5 * 0.0, **EXACT)  # fading late costs the worst part


def test_compose_jumps_is_nan_for_a_failed_simulation():
    tr = hops(2, 120, 40, 0.1)
    tr.failed[1] = True
    e = fitness.compose_jumps(tr, segments=1, jump_cap_m=0.15)
    assert e[0] > 0 and np.isnan(e[1])


def test_overturned_since():
    up = np.array([[1.0, 0.2, -0.1, 0.5, 1.0], [1.0, 1.0, 0.0, 1.0, 1.0]])
    np.testing.assert_array_equal(
        fitness.overturned_since(up), [[False, False, True, True, True], [False, False, False, False, False]]
    )


@pytest.mark.parametrize("lag", [0.0, 1 / 960, 1 / 3840])
def test_takeoff_speed_is_the_ballistic_launch_velocity_at_the_first_airborne_sample(lag):
    """The centre of mass flies ballistically from t0 (the first airborne sample) with
    v0; its sensor reads the velocity `lag` s before each sample. The torso's own
    velocity (legs still swinging) is deliberately wrong: it must not be used."""
    g = np.array([0.0, 0.0, -9.81])
    v0 = np.array([0.8, 0.1, 1.1])
    tr = grounded(1, 40)
    s, e = 10, 30
    tr.contacts[0, s:e] = 0
    t = (np.arange(41) - s) * DT - lag
    tr.com_vel[0] = v0 + g * t[:, None]
    tr.vel[0] = 5.0
    tr.sensor_lag = lag
    (jump,) = jump_metrics(tr, body_length=0.1, gravity=g)["jumps"]
    assert jump["takeoff_speed_mps"] == pytest.approx(np.linalg.norm(v0), rel=1e-12)
    assert jump["takeoff_angle_deg"] == pytest.approx(np.degrees(np.arctan2(1.1, np.hypot(0.8, 0.1))), rel=1e-12)


# ----- what a trial has earned so far (the environments' reward) ------------------------------


def test_held_repeats_the_sample_at_rest_and_changes_nothing_at_the_end():
    tr = flight_trajectory(2)
    tr.vel[:] = 1.0
    tr.choice[:, 10:] = 1
    h = tr.held([8, tr.steps])
    np.testing.assert_array_equal(h.pos[0, 9:], np.repeat(tr.pos[0, 8:9], tr.steps - 8, axis=0))
    np.testing.assert_array_equal(h.up[0, 9:], tr.up[0, 8])
    assert (h.vel[0, 9:] == 0).all() and (h.vel[0, :9] == 1).all()
    assert (h.choice[0, 8:] == tr.choice[0, 7]).all()
    for a in ("pos", "vel", "up", "angles", "contacts", "choice"):
        np.testing.assert_array_equal(getattr(h, a)[1], getattr(tr, a)[1])
    assert fitness.takeoff_robust(h)[1] == fitness.takeoff_robust(tr)[1]


def test_a_settled_robust_fitness_is_the_fitness_of_any_continuation():
    """Where settled says so, holding still now scores what running on would."""
    rng = np.random.default_rng(0)
    tr = flight_trajectory(3)
    tr.up[:, :-1] = 0.95
    tr.up[0, 6] = 0.4  # below the take-off bar mid-flight
    tr.up[1, 6] = -0.2  # overturned
    tr.vel[:] = rng.uniform(-1, 1, tr.vel.shape)
    assert fitness.takeoff_robust_settled(tr.held(6)).tolist() == [True, True, False]
    assert fitness.compose_robust_settled(tr.held(6)).tolist() == [False, True, False]
    for k in (6, 9, 20):  # held at or after the settling sample
        assert fitness.takeoff_robust(tr.held(k))[0] == fitness.takeoff_robust(tr)[0] == 0.0
        assert fitness.compose_robust(tr.held(k), 3)[1] == fitness.compose_robust(tr, 3)[1]
    assert fitness.compose_robust(tr.held(6), 3)[2] != fitness.compose_robust(tr, 3)[2]  # not settled: it can change


@pytest.mark.parametrize(
    "bad, message",
    [
        ("-1.0", "landing.posture_weight must be a finite number >= 0"),
        ("inf", "landing.posture_weight: must be finite"),
    ],
)
def test_a_bad_landing_posture_weight_is_named(bad, message):
    from locustjump import config

    with pytest.raises(config.ConfigError, match=message):
        config.load("tiny", overrides=[f"landing.posture_weight={bad}"])


# ----- landings of several cycles (landing.cycles) ---------------------------------------


def test_a_landing_of_several_cycles_is_the_mean_rest_of_its_landings():
    """Three landings ending at samples 9, 19 and 29 (rest window 3): the first rests
    still, the second slides 0.3 m/s in its window, the third rests with phi1 raised
    0.2 rad; the mean of landing_robust at each end, and the middle of the trial's
    samples (the jumps between) is read by no window."""
    tr = grounded(1, 29)
    tr.vel[0, 17:20, 0] = 0.3
    tr.angles[0, 27:30, 3] = 0.2
    tr.vel[0, 10:17, 0] = 2.0  # the next jump, outside every window
    got = fitness.landing_cycles(tr, rest_window=3, posture_weight=1.0, ends=(9, 19, 29))
    assert got[0] == pytest.approx(-(0.0 + 0.3 + 0.2) / 3, **EXACT)
    one = fitness.landing_cycles(tr, rest_window=3, posture_weight=1.0, ends=(29,))
    np.testing.assert_array_equal(one, fitness.landing_robust(tr, 3))  # one cycle: the robust landing, bit for bit


def test_an_overturn_in_a_later_cycle_costs_that_landing_and_every_one_after():
    tr = grounded(2, 29)
    tr.up[1, 15:] = -1.0  # on its back from the second cycle's jump on, still
    got = fitness.landing_cycles(tr, rest_window=3, posture_weight=1.0, ends=(9, 19, 29))
    assert got[0] == pytest.approx(0.0, abs=1e-15)
    assert got[1] == pytest.approx(-(0.0 + 40.0 + 40.0) / 3, **EXACT)
    tr.up[1, 15:] = 1.0
    tr.up[1, 15] = -0.1  # a moment on its back, upright again by the second landing: still costed
    assert fitness.landing_cycles(tr, rest_window=3, posture_weight=1.0, ends=(9, 19, 29))[1] < -20.0


# ----- take-offs of several cycles (takeoff.cycles) --------------------------------------


def hop(tr, row, start, dist, heading=0.0):
    """Row `row` hops `dist` m along +x from sample start: airborne start+2..start+7
    (apex 0.1 m), down from start+8 on, facing `heading` rad from then on."""
    x0 = tr.pos[row, start, 0]
    tr.contacts[row, start + 2 : start + 8] = 0
    tr.pos[row, start + 2 : start + 8, 2] = 0.1
    tr.pos[row, start + 8 :, 0] = x0 + dist
    tr.yaw[row, start + 8 :] = heading


def test_a_take_off_of_several_cycles_is_the_mean_of_each_take_off_from_where_it_began():
    """Two take-offs of 10 steps, the second from sample 15 (a 5-step stand-up between):
    each is read as a trial of its own, from where it began (the second hops 0.1 m on
    from 0.2 m), and the fitness is their mean; one cycle is the take-off's own."""
    tr = grounded(1, 25)
    hop(tr, 0, 0, 0.2)
    hop(tr, 0, 15, 0.1)
    one = fitness.takeoff_robust
    got = fitness.takeoff_cycles(tr, one, starts=(0, 15), steps=10)
    first, second = one(tr.window(0, 10))[0], one(tr.window(15, 25))[0]
    assert first == pytest.approx(0.2 * 0.1, **EXACT) and second == pytest.approx(0.1 * 0.1, **EXACT)
    assert got[0] == pytest.approx((first + second) / 2, **EXACT)
    np.testing.assert_array_equal(fitness.takeoff_cycles(tr, one, starts=(0,), steps=25), one(tr))


def test_a_take_off_after_an_overturn_earns_nothing_and_a_pivot_is_read_per_cycle():
    tr = grounded(2, 25)
    for row in (0, 1):
        hop(tr, row, 0, 0.2)
        hop(tr, row, 15, 0.2)
    tr.up[1, 12] = -0.2  # over in the stand-up, upright again for the second take-off
    got = fitness.takeoff_cycles(tr, fitness.takeoff_robust, starts=(0, 15), steps=10)
    assert got[0] == pytest.approx(0.02, **EXACT) and got[1] == pytest.approx(0.01, **EXACT)
    # pivots at command 1: each cycle's turn is held against the heading it began with
    piv = grounded(1, 25)
    piv.command[:] = 1.0
    piv.yaw[0, 5:] = np.deg2rad(45.0)
    piv.yaw[0, 20:] = np.deg2rad(67.5)  # the second turns half as far
    turn = dict(turn_deg=45.0, tolerance_deg=45.0, turn_of="pivot", pivot_worth=0.004)
    got = fitness.takeoff_cycles(piv, lambda t: fitness.takeoff_turn(t, **turn), starts=(0, 15), steps=10)
    assert got[0] == pytest.approx(0.004 * (1.0 + 0.5) / 2, **EXACT)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["takeoff.fitness=robust", "takeoff.cycles=0"], "takeoff.cycles must be at least 1"),
        (["takeoff.cycles=2"], "takeoff.cycles above 1 is the robust take-off's"),
        (["landing.fitness=robust", "landing.cycles=0"], "landing.cycles must be at least 1"),
        (["landing.cycles=3"], "landing.cycles above 1 is the robust landing's"),
    ],
)
def test_bad_landing_cycles_are_named(overrides, message):
    from locustjump import config

    with pytest.raises(config.ConfigError, match=message):
        config.load("tiny", overrides=overrides)
