"""A real backend that stops a training run part-way: for the tests of resume."""


class Interrupting:
    """A real backend that raises KeyboardInterrupt on its n-th evaluation."""

    def __init__(self, inner, n):
        self.inner, self.n, self.calls = inner, n, 0

    def evaluate(self, exp, genomes):
        self.calls += 1
        if self.calls == self.n:
            raise KeyboardInterrupt
        return self.inner.evaluate(exp, genomes)
