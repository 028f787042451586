"""Named random streams: every draw in the stack comes from a generator seeded by (seed, name).

Streams with different names are independent; the same (seed, name) always gives the same
sequence, whichever process or order the nodes start in.
"""

import zlib

import numpy as np


def stream(seed: int, name: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(name.encode())]))
