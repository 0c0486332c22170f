"""Place cells (paper section 3, Eq. 1), vectorised over cells.

    P_k = (1 / l_k) * sum_i  w_ik * f_s(L_i) * g_d(theta^L_ik - theta_i)

with ``w_ik`` in {0, 1} (landmark i was used to learn cell k), ``l_k = sum_i w_ik``,
``f_s(x) = [x - s]^+ / (1 - s)`` and ``g_d(x) = [1 - |x| / (d pi)]^+``. A new
cell is recruited when every cell is below the recognition threshold RT; it
learns the landmarks seen now and their azimuths. Among cells at or above RT
one wins: the one of highest Eq. 1 activity as written (below, E_k; with abstract
landmarks the most active, ``PlaceParams.abstract_eq1_competition``).

"The distance is computed only on the recruited neurons" (section 3). We take
it literally: the sum runs over the cell's landmarks that are recognised now
(``L_i > 0``) *at* their learned azimuth (within ``window_deg``; a landmark
neuron seen far from where the cell learned it is another occurrence of a
look-alike, not this landmark displaced: so with the vision stage; abstract
landmarks, whose identities are exact, have no look-alikes and use 180 degrees,
``PlaceParams.abstract_window_deg``), and is divided by how many those are, but
never by fewer than ``quorum * l_k``:

    S_k = {i : w_ik = 1, L_i > 0, |theta^L_ik - theta_i| <= window}
    P_k = sum_{i in S_k} f_s(L_i) g_d(theta^L_ik - theta_i) / max(|S_k|, quorum * l_k)

so a place stays recognised when some of its landmarks are missed (occlusion,
lighting, a detector that ranks other points first this frame: the paper's
reason for taking "a greater number" of landmarks, section 2), down to
``quorum`` of them; below that P falls in proportion. With ``quorum = 1`` and
``window_deg = 180`` (and no compass tolerance, below) this is Eq. 1 exactly (tests check both).

That normalisation is for the threshold only: *which* cell at or above RT wins is decided by Eq. 1 as
the paper writes it, every learned landmark counting, a missed one as 0:

    E_k = sum_{i in S_k} f_s(L_i) g_d(theta^L_ik - theta_i) / l_k        (the winner: argmax E over P_k >= RT)

Two neighbouring cells both at RT differ in their mean azimuth error by less than a frame's noise, while
the share of their landmarks found here tells them apart: a cell learned nearer finds more of its own
(PlaceParams.quorum: 0.81 at its spot, 0.49 10 cm away). ``scores`` gives P and E; ``winner`` is this rule;
``activity`` both in one number (its docstring).

The azimuths come from a compass (section 2), whose error turns every landmark of a view alike: each
cell takes the median signed difference of its found landmarks, at most ``compass_tolerance_deg``, as
that error and measures the rest (``PlaceParams.compass_tolerance_deg``; 0 for abstract landmarks):

    c_k = clip(median_{i in S_k} (theta^L_ik - theta_i), +-tolerance),  g_d(theta^L_ik - theta_i - c_k)

with S_k taken within the window of the corrected azimuths. (A cell that cannot reach RT whatever
c_k is, by the count of its landmarks near the window, keeps c_k = 0: the medians are only sorted for
the cells near the current place.)

A compass can err by more than the tolerance (a steel cabinet, a building's wiring: indoors 10-30 degrees
are common, and the photographs of a check may each carry their own reading). Such an error is the view's,
not a cell's: the differences theta^L_ik - theta_i of the pairs of the cells near the place (those that
could reach RT under some rotation) pile up at it. So the view's rotation r is estimated once, from all of
them (``PlaceParams.compass_search_deg``: how far it is looked for), and where it is beyond the tolerance
the view turned by r is scored too; where a cell reaches RT so, and the map recognises it better than as read
(the highest ``activity``), that reading is the view's. Within the tolerance nothing changes.

Rules in time, where the paper speaks of one view: a cycle with no cell at
RT is no place yet (winner -1, the agent stays in the place it was in), and a
new cell is recruited only after ``recruit_after`` such cycles in a row (a
frame is one noisy sample; a new place stays new as the robot moves on); the
cell the agent is in stays the winner while it is at RT and its E within
``keep_margin`` of the winner's (two neighbouring cells trade places by
the frame's noise, and each trade would be a transition); and another cell is
entered only once it has won ``enter_after`` cycles in a row. With
``recruit_after = 1``, ``keep_margin = 0`` and ``enter_after = 1`` the rule is
the paper's, frame by frame. (PlaceParams: the reasons and the measurements.)

Cost: P_k depends only on the cell's landmarks found within the window of
where it learned them. An index of the learned (landmark, azimuth) pairs,
sorted by landmark and azimuth bin (one bin >= the window wide), gives exactly
those pairs for the landmarks seen now: each active landmark reads its own bin
and the two beside it, so one evaluation costs the pairs near the current
azimuths, not cells x active landmarks. Cells recruited since the index was
built (a few; it is rebuilt when they reach an eighth of the indexed ones) are
evaluated on the dense matrices.

The ``batch`` axis holds independent agents (each its own cells).
"""

from __future__ import annotations

import math

import numpy as np

from .params import PlaceParams


def f_s(x: np.ndarray, s: float) -> np.ndarray:
    return np.maximum(np.asarray(x, dtype=float) - s, 0.0) / (1.0 - s)


def g_d(x: np.ndarray, d: float) -> np.ndarray:
    return np.maximum(1.0 - np.abs(x) / (d * math.pi), 0.0)


def angle_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.mod(a - b + math.pi, 2 * math.pi) - math.pi


def _wrap32(x: np.ndarray) -> np.ndarray:
    """float32 angle differences within one turn of [-pi, pi) wrapped into it, staying float32 (``angle_diff``
    goes through float64 and a modulo: a landmark seen where it was learned must read exactly 0)."""
    return np.where(x >= np.float32(math.pi), x - np.float32(2 * math.pi),
                    np.where(x < np.float32(-math.pi), x + np.float32(2 * math.pi), x))


def _median_shift(cell: np.ndarray, x: np.ndarray, k: int, tol: np.float32) -> np.ndarray:
    """Per cell, the median of the signed azimuth differences ``x`` of its pairs, clipped to +-``tol``
    (float32, (k,); 0 for a cell with no pair). The median: g_d is linear in the error, so of all common
    rotations of the view it is the one that maximises the cell's sum (a look-alike far off does not pull it)."""
    order = np.lexsort((x, cell))
    xs = x[order]
    n = np.bincount(cell, minlength=k)
    start = np.cumsum(n) - n
    has = n > 0
    lo, hi = (start + (n - 1) // 2)[has], (start + n // 2)[has]
    out = np.zeros(k, np.float32)
    out[has] = np.clip(0.5 * (xs[lo] + xs[hi]), -tol, tol)
    return out


def compete(p: np.ndarray, e: np.ndarray, rt: float) -> int:
    """Among the cells with P >= RT, the one of highest E (Eq. 1 over l_k; the first on a tie); -1 if none.
    (With ``PlaceParams.eq1_competition`` off, ``scores`` gives E = P: the most active cell.)"""
    at = p >= rt
    if not at.any():
        return -1
    return int(np.argmax(np.where(at, e, -np.inf)))


def best_guess(p: np.ndarray, e: np.ndarray, rt: float) -> int:
    """The winner (``compete``), or where no cell is at RT the most active one (an answer for every view, as a
    matcher gives: the experiments' and benches' question "which cell does it take this for?"); -1 with no cell."""
    if len(p) == 0:
        return -1
    w = compete(p, e, rt)
    return w if w >= 0 else int(np.argmax(p))


class _PairIndex:
    """The learned (landmark, azimuth) pairs of cells ``0 .. cells - 1`` of one agent, sorted by
    ``landmark * bins + azimuth bin``; ``indptr`` delimits each (landmark, bin)."""

    def __init__(self, w: np.ndarray, t: np.ndarray, cells: int, window: float) -> None:
        self.cells, self.n_landmarks = cells, w.shape[0]
        # bins at least the window wide (and a little more, against rounding at a bin's edge): a pair within
        # the window of an azimuth is in that azimuth's bin or one of its two neighbours
        self.bins = max(1, int(2 * math.pi / (window * 1.001)))
        self.width = 2 * math.pi / self.bins
        j, c = np.nonzero(w[:, :cells])  # landmark-major storage: already sorted by landmark, then cell
        th = t[j, c]
        key = j * self.bins + np.minimum((th / self.width).astype(np.int64), self.bins - 1)
        order = np.argsort(key, kind="stable")
        self.cell, self.theta = c[order].astype(np.int64), th[order]
        self.indptr = np.zeros(self.n_landmarks * self.bins + 1, np.int64)
        np.cumsum(np.bincount(key, minlength=self.n_landmarks * self.bins), out=self.indptr[1:])

    def pairs(self, act: np.ndarray, th: np.ndarray, reach: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For landmarks ``act`` seen at ``th``: (row in ``act``, cell, learned azimuth) of every indexed
        pair in the bins that can hold one within the window (``reach`` bins either side of the seen
        azimuth's: within ``reach`` bin widths)."""
        act = np.asarray(act)
        keep = act < self.n_landmarks  # landmarks learned after the index was built are in no indexed cell
        rows = np.nonzero(keep)[0]
        b0 = np.minimum((th[act[rows]] / self.width).astype(np.int64), self.bins - 1)
        apart = self.bins >= 2 * reach + 1
        near = np.arange(-reach, reach + 1) if apart else np.arange(self.bins)
        base = 1 if apart else 0  # (fewer bins than that: every bin of the landmark, once)
        keys = (act[rows, None] * self.bins + np.mod(b0[:, None] * base + near[None, :], self.bins)).reshape(-1)
        start, stop = self.indptr[keys], self.indptr[keys + 1]
        lens = stop - start
        total = int(lens.sum())
        # the concatenation of the ranges start[i] .. stop[i]
        idx = np.arange(total) + np.repeat(start - np.cumsum(lens) + lens, lens)
        row = np.repeat(np.repeat(rows, len(near)), lens)
        return row, self.cell[idx], self.theta[idx]


class PlaceCells:
    length: np.ndarray  # (batch, capacity) l_k
    _w: np.ndarray  # (batch, n_landmarks, capacity) bool
    _t: np.ndarray  # (batch, n_landmarks, capacity) float32
    _seen: np.ndarray  # (batch, n_landmarks, capacity) int32 pruning tallies, or (batch, 0, 0) with pruning off
    _wins: np.ndarray  # (batch, capacity) int32: wins near the spot, for the tallies

    # Stored landmark-major, (batch, n_landmarks, capacity): a view activates a few dozen landmarks, and
    # their rows are then contiguous runs over the cells. ``omega``/``theta`` are the (batch, cell, landmark)
    # views of the same memory.
    @property
    def omega(self) -> np.ndarray:
        """w_ik, (batch, capacity, n_landmarks) bool."""
        return self._w.transpose(0, 2, 1)

    @property
    def theta(self) -> np.ndarray:
        """theta^L_ik, the learned azimuths, (batch, capacity, n_landmarks) float32 radians."""
        return self._t.transpose(0, 2, 1)

    def __init__(self, n_landmarks: int, params: PlaceParams | None = None, batch: int = 1,
                 capacity: int = 64) -> None:
        self.p = params or PlaceParams()
        if not 0.0 < self.p.rt <= 1.0:
            raise ValueError(f"place.rt={self.p.rt} must be in (0, 1] (P is at most 1)")
        if not 0.0 <= self.p.s < 1.0:
            raise ValueError(f"place.s={self.p.s} must be in [0, 1)")
        if not 0.0 < self.p.d <= 4.0:
            raise ValueError(f"place.d={self.p.d} must be in (0, 4]")
        if not 0.0 < self.p.quorum <= 1.0:
            raise ValueError(f"place.quorum={self.p.quorum} must be in (0, 1]")
        if self.p.recruit_after < 1:
            raise ValueError(f"place.recruit_after={self.p.recruit_after} must be at least 1 cycle")
        if self.p.enter_after < 1:
            raise ValueError(f"place.enter_after={self.p.enter_after} must be at least 1 cycle")
        if not 0.0 < self.p.window_deg <= 180.0:
            raise ValueError(f"place.window_deg={self.p.window_deg} must be in (0, 180]")
        if not 0.0 <= self.p.compass_tolerance_deg <= 45.0:
            raise ValueError(f"place.compass_tolerance_deg={self.p.compass_tolerance_deg} must be in [0, 45]")
        if not 0.0 <= self.p.compass_search_deg <= 90.0:
            raise ValueError(f"place.compass_search_deg={self.p.compass_search_deg} must be in [0, 90]")
        if not 0.0 <= self.p.compass_search_share <= 1.0:
            raise ValueError(f"place.compass_search_share={self.p.compass_search_share} must be in [0, 1] (E is at "
                             "most 1)")
        mode = self.p.compass_search_mode_deg
        if not (mode >= 1 and int(mode) == mode):
            raise ValueError(f"place.compass_search_mode_deg={mode} must be a whole number of degrees, at least 1 "
                             "(the mode sums the counts of that many one-degree bins)")
        if not self.p.compass_search_median_deg > 0.0:
            raise ValueError(f"place.compass_search_median_deg={self.p.compass_search_median_deg} must be above 0")
        if not 0.0 <= self.p.prune_below < 1.0:
            raise ValueError(f"place.prune_below={self.p.prune_below} must be in [0, 1)")
        if self.p.prune_every < 1:
            raise ValueError(f"place.prune_every={self.p.prune_every} must be at least 1 win")
        if not 0.0 <= self.p.prune_near_e <= 1.0:
            raise ValueError(f"place.prune_near_e={self.p.prune_near_e} must be in [0, 1] (E is at most 1)")
        self.batch = batch
        self.n_landmarks = n_landmarks
        self.count = np.zeros(batch, dtype=np.int64)
        self.unrecognised = np.zeros(batch, dtype=np.int64)  # consecutive cycles with no cell at RT
        self.current = np.full(batch, -1, dtype=np.int64)  # the last winner (the place the agent is in)
        # a cell that beat the current place, and in how many cycles in a row (PlaceParams.enter_after)
        self.challenger = np.full(batch, -1, dtype=np.int64)
        self.challenges = np.zeros(batch, dtype=np.int64)
        # each agent's P of every cell at its last recognise() (for live views; the rule never reads it back)
        self.last_activity: list[np.ndarray] = [np.zeros(0)] * batch
        self._index: list[_PairIndex | None] = [None] * batch  # per agent, rebuilt as cells are added
        # (cell, landmark) of each pair the last _scores found, per agent (for the pruning tallies)
        self._found: list[tuple[np.ndarray, np.ndarray]] = [(np.zeros(0, np.int64), np.zeros(0, np.int64))] * batch
        # the rotation each agent's last view was turned by (radians; 0: as the compass gave it; _view_rotation)
        self.last_rotation = np.zeros(batch)
        self._alloc(capacity, n_landmarks)

    def _alloc(self, cap: int, nl: int) -> None:
        old = getattr(self, "_w", None)
        w = np.zeros((self.batch, nl, cap), bool)
        t = np.zeros((self.batch, nl, cap), np.float32)  # radians; float32 halves the memory of vision maps
        length = np.full((self.batch, cap), np.inf, np.float32)  # unused rows: bounds of 0, never candidates
        # pruning tallies (PlaceParams.prune_below; only when it is on): landmarks found / wins near the spot
        seen = np.zeros((self.batch, nl, cap) if self.p.prune_below > 0 else (self.batch, 0, 0), np.int32)
        wins = np.zeros((self.batch, cap), np.int32)
        if old is not None:
            n, c = old.shape[1], old.shape[2]
            w[:, :n, :c], t[:, :n, :c], length[:, :c] = self._w, self._t, self.length
            seen[:, : self._seen.shape[1], : self._seen.shape[2]] = self._seen
            wins[:, :c] = self._wins
        self._w, self._t, self.length, self._seen, self._wins = w, t, length, seen, wins
        self.capacity, self.n_landmarks = cap, nl

    def grow_landmarks(self, n: int) -> None:
        """More landmark neurons (vision mode learns them as it goes)."""
        if n > self.n_landmarks:
            self._alloc(self.capacity, max(n, 2 * self.n_landmarks))

    # -- Eq. 1 ------------------------------------------------------------------------------
    def _view(self, L: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.n_landmarks
        L = np.nan_to_num(np.asarray(L, dtype=float).reshape(-1))[:n]
        th = np.mod(np.nan_to_num(np.asarray(theta, dtype=float).reshape(-1))[:n], 2 * math.pi)
        if len(L) < n:
            L, th = np.pad(L, (0, n - len(L))), np.pad(th, (0, n - len(th)))
        return f_s(L, self.p.s), th

    def _scores(self, b: int, fl: np.ndarray, th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """P_k and E_k (Eq. 1 over l_k: the competition) of every cell of agent ``b`` for the view
        (f_s(L), theta): two (count,), each exactly; of the view turned by its rotation where that is
        beyond the compass tolerance and the map recognises it better so (the module's docstring)."""
        self.last_rotation[b] = 0.0
        k = int(self.count[b])
        act = np.nonzero(fl > 0)[0]
        if k == 0 or len(act) == 0:
            return np.zeros(k), np.zeros(k)
        prm = self.p
        search, tol = math.radians(prm.compass_search_deg), math.radians(prm.compass_tolerance_deg)
        searching = search > tol > 0
        # one gathering of the pairs serves both readings: wide enough, when searching, for the view turned by
        # up to the search and the pairs near its window then (the rule below reads only those, so the wider
        # gathering changes no score)
        row, cell, x = self._pairs(b, act, th, search + math.radians(prm.window_deg) + tol if searching else None)
        if not searching:
            return self._rule(b, fl, act, row, cell, x)
        near = np.float32(math.radians(prm.window_deg)) + np.float32(tol)  # (as the rule's own, to the last bit)
        keep = np.abs(x) <= near  # (the rule reads no pair beyond: kept in order, the same sums to the last bit)
        p1, e1 = self._rule(b, fl, act, row[keep], cell[keep], x[keep])
        r = self._view_rotation(b, fl, act, cell, x)
        if r is None:
            return p1, e1
        turned = _wrap32(x - np.float32(r))  # the view's azimuths + r: each difference learned - seen less r
        keep = np.abs(turned) <= near
        # turned, the view is taken only where a cell reaches RT so: none can where too few of its pairs are near
        # (the rule's own bound), and then the rule is not run again
        rt, k = prm.rt, int(self.count[b])
        bound = np.bincount(cell[keep], minlength=k) * float(fl[act].max())
        if not (bound >= rt * np.maximum(prm.quorum * self.length[b, :k], 1.0)).any():
            return p1, e1
        found = self._found[b]
        p2, e2 = self._rule(b, fl, act, row[keep], cell[keep], turned[keep])
        w = compete(p2, e2, rt)
        if w >= 0 and e2[w] >= prm.compass_search_share and (np.max(np.where(p2 >= rt, rt + (1.0 - rt) * e2, p2))
                                                 > np.max(np.where(p1 >= rt, rt + (1.0 - rt) * e1, p1))):
            self.last_rotation[b] = r
            return p2, e2
        self._found[b] = found  # (the pruning tallies count the pairs of the reading taken)
        return p1, e1

    def _pairs(self, b: int, act: np.ndarray, th: np.ndarray, span: float | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row in ``act``, cell, signed difference learned - seen azimuth, float32 in [-pi, pi)) of the
        learned pairs of agent ``b``'s cells for the landmarks ``act`` seen at ``th``: every pair within the
        window and the tolerance, or within ``span`` radians (and some beyond, as the index's bins fall), and
        every pair of a cell recruited since the index was built."""
        k = int(self.count[b])
        index = self._index[b]
        if index is None or k - index.cells > max(64, index.cells // 8):
            index = self._index[b] = _PairIndex(self._w[b], self._t[b], k,
                                                math.radians(self.p.window_deg + self.p.compass_tolerance_deg))
        row, cell, learned = index.pairs(act, th, 1 if span is None else max(1, math.ceil(span / index.width)))
        # the cells recruited since the index was built, from the dense matrices
        lo = index.cells
        if lo < k:
            w = self._w[b, act, lo:k]
            r, c = np.nonzero(w)
            row = np.concatenate([row, r])
            cell = np.concatenate([cell, c + lo])
            learned = np.concatenate([learned, self._t[b, act[r], c + lo]])
        # in float32 like the stored azimuths: a landmark seen exactly where it was learned is 0 off; the signed
        # difference wrapped to [-pi, pi) (azimuths are in [0, 2 pi))
        return row, cell, _wrap32(learned - th[act[row]].astype(np.float32))

    def _view_rotation(self, b: int, fl: np.ndarray, act: np.ndarray, cell: np.ndarray, x: np.ndarray
                       ) -> float | None:
        """The rotation (radians, added to the view's azimuths) of a compass error beyond the tolerance, or
        None: the mode of the signed differences ``x`` of the pairs of the cells near the place, within
        ``compass_search_deg`` (and the window) either way, where it is further off than the tolerance and
        within the search.

        The cells near the place are those with enough pairs within that range to reach RT under some
        rotation (as the tolerance's bound, places.py): a far cell's pairs are look-alikes at any angle, a
        flat background. The mode: the counts per degree summed over ``compass_search_mode_deg`` degrees, then
        the median of the differences within ``compass_search_median_deg`` of the peak (PlaceParams: why)."""
        p = self.p
        search, tol = math.radians(p.compass_search_deg), math.radians(p.compass_tolerance_deg)
        k = int(self.count[b])
        if len(act) < p.min_landmarks:
            return None
        reach = search + math.radians(p.window_deg)
        near = np.abs(x) <= reach
        bound = np.bincount(cell[near], minlength=k) * float(fl[act].max())
        near &= (bound >= p.rt * np.maximum(p.quorum * self.length[b, :k], 1.0))[cell]
        d = np.degrees(x[near].astype(float))
        if len(d) < p.min_landmarks:
            return None
        peak = _mode_centre(d, math.degrees(reach), int(p.compass_search_mode_deg))
        r = math.radians(float(np.median(d[np.abs(d - peak) <= p.compass_search_median_deg])))
        return r if tol < abs(r) <= search else None  # (the range takes in the window beyond the search)

    def _rule(self, b: int, fl: np.ndarray, act: np.ndarray, row: np.ndarray, cell: np.ndarray, x: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """P_k and E_k from the pairs (``_pairs``) and their differences ``x``; the pairs found, for the pruning
        tallies, in ``_found[b]``."""
        k = int(self.count[b])
        window = np.float32(math.radians(self.p.window_deg))
        tol = np.float32(math.radians(self.p.compass_tolerance_deg))
        if tol > 0:
            # the compass's own error, common to every landmark of the view (PlaceParams.compass_tolerance_deg):
            # each cell's median difference over the pairs near its azimuths, at most the tolerance, is taken
            # out before the window and g_d; then once more over the pairs found with that correction. Only
            # for the cells that can reach RT at all: P <= (pairs near the window) x max f_s / max(quorum l, 1),
            # whatever the correction, so a cell below RT by that bound keeps its azimuths as they are (the
            # median costs a sort of the pairs; this keeps it to the few cells near the current place)
            near = np.abs(x) <= window + tol
            bound = np.bincount(cell[near], minlength=k) * float(fl[act].max())
            hopeful = bound >= self.p.rt * np.maximum(self.p.quorum * self.length[b, :k], 1.0)
            sel = near & hopeful[cell]
            shift = _median_shift(cell[sel], x[sel], k, tol)
            found = np.abs(x - shift[cell]) <= window
            sel = found & hopeful[cell]
            shift = _median_shift(cell[sel], x[sel], k, tol)
            row, cell, x = row[found], cell[found], np.abs(x[found] - shift[cell[found]])
        else:
            found = np.abs(x) <= window
            row, cell, x = row[found], cell[found], np.abs(x[found])
        # each cell's pairs come in landmark order on both paths (a cell is indexed or pending, not both), so
        # its sum is the same to the last bit whichever path it took
        self._found[b] = (cell, act[row])
        g = np.maximum(1.0 - x.astype(float) / (self.p.d * math.pi), 0.0)
        num = np.bincount(cell, g * fl[act[row]], minlength=k)
        n_found = np.bincount(cell, minlength=k)
        # (never below 1: a cell learned from no landmark at all, by learn_cell, reads 0, not NaN)
        length = self.length[b, :k].astype(float)
        p = num / np.maximum(np.maximum(n_found, self.p.quorum * length), 1.0)
        return p, (num / np.maximum(length, 1.0) if self.p.eq1_competition else p)

    def activity(self, L: np.ndarray, theta: np.ndarray, b: int = 0) -> np.ndarray:
        """The layer's recognition, one number a cell (count,): the cells at RT read ``RT + (1 - RT) E_k``
        (at or above RT, in the order of the competition), the others their P_k (below RT). So ``activity
        >= RT`` is exactly ``P_k >= RT``, and its argmax is the winner (``compete``), or where no cell is at
        RT the most active one (``best_guess``): a caller that takes the most active cell, as a check on
        photographs does, gets the model's answer. (P alone ranks badly among the cells at RT: a cell learned
        far away that finds a few of its landmarks, the far ones, nearly where it learned them can have the
        highest P: with one cell per reference panorama, 60 references, queries 20-40 cm from one, the nearest
        reference was taken 46 / 65 / 85 % of the time by the highest P and 69 / 67.5 / 85 % by this in one /
        two / four rooms; ``python bench/compass.py --world W``.)
        ``scores`` gives P_k and E_k themselves. ``L``, ``theta``: (n_landmarks,) or shorter."""
        p, e = self.scores(L, theta, b)
        rt = self.p.rt
        return np.where(p >= rt, rt + (1.0 - rt) * e, p)

    def scores(self, L: np.ndarray, theta: np.ndarray, b: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(P_k, E_k) for every cell of agent ``b``: the threshold's activity and the competition's."""
        fl, th = self._view(L, theta)
        return self._scores(b, fl, th)

    def winner(self, L: np.ndarray, theta: np.ndarray, b: int = 0) -> int:
        """The cell this view alone makes the winner (no rule in time): the highest E_k among the cells
        with P_k >= RT (first on a tie); -1 when none is at RT."""
        return compete(*self.scores(L, theta, b), self.p.rt)

    def recognise(self, L: np.ndarray, theta: np.ndarray, learn: bool = True, clean: bool = False,
                  count: bool | np.ndarray = True):
        """One cycle for every agent. ``L``, ``theta``: (batch, n_landmarks); NaN/0 where unseen. ``count``
        (per agent, or one for all) False: a frame that cannot tell a new place (smeared by a turn): it
        recognises as any other, but where it recognises none it does not count towards ``recruit_after``.

        Returns ``winner`` (batch,) cell index (-1: no place: too few landmarks, or no cell at RT and
        not yet ``recruit_after`` such cycles in a row), ``activity`` (batch,) the winner's P (the best P
        where there is no winner; 1 for a new cell), and ``recruited`` (batch,) bool. (``clean`` is accepted
        for callers of the earlier API; every view is normalised here.)"""
        L = np.asarray(L).reshape(self.batch, -1)
        theta = np.asarray(theta).reshape(self.batch, -1)
        winner = np.full(self.batch, -1, dtype=np.int64)
        best = np.zeros(self.batch)
        recruit = np.zeros(self.batch, dtype=bool)
        counts = np.broadcast_to(np.asarray(count, bool), (self.batch,))
        views = []
        for b in range(self.batch):
            fl, th = self._view(L[b], theta[b])
            views.append((fl, th))
            if np.count_nonzero(fl > 0) < self.p.min_landmarks:
                self.last_activity[b] = np.zeros(int(self.count[b]))
                self.last_rotation[b] = 0.0  # (no view scored: none turned)
                self.challenger[b], self.challenges[b] = -1, 0  # (no place this cycle: a challenge is cycles in a row)
                continue
            p, e = self._scores(b, fl, th)
            self.last_activity[b] = p
            if len(p):
                best[b] = float(p.max())
            w = compete(p, e, self.p.rt)
            if w >= 0:
                winner[b] = w
                c = int(self.current[b])
                if 0 <= c < len(p) and c != w:
                    if p[c] >= self.p.rt and e[c] >= e[w] - self.p.keep_margin:
                        winner[b] = c  # the place it is in holds against a challenger within the frames' noise
                        self.challenger[b], self.challenges[b] = -1, 0  # (which ends a challenge: "in a row")
                    elif self.p.enter_after > 1:
                        # a new place is entered when it has won enter_after cycles in a row; until then the
                        # agent is where it was (PlaceParams.enter_after: why)
                        if self.challenger[b] != w:
                            self.challenger[b], self.challenges[b] = w, 0
                        self.challenges[b] += 1
                        if self.challenges[b] < self.p.enter_after:
                            winner[b] = c
                        else:
                            self.challenger[b], self.challenges[b] = -1, 0
                else:
                    self.challenger[b], self.challenges[b] = -1, 0
                best[b] = float(p[winner[b]])
                if learn and self.p.prune_below > 0 and e[winner[b]] >= self.p.prune_near_e:
                    self._tally(b, int(winner[b]))
                self.current[b] = winner[b]
                self.unrecognised[b] = 0
                continue
            # no place: a new one once this has lasted ``recruit_after`` cycles (PlaceParams: why);
            # until then the agent is in no recognised place (winner -1) and stays where it was
            self.unrecognised[b] += bool(counts[b])
            self.challenger[b], self.challenges[b] = -1, 0  # (a challenge is cycles in a row)
            if learn and self.unrecognised[b] >= self.p.recruit_after:
                recruit[b] = True
                self.unrecognised[b] = 0
        if recruit.any():
            bs = np.nonzero(recruit)[0]
            fl = np.stack([views[b][0] for b in range(self.batch)])
            th = np.stack([views[b][1] for b in range(self.batch)])
            self._recruit(bs, fl > 0, th)
            winner[recruit] = self.count[recruit] - 1
            self.current[recruit] = winner[recruit]
            best[recruit] = 1.0
        return winner, best, recruit

    def _tally(self, b: int, k: int) -> None:
        """Cell ``k`` of agent ``b`` won near its spot: count the landmarks it found, and every ``prune_every``
        such wins drop those found in fewer than ``prune_below`` of them (PlaceParams.prune_below: why)."""
        cell, lm = self._found[b]
        self._seen[b, lm[cell == k], k] += 1
        self._wins[b, k] += 1
        if self._wins[b, k] % self.p.prune_every:
            return
        learned = self._w[b, :, k]
        drop = learned & (self._seen[b, :, k] < self.p.prune_below * self._wins[b, k])
        if not drop.any() or np.count_nonzero(learned & ~drop) < max(self.p.min_landmarks, 8):
            return
        self._w[b, drop, k] = False
        self._t[b, drop, k] = 0.0
        self.length[b, k] = np.count_nonzero(self._w[b, :, k])
        index = self._index[b]
        if index is not None and k < index.cells:  # its indexed pairs are stale: rebuilt at the next view
            self._index[b] = None

    def _recruit(self, bs: np.ndarray, seen: np.ndarray, th: np.ndarray) -> None:
        if (self.count[bs] >= self.capacity).any():
            self._alloc(2 * self.capacity, self.n_landmarks)
        ks = self.count[bs]
        self.omega[bs, ks] = seen[bs]
        self.theta[bs, ks] = np.where(seen[bs], th[bs], 0.0)
        self.length[bs, ks] = seen[bs].sum(axis=1)
        self.count[bs] += 1

    def learn_cell(self, L: np.ndarray, theta: np.ndarray, b: int = 0) -> int:
        """Recruit a cell for this view unconditionally (tests, and map editing)."""
        if len(np.asarray(L).reshape(-1)) > self.n_landmarks:
            self.grow_landmarks(len(np.asarray(L).reshape(-1)))
        fl, th = self._view(L, theta)
        self._recruit(np.array([b]), np.repeat((fl > 0)[None], self.batch, axis=0),
                      np.repeat(th[None], self.batch, axis=0))
        return int(self.count[b] - 1)

    def learned_view(self, cell: int, b: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The view cell ``cell`` of agent ``b`` learned: which landmarks (n_landmarks,) bool, and their azimuths
        (radians; 0 where not learned)."""
        if not 0 <= cell < int(self.count[b]):
            raise IndexError(f"place cell {cell} not learned (agent {b} has {int(self.count[b])})")
        return self._w[b][:, cell].copy(), self._t[b][:, cell].astype(float)

    def rotate(self, cells: np.ndarray, delta: np.ndarray, b: int = 0) -> None:
        """Turn the learned azimuths of ``cells`` of agent ``b`` by ``delta`` (radians, one per cell): the
        compass they were learned with was found to err by that much then (compass_calibration.py)."""
        cells = np.asarray(cells, np.int64)
        if len(cells) == 0:
            return
        t, w = self._t[b][:, cells], self._w[b][:, cells]
        turned = np.mod(t + np.asarray(delta, np.float32)[None, :], np.float32(2 * math.pi))
        self._t[b][:, cells] = np.where(w, turned, t).astype(np.float32)
        self._index[b] = None  # the index sorts the pairs by azimuth: built again

    # -- persistence ------------------------------------------------------------------------------
    def state(self, b: int = 0) -> dict[str, np.ndarray]:
        """Agent ``b``'s cells as their learned (cell, landmark, azimuth) pairs and l_k. A cell holds a few
        dozen of the landmark neurons (a 5,000-cell map with 4,096 neurons uses 0.8 % of the dense matrices:
        ~100 MB of them in a model file against ~2 MB of pairs)."""
        k = int(self.count[b])
        j, c = np.nonzero(self._w[b, :, :k])  # landmark-major: by landmark, then cell
        return {"pair_cell": c.astype(np.int32), "pair_landmark": j.astype(np.int32),
                "pair_theta": self._t[b, j, c].copy(), "length": self.length[b, :k].copy(),
                "shape": np.array([k, self.n_landmarks], np.int64)}

    def load_state(self, st: dict[str, np.ndarray], b: int = 0) -> None:
        """The cells of a ``state()``, or of the dense ``omega``/``theta`` matrices files of format 1 hold;
        a ValueError names what does not fit."""
        if "omega" in st:  # (format 1: the (cell, landmark) matrices themselves)
            k, nl = st["omega"].shape
            cells, lms = np.nonzero(st["omega"])
            theta = np.asarray(st["theta"], np.float32)[cells, lms]
        else:
            shape = np.asarray(st["shape"]).reshape(-1)
            if len(shape) != 2 or shape.min() < 0:
                raise ValueError(f"places/shape is {shape.tolist()}, not [cells, landmarks]")
            k, nl = int(shape[0]), int(shape[1])
            cells, lms = np.asarray(st["pair_cell"], np.int64), np.asarray(st["pair_landmark"], np.int64)
            theta = np.asarray(st["pair_theta"], np.float32)
            if not len(cells) == len(lms) == len(theta):
                raise ValueError(f"places: {len(cells)} pair cells, {len(lms)} landmarks, {len(theta)} azimuths")
            if len(cells) and not (cells.min() >= 0 and cells.max() < k and lms.min() >= 0 and lms.max() < nl):
                raise ValueError(f"places: a pair outside the {k} cells x {nl} landmarks it declares")
        if len(st["length"]) != k:
            raise ValueError(f"places/length holds {len(st['length'])} cells, the pairs {k}")
        cap = max(self.capacity, 1 << max(k, 1).bit_length())
        self._alloc(cap, max(nl, self.n_landmarks))
        self._w[b], self._t[b] = False, 0.0
        self._w[b, lms, cells], self._t[b, lms, cells] = True, theta
        self.length[b, :k], self.length[b, k:] = st["length"], np.inf
        self.count[b] = k
        self.unrecognised[b], self.current[b] = 0, -1
        self.challenger[b], self.challenges[b] = -1, 0
        self._index[b] = None
        if self._seen.size:
            self._seen[b] = 0
        self._wins[b] = 0  # (the pruning tallies are not saved: they start again)


def _mode_centre(d: np.ndarray, lim: float, width: int) -> float:
    """The centre (degrees) of the ``width``-degree span holding most of the differences ``d`` (all within
    +-``lim``): counts per degree from -``lim``, summed over ``width`` consecutive degrees. (``np.convolve``'s
    "same" span for an odd width is centred on a degree's middle, for an even one on its lower edge.)"""
    counts = np.bincount(np.minimum((d + lim).astype(np.int64), int(2 * lim)), minlength=int(2 * lim) + 1)
    start = int(np.argmax(np.convolve(counts, np.ones(width), mode="same")))
    return start + (0.5 if width % 2 else 0.0) - lim
