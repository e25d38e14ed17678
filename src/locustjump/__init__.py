"""locustjump: a simulated locust that learns to jump, land and jump again.

Data flows one way: genome -> controller -> batched rollout -> trajectory ->
fitness -> optimiser. The modules are layered the same way. Layers, lowest
first; a module imports only from its own layer and the layers before it, and
the imports (lazy ones too) have no cycle. tests/test_layers.py reads this list.

  1. gl, config, kernels, tasks, metrics, optim, worlds: ground; no physics model; targets
  2. creature, fitness: the MJCF and its accessors; fitness from trajectories
  3. controllers, runs: genomes and ANNs; run folders and checkpoints
  4. experiments, rollout: the stage registry; the closed control loop
  5. backends: physics adapters that run the loop over a population
  6. train, evaluate, fidelity, robustness, study, bench, report, envs: what the commands do; Gymnasium
  7. cli: the command line, thin
"""

__version__ = "0.1.0"

from locustjump import gl as _gl

_gl.choose()  # before anything imports mujoco
