"""A real-coded genetic algorithm (RCGA), shaped as init / ask / tell (locustjump.optim).

It knows nothing of physics: fitness arrives as numbers. The state holds
everything that changes, the RNG's state included, so a checkpoint of it
resumes the run exactly. Operators are module-level functions that take the
random generator as an argument.

Each new generation (the paper's section on the GA; our reading, docs/method.md):
  elites       elite_frac      best individuals, copied unchanged
  crossover    crossover_frac  uniform crossover of two tournament winners
  BLX-alpha    blx_frac        blend crossover of two tournament winners
  survivors    the rest        tournament winners, copied
then every gene of every non-elite mutates with probability mutation_rate
(Gaussian step, mutation_sigma of the gene's range, clipped to the bounds).

Restarts (opt-in, not the paper's): a collapsed real-coded population cannot
leave its basin at a 0.1% mutation rate, so when the best has not improved for
restart_stagnation generations, or the diversity has fallen below
restart_diversity, every non-elite of the next generation is drawn afresh from the
initial range; the elites stay.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from locustjump.optim import ask_with_best, diversity, generation_metrics, told_best

__all__ = ["GAParams", "GAState", "RCGA", "diversity", "generation_metrics", "init", "ask", "tell"]


@dataclasses.dataclass(frozen=True)
class GAParams:
    population: int
    elite_frac: float
    crossover_frac: float
    blx_frac: float
    mutation_rate: float
    blx_alpha: float
    tournament_size: int
    mutation_sigma: float
    restart_stagnation: int = 0  # generations without a new best before a restart; 0: never
    restart_diversity: float = 0.0  # diversity below which to restart; 0: never
    reevaluate_elites: bool = False  # True where evaluation changes between generations (randomised worlds)
    rescore_best: bool = False  # score the best so far again every generation (optim.ask_with_best)

    @classmethod
    def from_config(cls, ga) -> GAParams:
        """From any object with these fields by name (config.GAConfig has all but
        reevaluate_elites and rescore_best, which are the experiment's to say)."""
        return cls(**{f.name: getattr(ga, f.name) for f in dataclasses.fields(cls) if hasattr(ga, f.name)})

    def evaluations(self, generations: int) -> int:
        """Evaluations a run of `generations` makes: the whole first generation,
        then all but the elites, whose fitness is known (unless reevaluate_elites).
        A failed elite is re-run, so with failures this is a lower bound. The best
        so far, scored again (rescore_best), is one more from the second on."""
        carried = 0 if self.reevaluate_elites else self.counts()[0]
        return self.population + (generations - 1) * (self.population - carried + int(self.rescore_best))

    def counts(self) -> tuple[int, int, int, int]:
        """(elites, crossover children, BLX children, survivors); they sum to population."""
        p = self.population
        n_elite = max(1, round(p * self.elite_frac))
        n_cross = round(p * self.crossover_frac)
        n_blx = round(p * self.blx_frac)
        n_cross = min(n_cross, p - n_elite)
        n_blx = min(n_blx, p - n_elite - n_cross)
        return n_elite, n_cross, n_blx, p - n_elite - n_cross - n_blx


@dataclasses.dataclass(frozen=True)
class GAState:
    population: np.ndarray  # (P, G), the generation to evaluate next
    generation: int  # how many generations have been told
    rng_state: dict  # numpy bit-generator state
    best_genome: np.ndarray  # (G,), best ever seen
    best_fitness: float
    # fitness already known for some of `population` (the elites, carried over
    # unchanged): evaluation is deterministic, so they need not be run again
    known_fitness: np.ndarray | None = None  # (P,), NaN where unknown
    improved_at: int = 0  # the last generation that raised the best, or restarted
    restarts: int = 0  # how many restarts there have been

    def unknown(self) -> np.ndarray:
        """Indices of the individuals whose fitness must still be evaluated."""
        if self.known_fitness is None:
            return np.arange(len(self.population))
        return np.flatnonzero(np.isnan(self.known_fitness))

    def complete(self, evaluated: np.ndarray) -> np.ndarray:
        """The whole population's fitness, from the values of unknown() in order."""
        fit = np.full(len(self.population), np.nan) if self.known_fitness is None else self.known_fitness.copy()
        fit[self.unknown()] = evaluated
        return fit


def make_rng(seed_or_state) -> np.random.Generator:
    rng = np.random.Generator(np.random.PCG64())
    if isinstance(seed_or_state, dict):
        rng.bit_generator.state = seed_or_state
    else:
        rng = np.random.Generator(np.random.PCG64(seed_or_state))
    return rng


def init(
    params: GAParams,
    rng: np.random.Generator,
    init_low: np.ndarray,
    init_high: np.ndarray,
    start: np.ndarray | None = None,
    low: np.ndarray | None = None,
    high: np.ndarray | None = None,
) -> GAState:
    """Generation 0: uniform in the initial range; or, warm-started from `start`
    (a genome of an earlier run), start itself and the rest start plus Gaussian
    noise of mutation_sigma times each gene's initial range, held in [low, high]."""
    pop = rng.uniform(init_low, init_high, size=(params.population, init_low.size))
    if start is not None:
        noise = rng.normal(0.0, params.mutation_sigma, pop.shape) * (init_high - init_low)
        pop = np.clip(np.asarray(start, dtype=float)[None] + noise, low, high)
        pop[0] = np.clip(start, low, high)
    return GAState(pop, 0, rng.bit_generator.state, pop[0].copy(), -np.inf)


def ask(state: GAState) -> np.ndarray:
    """The individuals whose fitness is still unknown, in population order."""
    if state.known_fitness is None:
        return state.population
    return state.population[state.unknown()]


def should_restart(params: GAParams, generation: int, improved_at: int, div: float) -> bool:
    """After evaluating `generation`: has the search stalled, by the params' triggers?"""
    stalled = params.restart_stagnation > 0 and generation - improved_at >= params.restart_stagnation
    collapsed = params.restart_diversity > 0 and div < params.restart_diversity
    return stalled or collapsed


def tell(
    state: GAState,
    fitness: np.ndarray,
    params: GAParams,
    low: np.ndarray,
    high: np.ndarray,
    init_low: np.ndarray | None = None,
    init_high: np.ndarray | None = None,
) -> tuple[GAState, dict]:
    """Rank the population, given the fitness of ask(state) in order, and breed the
    next one; returns the new state and the evaluated generation's metrics. A
    restart redraws the non-elites from [init_low, init_high] (default: the bounds)."""
    fitness = np.asarray(fitness, dtype=float)
    expected = len(state.unknown())
    if fitness.shape != (expected,):
        raise ValueError(
            f"tell: expected the fitness of the {expected} individuals ask() gave, got shape {fitness.shape}"
        )
    full = state.complete(fitness)
    fit = clean_fitness(full)
    order = rank(fit)
    best_genome, best_fitness, improved_at = state.best_genome, state.best_fitness, state.improved_at
    if fit[order[0]] > best_fitness:
        best_genome, best_fitness = state.population[order[0]].copy(), float(fit[order[0]])
        improved_at = state.generation
    rng = make_rng(state.rng_state)
    new = next_generation(rng, state.population, fit, order, params, low, high)
    known = np.full(len(new), np.nan)
    n_elite = params.counts()[0]
    known[:n_elite] = fit[order[:n_elite]]  # elites lead the new generation unchanged
    known[:n_elite][~np.isfinite(known[:n_elite])] = np.nan  # a failed elite is simply re-run
    if params.reevaluate_elites:
        known[:] = np.nan
    div = diversity(state.population, low, high)
    restarts = state.restarts
    if should_restart(params, state.generation, improved_at, div):
        lo = low if init_low is None else init_low
        hi = high if init_high is None else init_high
        new[n_elite:] = rng.uniform(lo, hi, size=(len(new) - n_elite, new.shape[1]))
        improved_at, restarts = state.generation, restarts + 1  # the stall is counted afresh
    new_state = GAState(
        new, state.generation + 1, rng.bit_generator.state, best_genome, best_fitness, known, improved_at, restarts
    )
    metrics = generation_metrics(state.generation, full, best_fitness, div)
    return new_state, dict(metrics, restarts=restarts)


@dataclasses.dataclass(frozen=True)
class RCGA:
    """The strategy object: parameters and gene bounds, fixed for a run."""

    params: GAParams
    low: np.ndarray  # (G,) gene bounds, kept by every operator
    high: np.ndarray
    init_low: np.ndarray  # (G,) where generation 0 is drawn
    init_high: np.ndarray

    def init(self, rng: np.random.Generator, start: np.ndarray | None = None) -> GAState:
        return init(self.params, rng, self.init_low, self.init_high, start, self.low, self.high)

    def ask(self, state: GAState) -> np.ndarray:
        return ask_with_best(ask(state), state, self.params.rescore_best)

    def tell(self, state: GAState, fitness: np.ndarray) -> tuple[GAState, dict]:
        fitness, best = told_best(fitness, state, self.params.rescore_best, len(state.unknown()))
        state = dataclasses.replace(state, best_fitness=best)
        return tell(state, fitness, self.params, self.low, self.high, self.init_low, self.init_high)


# ----- operators ------------------------------------------------------------------------


def clean_fitness(fitness: np.ndarray) -> np.ndarray:
    """NaN (a failed individual) ranks below every real value."""
    fit = np.asarray(fitness, dtype=float).copy()
    fit[np.isnan(fit)] = -np.inf
    return fit


def rank(fitness: np.ndarray) -> np.ndarray:
    """Indices from best to worst; ties keep index order, so ranking is deterministic."""
    return np.argsort(-fitness, kind="stable")


def tournament(rng: np.random.Generator, fitness: np.ndarray, k: int, n: int) -> np.ndarray:
    """n winners of k-way tournaments drawn with replacement."""
    entrants = rng.integers(0, fitness.size, size=(n, k))
    # on a tie the entrant drawn first wins: deterministic, and unbiased
    scores = fitness[entrants]
    best = np.argmax(scores, axis=1)
    return entrants[np.arange(n), best]


def uniform_crossover(rng: np.random.Generator, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    mask = rng.random(a.shape) < 0.5
    return np.where(mask, a, b)


def blx_alpha(rng: np.random.Generator, a: np.ndarray, b: np.ndarray, alpha: float, low, high) -> np.ndarray:
    """Each gene uniform in [min - alpha*d, max + alpha*d], d = |a - b|, then clipped to bounds."""
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    d = hi - lo
    child = rng.uniform(lo - alpha * d, hi + alpha * d)
    return np.clip(child, low, high)


def mutate(rng: np.random.Generator, pop: np.ndarray, rate: float, sigma: float, low, high) -> np.ndarray:
    mask = rng.random(pop.shape) < rate
    step = rng.normal(0.0, 1.0, size=pop.shape) * (sigma * (high - low))
    return np.clip(np.where(mask, pop + step, pop), low, high)


def next_generation(rng, pop, fitness, order, params: GAParams, low, high) -> np.ndarray:
    n_elite, n_cross, n_blx, n_surv = params.counts()
    k = params.tournament_size
    elites = pop[order[:n_elite]]
    pa = pop[tournament(rng, fitness, k, n_cross)]
    pb = pop[tournament(rng, fitness, k, n_cross)]
    cross = uniform_crossover(rng, pa, pb)
    qa = pop[tournament(rng, fitness, k, n_blx)]
    qb = pop[tournament(rng, fitness, k, n_blx)]
    blx = blx_alpha(rng, qa, qb, params.blx_alpha, low, high)
    surv = pop[tournament(rng, fitness, k, n_surv)]
    rest = mutate(rng, np.concatenate([cross, blx, surv]), params.mutation_rate, params.mutation_sigma, low, high)
    return np.concatenate([elites, rest])
