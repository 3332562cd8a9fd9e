"""numba kernel of the space-time search: the earliest departure outside the bad ones."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def earliest_free(bad, lo, hi):
    """The earliest time in ``[lo, hi]`` outside the sorted merged intervals ``bad``, or
    ``inf`` when there is none."""
    t = lo
    for k in range(bad.shape[0]):
        if bad[k, 1] < t:
            continue
        if bad[k, 0] > t:
            break
        t = bad[k, 1] + 1e-9  # the intervals are closed: just past the end
    return t if t <= hi else math.inf
