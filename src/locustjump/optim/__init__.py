"""Optimisers behind one seam, shaped as evosax's; they know nothing of physics.

A strategy object holds only what is fixed (its parameters and the genes'
bounds); everything that changes lives in an explicit state, the random
generator's state included, so a checkpoint of the state resumes a run exactly:

  state = strategy.init(rng)
  genomes = strategy.ask(state)               # only those still to be evaluated
  state, metrics = strategy.tell(state, fitness_of_those_genomes)

metrics has generation, best, mean, worst (of the generation's finite fitness),
best_ever, diversity and n_failed. Where every generation scores in worlds or on
targets of its own, a strategy may score its best so far again each generation
(ask_with_best, told_best): best_ever is then that genome's score in this
generation's worlds, and can fall. evolve() is the one loop over a strategy: training and
the benchmark both run it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import numpy as np


def evolve(strategy, state, evaluate: Callable[[np.ndarray], np.ndarray], generations: int) -> Iterator[tuple]:
    """Run generations until state.generation reaches `generations`, yielding
    (state, metrics) after each; metrics["eval_s"] is the evaluation's wall time.

    evaluate(genomes (K, G)) -> fitness (K,); NaN marks a failed individual."""
    while state.generation < generations:
        t0 = time.perf_counter()
        fitness = evaluate(strategy.ask(state))
        eval_s = time.perf_counter() - t0
        state, metrics = strategy.tell(state, fitness)
        yield state, dict(metrics, eval_s=eval_s)


def ask_with_best(genomes: np.ndarray, state, rescore: bool) -> np.ndarray:
    """ask()'s genomes, and after them the best so far where it is scored again
    (rescore: every generation scores in worlds or on targets of its own)."""
    if rescore and np.isfinite(state.best_fitness):
        return np.vstack([genomes, state.best_genome[None]])
    return genomes


def told_best(fitness, state, rescore: bool, n_asked: int) -> tuple[np.ndarray, float]:
    """(the fitness of ask()'s own genomes, the best so far's fitness to beat): where
    it was scored again (ask_with_best), its score in this generation's worlds, so that
    only a genome that beats it in the same ones replaces it; else its old score."""
    fitness = np.asarray(fitness, dtype=float)
    if not (rescore and np.isfinite(state.best_fitness)):
        return fitness, state.best_fitness
    if fitness.shape != (n_asked + 1,):
        raise ValueError(f"tell: expected the fitness of {n_asked} genomes and the best so far, got {fitness.shape}")
    again = fitness[-1]
    return fitness[:-1], float(again) if np.isfinite(again) else -np.inf


def generation_metrics(generation: int, fitness: np.ndarray, best_ever: float, diversity: float) -> dict:
    """What one generation's metrics row holds; NaN where no individual had a finite fitness."""
    fin = fitness[np.isfinite(fitness)]
    return {
        "generation": generation,
        "best": float(fin.max()) if fin.size else np.nan,
        "mean": float(fin.mean()) if fin.size else np.nan,
        "worst": float(fin.min()) if fin.size else np.nan,
        "best_ever": best_ever,
        "diversity": diversity,
        "n_failed": int((~np.isfinite(fitness)).sum()),
    }


def diversity(pop: np.ndarray, low: np.ndarray, high: np.ndarray) -> float:
    """Mean per-gene standard deviation, as a fraction of each gene's range."""
    return float(np.mean(pop.std(axis=0) / (high - low)))
