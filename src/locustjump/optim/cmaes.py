"""CMA-ES behind the optimiser seam, from the maintained pycma package (`cma`).

pycma draws from numpy's global generator unless told otherwise, and seeds it.
Here it samples from a generator of its own (a RandomState seeded from the run's
generator, pickled with the pycma object), and each pycma call runs with numpy's
global generator set to the state this optimiser saved, which is saved again
after the call, and the caller's state put back. So a run draws nothing from, and
leaks nothing into, numpy's global generator, and a checkpoint (the pickled
pycma object plus that saved state) resumes bit for bit.

Gene bounds are pycma's own (its boundary transformation, so every sample lies
inside them). pycma minimises; fitness here is maximised, and a failed (NaN)
individual ranks below every real value, as in the RCGA.

Restarts (opt-in, optimizer.restarts): "restart" starts a fresh CMA-ES from a new
mean drawn in the initial range when pycma's own termination criteria fire, or the
current CMA-ES has gone `stagnation` iterations without a new best of its own, after
at least MIN_ES_ITERATIONS iterations; "ipop" also doubles the population each time
(Auger and Hansen's IPOP-CMA-ES, as pycma's fmin does it with incpopsize=2), never
past the budget left. A generation counts population / base population budget
units, so a run's budget stays its evaluations: generations x base population (a
grown last generation that does not fit is cut to what is left).
"""

from __future__ import annotations

import contextlib
import dataclasses
import pickle

import numpy as np

from locustjump.optim import ask_with_best, diversity, generation_metrics, told_best


@dataclasses.dataclass(frozen=True)
class CMAState:
    population: np.ndarray  # (P, G), the generation to evaluate next
    generation: int  # how many generations have been told
    es: bytes  # the pickled cma.CMAEvolutionStrategy, after it sampled `population`
    np_state: tuple  # numpy's global generator (MT19937) as pycma left it
    best_genome: np.ndarray  # (G,), best ever seen
    best_fitness: float
    improved_at: int = 0  # the generation (budget units) of the last new best ever (rescore_best: or restart)
    restarts: int = 0


MIN_ES_ITERATIONS = 10  # before any restart: on a plateau pycma's flat-fitness test fires at once


@contextlib.contextmanager
def _global_rng(state):
    """numpy's global generator set to `state` for the block; the block's result
    state is in out[0]; the caller's generator is restored afterwards."""
    caller = np.random.get_state()
    out = [None]
    try:
        np.random.set_state(state)
        yield out
        out[0] = np.random.get_state()
    finally:
        np.random.set_state(caller)


def _sample(es, n_genes: int) -> np.ndarray:
    return np.asarray(es.ask(), dtype=float).reshape(-1, n_genes)


@dataclasses.dataclass(frozen=True)
class CMAES:
    """The strategy object: population size, sigma0 and the genes' bounds."""

    population: int
    sigma0: float  # initial step size, in units of each gene's initial half-range
    low: np.ndarray  # (G,) gene bounds
    high: np.ndarray
    init_low: np.ndarray  # (G,) where the initial mean is drawn
    init_high: np.ndarray
    restarts: str = "none"  # none, restart or ipop (config.CMA_RESTARTS)
    stagnation: int = 0  # iterations of one CMA-ES without a new best of its own that restart it; 0: never
    budget: int = 0  # the stage's generations: a restart's population never outgrows what is left; 0: unknown
    rescore_best: bool = False  # score the best so far again every generation (optim.ask_with_best)

    def _new_es(self, x0: np.ndarray, popsize: int, seed: int):
        """A CMA-ES at x0; call inside _global_rng (pycma seeds numpy's global generator)."""
        import cma  # imported here (it takes a second): only this optimiser needs it

        from locustjump.optim.cma_archive import StableArchive

        opts = {
            "popsize": popsize,
            "bounds": [self.low.tolist(), self.high.tolist()],
            "CMA_stds": ((self.init_high - self.init_low) / 2).tolist(),
            "seed": seed,
            "randn": np.random.RandomState(seed).randn,  # its samples, from its own generator
            "verbose": -9,  # silent; pycma's stop criteria are consulted only for restarts
            "signals_filename": False,  # no cma_signals.in read from the working directory
        }
        es = cma.CMAEvolutionStrategy(x0, self.sigma0, opts)
        es.sent_solutions = StableArchive()  # still empty: nothing sampled yet
        return es

    def init(self, rng: np.random.Generator, start: np.ndarray | None = None) -> CMAState:
        """The first generation, about a mean drawn in the initial range, or about
        `start` (a warm start: a genome from an earlier run, held inside the bounds)."""
        x0 = rng.uniform(self.init_low, self.init_high)
        if start is not None:
            x0 = np.clip(np.asarray(start, dtype=float), self.low, self.high)
        seed = int(rng.integers(1, 2**31 - 1))
        with _global_rng(np.random.RandomState(seed).get_state()) as after:
            es = self._new_es(x0, self.population, seed)
            pop = _sample(es, x0.size)
            es_bytes = pickle.dumps(es)
        return CMAState(pop, 0, es_bytes, after[0], pop[0].copy(), -np.inf)

    def budget_units(self, state: CMAState) -> int:
        """What evaluating state.population costs, in generations of the base population."""
        return max(1, len(state.population) // self.population)

    def should_restart(self, es, budget_left: int, since_best: int) -> bool:
        """After a tell: has this CMA-ES stalled (pycma's own criteria, or `stagnation`
        iterations without a new best of its own), with budget left for another? With
        rescore_best its own best is of luckier worlds than the others': then the
        stall is `since_best` generations (budget units) without a new best of the run,
        counted from this CMA-ES's start at the latest."""
        if self.restarts == "none" or es.countiter < MIN_ES_ITERATIONS or budget_left <= 0:
            return False
        if self.rescore_best:
            stalled = self.stagnation > 0 and since_best >= self.stagnation
        else:
            best_iteration = es.best.evals // es.popsize + 1
            stalled = self.stagnation > 0 and es.countiter - best_iteration >= self.stagnation
        return stalled or bool(es.stop())

    def restart_popsize(self, restarts: int, budget_left: int) -> int:
        """IPOP doubles the population at each restart, never past the budget left."""
        grow = 2**restarts if self.restarts == "ipop" else 1
        if self.budget:
            grow = min(grow, max(1, budget_left))
        return self.population * grow

    def ask(self, state: CMAState) -> np.ndarray:
        return ask_with_best(state.population, state, self.rescore_best)

    def tell(self, state: CMAState, fitness: np.ndarray) -> tuple[CMAState, dict]:
        fitness, best_fitness = told_best(fitness, state, self.rescore_best, len(state.population))
        if fitness.shape != (len(state.population),):
            raise ValueError(f"tell: expected the fitness of the {len(state.population)} samples, got {fitness.shape}")
        best_genome, improved_at = state.best_genome, state.improved_at
        ok = np.isfinite(fitness)
        if ok.any() and fitness[ok].max() > best_fitness:
            i = int(np.flatnonzero(ok)[np.argmax(fitness[ok])])
            best_genome, best_fitness = state.population[i].copy(), float(fitness[i])
            improved_at = state.generation
        cost = np.where(np.isnan(fitness), np.inf, -fitness)  # minimised; NaN is the worst
        es = pickle.loads(state.es)
        generation = state.generation + self.budget_units(state)
        restarts = state.restarts
        with _global_rng(state.np_state) as after:
            es.tell(list(state.population), cost.tolist())
            left = (self.budget - generation) if self.budget else 1
            if self.should_restart(es, left, generation - improved_at):
                restarts += 1
                if self.rescore_best:  # the new CMA-ES's stall is counted from its start
                    improved_at = generation
                x0 = np.random.uniform(self.init_low, self.init_high)  # pycma's generator, checkpointed
                popsize = self.restart_popsize(restarts, left)
                es = self._new_es(x0, popsize, int(np.random.randint(1, 2**31 - 1)))
            pop = _sample(es, state.population.shape[1])
            es_bytes = pickle.dumps(es)
        if self.budget and 0 < self.budget - generation < len(pop) // self.population:
            # the last generation of a grown population: only what is left of the budget (pycma takes
            # a partial tell), so that a run's evaluations are its budget exactly
            pop = pop[: (self.budget - generation) * self.population]
        metrics = generation_metrics(
            state.generation, fitness, best_fitness, diversity(state.population, self.low, self.high)
        )
        new = CMAState(pop, generation, es_bytes, after[0], best_genome, best_fitness, improved_at, restarts)
        return new, dict(metrics, restarts=restarts)
