"""The optimiser seam: init / ask / tell on the RCGA strategy, and the one loop over it."""

import dataclasses

import numpy as np
import pytest

from locustjump import config, optim
from locustjump.optim import cmaes as cmaes_mod
from locustjump.optim import rcga
from locustjump.optim.cmaes import CMAES
from locustjump.optim.rcga import RCGA, GAParams


def strategy(p=10, g=4, **ga):
    params = GAParams.from_config(
        config.load(overrides=[f"ga.population={p}"] + [f"ga.{k}={v}" for k, v in ga.items()]).ga
    )
    low, high = np.full(g, -1.0), np.full(g, 1.0)
    return RCGA(params, low, high, low / 2, high / 2)


def test_params_come_from_the_config_by_field_name():
    ga = config.load("quick").ga
    p = GAParams.from_config(ga)
    assert p.population == 32 and p.elite_frac == ga.elite_frac and p.mutation_sigma == ga.mutation_sigma
    own = ("reevaluate_elites", "rescore_best")
    assert all(getattr(p, f) == getattr(ga, f) for f in p.__dataclass_fields__ if f not in own)
    assert not p.reevaluate_elites and not p.rescore_best  # the experiment's to set (randomised worlds)


def test_ask_returns_only_the_individuals_still_to_evaluate():
    opt = strategy(10)
    st = opt.init(rcga.make_rng(0))
    assert np.array_equal(opt.ask(st), st.population)  # generation 0: everybody
    st, _ = opt.tell(st, np.arange(10.0))
    asked = opt.ask(st)
    assert len(asked) == 9  # the one elite keeps its fitness
    assert np.array_equal(asked, st.population[1:])
    assert st.known_fitness[0] == 9.0


def test_tell_refuses_fitness_of_the_wrong_length():
    opt = strategy(10)
    st, _ = opt.tell(opt.init(rcga.make_rng(0)), np.arange(10.0))
    with pytest.raises(ValueError, match="fitness of the 9 individuals"):
        opt.tell(st, np.arange(10.0))  # the whole population: the elite's is already known


def test_tell_reports_the_generation_metrics():
    opt = strategy(5, 2, elite_frac=0.2)
    st = opt.init(rcga.make_rng(1))
    pop = st.population.copy()
    st2, m = opt.tell(st, np.array([1.0, np.nan, 4.0, -2.0, np.inf * -1]))
    assert m["generation"] == 0 and st2.generation == 1
    assert (m["best"], m["worst"], m["best_ever"], m["n_failed"]) == (4.0, -2.0, 4.0, 2)
    assert m["mean"] == 1.0
    assert m["diversity"] == rcga.diversity(pop, opt.low, opt.high) > 0
    # every new individual fails: the elite, not re-run, is the generation's only value
    _, m2 = opt.tell(st2, np.full(len(opt.ask(st2)), np.nan))
    assert (m2["best"], m2["worst"], m2["n_failed"], m2["best_ever"]) == (4.0, 4.0, 4, 4.0)
    nothing = rcga.generation_metrics(3, np.full(4, np.nan), -np.inf, 0.0)
    assert np.isnan(nothing["best"]) and np.isnan(nothing["mean"]) and nothing["n_failed"] == 4


def test_the_strategy_object_equals_the_functions():
    opt = strategy(8, 3)
    a = opt.init(rcga.make_rng(2))
    b = rcga.init(opt.params, rcga.make_rng(2), opt.init_low, opt.init_high)
    fit = np.random.default_rng(0).normal(size=8)
    a, ma = opt.tell(a, fit)
    b, mb = rcga.tell(b, fit, opt.params, opt.low, opt.high)
    assert np.array_equal(a.population, b.population) and ma == mb


def sphere(genomes):
    return -np.sum(genomes**2, axis=1)


def test_evolve_runs_to_the_given_generation_and_counts_evaluations():
    opt = strategy(20, 3)
    counted = []

    def evaluate(g):
        counted.append(len(g))
        return sphere(g)

    gens = [(st.generation, m["generation"]) for st, m in optim.evolve(opt, opt.init(rcga.make_rng(3)), evaluate, 6)]
    assert gens == [(k + 1, k) for k in range(6)]
    assert sum(counted) == opt.params.evaluations(6) == 20 + 5 * 18


def test_evolve_resumes_exactly_from_a_state():
    opt = strategy(12, 3)
    whole = list(optim.evolve(opt, opt.init(rcga.make_rng(4)), sphere, 5))
    part = list(optim.evolve(opt, opt.init(rcga.make_rng(4)), sphere, 2))
    rest = list(optim.evolve(opt, part[-1][0], sphere, 5))
    assert len(rest) == 3
    assert np.array_equal(rest[-1][0].population, whole[-1][0].population)
    assert [m["best"] for _, m in part + rest] == [m["best"] for _, m in whole]
    assert list(optim.evolve(opt, whole[-1][0], sphere, 5)) == []  # already there


def test_the_rcga_improves_a_smooth_problem():
    opt = strategy(30, 3, mutation_rate=0.2)
    best = [m["best_ever"] for _, m in optim.evolve(opt, opt.init(rcga.make_rng(5)), sphere, 30)]
    assert best == sorted(best)  # elitism: never worse
    assert best[-1] > 0.5 * best[0] and best[-1] > -0.05


# ----- CMA-ES ----------------------------------------------------------------------------------


def cmaes(p=12, g=4):
    low, high = np.full(g, -1.0), np.full(g, 1.0)
    low[-1], high[-1] = 0.2, 5.0  # a temperature gene, as in a genome
    return CMAES(p, 0.5, low, high, np.r_[np.full(g - 1, -0.5), 0.5], np.r_[np.full(g - 1, 0.5), 2.0])


def test_cmaes_samples_inside_the_bounds_and_improves():
    opt = cmaes(16, 5)
    runs = list(optim.evolve(opt, opt.init(rcga.make_rng(1)), lambda g: -np.sum((g[:, :4] - 0.9) ** 2, axis=1), 40))
    for st, _ in runs:
        assert st.population.shape == (16, 5)
        assert np.all(st.population >= opt.low) and np.all(st.population <= opt.high)
    best = [m["best_ever"] for _, m in runs]
    assert best == sorted(best) and best[-1] > -0.01  # the optimum at 0.9 lies inside the bounds
    assert np.allclose(runs[-1][0].best_genome[:4], 0.9, atol=0.1)


def test_cmaes_neither_reads_nor_moves_numpys_global_generator():
    opt = cmaes()
    np.random.seed(1)
    a = [m["best"] for _, m in optim.evolve(opt, opt.init(rcga.make_rng(2)), sphere, 5)]
    after = np.random.get_state()
    assert np.array_equal(after[1], np.random.RandomState(1).get_state()[1]) and after[2] == 624
    np.random.seed(99)  # a different caller state changes nothing
    b = [m["best"] for _, m in optim.evolve(opt, opt.init(rcga.make_rng(2)), sphere, 5)]
    assert a == b
    c = [m["best"] for _, m in optim.evolve(opt, opt.init(rcga.make_rng(3)), sphere, 5)]
    assert a != c  # the seed is ours


def test_cmaes_resumes_exactly_from_a_state_and_its_checkpoint(tmp_path):
    from locustjump import runs

    opt = cmaes()
    whole = list(optim.evolve(opt, opt.init(rcga.make_rng(4)), sphere, 6))
    part = list(optim.evolve(opt, opt.init(rcga.make_rng(4)), sphere, 3))
    runs.save_checkpoint(tmp_path / "c.ckpt", part[-1][0])
    back = runs.load_checkpoint(tmp_path / "c.ckpt")
    assert runs.checkpoint_kind(back) == "cmaes" and back.generation == 3
    rest = list(optim.evolve(opt, back, sphere, 6))
    assert np.array_equal(rest[-1][0].population, whole[-1][0].population)
    assert [m["best"] for _, m in part + rest] == [m["best"] for _, m in whole]


def test_cmaes_ranks_a_failed_sample_last():
    opt = cmaes(6)
    st = opt.init(rcga.make_rng(5))
    fit = np.array([np.nan, 1.0, 2.0, 3.0, 4.0, np.nan])
    st2, m = opt.tell(st, fit)
    assert m["n_failed"] == 2 and m["best"] == 4.0 and np.array_equal(st2.best_genome, st.population[4])
    with pytest.raises(ValueError, match="6 samples"):
        opt.tell(st2, fit[:5])


def restarting_cmaes(mode, p=8, g=4, stagnation=2, budget=0):
    base = cmaes(p, g)
    return CMAES(p, 0.5, base.low, base.high, base.init_low, base.init_high, mode, stagnation, budget)


def worsening():
    """A fitness whose every generation is worse than the last, and not flat (pycma
    stops on a flat one by itself): nothing improves after generation 0."""
    calls = [0]

    def fitness(genomes):
        calls[0] += 1
        return -np.sum(genomes**2, axis=1) - 100.0 * calls[0]

    return fitness


M = cmaes_mod.MIN_ES_ITERATIONS


@pytest.mark.parametrize("mode", ["restart", "ipop"])
def test_cmaes_restarts_on_stagnation_and_ipop_doubles_the_population(mode):
    """Stagnation 2: the first restart when the first CMA-ES has run its minimum of
    iterations; the next when the new one has too, counted in its own iterations."""
    opt = restarting_cmaes(mode)
    np.random.seed(5)
    caller = np.random.get_state()[1].copy()
    steps = list(optim.evolve(opt, opt.init(rcga.make_rng(1)), worsening(), 40))
    sizes = [len(st.population) for st, _ in steps]
    grow = 2 if mode == "ipop" else 1
    assert sizes[: M - 1] == [8] * (M - 1) and sizes[M - 1] == 8 * grow  # restarted after its M-th iteration
    assert sizes[2 * M - 1] == 8 * grow**2 and sizes[2 * M - 2] == 8 * grow
    units = [1] + [len(steps[i - 1][0].population) // 8 for i in range(1, len(steps))]
    assert [st.generation for st, _ in steps] == list(np.cumsum(units))  # a generation of 2P costs two
    assert steps[-1][1]["restarts"] == steps[-1][0].restarts >= 2
    np.testing.assert_array_equal(np.random.get_state()[1], caller)  # numpy's global generator untouched


@pytest.mark.parametrize("budget", [60, 61, 37])
def test_a_plateau_restarts_at_most_every_minimum_run_and_ipop_keeps_to_the_budget(budget):
    """pycma's flat-fitness test fires at once on a plateau: no restart before the
    minimum of iterations; IPOP's population never outgrows the budget left, and a
    grown last generation is cut to what is left, so the run spends its budget exactly."""
    opt = restarting_cmaes("ipop", stagnation=0, budget=budget)
    first = opt.init(rcga.make_rng(2))
    steps = list(optim.evolve(opt, first, lambda g: np.zeros(len(g)), budget))
    last = steps[-1][0]
    assert last.restarts >= 1 and all(len(st.population) >= 8 for st, _ in steps)
    evaluated = [len(first.population)] + [len(st.population) for st, _ in steps[:-1]]
    assert last.generation == budget and sum(evaluated) == budget * 8
    assert evaluated[-1] < max(evaluated)  # these budgets end on a cut generation
    for (before, _), (after, _) in zip(steps, steps[1:], strict=False):
        if after.restarts > before.restarts:  # a restart's population fits what is left of the budget
            assert len(after.population) // 8 <= max(1, budget - after.generation)


def test_a_restarted_cmaes_resumes_exactly_from_its_checkpoint(tmp_path):
    from locustjump import runs

    opt = restarting_cmaes("ipop")
    whole = list(optim.evolve(opt, opt.init(rcga.make_rng(4)), worsening(), 40))
    fit = worsening()
    part = list(optim.evolve(opt, opt.init(rcga.make_rng(4)), fit, M + 4))
    assert part[-1][0].restarts >= 1
    runs.save_checkpoint(tmp_path / "c.ckpt", part[-1][0])
    back = runs.load_checkpoint(tmp_path / "c.ckpt")
    assert (back.restarts, back.improved_at) == (part[-1][0].restarts, part[-1][0].improved_at)
    rest = list(optim.evolve(opt, back, fit, 40))
    assert np.array_equal(rest[-1][0].population, whole[-1][0].population)
    assert rest[-1][0].generation == whole[-1][0].generation


def test_cmaes_without_restarts_ignores_its_stop_criteria():
    opt = restarting_cmaes("none")
    steps = list(optim.evolve(opt, opt.init(rcga.make_rng(1)), lambda g: np.zeros(len(g)), 20))  # flat
    assert [len(st.population) for st, _ in steps] == [8] * 20 and steps[-1][0].restarts == 0


# ----- the best so far, scored again where every generation has worlds of its own ---------------


def rescoring(kind, on=True):
    if kind == "rcga":
        opt = strategy(16, 3, mutation_rate=0.2)
        # worlds of its own every generation: the elites are scored again too (train.ga_params)
        return dataclasses.replace(opt, params=dataclasses.replace(opt.params, reevaluate_elites=True, rescore_best=on))
    return dataclasses.replace(cmaes(16, 3), rescore_best=on)


@pytest.mark.parametrize("kind", ["rcga", "cmaes"])
def test_the_best_so_far_is_asked_again_and_kept_only_if_beaten_in_the_same_worlds(kind):
    opt = rescoring(kind)
    st = opt.init(rcga.make_rng(0))
    n0 = len(opt.ask(st))  # generation 0: no best yet, nothing extra
    assert n0 == len(st.population)
    st, m = opt.tell(st, np.arange(float(n0)))
    assert m["best_ever"] == n0 - 1
    best = st.best_genome.copy()
    asked = opt.ask(st)
    n = len(asked) - 1
    assert np.array_equal(asked[-1], best)  # the best so far, last
    # this generation's worlds are harder: the best scores 0.5 now; a genome scoring 0.4 does not replace it
    st2, m2 = opt.tell(st, np.r_[np.full(n, 0.4), 0.5])
    assert np.array_equal(st2.best_genome, best) and m2["best_ever"] == 0.5  # its score here: it can fall
    # one that beats it in the same worlds does
    st3, m3 = opt.tell(st, np.r_[np.full(n - 1, 0.4), 0.6, 0.5])
    assert np.array_equal(st3.best_genome, asked[n - 1]) and m3["best_ever"] == 0.6
    # a best that fails in these worlds loses to any real value
    st4, _ = opt.tell(st, np.r_[np.full(n, -3.0), np.nan])
    assert st4.best_fitness == -3.0
    with pytest.raises(ValueError, match="and the best so far"):
        opt.tell(st, np.zeros(n))


@pytest.mark.parametrize("kind", ["rcga", "cmaes"])
def test_a_lucky_generation_does_not_keep_its_best_when_the_best_is_scored_again(kind):
    """Generation 2's worlds add 100 to every score. Kept by that score, its best
    stays the best ever; scored again in the next worlds, it gives way to the better
    genomes the search finds after it."""
    luck = {2: 100.0}

    def run(opt):
        g = [0]

        def evaluate(genomes):
            g[0] += 1
            return sphere(genomes) + luck.get(g[0] - 1, 0.0)

        return [st for st, _ in optim.evolve(opt, opt.init(rcga.make_rng(7)), evaluate, 30)][-1]

    kept, rescored = run(rescoring(kind, on=False)), run(rescoring(kind))
    assert kept.best_fitness > 99.0  # the lucky generation's, for ever
    assert sphere(rescored.best_genome[None])[0] > sphere(kept.best_genome[None])[0]
    assert rescored.best_fitness < 1.0 and rescored.best_fitness == sphere(rescored.best_genome[None])[0]


def test_rescoring_counts_one_evaluation_more_a_generation():
    opt = rescoring("rcga")
    counted = []

    def evaluate(g):
        counted.append(len(g))
        return sphere(g)

    list(optim.evolve(opt, opt.init(rcga.make_rng(3)), evaluate, 6))
    assert sum(counted) == opt.params.evaluations(6) == 16 + 5 * (16 + 1)  # the elites scored again, and the best
