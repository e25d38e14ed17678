"""Several runs' evaluations gathered into one batch: a study's seeds in lockstep.

Each run trains in its own thread, exactly as it would alone, with a member of the
pool as its backend. A member's evaluate() waits until every run still training has
asked for one (or has finished); then all their jobs run as one rollout
(Backend.evaluate_many), which fills a GPU that one run's population cannot. On a
backend whose simulations do not depend on the batch around them (every backend
here, the warp backend on one device included: tests/test_warp.py), each run gets
exactly what it would get alone. Runs at different stages (a resumed seed ahead of
the others) run one rollout per stage. An error in a rollout is raised in every run
whose jobs were in it.
"""

from __future__ import annotations

import threading


class Pool:
    def __init__(self, backend):
        self.backend = backend
        self._active = 0  # members that have not left
        self._pending: dict[int, tuple] = {}  # member id: (experiment, genomes)
        self._results: dict[int, object] = {}  # member id: (fitness, trajectory), or the exception
        self._cv = threading.Condition()
        self._next_id = 0

    def member(self) -> Member:
        """A new member; every member must join before any evaluates (or it would run alone)."""
        with self._cv:
            self._next_id += 1
            self._active += 1
            return Member(self, self._next_id)

    def _evaluate(self, who: int, experiment, genomes):
        with self._cv:
            self._pending[who] = (experiment, genomes)
            self._run_if_all_asked()
            while who not in self._results:
                self._cv.wait()
            out = self._results.pop(who)
        if isinstance(out, BaseException):
            raise out
        return out

    def _leave(self) -> None:
        with self._cv:
            self._active -= 1
            self._run_if_all_asked()

    def _run_if_all_asked(self) -> None:
        """Run the pending jobs once every active member has one (the lock held)."""
        if not self._pending or len(self._pending) < self._active:
            return
        jobs, self._pending = self._pending, {}
        groups: dict[tuple, list[int]] = {}  # one rollout per stage and trial length
        for who in sorted(jobs):  # in the members' order, not their arrival's
            experiment = jobs[who][0]
            groups.setdefault((experiment.stage, experiment.steps), []).append(who)
        try:
            for members in groups.values():
                try:
                    outs = self.backend.evaluate_many([jobs[who] for who in members])
                except BaseException as err:  # every member waiting on it raises it (Ctrl-C included)
                    outs = [err] * len(members)
                self._results.update(zip(members, outs, strict=True))
        finally:  # whatever happened, nobody is left waiting
            for who in jobs:
                self._results.setdefault(who, RuntimeError("the pooled rollout did not run"))
            self._cv.notify_all()

    def close(self) -> None:
        self.backend.close()


class Member:
    """One run's backend: evaluate() as a Backend's, run with the other members' jobs."""

    def __init__(self, pool: Pool, who: int):
        self.pool = pool
        self.who = who
        self.creature = pool.backend.creature
        self._left = False

    def evaluate(self, experiment, genomes):
        return self.pool._evaluate(self.who, experiment, genomes)

    def close(self) -> None:
        """The run has finished (or failed): the others no longer wait for it."""
        if not self._left:
            self._left = True
            self.pool._leave()
