"""Random seeds of a run: the StatePoint's, its replicas', and the primes LIGGGHTS wants.

LAMMPS's and LIGGGHTS's Marsaglia generator (``RanMars``) takes seeds 0 < seed ≤ 900000000;
LIGGGHTS also wants them prime and above 10000.  Replica 0 of a StatePoint runs with its ``seed``,
replica r ≥ 1 with one derived from (seed, r), small enough for both engines.
"""

from __future__ import annotations

import hashlib
import math

#: Largest seed of LAMMPS's (and LIGGGHTS's) Marsaglia generator (``RanMars``: 0 < seed ≤ 900000000).
MARSAGLIA_MAX_SEED = 900_000_000
#: Largest StatePoint seed: the LAMMPS input seeds its velocities with seed and seed + 1.
MAX_SEED = MARSAGLIA_MAX_SEED - 1


def replica_seed(seed, replica):
    """Seed of replica ``replica`` of a StatePoint seeded ``seed``: ``seed`` itself for replica 0, else
    1 + SHA-256("seed:replica") mod LIGGGHTS_MAX_SEED (so LIGGGHTS can take it too)."""
    if replica == 0:
        return seed
    digest = hashlib.sha256(f"{seed}:{replica}".encode()).digest()
    return 1 + int.from_bytes(digest[:8], "big") % LIGGGHTS_MAX_SEED


def is_prime(n):
    """Whether the integer n is prime (trial division; n < 2**31 here)."""
    if n < 2:
        return False
    if n % 2 == 0:
        return n == 2
    return all(n % k for k in range(3, math.isqrt(n) + 1, 2))


#: Spacing of the LIGGGHTS seeds of consecutive StatePoint seeds: prime gaps below 2**31
#: are at most 292, so the first primes after b and after b + 300 (b = 10007 + 600·seed)
#: never meet those of another seed.
_SEED_SPACING = 600
#: Largest StatePoint seed a LIGGGHTS run can take: both its seeds (the primes after b and b + 300, with
#: b = 10007 + 600·seed; prime gaps are below 300 there) must be valid Marsaglia seeds.
LIGGGHTS_MAX_SEED = (MARSAGLIA_MAX_SEED - 10007 - _SEED_SPACING) // _SEED_SPACING


def _next_prime(n):
    while not is_prime(n):
        n += 1
    return n


def liggghts_seeds(seed):
    """Two prime seeds above 10000 (LIGGGHTS refuses others) for a StatePoint seed.

    The first primes ≥ b and ≥ b + 300, with b = 10007 + 600·seed: different seeds give
    different primes, and the two streams of one seed are not those of another.
    """
    base = 10007 + _SEED_SPACING * seed
    return _next_prime(base), _next_prime(base + _SEED_SPACING // 2)
