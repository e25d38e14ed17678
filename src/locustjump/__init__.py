"""locustjump: a simulated locust that learns to jump, land and jump again.

Layers, each importing only those above it in this list:
  gl, creature, rcga, metrics, fitness, config   (ground)
  controllers, runs
  experiments
  backends (batch, reference, ray)
  train, evaluate, bench, report
  cli
"""

__version__ = "0.1.0"

from locustjump import gl as _gl

_gl.choose()  # before anything imports mujoco
