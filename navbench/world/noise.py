"""Counter-based random numbers, vectorised over robots.

Every draw is a pure function of (stream key, step, index): a key is a 64-bit
digest of (world hash, world seed, episode seed, stream name) - never of the
algorithm or the batch - and a SplitMix64 finaliser of ``key + counter``
turns it into uniform bits. One call serves a whole batch (keys of shape
(B,)), so no per-robot ``Generator`` call is made at any step.
"""

from __future__ import annotations

import hashlib

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_TWO_53 = 2.0**-53


def stream_key(*parts):
    """A 64-bit key from any printable parts, e.g. (world_hash, world_seed, seed, "ir")."""
    digest = hashlib.blake2b("\x1f".join(map(str, parts)).encode(), digest_size=8).digest()
    return np.uint64(int.from_bytes(digest, "little"))


def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def uniform(keys, step, n):
    """(B, n) uniforms in (0, 1) for streams ``keys`` (B,) uint64 at ``step``."""
    keys = np.asarray(keys, dtype=np.uint64).reshape(-1, 1)
    counter = np.uint64(step) * np.uint64(n) + np.arange(n, dtype=np.uint64)
    with np.errstate(over="ignore"):
        bits = _mix(keys + (counter + np.uint64(1)) * _GOLDEN)
    return ((bits >> np.uint64(11)).astype(np.float64) + 0.5) * _TWO_53


def normal(keys, step, n):
    """(B, n) standard normals (Box-Muller on two counter-based uniform blocks)."""
    u = uniform(keys, step, 2 * n)
    return np.sqrt(-2.0 * np.log(u[:, :n])) * np.cos(2.0 * np.pi * u[:, n:])


class Streams:
    """Named noise streams of a batch: ``streams.normal("ir", step, 8) -> (B, 8)``.

    ``identities`` is one tuple per robot, (world hash, world seed, episode seed).
    """

    def __init__(self, identities):
        self.identities = list(identities)
        self._keys = {}

    def subset(self, members):
        """The streams of the robots ``members`` (indices into this batch)."""
        return Streams(self.identities[int(i)] for i in members)

    def keys(self, name):
        if name not in self._keys:
            self._keys[name] = np.array(
                [stream_key(*ident, name) for ident in self.identities], dtype=np.uint64
            )
        return self._keys[name]

    def normal(self, name, step, n):
        return normal(self.keys(name), step, n)

    def uniform(self, name, step, n):
        return uniform(self.keys(name), step, n)
