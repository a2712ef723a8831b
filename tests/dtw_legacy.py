"""A frozen copy of the online row kernels as they were before issue 18's speed work (commit e92d5b5).

The oracle for "results identical to the previous kernels (to 1e-12)": :func:`legacy_stream` feeds a
query through these distance and row kernels (two exponentials and two logarithms per cell). Do not edit: it is the yardstick, not the implementation.
"""

import functools
import math

import numpy as np
from numba import njit

from pace_twin.dtw._kernels import EUCLIDEAN, INF, VAR_EPS, WINDOWED_PEARSON, _new_state

jit = functools.partial(njit, cache=True, error_model="numpy")
_inline = functools.partial(njit, cache=True, error_model="numpy", inline="always")

_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.4426950408889634
_SQRT2 = 1.4142135623730951
_MANTISSA = 0x000FFFFFFFFFFFFF
_ONE_BITS = 0x3FF0000000000000
EXP_CLAMP = 60.0

@_inline
def exp_neg(z):
    """exp(-z) for z in [0, 60] (z is clamped to that range), relative error < 1e-15.

    z = k ln2 / 2 + r with |r| <= ln2 / 4 (Cody-Waite), exp(-r) by a degree-10 Taylor polynomial,
    then an exact scaling by 2**-(k // 2) bit by bit and by 1/sqrt2 when k is odd.
    """
    z = min(max(z, 0.0), EXP_CLAMP)
    k = math.floor(z * (2.0 * _INV_LN2) + 0.5)
    x = -((z - k * (0.5 * _LN2_HI)) - k * (0.5 * _LN2_LO))  # |x| <= ln2 / 4
    p = 1.0 / 3628800.0
    p = p * x + 1.0 / 362880.0
    p = p * x + 1.0 / 40320.0
    p = p * x + 1.0 / 5040.0
    p = p * x + 1.0 / 720.0
    p = p * x + 1.0 / 120.0
    p = p * x + 1.0 / 24.0
    p = p * x + 1.0 / 6.0
    p = p * x + 0.5
    p = p * x + 1.0
    p = p * x + 1.0
    ki = int(k)  # 0..174
    sc = 0.7071067811865476 if ki & 1 else 1.0
    sc = sc * 0.5 if ki & 2 else sc
    sc = sc * 0.25 if ki & 4 else sc
    sc = sc * 0.0625 if ki & 8 else sc
    sc = sc * 0.00390625 if ki & 16 else sc
    sc = sc * 1.52587890625e-05 if ki & 32 else sc
    sc = sc * 2.3283064365386963e-10 if ki & 64 else sc
    sc = sc * 5.421010862427522e-20 if ki & 128 else sc
    return p * sc


@_inline
def _log_reduced(y, k):
    """k ln2 + log(y) for y in [1/sqrt2, sqrt2] (atanh series)."""
    u = (y - 1.0) / (y + 1.0)  # |u| <= 0.1716, u**2 <= 0.0295
    w = u * u
    p = 1.0 / 21.0
    p = p * w + 1.0 / 19.0
    p = p * w + 1.0 / 17.0
    p = p * w + 1.0 / 15.0
    p = p * w + 1.0 / 13.0
    p = p * w + 1.0 / 11.0
    p = p * w + 1.0 / 9.0
    p = p * w + 1.0 / 7.0
    p = p * w + 1.0 / 5.0
    p = p * w + 1.0 / 3.0
    p = p * w + 1.0
    return k * _LN2_HI + (k * _LN2_LO + 2.0 * u * p)


@_inline
def log1p_unit(s):
    """log(1 + s) for s in [0, 1]."""
    y = 1.0 + s
    c = 1.0 * (y > _SQRT2)
    return _log_reduced(y * (1.0 - 0.5 * c), c)


@jit
def _soft_row(dist, row, gamma, center, work):
    """Next row of R for gamma > 0, in place, as a prefix soft-minimum (vectorisable passes).

    r[j] = d[j] + min_g(p[j-1], p[j], r[j-1]) unrolls to r[j] = C[j] + min_g_{k<=j}(v[k]) with
    t[k] = min_g(p[k-1], p[k]) (t[0] = p[0]), C the cumulative distance and v[k] = t[k] - C[k-1];
    the prefix soft-minimum is a running minimum M and a running sum acc of exp(-(v - M) / gamma)
    (one exponential per cell), so only additions remain on the sequential path. C is offset so that
    C[center] ~ 0 (the previous argmin), where the row matters most for rounding.
    """
    n = dist.shape[0]
    inv = 1.0 / gamma
    v = work[0]
    cum = work[1]
    mins = work[2]
    dz = work[3]
    acc = work[4]
    v[0] = row[0]
    for j in range(1, n):
        a = row[j - 1]
        b = row[j]
        lo = min(a, b)
        v[j] = lo - gamma * log1p_unit(exp_neg((max(a, b) - lo) * inv))
    base = 0.0
    for j in range(center):
        base += dist[j]
    c = -base
    m = INF
    for j in range(n):
        vj = v[j] - c
        c += dist[j]
        cum[j] = c
        dz[j] = (vj - m) * inv
        m = min(m, vj)
        mins[j] = m
    for j in range(1, n):
        acc[j] = exp_neg(abs(dz[j]))
    a = 1.0
    acc[0] = 1.0
    for j in range(1, n):
        e = acc[j]
        a = a * e + 1.0 if dz[j] < 0.0 else a + e
        acc[j] = a
    # log(acc) with acc >= 1: exponent and mantissa straight from the IEEE bits (two vectorised passes)
    bits = acc.view(np.int64)
    mant_bits = dz.view(np.int64)
    for j in range(n):
        b = bits[j]
        v[j] = float((b >> 52) - 1023)
        mant_bits[j] = (b & _MANTISSA) | _ONE_BITS
    for j in range(n):
        y = dz[j]  # in [1, 2)
        c = 1.0 * (y > _SQRT2)
        row[j] = cum[j] + mins[j] - gamma * _log_reduced(y * (1.0 - 0.5 * c), v[j] + c)


@jit
def dtw_row(dist, row, first, gamma, rebase, center, work):
    """Overwrite ``row`` (the previous accumulated-cost row) with the next one; return its argmin.

    ``first``: this is query row 0 (cumulative sum of ``dist``). ``rebase``: subtract the row minimum.
    ``center``: the previous row's argmin. ``work``: scratch (5, n).
    """
    n = dist.shape[0]
    if first:
        acc = 0.0
        for j in range(n):
            acc += dist[j]
            row[j] = acc
    elif gamma == 0.0:
        diag = row[0]
        row[0] = dist[0] + diag
        left = row[0]
        for j in range(1, n):
            up = row[j]
            left = dist[j] + min(min(diag, up), left)
            row[j] = left
            diag = up
    else:
        _soft_row(dist, row, gamma, center, work)
    best = 0
    best_v = row[0]
    for j in range(1, n):
        if row[j] < best_v:
            best_v = row[j]
            best = j
    if rebase and best_v != 0.0:
        for j in range(n):
            row[j] -= best_v
    return best



@jit
def _exact_query_stats(hist, qstat, w):
    d = hist.shape[1]
    for k in range(d):
        m = 0.0
        for t in range(w):
            m += hist[t, k]
        m /= w
        v = 0.0
        for t in range(w):
            e = hist[t, k] - m
            v += e * e
        qstat[0, k] = m
        qstat[1, k] = v


@jit
def distance_step(x, i, pack, metric, w, hist, qstat, comom, dist):
    """Fill ``dist`` (n,) with delta(a_i, b_j) for the i-th query sample ``x`` (d,).

    Windowed Pearson: O(n d) by sliding co-moments along the diagonals of the (query, reference) window
    grid; the co-moments of the columns j = i (mod w) are recomputed exactly at every step, so each
    diagonal restarts from an exact value at least every w steps (bounded drift, cost O(n d) per step).
    """
    d = pack.shape[1]
    n = pack.shape[2]
    if metric != WINDOWED_PEARSON:
        for j in range(n):
            dist[j] = 0.0
        for k in range(d):
            xk = x[k]
            bk = pack[0, k]
            for j in range(n):
                t = xk - bk[j]
                dist[j] += t * t
        if metric == EUCLIDEAN:
            for j in range(n):
                dist[j] = math.sqrt(dist[j])
        return
    cur = comom[i % 2]
    old = comom[(i + 1) % 2]
    slot = i % w
    if i == 0:
        for k in range(d):
            for t in range(w):
                hist[t, k] = x[k]
            qstat[0, k] = x[k]
            qstat[1, k] = 0.0
            for j in range(n):
                cur[k, j] = 0.0
    else:
        inv_w = 1.0 / w
        for k in range(d):
            x_in = x[k]
            x_out = hist[slot, k]
            ma = qstat[0, k]
            dx = x_in - x_out
            ai = x_in - ma
            ao = x_out - ma
            c_new = cur[k]
            c_old = old[k]
            p3 = pack[3, k]
            p4 = pack[4, k]
            p5 = pack[5, k]
            c_new[0] = 0.0
            for j in range(1, n):
                c_new[j] = c_old[j - 1] + ai * p3[j] - ao * p4[j] - dx * p5[j]
            qstat[1, k] += ai * ai - ao * ao - dx * dx * inv_w
            qstat[0, k] = ma + dx * inv_w
            hist[slot, k] = x_in
        if slot == 0:
            _exact_query_stats(hist, qstat, w)
        # exact co-moments for the columns whose diagonal is due (win: the centred window, newest first)
        win = np.empty(w)
        for k in range(d):
            ma = qstat[0, k]
            for t in range(slot + 1):
                win[t] = hist[slot - t, k] - ma
            for t in range(slot + 1, w):
                win[t] = hist[slot - t + w, k] - ma
            c_new = cur[k]
            bk = pack[0, k]
            mbk = pack[1, k]
            for j in range(slot, n, w):
                mb = mbk[j]
                s = 0.0
                if j >= w - 1:
                    for t in range(w):
                        s += win[t] * (bk[j - t] - mb)
                else:
                    for t in range(w):
                        s += win[t] * (bk[max(j - t, 0)] - mb)
                c_new[j] = s
    for j in range(n):
        dist[j] = float(d)
    for k in range(d):
        ca = qstat[1, k]
        if ca < 0.0:
            ca = 0.0
        sa = 1.0 / math.sqrt(ca / (w - 1) + VAR_EPS)
        c_new = cur[k]
        sb = pack[2, k]
        for j in range(n):
            dist[j] -= c_new[j] * sb[j] * sa
    return


@jit
def legacy_stream(query, pack, metric, w, gamma, rows):
    """Argmins (m,) of the rebased rows, each row written into ``rows`` (m, n)."""
    m, d = query.shape
    n = pack.shape[2]
    hist, qstat, comom = _new_state(d, n, metric, w)
    dist = np.empty(n)
    row = np.empty(n)
    work = np.empty((5, n))
    out = np.empty(m, dtype=np.int64)
    center = 0
    for i in range(m):
        distance_step(query[i], i, pack, metric, w, hist, qstat, comom, dist)
        center = dtw_row(dist, row, i == 0, gamma, True, center, work)
        out[i] = center
        rows[i] = row
    return out
