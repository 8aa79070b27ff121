"""Boxes of parameters (Pa, m): bisection, the splits of the cover and of step 2, the
pairs of boxes that touch, and the text that says where boxes lie (docs/method.md §8.2,
§8.4).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..model.parameters import ParameterSpace

# touching_pairs compares at most PAIR_CHUNK candidate pairs at once
PAIR_CHUNK = 1 << 18

__all__ = ["PAIR_CHUNK", "bisect", "bisect_dims", "region_text", "split_by_effect",
           "split_widest", "touching_pairs"]


def bisect(lo: np.ndarray, hi: np.ndarray, dim: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """The two halves of the box ``[lo, hi]`` cut at the midpoint of dimension ``dim``."""
    mid = 0.5 * (lo[dim] + hi[dim])
    a_hi, b_lo = hi.copy(), lo.copy()
    a_hi[dim] = mid
    b_lo[dim] = mid
    return [(lo.copy(), a_hi), (b_lo, hi.copy())]


def bisect_dims(lo: np.ndarray, hi: np.ndarray, dims: list[int]
                ) -> list[tuple[np.ndarray, np.ndarray]]:
    """The 2^len(dims) boxes of bisecting ``[lo, hi]`` in each of ``dims``."""
    boxes = [(lo.copy(), hi.copy())]
    for d in dims:
        boxes = [half for b in boxes for half in bisect(b[0], b[1], d)]
    return boxes


def split_widest(lo: np.ndarray, hi: np.ndarray, scale: np.ndarray, dims: int = 2
                 ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Bisect the (up to ``dims``) widest dimensions relative to ``scale`` (the
    parameter ranges) at once: a box whose enclosure failed is usually far too wide,
    and one split per level would spend an enclosure attempt on every intermediate
    box. A point gives itself back (one box).
    """
    rel = (hi - lo) / np.maximum(scale, 1e-300)
    order = [int(d) for d in np.argsort(-rel)[:dims] if rel[d] > 0.5 * rel.max()]
    return bisect_dims(lo, hi, order)


def split_by_effect(lo: np.ndarray, hi: np.ndarray, effect: np.ndarray, dims: int = 2
                    ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Bisect the (up to ``dims``) dimensions of largest ``effect`` (m,) at once, those
    above half the largest: a parameter that barely moves the branch over the box is
    not split (CoGiRo's moduli next to millimetres of rest length). A box without
    width or effect gives itself back (one box).
    """
    eff = np.where(hi > lo, np.nan_to_num(effect, nan=0.0), 0.0)
    if not eff.max() > 0.0:
        return [(lo.copy(), hi.copy())]
    order = [int(d) for d in np.argsort(-eff)[:dims] if eff[d] > 0.5 * eff.max()]
    return bisect_dims(lo, hi, order)


def touching_pairs(lo: np.ndarray, hi: np.ndarray, stop: Callable[[], str] = lambda: "",
                   chunk: int | None = None, facets: np.ndarray | None = None,
                   max_pairs: int | None = None) -> tuple[np.ndarray, np.ndarray] | str:
    """The pairs ``(a, b)``, ``a < b``, of closed boxes ``[lo, hi]`` (r, m) that intersect
    (faces, edges and corners count), in lexicographic order; or the reason given by
    ``stop()`` (checked between batches) when it gives one. With ``facets`` (m,) bool,
    the active dimensions (D of them), only the pairs that share a facet: whose
    intersection has a positive width in at least D - 1 active dimensions. More than
    ``max_pairs`` pairs found: the reason (a budget failure) instead of the pairs.

    A sweep along the dimension with the most distinct lower bounds: after sorting the
    boxes by that lower bound, the candidates of a box are the boxes after it that start
    before it ends, compared in all dimensions at most ``chunk`` (default
    ``PAIR_CHUNK``) at a time. Memory is linear in r, the chunk and the pairs found (an
    all-pairs comparison of 10 000 roots in 8 dimensions would take 6 GiB).
    """
    chunk = PAIR_CHUNK if chunk is None else max(1, int(chunk))
    r, m = lo.shape
    none = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    if r < 2:
        return none
    dim = 0 if m == 0 else int(np.argmax([len(np.unique(lo[:, d])) for d in range(m)]))
    order = np.argsort(lo[:, dim], kind="stable") if m else np.arange(r)
    slo, shi = lo[order], hi[order]
    # box i (sorted) meets only boxes j > i with slo[j, dim] <= shi[i, dim] (j < end[i])
    end = np.searchsorted(slo[:, dim], shi[:, dim], side="right") if m else np.full(r, r)
    count = np.maximum(end - np.arange(r) - 1, 0)
    total = np.concatenate([[0], np.cumsum(count)])
    found_a, found_b = [], []
    n_found = 0
    i0 = 0
    while i0 < r:
        why = stop()
        if why:
            return why
        # the rows i0..i1-1 hold at most `chunk` candidates (at least one row)
        i1 = max(i0 + 1, int(np.searchsorted(total, total[i0] + chunk, side="right")) - 1)
        i1 = min(i1, r)
        rows = np.arange(i0, i1)
        cnt = count[rows]
        ii = np.repeat(rows, cnt)
        # j runs over i+1 .. end[i]-1 for each i
        start = np.repeat(total[rows] - total[i0], cnt)
        jj = ii + 1 + (np.arange(len(ii)) - start)
        meet = np.all((slo[jj] <= shi[ii]) & (slo[ii] <= shi[jj]), axis=1)
        if facets is not None and facets.any():
            wide = (np.minimum(shi[ii], shi[jj]) > np.maximum(slo[ii], slo[jj]))[:, facets]
            meet &= wide.sum(axis=1) >= int(facets.sum()) - 1
        found_a.append(order[ii[meet]])
        found_b.append(order[jj[meet]])
        n_found += int(meet.sum())
        if max_pairs is not None and n_found > max_pairs:
            return (f"budget exhausted: more than {max_pairs} pairs of intersecting roots "
                    "to link (the memory budget)")
        i0 = i1
    a = np.concatenate(found_a) if found_a else none[0]
    b = np.concatenate(found_b) if found_b else none[1]
    ea, eb = np.minimum(a, b), np.maximum(a, b)
    key = np.lexsort((eb, ea))
    return ea[key].astype(np.int64), eb[key].astype(np.int64)


def region_text(space: ParameterSpace, lo: np.ndarray, hi: np.ndarray) -> str:
    """Where the boxes ``[lo, hi]`` (K, m) of ``space`` lie, for a reason: their narrowest
    side of nonzero width as a fraction of that parameter's range, and their hull in the
    parameters where it is narrower than the whole range (at most six named).
    """
    rng = np.maximum(space.upper - space.lower, 1e-300)
    rel = (hi - lo) / rng
    # sides of zero width (faces and points of the box, where a parameter is fixed at
    # a bound) are not a measure of how far the splitting went
    sized = (rng > 1e-300) & (rel > 0)
    h_lo, h_hi = lo.min(axis=0), hi.max(axis=0)
    narrow = [f"{name} in [{a:.6g}, {b:.6g}]"
              for name, a, b, r in zip(space.names, h_lo, h_hi, rng, strict=True)
              if b - a < 0.999 * r]
    if sized.any():
        smallest = float(np.min(rel[sized]))
        text = f"their sides down to 1/{1.0 / smallest:.0f} of the parameter ranges"
    else:
        text = "all of them points"
    if narrow:
        text += ", within " + ", ".join(narrow[:6]) + (", ..." if len(narrow) > 6 else "")
    return text
