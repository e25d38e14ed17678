"""The real-coded GA: each operator on small hand-built populations, then tell()."""

import itertools

import numpy as np
import pytest

from locustjump.optim import rcga


def params(
    population=10,
    elite_frac=0.1,
    crossover_frac=0.3,
    blx_frac=0.3,
    mutation_rate=0.001,
    blx_alpha=0.5,
    tournament_size=3,
    mutation_sigma=0.1,
):
    return rcga.GAParams(
        population, elite_frac, crossover_frac, blx_frac, mutation_rate, blx_alpha, tournament_size, mutation_sigma
    )


def bounds(g, lo=-1.0, hi=1.0):
    return np.full(g, lo), np.full(g, hi)


def tell_all(state, fitness, pr, low, high):
    """tell() given a fitness for every individual: those whose fitness the state
    already knows (the elites) keep theirs, as in a run."""
    return rcga.tell(state, np.asarray(fitness)[state.unknown()], pr, low, high)[0]


def state_of(pop, seed=0):
    """A GAState holding a hand-built population."""
    rng = rcga.make_rng(seed)
    return rcga.GAState(np.array(pop, dtype=float), 0, rng.bit_generator.state, np.array(pop[0], dtype=float), -np.inf)


# ----- counts ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "p, fracs, expected",
    [
        (50, (0.1, 0.3, 0.3), (5, 15, 15, 15)),  # the paper's protocol
        (8, (0.1, 0.3, 0.3), (1, 2, 2, 3)),  # the tiny preset
        (32, (0.1, 0.3, 0.3), (3, 10, 10, 9)),  # the quick preset
        (10, (0.2, 0.8, 0.0), (2, 8, 0, 0)),
        (10, (0.5, 0.5, 0.5), (5, 5, 0, 0)),  # over-full fractions are clamped, crossover first
    ],
)
def test_counts_by_hand(p, fracs, expected):
    assert params(p, *fracs).counts() == expected


def test_counts_sum_to_population_for_many_combos():
    fracs = [0.0, 0.01, 0.05, 0.1, 0.25, 0.3, 0.33, 0.5, 0.7, 1.0]
    n = 0
    for p in [1, 2, 3, 4, 5, 7, 8, 10, 13, 32, 50, 99, 100, 257]:
        for e, c, b in itertools.product(fracs, repeat=3):
            if e == 0.0:
                continue
            counts = params(p, e, c, b).counts()
            assert sum(counts) == p, (p, e, c, b, counts)
            assert all(k >= 0 for k in counts), (p, e, c, b, counts)
            assert counts[0] == max(1, round(p * e))
            n += 1
    assert n > 1000


# ----- fitness cleaning and ranking ------------------------------------------------------


def test_clean_fitness_maps_nan_to_minus_inf_without_touching_input():
    raw = np.array([1.0, np.nan, -2.0, np.nan])
    fit = rcga.clean_fitness(raw)
    np.testing.assert_array_equal(fit, [1.0, -np.inf, -2.0, -np.inf])
    assert np.isnan(raw[1]) and np.isnan(raw[3])  # the input is left alone
    assert fit.dtype == float


def test_rank_puts_nan_last():
    fit = rcga.clean_fitness([np.nan, -1e300, 3.0, np.nan, 0.0])
    np.testing.assert_array_equal(rcga.rank(fit), [2, 4, 1, 0, 3])


def test_rank_is_stable_for_ties():
    fit = np.array([1.0, 2.0, 2.0, 1.0, 2.0, 0.0])
    np.testing.assert_array_equal(rcga.rank(fit), [1, 2, 4, 0, 3, 5])
    np.testing.assert_array_equal(rcga.rank(np.zeros(5)), np.arange(5))


# ----- tournament ----------------------------------------------------------------------------


@pytest.mark.parametrize("k", [1, 2, 3, 7])
def test_tournament_picks_the_best_of_its_entrants(k):
    fit = np.random.default_rng(1).permutation(20).astype(float)  # distinct values
    winners = rcga.tournament(np.random.default_rng(7), fit, k, 500)
    entrants = np.random.default_rng(7).integers(0, fit.size, size=(500, k))  # the same draws
    assert winners.shape == (500,)
    assert np.all(np.any(winners[:, None] == entrants, axis=1))
    np.testing.assert_array_equal(fit[winners], fit[entrants].max(axis=1))


def test_tournament_prefers_the_fit_and_never_picks_nan_when_facing_a_real_value():
    fit = rcga.clean_fitness([np.nan, 1.0, 2.0])
    rng = np.random.default_rng(3)
    winners = rcga.tournament(rng, fit, 2, 3000)
    entrants = np.random.default_rng(3).integers(0, 3, size=(3000, 2))
    only_nan = np.all(entrants == 0, axis=1)
    assert np.all(winners[~only_nan] != 0)
    assert np.all(winners[only_nan] == 0)
    # best of two among three: P(win) = 5/9, 3/9, 1/9 for fitness 2, 1, NaN
    freq = np.bincount(winners, minlength=3) / winners.size
    np.testing.assert_allclose(freq, [1 / 9, 3 / 9, 5 / 9], atol=0.03)


# ----- crossover -----------------------------------------------------------------------------


def test_uniform_crossover_takes_each_gene_from_one_parent():
    a = np.arange(1.0, 201.0).reshape(2, 100)
    b = -a
    child = rcga.uniform_crossover(np.random.default_rng(0), a, b)
    assert child.shape == a.shape
    from_a, from_b = child == a, child == b
    assert np.all(from_a | from_b)
    assert not np.any(from_a & from_b)
    # both parents contribute, roughly half each
    assert 0.35 < from_a.mean() < 0.65


def test_uniform_crossover_of_identical_parents_is_the_parent():
    a = np.array([[0.1, -0.2, 0.3]])
    np.testing.assert_array_equal(rcga.uniform_crossover(np.random.default_rng(0), a, a.copy()), a)


@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.5, 1.0])
def test_blx_alpha_stays_inside_the_extended_box(alpha):
    rng = np.random.default_rng(11)
    a = rng.uniform(-1, 1, size=(2000, 4))
    b = rng.uniform(-1, 1, size=(2000, 4))
    low, high = bounds(4, -3.0, 3.0)  # wide enough never to clip
    child = rcga.blx_alpha(np.random.default_rng(5), a, b, alpha, low, high)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    d = hi - lo
    assert np.all(child >= lo - alpha * d)
    assert np.all(child <= hi + alpha * d)
    outside = (child < lo) | (child > hi)
    if alpha == 0.0:
        assert not outside.any()
    else:
        # uniform on a box of width (1 + 2 alpha) d: a share 2 alpha / (1 + 2 alpha) falls outside [min, max]
        expected = 2 * alpha / (1 + 2 * alpha)
        assert abs(outside.mean() - expected) < 0.03
        assert (child < lo).any() and (child > hi).any()


def test_blx_alpha_two_parents_and_the_bounds():
    a = np.array([[0.0, 0.8, -0.5]])
    b = np.array([[0.4, 1.0, -0.5]])  # gene 2: d = 0, so the child is that value
    low, high = bounds(3, -1.0, 1.0)
    kids = np.concatenate([rcga.blx_alpha(np.random.default_rng(s), a, b, 0.5, low, high) for s in range(400)])
    # gene 0: [0 - 0.2, 0.4 + 0.2]
    assert kids[:, 0].min() >= -0.2 and kids[:, 0].max() <= 0.6
    assert kids[:, 0].min() < 0.0 and kids[:, 0].max() > 0.4
    # gene 1: [0.7, 1.1] clipped to [0.7, 1.0]; the clip is hit
    assert kids[:, 1].min() >= 0.7 and kids[:, 1].max() == 1.0
    assert np.mean(kids[:, 1] == 1.0) > 0.1
    np.testing.assert_array_equal(kids[:, 2], -0.5)


# ----- mutation ------------------------------------------------------------------------------


def test_mutation_rate_is_observed():
    rate, shape = 0.01, (1000, 1000)
    pop = np.zeros(shape)
    low, high = bounds(shape[1])
    out = rcga.mutate(np.random.default_rng(21), pop, rate, 0.1, low, high)
    n = pop.size
    changed = np.count_nonzero(out != pop)
    sd = np.sqrt(n * rate * (1 - rate))
    assert abs(changed - n * rate) < 5 * sd, (changed, n * rate, sd)
    assert np.all(out >= low) and np.all(out <= high)
    # the step is Gaussian with sigma = mutation_sigma * range = 0.2
    steps = out[out != pop]
    assert abs(steps.std() - 0.2) < 0.01


def test_mutation_clips_to_the_bounds_and_rate_zero_changes_nothing():
    pop = np.full((50, 20), 0.99)
    low, high = bounds(20)
    out = rcga.mutate(np.random.default_rng(0), pop, 1.0, 0.5, low, high)
    assert np.all(out <= 1.0) and np.all(out >= -1.0)
    assert np.any(out == 1.0)
    assert np.all(out != pop)
    np.testing.assert_array_equal(rcga.mutate(np.random.default_rng(0), pop, 0.0, 0.5, low, high), pop)


def test_mutation_rate_through_tell_on_an_identical_population():
    # every operator maps identical parents to the same genome, so every change is a mutation
    p, g, rate = 1000, 200, 0.01
    pr = params(p, 0.1, 0.3, 0.3, rate)
    low, high = bounds(g)
    st = state_of(np.full((p, g), 0.25), seed=4)
    fit = np.random.default_rng(0).normal(size=p)
    new = rcga.tell(st, fit, pr, low, high)[0].population
    n_elite = pr.counts()[0]
    np.testing.assert_array_equal(new[:n_elite], 0.25)
    rest = new[n_elite:]
    n = rest.size
    changed = np.count_nonzero(rest != 0.25)
    sd = np.sqrt(n * rate * (1 - rate))
    assert abs(changed - n * rate) < 5 * sd, (changed, n * rate)


# ----- elites --------------------------------------------------------------------------------


def test_three_individuals_the_elite_survives_even_with_mutation_rate_one():
    pop = np.array([[0.1, 0.2, 0.3], [-0.4, 0.5, -0.6], [0.7, -0.8, 0.9]])
    pr = params(3, elite_frac=0.34, crossover_frac=0.33, blx_frac=0.33, mutation_rate=1.0, tournament_size=2)
    assert pr.counts() == (1, 1, 1, 0)
    low, high = bounds(3)
    new = rcga.tell(state_of(pop), np.array([1.0, 3.0, 2.0]), pr, low, high)[0].population
    assert new.shape == (3, 3)
    assert np.array_equal(new[0], pop[1])
    # with rate 1 nothing else is a copy of anybody
    for row in new[1:]:
        assert not any(np.array_equal(row, q) for q in pop)


def test_elites_appear_bit_identically_at_the_head_in_rank_order():
    rng = np.random.default_rng(2)
    p, g = 10, 6
    pop = rng.uniform(-0.9, 0.9, size=(p, g))
    fit = rng.normal(size=p)
    pr = params(p, elite_frac=0.3, mutation_rate=1.0, mutation_sigma=0.3)
    low, high = bounds(g)
    new = rcga.tell(state_of(pop), fit, pr, low, high)[0].population
    order = np.argsort(-fit)
    assert np.array_equal(new[:3], pop[order[:3]])
    assert np.all(new[3:] != pop[order[:3]][0])  # rate 1: every non-elite gene moved


def test_a_nan_individual_is_never_an_elite():
    p, g = 6, 4
    pop = np.arange(p * g, dtype=float).reshape(p, g) / 100.0
    fit = np.array([np.nan, -1e300, np.nan, -5.0, np.nan, -7.0])  # real values all very poor
    pr = params(p, elite_frac=0.5, mutation_rate=1.0)
    assert pr.counts()[0] == 3
    new = rcga.tell(state_of(pop), fit, pr, *bounds(g))[0].population
    np.testing.assert_array_equal(new[:3], pop[[3, 5, 1]])
    for i in (0, 2, 4):
        assert not any(np.array_equal(row, pop[i]) for row in new[:3])


# ----- tell() over generations ---------------------------------------------------------------


def test_population_size_is_constant_over_generations():
    p, g = 13, 7
    pr = params(p, 0.1, 0.3, 0.3, 0.05)
    low, high = bounds(g, -2.0, 2.0)
    st = rcga.init(pr, rcga.make_rng(0), *bounds(g, -0.5, 0.5))
    assert st.population.shape == (p, g)
    fit_rng = np.random.default_rng(9)
    for gen in range(1, 9):
        pop = st.population
        fit = fit_rng.normal(size=p)
        fit[fit_rng.random(p) < 0.2] = np.nan
        st = tell_all(st, fit, pr, low, high)
        assert st.population.shape == (p, g)
        assert st.generation == gen
        assert np.all(np.isfinite(st.population))
        assert np.all(st.population >= low) and np.all(st.population <= high)
        assert not np.array_equal(st.population, pop)


def test_tell_is_deterministic_given_the_state():
    p, g = 12, 5
    pr = params(p, 0.1, 0.3, 0.3, 0.2)
    low, high = bounds(g)
    st = rcga.init(pr, rcga.make_rng(42), *bounds(g, -0.5, 0.5))
    fit = np.random.default_rng(0).normal(size=p)
    a = tell_all(st, fit, pr, low, high)
    b = tell_all(st, fit.copy(), pr, low, high)
    assert np.array_equal(a.population, b.population)
    assert a.rng_state == b.rng_state
    assert a.rng_state != st.rng_state  # the generator advanced
    # and from there on, too
    a2, b2 = tell_all(a, fit, pr, low, high), tell_all(b, fit, pr, low, high)
    assert np.array_equal(a2.population, b2.population)
    assert not np.array_equal(a2.population, a.population)


def test_make_rng_resumes_from_a_state():
    rng = rcga.make_rng(5)
    rng.random(3)
    state = rng.bit_generator.state
    expect = rng.random(4)
    np.testing.assert_array_equal(rcga.make_rng(state).random(4), expect)


def test_seeds_decide_the_initial_population():
    pr = params(8)
    lo, hi = bounds(6, -0.5, 0.5)
    a = rcga.init(pr, rcga.make_rng(1), lo, hi)
    b = rcga.init(pr, rcga.make_rng(1), lo, hi)
    c = rcga.init(pr, rcga.make_rng(2), lo, hi)
    assert np.array_equal(a.population, b.population)
    assert not np.array_equal(a.population, c.population)
    assert np.all(a.population >= lo) and np.all(a.population < hi)
    assert a.generation == 0 and a.best_fitness == -np.inf


def test_init_respects_per_gene_ranges():
    lo = np.array([-1.0, 0.5])
    hi = np.array([1.0, 2.0])
    st = rcga.init(params(500), rcga.make_rng(0), lo, hi)
    assert np.all(st.population >= lo) and np.all(st.population < hi)
    assert st.population[:, 1].min() < 0.6 and st.population[:, 1].max() > 1.9


def test_best_tracks_the_best_ever_seen():
    p, g = 4, 3
    pr = params(p, 0.25, 0.25, 0.25, 0.5)
    low, high = bounds(g)
    st = state_of(np.arange(p * g, dtype=float).reshape(p, g) / 20.0)
    pop0 = st.population.copy()
    st = tell_all(st, np.array([1.0, 5.0, np.nan, 3.0]), pr, low, high)
    assert st.best_fitness == 5.0
    assert np.array_equal(st.best_genome, pop0[1])
    st = tell_all(st, np.array([4.0, 0.0, np.nan, -1.0]), pr, low, high)  # worse: keep the old best
    assert st.best_fitness == 5.0
    assert np.array_equal(st.best_genome, pop0[1])
    st = tell_all(st, np.full(p, np.nan), pr, low, high)  # all failed: keep it
    assert st.best_fitness == 5.0
    assert np.array_equal(st.best_genome, pop0[1])
    pop3 = st.population.copy()
    st = tell_all(st, np.array([0.0, 0.0, 9.0, 0.0]), pr, low, high)
    assert st.best_fitness == 9.0
    assert np.array_equal(st.best_genome, pop3[2])
    st = tell_all(st, np.array([9.0, 9.0, 9.0, 9.0]), pr, low, high)  # a tie is no improvement
    assert np.array_equal(st.best_genome, pop3[2])


def test_best_genome_is_the_individual_that_scored():
    p, g = 5, 2
    pr = params(p, 0.2, 0.4, 0.4, 1.0)
    low, high = bounds(g)
    st = state_of(np.linspace(-0.5, 0.5, p * g).reshape(p, g))
    st = tell_all(st, np.zeros(p), pr, low, high)
    evaluated = st.population.copy()
    st = tell_all(st, np.array([0.0, 0.0, 0.0, 2.0, 0.0]), pr, low, high)
    assert st.best_fitness == 2.0
    assert np.array_equal(st.best_genome, evaluated[3])
    assert isinstance(st.best_fitness, float)


# ----- diversity -----------------------------------------------------------------------------


def test_diversity():
    low, high = np.array([0.0, -1.0]), np.array([4.0, 1.0])
    assert rcga.diversity(np.tile([1.0, 0.3], (5, 1)), low, high) == 0.0
    # gene 0: values 0, 2 -> std 1, range 4 -> 0.25; gene 1: identical -> 0
    assert rcga.diversity(np.array([[0.0, 0.5], [2.0, 0.5]]), low, high) == pytest.approx(0.125, abs=1e-15)
    rng = np.random.default_rng(0)
    assert rcga.diversity(rng.uniform(low, high, size=(10, 2)), low, high) > 0.0


# ----- restarts (opt-in) ---------------------------------------------------------------------


def restart_params(stagnation=0, div=0.0):
    return rcga.GAParams(10, 0.2, 0.3, 0.3, 0.0, 0.5, 3, 0.1, stagnation, div)


def test_a_stalled_search_redraws_every_non_elite_and_keeps_the_elites():
    g = 6
    low, high = bounds(g, -5.0, 5.0)
    init_lo, init_hi = bounds(g, -1.0, 1.0)
    pr = restart_params(stagnation=3)
    st = rcga.init(pr, rcga.make_rng(0), init_lo, init_hi)
    fit = np.arange(10.0)  # the same fitness every generation: nothing improves after generation 0
    restarted_at = []
    for gen in range(8):
        before = st
        st, m = rcga.tell(st, fit[st.unknown()], pr, low, high, init_lo, init_hi)
        if st.restarts > before.restarts:
            restarted_at.append(gen)
            elites = before.population[rcga.rank(before.complete(fit[before.unknown()]))[:2]]
            np.testing.assert_array_equal(st.population[:2], elites)
            rest = st.population[2:]
            assert np.all(rest >= init_lo) and np.all(rest <= init_hi)
            assert rcga.diversity(rest, low, high) > rcga.diversity(before.population[2:], low, high)
        assert m["restarts"] == st.restarts
    assert restarted_at == [3, 6]  # 3 generations without a new best, then counted afresh


def test_a_collapsed_population_restarts_at_the_diversity_trigger():
    g = 4
    low, high = bounds(g)
    pr = restart_params(div=0.05)
    st = state_of(np.zeros((10, g)) + 0.3)  # every individual alike: diversity 0
    st2, _ = rcga.tell(st, np.arange(10.0), pr, low, high)
    assert st2.restarts == 1 and rcga.diversity(st2.population, low, high) > 0.05
    st3 = state_of(np.random.default_rng(0).uniform(-1, 1, (10, g)))
    assert rcga.tell(st3, np.arange(10.0), pr, low, high)[0].restarts == 0  # diverse: no restart


def test_restarts_off_change_nothing():
    """The paper's GA: defaults of 0 leave every generation as it was."""
    g = 5
    low, high = bounds(g)
    st = rcga.init(params(10), rcga.make_rng(1), *bounds(g, -0.5, 0.5))
    fit = np.zeros(10)
    a = b = st
    for _ in range(6):
        a = rcga.tell(a, fit[a.unknown()], params(10), low, high)[0]
        b = rcga.tell(b, fit[b.unknown()], params(10), low, high, *bounds(g, -0.5, 0.5))[0]
    np.testing.assert_array_equal(a.population, b.population)
    assert a.restarts == 0
