"""pycma's archive of samples, with a hash that is the same in every process.

pycma finds each sample's genotype again, when it is told its fitness, in an
archive keyed by hash(x.tobytes()), and Python salts that hash per process
(PYTHONHASHSEED). After a resume in a new process every look-up would miss and
the genotypes would be recomputed from the samples: a run that differs in the
last bits from an uninterrupted one. The same archive with an unsalted hash
keeps a resumed run bit-identical. Its own module, so that the pickled pycma
object names it and only code that uses pycma imports pycma.
"""

from __future__ import annotations

import hashlib

import numpy as np
from cma import evolution_strategy as _es


class StableArchive(_es._CMASolutionDict_functional):
    def key(self, x):
        if isinstance(x, np.ndarray):
            return int.from_bytes(hashlib.blake2b(x.tobytes(), digest_size=8).digest(), "little", signed=True)
        return super().key(x)
