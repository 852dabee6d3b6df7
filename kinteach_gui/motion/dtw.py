"""Dynamic time warping with a band, vectorised along each row (numpy only).

The accumulated cost follows dtaidistance's definition, so it serves as an oracle: squared
Euclidean distances summed along the warping path, the cost being its square root; a band
``window`` allows ``-(max(0, n - m) + window - 1) <= j - i <= max(0, m - n) + window - 1``.

A row's cells depend on the row above (diagonal and upper predecessors: one vectorised minimum)
and on their left neighbour, a recursion that unrolls into a running minimum over prefix sums
(`numpy.minimum.accumulate`), so each row is a few vectorised steps and there is no loop over
cells. The table is stored banded — row i holds the band's columns — with one column of ∞ on
each side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from kinteach_gui.core.errors import InputError

#: Band fraction of the longer sequence (SPEC §3: max(10 %, |n − m|)).
BAND_FRACTION = 0.1
#: Largest table (cells) an alignment may allocate: 2·10⁷ cells are 160 MB of float64 (a 60 s demonstration
#: at 100 Hz with the default band needs 7.2·10⁶).
MAX_CELLS = 20_000_000
#: Rows whose local distances are computed at once.
BLOCK_ROWS = 256


@dataclass(frozen=True, eq=False)
class Warping:
    """A warping path between a query (n samples) and a reference (m samples).

    Attributes
    ----------
    cost : float
        Square root of the summed squared distances along the path [units of the values].
    path : (L, 2) int array
        Index pairs (query i, reference j), both non-decreasing, from (first, first) to (n-1, m-1)
        (subsequence alignment: from the query's first to its last sample, anywhere in the reference).
    """

    cost: float
    path: np.ndarray

    @property
    def rms(self) -> float:
        """RMS distance between matched samples along the path [units of the values]."""
        return self.cost / np.sqrt(len(self.path))

    def reference_index(self, n: int) -> np.ndarray:
        """For each query sample, the mean reference index it is matched to: (n,) float."""
        sums = np.bincount(self.path[:, 0], weights=self.path[:, 1], minlength=n)
        counts = np.bincount(self.path[:, 0], minlength=n)
        return sums / np.maximum(counts, 1)

    def query_mean_on_reference(self, values: np.ndarray, m: int) -> np.ndarray:
        """The query's values averaged onto each reference sample: (m, d) (NaN where unmatched).

        Parameters
        ----------
        values : (n, d) array
            The query's values (not necessarily the ones aligned), sample by sample.
        """
        v = np.asarray(values, dtype=float)
        counts = np.bincount(self.path[:, 1], minlength=m).astype(float)
        out = np.full((m, v.shape[1]), np.nan)
        hit = counts > 0
        for k in range(v.shape[1]):
            out[hit, k] = np.bincount(self.path[:, 1], weights=v[self.path[:, 0], k], minlength=m)[hit] / counts[hit]
        return out


def default_window(n: int, m: int, fraction: float = BAND_FRACTION) -> int:
    """The band half-width in samples: max(fraction of the longer, the length difference), at least 1."""
    return max(1, int(np.ceil(fraction * max(n, m))), abs(n - m))


def dtw(query: np.ndarray, reference: np.ndarray, window: int | None = None, subsequence: bool = False) -> Warping:
    """Align ``query`` to ``reference``.

    Parameters
    ----------
    query : (n, d) or (n,) array
    reference : (m, d) or (m,) array
        Same units as the query (e.g. TCP positions [m]).
    window : int, optional
        Band as in dtaidistance (1 = the diagonal only); None: `default_window`. Ignored for a
        subsequence alignment, which searches the whole reference.
    subsequence : bool
        Match the whole query to the best-matching part of the reference (open begin and end in
        the reference): a partial demonstration against the full motion.
    """
    a, b = _as_2d(query, "query"), _as_2d(reference, "reference")
    if a.shape[1] != b.shape[1]:
        raise InputError(f"DTW: the query has {a.shape[1]} dimensions and the reference {b.shape[1]}; they must match")
    n, m = len(a), len(b)
    if subsequence:
        low, high = -(n - 1), m - 1
    else:
        w = default_window(n, m) if window is None else int(window)
        if w < 1:
            raise InputError(f"DTW: the band must be at least 1 sample, got {window!r}")
        low, high = -(max(0, n - m) + w - 1), max(0, m - n) + w - 1
        low, high = max(low, -(n - 1)), min(high, m - 1)
    width = high - low + 3  # the band plus an ∞ column on each side
    cells = (n + 1) * width
    if cells > MAX_CELLS:
        raise InputError(f"DTW: aligning {n} with {m} samples needs {cells:,} cells, more than the {MAX_CELLS:,} allowed; "
                         "trim the recordings' motionless ends or shorten them")
    # Row r (0..n) is query sample i = r - 1 (row 0 the virtual start); column c holds reference sample
    # j = i + c - 1 + low, so a cell's diagonal and upper predecessors are columns c and c + 1 of the row above.
    table = np.full((n + 1, width), np.inf)
    if subsequence:
        table[0, 1 - low:] = 0.0  # a path may start against any reference sample
    else:
        table[0, 1 - low] = 0.0  # the virtual cell before (0, 0)
    # The reference padded with zeros so that row i's band, reference samples i - 1 + low ... i + width - 2 + low, is
    # the window starting at i of each padded coordinate: a strided view, no gather.
    pad = 1 - low
    padded = np.zeros((pad + m + width, a.shape[1]))
    padded[pad:pad + m] = b
    windows = [sliding_window_view(padded[:, k], width) for k in range(a.shape[1])]
    # Each row's columns with a reference sample (0 <= j <= m - 1), [c0, c1).
    c0s = np.maximum(1, 1 - low - np.arange(n)).tolist()
    c1s = (np.minimum(width - 2, m - np.arange(n) - low) + 1).tolist()
    buffer = np.empty(width)
    for first in range(0, n, BLOCK_ROWS):
        # Squared distances of a block of rows' band cells at once (0 outside the reference: the prefix sums stay
        # finite); in blocks, so only the table itself grows with the recordings.
        last = min(n, first + BLOCK_ROWS)
        local = np.zeros((last - first, width))
        for k, window in enumerate(windows):
            difference = window[first:last] - a[first:last, k, None]
            difference *= difference
            local += difference
        columns = np.arange(first, last)[:, None] + np.arange(width)[None, :] - 1 + low  # reference index j
        local[(columns < 0) | (columns >= m)] = 0.0
        prefix = np.cumsum(local, axis=1)
        step_less_prefix = local - prefix
        for r, i in enumerate(range(first, last)):
            c0, c1 = c0s[i], c1s[i]
            # D[j] = step[j] + min(diagonal, upper, D[j - 1]) unrolled along the row: D[j] = min over k <= j of
            # (above[k] + step[k..j]), a running minimum over prefix sums P: D = P + min.accumulate(above + step - P).
            above = buffer[:c1 - c0]
            np.minimum(table[i, c0:c1], table[i, c0 + 1:c1 + 1], out=above)
            above += step_less_prefix[r, c0:c1]
            np.minimum.accumulate(above, out=above)
            np.add(above, prefix[r, c0:c1], out=table[i + 1, c0:c1])
    table = table.ravel()
    last_row = table[n * width:(n + 1) * width]
    if subsequence:
        j_cols = np.arange(width) - 1 + (n - 1) + low
        valid = (j_cols >= 0) & (j_cols < m)
        end_j = int(j_cols[valid][np.argmin(last_row[valid])])
    else:
        end_j = m - 1
    total = float(table[n * width + end_j - (n - 1) - low + 1])
    if not np.isfinite(total):
        raise InputError("DTW: no warping path inside the band; widen the band")
    return Warping(float(np.sqrt(total)), _backtrack(table, width, low, n, end_j, subsequence))


def _backtrack(table: np.ndarray, width: int, low: int, n: int, end_j: int, subsequence: bool) -> np.ndarray:
    path = []
    i, j = n - 1, end_j
    t = table.item
    while True:
        path.append((i, j))
        if i == 0 and (j == 0 or subsequence):
            break
        k = (i + 1) * width + (j - i - low + 1)
        diag, up, left = t(k - width), t(k - width + 1), t(k - 1)
        if i == 0:  # on the first row only the left move stays inside the table
            j -= 1
        elif j == 0:
            i -= 1
        elif diag <= up and diag <= left:
            i, j = i - 1, j - 1
        elif up <= left:
            i -= 1
        else:
            j -= 1
    return np.array(path[::-1], dtype=int)


def _as_2d(values: np.ndarray, what: str) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    if v.ndim != 2 or len(v) < 2:
        raise InputError(f"DTW: the {what} must be (n, d) with at least 2 samples, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"DTW: the {what} holds a value that is not a finite number")
    return v
