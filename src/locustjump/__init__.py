"""locustjump: a simulated locust that learns to jump, land and jump again.

Layers, each importing only those above it in this list:
  creature, rcga, metrics, fitness, config   (ground: no knowledge of each other)
  controllers, runs
  experiments
  backends
  train, evaluate
  cli
"""

__version__ = "0.1.0"

from locustjump import gl as _gl

_gl.choose()  # before anything imports mujoco
