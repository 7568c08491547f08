"""Random seeds of a run: the StatePoint's and its replicas'.

LAMMPS's and LIGGGHTS's Marsaglia generator (``RanMars``) takes seeds 0 < seed ≤ 900000000.
Replica 0 of a StatePoint runs with its ``seed``, replica r ≥ 1 with one derived from (seed, r),
small enough for every engine (the LIGGGHTS engine turns a seed into two primes, which needs
seeds ≤ :data:`REPLICA_SEED_MAX`; see :mod:`lmpgran.engines`).
"""

from __future__ import annotations

import hashlib

#: Largest seed of LAMMPS's (and LIGGGHTS's) Marsaglia generator (``RanMars``: 0 < seed ≤ 900000000).
MARSAGLIA_MAX_SEED = 900_000_000
#: Largest StatePoint seed: the LAMMPS input seeds its velocities with seed and seed + 1.
MAX_SEED = MARSAGLIA_MAX_SEED - 1
#: Replica seeds are ≤ this: the largest seed every engine takes (1 499 982, the LIGGGHTS engine's limit).
REPLICA_SEED_MAX = (MARSAGLIA_MAX_SEED - 10007 - 600) // 600


def replica_seed(seed, replica):
    """Seed of replica ``replica`` of a StatePoint seeded ``seed``.

    ``seed`` itself for replica 0, else 1 + SHA-256("seed:replica") mod REPLICA_SEED_MAX (so every engine takes it).
    """
    if replica == 0:
        return seed
    digest = hashlib.sha256(f"{seed}:{replica}".encode()).digest()
    return 1 + int.from_bytes(digest[:8], "big") % REPLICA_SEED_MAX
