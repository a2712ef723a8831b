"""numba kernels of the alignment core (private: validate at the NumPy-facing functions, not here).

Every kernel takes float64 C-contiguous arrays and plain scalars, so each compiles to one specialisation
(cached on disk with ``cache=True``). No ``fastmath`` that assumes finite values (``_skewed_rows``,
``_soft_row`` and its inlined passes only allow fused multiply-adds and reciprocals): the DTW boundaries
are ``+inf`` and the kernels rely on IEEE semantics for them (an infinite predecessor gets weight exactly 0; a soft minimum of infinities is
+inf). ``error_model="numpy"`` drops the division-by-zero checks that would stop LLVM from vectorising.
Inputs are bounded by ``MAX_ABS`` (checked at the boundary and by ``online_update``), so every distance,
accumulated cost and soft minimum stays finite.

Speed comes from vectorising the transcendental work: ``exp_neg`` / ``log_small`` / ``_log_reduced`` are
branch-free minimax polynomials (relative error <= 6e-16 and <= 8e-16 over their whole input ranges,
``tests/test_dtw_kernels_accuracy.py``; coefficients from ``scripts/fit_kernel_polynomials.py``) whose
range reductions are integer operations on the IEEE bits (``_bits`` / ``_from_bits``: no rounding or
conversion instruction, no selects), which LLVM inlines into SIMD loops. The online
row (``_soft_row``) is rewritten as a prefix soft-minimum (two exponentials and one logarithm per cell),
so only additions, minima and one multiply-add per cell stay on the sequential path, and those two chains
run interleaved (software-pipelined over chunks of the row, two cells per round);
the offline kernels (``_skewed_rows``) sweep BLOCK query rows at once along anti-diagonals, with the
distances and the stored predecessor probabilities in the same skewed layout (one contiguous BLOCK vector
per step), and the alignment's backward recursion sweeps the same skewed blocks in reverse.

Layouts
-------
``pack`` (P, d, n): the reference prepared for a metric, one contiguous row per dimension.
  Euclidean metrics: P = 1, ``pack[0] = reference.T``.
  Windowed Pearson (window w): P = 6 + (planes of de-interleaved rows),
  ``pack[0] = b`` (sample b_j), ``pack[1] = mb`` (mean of the window ending at j), ``pack[2] = sb``
  (``1 / ((w - 1) * sqrt(var_j + 1e-12))``), ``pack[3] = b_j - mb_{j-1}``, ``pack[4] = b_{j-w} - mb_{j-1}``,
  ``pack[5] = (b_j - b_{j-w}) / w`` (out-of-range indices are padded with the first sample; ``mb_{-1} = b_0``);
  ``pack[WP_ROWS:]``, read as (d, S): b and mb de-interleaved by index mod w (``wp_reference_pack``), so the
  exact co-moments of the columns due at step i (j = 2 i (mod w), ``distance_step``) read contiguous runs. The
  streaming step reads planes 2-5 and the rows; planes 0 and 1 are the reference and its window means as such.
Online stream (``OnlineOSDTW``): one flat float64 array (``new_online_state``, ``_state_views``): a header
(n, d, pack planes, metric, window, step, argmin, gamma), the pack, the distance row, the cost row, the
row scratch (5 n), then the windowed Pearson's stream state; ``online_update`` (one explicit signature) and
``online_stream`` take it. ``online_update`` is compiled without numba's runtime (NRT): its arguments are
unboxed without a meminfo each and the state's views are not reference-counted, so nothing in its call tree
may allocate. Stream state (windowed Pearson only; zero-size arrays for the Euclidean
metrics):
  ``hist`` (w, d) ring buffer of the last w (front-padded) samples, ``qstat`` (2, d) the query window's
  mean and co-moment sum of squares, ``comom`` (2, d, n) double-buffered co-moments
  ``C[k, j] = sum_t (a_{i-t,k} - ma_k) (b_{j-t,k} - mb_{j,k})`` of the current query window with every
  reference window.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.extending import intrinsic

from ._checks import MAX_ABS

SQEUCLIDEAN = 0
EUCLIDEAN = 1
WINDOWED_PEARSON = 2

VAR_EPS = 1e-12
INF = np.inf


# --------------------------------------------------------------------------------------------------
# branch-free exp / log (inlined, so LLVM vectorises the loops that call them)
# --------------------------------------------------------------------------------------------------
# Typed ``Any``: a type checker cannot see through numba's compilation, so the kernels are untyped to it
# (their shapes and dtypes are in the docstrings; the NumPy-facing modules above them are typed).
jit: Any = functools.partial(njit, cache=True, error_model="numpy")
_inline: Any = functools.partial(njit, cache=True, error_model="numpy", inline="always")
# offline sweeps: fused multiply-adds and reciprocals (no flag that assumes away inf / nan)
_jit_fma: Any = functools.partial(njit, cache=True, error_model="numpy", fastmath={"contract", "arcp"})
_inline_fma: Any = functools.partial(njit, cache=True, error_model="numpy", fastmath={"contract", "arcp"},
                                     inline="always")
_jit_parallel: Any = njit(cache=True, error_model="numpy", parallel=True)

_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.4426950408889634
_ONE_BITS = 0x3FF0000000000000
_INV_SQRT2_BITS = 0x3FE6A09E667F3BCD  # 1/sqrt2: its mantissa is sqrt2's
_SHIFTER = 6755399441055744.0  # 1.5 * 2**52: x + _SHIFTER rounds x to an integer, held in the low bits
#: exp(x) = 1 + x + x**2 (c[0] + c[1] x + ... + c[8] x**8) on |x| <= ln2 / 2: relative minimax, from
#: ``scripts/fit_kernel_polynomials.py --exp-degree 10`` (fit bound 3.0e-16)
_EXP_C = (0.4999999999999831, 0.1666666666661138, 0.04166666666814403, 0.00833333337094324,
          0.0013888888514481056, 0.00019841185143553244, 2.4801933316498137e-05, 2.7635027094062517e-06,
          2.7476283676620146e-07)
#: atanh(u) / u = 1 + w (c[0] + c[1] w + ... + c[5] w**5), w = u**2 <= ((sqrt2 - 1) / (sqrt2 + 1))**2:
#: relative minimax, from ``scripts/fit_kernel_polynomials.py --log-degree 6`` (fit bound 1.9e-16)
_LOG_C = (0.3333333333329372, 0.20000000026078493, 0.1428570857429938, 0.11111685181998374,
          0.09061842238388178, 0.0840966386062485)
E_FLUSH = 1e-250
EXP_CLAMP = 60.0  # exp(-60) = 8.8e-27: below it, terms are negligible next to the 1 every sum holds
#: exp(-38) = 3.1e-17: two such terms added to 1 round to exactly 1 (half an ulp of 1 is 1.1e-16)
SOFT_SKIP = 38.0


@intrinsic
def _bits(typingctx, x):
    """The IEEE bits of a float64 as an int64 (a bit cast: free, and vectorisable, unlike an array view)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def _from_bits(typingctx, b):
    """The float64 whose IEEE bits are the int64 ``b`` (inverse of ``_bits``)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


@_inline
def exp_neg(z):
    """exp(-z) for z >= 0 (z above 60 is clamped to 60): relative error <= 6e-16 over [0, 60] (5.0e-16
    measured against ``np.exp`` by ``tests/test_dtw_kernels_accuracy.py``, the fit's own bound 3.0e-16).

    z = k ln2 + r with |r| <= ln2 / 2 (Cody-Waite; k rounded by adding and subtracting 1.5 2**52), exp(-r)
    by a degree-10 minimax polynomial with its first two coefficients exactly 1
    (``scripts/fit_kernel_polynomials.py``: the error vanishes like r**2 at 0, so a product of many factors
    close to 1 does not gather it factor by factor), then an exact scaling by 2**-k built from its IEEE
    bits. Every caller passes z >= 0 (absolute values, or differences from a minimum), so there is no
    lower clamp; +inf gives exp(-60) (finite: the callers that need an exact 0 mask it).
    """
    z = min(z, EXP_CLAMP)
    t = z * _INV_LN2 + _SHIFTER  # rounded to an integer: t = 1.5 2**52 + k, k = round(z / ln2) in 0 .. 87
    k = t - _SHIFTER
    x = -((z - k * _LN2_HI) - k * _LN2_LO)  # |x| <= ln2 / 2
    p = _EXP_C[8]
    p = p * x + _EXP_C[7]
    p = p * x + _EXP_C[6]
    p = p * x + _EXP_C[5]
    p = p * x + _EXP_C[4]
    p = p * x + _EXP_C[3]
    p = p * x + _EXP_C[2]
    p = p * x + _EXP_C[1]
    p = p * x + _EXP_C[0]
    p = p * x + 1.0
    p = p * x + 1.0
    # 2**-k: k sits in the low bits of t's IEEE bits; shifted into the exponent field, the shifter's own
    # bits drop out (no rounding or integer conversion instruction)
    return p * _from_bits(_ONE_BITS - (_bits(t) << 52))


@_inline
def _log_reduced(y, k):
    """k ln2 + log(y) for y in [1/sqrt2, sqrt2]: 2 u P(u**2), u = (y - 1) / (y + 1), P a degree-6 minimax
    polynomial with P(0) = 1 exactly (``scripts/fit_kernel_polynomials.py``; the error vanishes like u**2
    at y = 1). log(y) to a relative error <= 8e-16 (6.6e-16 measured against ``np.log`` by
    ``tests/test_dtw_kernels_accuracy.py``, the fit's own bound 1.9e-16)."""
    u = (y - 1.0) / (y + 1.0)  # |u| <= 0.1716, u**2 <= 0.0295
    w = u * u
    p = _LOG_C[5]
    p = p * w + _LOG_C[4]
    p = p * w + _LOG_C[3]
    p = p * w + _LOG_C[2]
    p = p * w + _LOG_C[1]
    p = p * w + _LOG_C[0]
    p = p * w + 1.0
    return k * _LN2_HI + (k * _LN2_LO + 2.0 * u * p)


@_inline
def _log_bits(y):
    """log(y) for a normal y > 0: y = 2**k r with r in [1/sqrt2, sqrt2) straight from the IEEE bits (k from
    the bits less those of 1/sqrt2, so the mantissa's comparison with sqrt2 is the borrow), then
    ``_log_reduced``. Integer operations and one conversion only: vectorisable, no selects."""
    b = _bits(y)
    k = (b - _INV_SQRT2_BITS) >> 52
    return _log_reduced(_from_bits(b - (k << 52)), float(k))


@_inline
def log_small(y):
    """log(y) for y in [1, 4) (the offline soft minimum's 1 + e1 + e2 in [1, 3]): ``_log_bits``."""
    return _log_bits(y)


# --------------------------------------------------------------------------------------------------
# one accumulated-cost row
# --------------------------------------------------------------------------------------------------
#: cells per chunk of the online row's software pipeline (``_soft_row``): long enough that each chunk's
#: vectorised pass amortises its loop set-up, short enough that both scalar chains stay interleaved
ROW_CHUNK = 128


@_inline_fma
def _pair_factors(prev, cur, fac, lo, inv):
    """The soft minimum of two neighbours as lo * f: fac[t] <- 1 + exp(-|cur[t] - prev[t]| / gamma) in [1, 2],
    lo[t] <- min(prev[t], cur[t])."""
    for t in range(fac.shape[0]):
        a = prev[t]
        b = cur[t]
        lo[t] = min(a, b)
        fac[t] = 1.0 + exp_neg(abs(b - a) * inv)


@_inline_fma
def _prefix_terms(u, m_prev, fac, acc, inv):
    """The prefix sum's step as acc[j] = alpha[j] acc[j-1] + beta[j] (alpha into ``acc``, beta into ``fac``),
    from dz = (u - M[j-1]) / gamma: at a new running minimum (dz < 0) the old terms shrink by
    e = exp(-|dz|) and the new one is f, else the new term is e f."""
    for t in range(u.shape[0]):
        dz = (u[t] - m_prev[t]) * inv
        e = exp_neg(abs(dz))
        f = fac[t]
        neg = dz < 0.0
        acc[t] = e if neg else 1.0
        fac[t] = f if neg else e * f


@_inline_fma
def _two_chains(dist, cum, u, mins, c, m, acc, fac, a):
    """The row's two sequential chains, on different chunks, interleaved in one loop (each alone is
    latency-bound; together they share the cycles). Chain 1 on ``dist``'s cells: the cumulative distance
    ``c`` (into ``cum``), u = lo - c (the two-neighbour minimum, in ``mins``, less the cumulative distance
    before the cell; into ``u``) and the running minimum ``m`` of u (into ``mins``). Chain 2 on ``acc``'s
    cells: a <- a alpha + beta (a fused multiply-add, into ``acc``). Returns (c, m, a)."""
    nb = dist.shape[0]
    nd = acc.shape[0]
    both = min(nb, nd) // 2 * 2
    for t in range(0, both, 2):  # two cells per chain and round: one addition, minimum, multiply-add deep
        d0 = dist[t]
        d1 = dist[t + 1]
        u0 = mins[t] - c
        c0 = c + d0
        u1 = mins[t + 1] - c0
        c = c + (d0 + d1)
        cum[t] = c0
        cum[t + 1] = c
        u[t] = u0
        u[t + 1] = u1
        mins[t] = min(m, u0)
        m = min(m, min(u0, u1))
        mins[t + 1] = m
        al0 = acc[t]
        al1 = acc[t + 1]
        be0 = fac[t]
        be1 = fac[t + 1]
        acc[t] = a * al0 + be0
        a = a * (al0 * al1) + (be0 * al1 + be1)
        acc[t + 1] = a
    for t in range(both, nb):
        ut = mins[t] - c
        c += dist[t]
        cum[t] = c
        u[t] = ut
        m = min(m, ut)
        mins[t] = m
    for t in range(both, nd):
        a = a * acc[t] + fac[t]
        acc[t] = a
    return c, m, a


@_inline_fma
def _log_row(acc, cum, mins, row, gamma):
    """row <- cum + mins - gamma log(acc) with acc >= 1 (``_log_bits``: exponent and mantissa straight from
    the IEEE bits, as scalar bit casts in one vectorised loop)."""
    for j in range(acc.shape[0]):
        row[j] = cum[j] + mins[j] - gamma * _log_bits(acc[j])


@_inline
def _prefix_total(x, k):
    """x[0] + ... + x[k-1] in four interleaved partial sums (one addition chain would cost its latency per
    term)."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    k4 = k - k % 4
    for j in range(0, k4, 4):
        s0 += x[j]
        s1 += x[j + 1]
        s2 += x[j + 2]
        s3 += x[j + 3]
    for j in range(k4, k):
        s0 += x[j]
    return (s0 + s1) + (s2 + s3)


@_jit_fma
def _soft_row(dist, row, gamma, center, work):
    """Next row of R for gamma > 0, in place, as a prefix soft-minimum (vectorisable passes).

    r[j] = d[j] + min_g(p[j-1], p[j], r[j-1]) unrolls to r[j] = C[j] - gamma log sum_{k<=j} exp(-v[k] / gamma)
    with C the cumulative distance, v[k] = t[k] - C[k-1] and t[k] = min_g(p[k-1], p[k]) (t[0] = p[0]).
    Writing exp(-t[k] / gamma) = exp(-lo[k] / gamma) f[k], lo[k] = min(p[k-1], p[k]) and
    f[k] = 1 + exp(-|p[k] - p[k-1]| / gamma) in [1, 2], the prefix sum runs on u[k] = lo[k] - C[k-1]
    shifted by its running minimum M: acc = sum_k exp(-(u[k] - M) / gamma) f[k] in [1, 2 n], one
    exponential per cell for f and one for the running sum, one logarithm per cell at the end; only
    additions, minima and one multiply-add per cell stay on the sequential path. C is offset so that
    C[center] ~ 0 (the previous argmin), where the row matters most for rounding.

    Software-pipelined over chunks of ``ROW_CHUNK`` cells: chunk k's (C, M) chain runs in one loop with
    chunk k-1's prefix-sum chain, after chunk k-1's terms (vectorised), so the latency-bound chains overlap;
    each chain advances two cells per step (``_two_chains``: rounding within a few ulp of one cell per step).
    """
    n = dist.shape[0]
    inv = 1.0 / gamma
    mins = work[0:n]
    fac = work[n:2 * n]
    cum = work[2 * n:3 * n]
    dz = work[3 * n:4 * n]
    acc = work[4 * n:5 * n]
    fac[0] = 1.0
    _pair_factors(row[0:n - 1], row[1:n], fac[1:n], mins[1:n], inv)
    base = _prefix_total(dist, center)
    c = -base
    u = row[0] - c  # cell 0: t[0] = p[0], the first running minimum
    c += dist[0]
    cum[0] = c
    m = u
    mins[0] = m
    acc[0] = 1.0
    a = 1.0
    chunks = (n - 2) // ROW_CHUNK + 1  # chunks of cells 1 .. n-1
    for k in range(chunks + 1):
        lb = min(1 + k * ROW_CHUNK, n)  # chain 1 on cells lb .. hb-1 (none in the last round)
        hb = min(lb + ROW_CHUNK, n)
        ld = 1 + (k - 1) * ROW_CHUNK if k >= 1 else 1  # terms and chain 2 on cells ld .. lb-1 (none in the first)
        _prefix_terms(dz[ld:lb], mins[ld - 1:lb - 1], fac[ld:lb], acc[ld:lb], inv)
        c, m, a = _two_chains(dist[lb:hb], cum[lb:hb], dz[lb:hb], mins[lb:hb], c, m, acc[ld:lb], fac[ld:lb], a)
    _log_row(acc, cum, mins, row, gamma)


@_inline
def _row_min(row):
    """min(row) in eight independent lanes (a vectorised reduction; the row is never NaN)."""
    n = row.shape[0]
    m0 = m1 = m2 = m3 = m4 = m5 = m6 = m7 = row[0]  # scalars, not an array: no allocation (see online_update)
    n8 = n - n % 8
    for j in range(0, n8, 8):
        m0 = min(m0, row[j])
        m1 = min(m1, row[j + 1])
        m2 = min(m2, row[j + 2])
        m3 = min(m3, row[j + 3])
        m4 = min(m4, row[j + 4])
        m5 = min(m5, row[j + 5])
        m6 = min(m6, row[j + 6])
        m7 = min(m7, row[j + 7])
    m = min(min(min(m0, m1), min(m2, m3)), min(min(m4, m5), min(m6, m7)))
    for j in range(n8, n):
        m = row[j] if row[j] < m else m
    return m


@_inline
def dtw_row(dist, row, first, gamma, rebase, center, work):
    """Overwrite ``row`` (the previous accumulated-cost row) with the next one; return its argmin.

    ``first``: this is query row 0 (cumulative sum of ``dist``). ``rebase``: subtract the row minimum.
    ``center``: the previous row's argmin. ``work``: scratch (5 n,).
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
    best_v = _row_min(row)
    # the first index of the minimum: where it is unique, the sum of the indices holding it (integer
    # reductions, vectorised, in the rebase pass); a tie is searched for from the left
    hits = 0
    where = 0
    if rebase:
        for j in range(n):
            v = row[j]
            hit = v == best_v
            hits += 1 if hit else 0
            where += j if hit else 0
            row[j] = v - best_v
    else:
        for j in range(n):
            hit = row[j] == best_v
            hits += 1 if hit else 0
            where += j if hit else 0
    if hits == 1:
        return where
    best = 0
    while row[best] != (0.0 if rebase else best_v):
        best += 1
    return best


BLOCK = 64  # query rows per anti-diagonal sweep of the offline kernels (one SIMD lane per row)


@jit
def _skewed_distances(query, i0, kb, pack, metric, w, hist, qstat, comom, dblk, xblk, ypad, dsk):
    """Distances of query rows i0 .. i0+kb-1 in the skewed layout ``dsk[t, q] = delta(a_{i0+q}, b_{t-q})``
    (T, BLOCK), T = n + BLOCK - 1; out-of-range cells hold finite filler (never read into a valid cell).

    Euclidean metrics: computed directly along anti-diagonals from ``ypad`` (d, n + 2 BLOCK), the reference
    reversed (``ypad[k, BLOCK + n - 1 - j] = b_{j,k}``), so a step's BLOCK cells are one contiguous
    vector; same operations, in the same order, as ``distance_step``. Windowed Pearson: the streaming rows
    (``dblk`` (BLOCK, n)), then skewed (``dsk`` is zero outside the valid cells).
    """
    d = pack.shape[1]
    n = pack.shape[2]
    T = dsk.shape[0]
    if metric != WINDOWED_PEARSON:
        for k in range(d):
            for q in range(kb):
                xblk[k, q] = query[i0 + q, k]
            for q in range(kb, BLOCK):
                xblk[k, q] = 0.0
        for t in range(T):
            row = dsk[t]
            off = BLOCK + n - 1 - t
            for q in range(BLOCK):
                row[q] = 0.0
            for k in range(d):
                xk = xblk[k]
                yk = ypad[k, off:off + BLOCK]
                for q in range(BLOCK):
                    s = xk[q] - yk[q]
                    row[q] += s * s
            if metric == EUCLIDEAN:
                for q in range(BLOCK):
                    row[q] = math.sqrt(row[q])
        return
    for q in range(kb):
        distance_step(query[i0 + q], i0 + q, pack, metric, w, hist, qstat, comom, dblk[q])
    for q in range(BLOCK):
        dq = dblk[q]
        for j in range(n):
            dsk[q + j, q] = dq[j]


@_inline
def block_lanes(kb):
    """Lanes swept for a block of kb <= BLOCK query rows: kb rounded up to a multiple of 8 (a lane depends
    only on itself and its neighbour on one side, so lanes beyond the block's rows never reach its cells)."""
    return min(BLOCK, (kb + 7) // 8 * 8)


@_inline
def _far_apart(old2, old1, inv, lanes):
    """Whether in every lane of a step both non-minimal predecessors lie at least ``SOFT_SKIP`` gamma above
    the minimum (then their terms, <= exp(-38) = 3.1e-17 each, vanish: 1 + e1 + e2 rounds to exactly 1,
    whose logarithm is exactly 0). Lanes 0 .. lanes-1 are checked."""
    near = 0  # lanes with a term above 3.1e-17 (an integer sum vectorises; a floating-point minimum does not)
    for q in range(lanes):
        a = old2[q]
        b = old1[q]
        c = old1[q + 1]
        lo_ab = min(a, b)
        lo = min(lo_ab, c)
        gap = min(max(a, b), max(lo_ab, c)) - (lo if lo < INF else 0.0)
        near += 1 if gap * inv < SOFT_SKIP else 0
    return near == 0


@_inline
def _soft_terms(a, b, c, inv):
    """(min, e1, e2) of the soft minimum of a (diag), b (up), c (left): the minimum's own term is exactly 1,
    e1 = exp(-(max(a, b) - min) / gamma) and e2 = exp(-(max(min(a, b), c) - min) / gamma) are the other two
    (0 for an infinite predecessor). ``exp_neg`` is evaluated unconditionally (clamped: finite) and masked
    afterwards, so the loops that call this have no branches."""
    lo_ab = min(a, b)
    hi_ab = max(a, b)
    lo = min(lo_ab, c)
    hi = max(lo_ab, c)
    base = lo if lo < INF else 0.0
    e1 = exp_neg((hi_ab - base) * inv)
    e2 = exp_neg((hi - base) * inv)
    return lo, (e1 if hi_ab < INF else 0.0), (e2 if hi < INF else 0.0)


@_jit_fma
def _soft_step(old2, old1, new, dv, gamma, inv, lanes):
    """One anti-diagonal step of the value sweep (``_skewed_rows`` without stores): lane q's soft minimum of
    diag ``old2[q]``, up ``old1[q]`` and left ``old1[q + 1]`` plus ``dv[q]`` into ``new[q + 1]``. A function of its
    own: inside ``_skewed_rows`` LLVM vectorised this loop badly (7.4 against 4.9 ns per cell here).

    A step whose lanes are all ``_far_apart`` is ``dv + min`` bit for bit, without the exponentials and the
    logarithm (most steps on unit-step walks at small gamma). Lanes 0 .. lanes-1 are computed (a lane
    depends only on itself and the lane before it).
    """
    if _far_apart(old2, old1, inv, lanes):
        for q in range(lanes):
            new[q + 1] = dv[q] + min(min(old2[q], old1[q]), old1[q + 1])
        return
    for q in range(lanes):
        lo, e1, e2 = _soft_terms(old2[q], old1[q], old1[q + 1], inv)
        soft = dv[q] + (lo - gamma * log_small(1.0 + (e1 + e2)))  # the sum is in [1, 3]
        new[q + 1] = soft if lo < INF else INF


@_jit_fma
def _soft_step_store(old2, old1, new, dv, gamma, inv, pd, pu, lanes):
    """``_soft_step`` that also gives the two stored values of each lane (``pd``, ``pu`` (BLOCK,): see
    ``_skewed_rows``), lanes 0 .. lanes-1. A step whose lanes are all ``_far_apart`` stores the hard choice (terms 0 instead of
    <= 3.1e-17, which changes the alignment by less than 1e-16 relative; the value is the same bit for bit)."""
    if _far_apart(old2, old1, inv, lanes):
        for q in range(lanes):
            a = old2[q]
            b = old1[q]
            c = old1[q + 1]
            lo_ab = min(a, b)
            new[q + 1] = dv[q] + min(lo_ab, c)
            pd[q] = -0.0 if a <= b else 0.0
            pu[q] = -0.0 if c < lo_ab else 0.0
        return
    for q in range(lanes):
        a = old2[q]
        b = old1[q]
        c = old1[q + 1]
        lo, e1, e2 = _soft_terms(a, b, c, inv)
        soft = dv[q] + (lo - gamma * log_small(1.0 + (e1 + e2)))
        new[q + 1] = soft if lo < INF else INF
        # stored: the two non-minimal terms, signs = the order bits (see _decode_probs)
        pd[q] = -e1 if a <= b else e1
        pu[q] = -e2 if c < min(a, b) else e2


@_jit_fma
def _skewed_rows(dsk, kb, above, below, gamma, psk, store):
    """Rows i0 .. i0+kb-1 of R (kb <= BLOCK) in one skewed sweep: lane q handles cell (i0+q, t-q) at step
    t, so the BLOCK cells of a step are independent and their soft minima vectorise.

    Lane values live at index q + 1 of three rotating (BLOCK + 1,) buffers (steps t, t-1, t-2); index 0 is
    the row above (R[i0-1, s+1] at step s), so up / left / diag are plain shifted loads.
    ``above`` (n+1,): R[i0-1, j-1] at index j (index 0 is the virtual column R[i0-1, -1]: 0 for i0 == 0,
    else +inf). ``below`` (n+1,): receives row i0+kb-1 in the same convention. ``store``: also write into
    ``psk`` (T, 2, BLOCK) what gives the probability of each predecessor (diag, up, left) of every cell
    under the soft minimum (gamma = 0: the hard choice; ties: diag, up, left; a missing predecessor has
    probability 0): the two non-minimal terms, encoded as ``_decode_probs`` reads them.
    """
    n = above.shape[0] - 1
    inv = 1.0 / gamma if gamma > 0.0 else 0.0
    new = np.full(BLOCK + 1, INF)
    old1 = np.full(BLOCK + 1, INF)  # step t-1
    old2 = np.full(BLOCK + 1, INF)  # step t-2
    old2[0] = above[0]
    old1[0] = above[1]
    below[0] = INF
    # a partial block (the last one) sweeps only its kb lanes (rounded up to 8) and the n + kb - 1 steps
    # that hold its cells; the backward pass of the alignment reads no other stored value
    lanes = block_lanes(kb)
    for t in range(n + kb - 1):
        dv = dsk[t]
        if gamma > 0.0 and store:
            pt = psk[t]
            _soft_step_store(old2, old1, new, dv, gamma, inv, pt[0], pt[1], lanes)
        elif gamma > 0.0:
            _soft_step(old2, old1, new, dv, gamma, inv, lanes)
        else:
            for q in range(lanes):
                a = old2[q]
                b = old1[q]
                c = old1[q + 1]
                lo = min(min(a, b), c)
                new[q + 1] = dv[q] + lo
            if store:
                pt = psk[t]
                for q in range(lanes):
                    # both terms 0: the order bits alone give the hard choice (ties: diag, up, left)
                    pt[0, q] = -0.0 if old2[q] <= old1[q] else 0.0
                    pt[1, q] = -0.0 if old1[q + 1] < min(old2[q], old1[q]) else 0.0
        new[0] = above[t + 2] if t + 2 <= n else INF
        j = t - (kb - 1)
        if 0 <= j < n:
            below[j + 1] = new[kb]
        old2, old1, new = old1, new, old2


@jit
def _skewed_sweep(query, pack, metric, w, gamma, psk, store):
    """All rows of R, BLOCK rows at a time; returns the last row (n+1,) (index 0 is the virtual column).
    ``store``: also write the predecessor probabilities into ``psk`` (blocks, T, 3, BLOCK)."""
    m, d = query.shape
    n = pack.shape[2]
    T = n + BLOCK - 1
    hist, qstat, comom = _new_state(d, n, metric, w)
    dsk = np.zeros((T, BLOCK))
    dblk = np.zeros((BLOCK, n if metric == WINDOWED_PEARSON else 0))
    xblk = np.zeros((d, BLOCK))
    ypad = np.zeros((d, n + 2 * BLOCK))
    if metric != WINDOWED_PEARSON:
        for k in range(d):
            for j in range(n):
                ypad[k, BLOCK + n - 1 - j] = pack[0, k, j]
    above = np.full(n + 1, INF)
    above[0] = 0.0
    below = np.empty(n + 1)
    for b in range((m + BLOCK - 1) // BLOCK):
        i0 = b * BLOCK
        kb = min(BLOCK, m - i0)
        _skewed_distances(query, i0, kb, pack, metric, w, hist, qstat, comom, dblk, xblk, ypad, dsk)
        _skewed_rows(dsk, kb, above, below, gamma, psk[b] if store else psk[0], store)
        above, below = below, above
    return above


def alignment_scratch(m, n):
    """Scratch for ``soft_dtw_alignment``: (blocks, n + BLOCK - 1, 2, BLOCK)."""
    return np.empty(((m + BLOCK - 1) // BLOCK, n + BLOCK - 1, 2, BLOCK))


@_inline
def _decode_probs(s1, s2):
    """(P_diag, P_up, P_left) of a cell from its two stored values.

    The soft minimum's terms are exp(-(x - min) / gamma) for x = diag, up, left: the minimum's is 1, the
    other two are e1 (the larger of diag and up) and e2 (the larger of min(diag, up) and left), 0 for an
    infinite predecessor. Stored: s1 = e1 with the sign bit set when diag <= up, s2 = e2 with the sign bit
    set when left < min(diag, up) (e1 = e2 = 0 with the same bits: gamma = 0's hard choice).
    """
    a_low = math.copysign(1.0, s1) < 0.0
    c_low = math.copysign(1.0, s2) < 0.0
    e1 = abs(s1)
    e2 = abs(s2)
    e_lo_ab = e2 if c_low else 1.0
    ec = 1.0 if c_low else e2
    ea = e_lo_ab if a_low else e1
    eb = e1 if a_low else e_lo_ab
    inv_tot = 1.0 / (ea + eb + ec)
    return ea * inv_tot, eb * inv_tot, ec * inv_tot


# --------------------------------------------------------------------------------------------------
# distances
# --------------------------------------------------------------------------------------------------
#: first plane of the windowed Pearson pack's de-interleaved rows (see ``wp_reference_pack``)
WP_ROWS = 6


@_inline
def _wp_row_length(n, w):
    """Length of the windowed Pearson pack's de-interleaved rows: the columns j = r, r + w, r + 2 w, ...
    (ceil(n / w) at most) share a row; a row holds one value more, for the taps reaching one step before
    the reference's start (``wp_reference_pack``)."""
    return (n + w - 1) // w + 1


@jit
def wp_reference_pack(ref, w):
    """Prepare a reference (n, d) for the windowed Pearson distance (direct two-pass window stats).

    Planes 0-5: see the module docstring. Planes ``WP_ROWS`` on, read as one (d, S) array: for each dimension
    2 w de-interleaved rows of ``_wp_row_length`` values, row q from offset q * length: row r < w holds
    b~[r + m w] (m = 0 .. length-1) for the reference padded in front with w copies of its first sample
    (b~[u] = b[max(u - w, 0)], clamped at the end), row w + r holds mb[r + m w] (clamped); the exact
    co-moments of the columns j = r (mod w) read contiguous runs of them (``_exact_columns``).
    """
    n, d = ref.shape
    length = _wp_row_length(n, w)
    planes = WP_ROWS + (2 * w * length + n - 1) // n
    pack = np.zeros((planes, d, n))
    rows = pack[WP_ROWS:].reshape((d, -1))
    for k in range(d):
        for j in range(n):
            m = 0.0
            for t in range(w):
                m += ref[max(j - t, 0), k]
            m /= w
            v = 0.0
            for t in range(w):
                e = ref[max(j - t, 0), k] - m
                v += e * e
            v /= w - 1
            pack[0, k, j] = ref[j, k]
            pack[1, k, j] = m
            pack[2, k, j] = 1.0 / ((w - 1) * math.sqrt(v + VAR_EPS))
        for j in range(n):
            mb_prev = pack[1, k, j - 1] if j > 0 else ref[0, k]
            b_in = ref[j, k]
            b_out = ref[max(j - w, 0), k]
            pack[3, k, j] = b_in - mb_prev
            pack[4, k, j] = b_out - mb_prev
            pack[5, k, j] = (b_in - b_out) / w
        for q in range(2 * w):
            for m in range(length):
                if q < w:
                    value = ref[min(max(q + m * w - w, 0), n - 1), k]
                else:
                    value = pack[1, k, min(q - w + m * w, n - 1)]
                rows[k, q * length + m] = value
    return pack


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


@_inline
def _tap(hist, slot, t, w, k, ma):
    """Tap t (0: newest) of dimension k of the query window held in the ring buffer ``hist`` (newest sample at
    row ``slot``), centred on its mean ``ma``."""
    h = slot - t
    return hist[h if h >= 0 else h + w, k] - ma


@_inline
def _exact_columns(hist, qstat, pack, cur, w, slot, r, acc):
    """Exact co-moments of the columns j = r + m w (0 <= r < w) into ``cur`` (d, n): for each, the sum over
    the taps t = 0 .. w-1, in that order, of win[t] (b_{max(j-t, 0)} - mb_j), win the centred query window
    newest first (``_tap``; the newest sample at row ``slot`` of the ring buffer). All the columns of one
    residue at once, from the pack's de-interleaved rows (``wp_reference_pack``): a vectorised loop over the
    columns, two taps per pass, each column with its own sum in the same order (the same bits as one column
    at a time). Tap t reads row r - t from column 1 on (t <= r), else row r - t + w from column 0. ``acc``
    (>= ceil(n / w),): scratch."""
    d, n = cur.shape
    if r >= n:
        return
    length = _wp_row_length(n, w)
    cols = length - 1
    cnt = cols if r + (cols - 1) * w < n else cols - 1
    rows = pack[WP_ROWS:].reshape((d, -1))
    o_mb = (w + r) * length
    for k in range(d):
        ma = qstat[0, k]
        rk = rows[k]
        for m in range(cnt):
            acc[m] = 0.0
        for lo, hi, o in ((0, r + 1, r * length + 1), (r + 1, w, (w - 1) * length)):
            # taps lo .. hi-1 read consecutive rows downwards, from offset o
            t = lo
            while t + 1 < hi:
                w0 = _tap(hist, slot, t, w, k, ma)
                w1 = _tap(hist, slot, t + 1, w, k, ma)
                _two_taps(acc, rk, np.uint64(o), np.uint64(o - length), np.uint64(o_mb), w0, w1, cnt)
                o -= 2 * length
                t += 2
            if t < hi:
                _two_taps(acc, rk, np.uint64(o), np.uint64(o), np.uint64(o_mb), _tap(hist, slot, t, w, k, ma), 0.0,
                          cnt)
        for m in range(cnt):
            cur[k, r + m * w] = acc[m]


@_inline
def _two_taps(acc, rk, u0, u1, um, w0, w1, cnt):
    """acc[m] <- (acc[m] + w0 (rk[u0 + m] - rk[um + m])) + w1 (rk[u1 + m] - rk[um + m]) for m < cnt (w1 = 0: one
    tap; adding the zero w1 (...) changes no value)."""
    for m in range(cnt):
        u = np.uint64(m)
        mb = rk[um + u]
        acc[m] = (acc[m] + w0 * (rk[u0 + u] - mb)) + w1 * (rk[u1 + u] - mb)


#: windows up to this many samples: every co-moment and the query window's mean and sum of squares computed
#: directly at every step (O(n w d)); the slide's rounding, amplified by a near-constant window's normaliser, is
#: worst at small w. At w = 2 / 3 the direct step costs 1.0x / 1.1-1.2x the slide's, at w = 4 / 5 1.2-1.4x /
#: 1.3-1.55x (benchmarks/RESULTS.md, "WP small windows: direct co-moments")
WP_DIRECT_MAX = 3


@jit
def distance_step(x, i, pack, metric, w, hist, qstat, comom, dist):
    """Fill ``dist`` (n,) with delta(a_i, b_j) for the i-th query sample ``x`` (d,).

    Windowed Pearson: O(n d) by sliding co-moments along the diagonals of the (query, reference) window
    grid (C[i, j] from C[i-1, j-1]); at step i the co-moments of the columns j = 2 i (mod w), i.e. of the
    diagonals j - i = i (mod w), are recomputed exactly (``_exact_columns``, n / w columns: cost O(n d) per
    step). The diagonal residue due cycles through all w residues in w steps, so every diagonal restarts
    from an exact value at least every w steps (or starts exactly, 0 at column 0 or at step 0, fewer than w
    steps before): each distance carries at most w - 1 slide steps of rounding, whatever the stream's
    length. The query window's mean and sum of squares are recomputed exactly every w steps (i = 0 mod w).
    Windows of at most ``WP_DIRECT_MAX`` samples slide nothing: every step computes all the co-moments
    (``_exact_columns`` for every residue) and the query window's statistics directly, O(n w d).
    Allocates nothing (``online_update``).
    """
    d = pack.shape[1]
    n = pack.shape[2]
    if metric != WINDOWED_PEARSON:
        if d == 3:  # hand positions: one fused pass (same operations in the same order as below)
            b0 = pack[0, 0]
            b1 = pack[0, 1]
            b2 = pack[0, 2]
            x0 = x[0]
            x1 = x[1]
            x2 = x[2]
            for j in range(n):
                t0 = x0 - b0[j]
                t1 = x1 - b1[j]
                t2 = x2 - b2[j]
                sq = 0.0 + t0 * t0
                sq += t1 * t1
                sq += t2 * t2
                dist[j] = math.sqrt(sq) if metric == EUCLIDEAN else sq
            return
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
    elif w <= WP_DIRECT_MAX:  # small windows: every co-moment direct (see the docstring)
        for k in range(d):
            hist[slot, k] = x[k]
        _exact_query_stats(hist, qstat, w)
        for r in range(w):
            _exact_columns(hist, qstat, pack, cur, w, slot, r, dist)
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
        _exact_columns(hist, qstat, pack, cur, w, slot, 2 * slot % w, dist)
    if d == 3:  # hand positions: one fused pass (same operations in the same order as below)
        sa0 = 1.0 / math.sqrt(max(qstat[1, 0], 0.0) / (w - 1) + VAR_EPS)
        sa1 = 1.0 / math.sqrt(max(qstat[1, 1], 0.0) / (w - 1) + VAR_EPS)
        sa2 = 1.0 / math.sqrt(max(qstat[1, 2], 0.0) / (w - 1) + VAR_EPS)
        c0 = cur[0]
        c1 = cur[1]
        c2 = cur[2]
        s0 = pack[2, 0]
        s1 = pack[2, 1]
        s2 = pack[2, 2]
        for j in range(n):
            v = 3.0 - c0[j] * s0[j] * sa0
            v -= c1[j] * s1[j] * sa1
            v -= c2[j] * s2[j] * sa2
            dist[j] = v
        return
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
def wp_direct_row(window, ref, w):
    """Direct windowed Pearson between one padded query window (w, d) and every reference window."""
    n, d = ref.shape
    out = np.empty(n)
    for j in range(n):
        total = 0.0
        for k in range(d):
            ma = 0.0
            mb = 0.0
            for t in range(w):
                ma += window[t, k]
                mb += ref[max(j - w + 1 + t, 0), k]
            ma /= w
            mb /= w
            cab = 0.0
            caa = 0.0
            cbb = 0.0
            for t in range(w):
                ea = window[t, k] - ma
                eb = ref[max(j - w + 1 + t, 0), k] - mb
                cab += ea * eb
                caa += ea * ea
                cbb += eb * eb
            total += 1.0 - (cab / (w - 1)) / math.sqrt(
                (caa / (w - 1) + VAR_EPS) * (cbb / (w - 1) + VAR_EPS)
            )
        out[j] = total
    return out


@jit
def distance_matrix(query, pack, metric, w, out):
    """Full distance matrix into ``out`` (m, n), row by row with the streaming distance."""
    m, d = query.shape
    n = pack.shape[2]
    hist, qstat, comom = _new_state(d, n, metric, w)
    for i in range(m):
        distance_step(query[i], i, pack, metric, w, hist, qstat, comom, out[i])
    return out


@jit
def _new_state(d, n, metric, w):
    if metric == WINDOWED_PEARSON:
        return np.zeros((w, d)), np.zeros((2, d)), np.zeros((2, d, n))
    return np.zeros((0, d)), np.zeros((2, 0)), np.zeros((2, 0, 0))


# --------------------------------------------------------------------------------------------------
# streams: open-end alignment
# --------------------------------------------------------------------------------------------------
#: header of an online stream's flat state: n, d, pack planes, metric, window, step, argmin, gamma (small
#: integers and the step count are exact in float64)
HEADER = 8
_STEP = 5
_ARGMIN = 6


def new_online_state(pack, metric, w, gamma):
    """The flat float64 state of one online stream at step 0 (layout: ``_state_views``): the kernels get
    one array per call instead of five (numba unboxes each argument on every call)."""
    planes, d, n = pack.shape
    extra = w * d + 2 * d + 2 * d * n if metric == WINDOWED_PEARSON else 0
    state = np.zeros(HEADER + planes * d * n + 7 * n + extra)
    state[:HEADER] = (n, d, planes, metric, w, 0, 0, gamma)
    state[HEADER:HEADER + planes * d * n] = pack.ravel()
    o = HEADER + planes * d * n
    state[o:o + 2 * n] = INF  # dist and row before the first sample
    return state


@_inline
def _state_views(state):
    """(pack (P, d, n), dist (n,), row (n,), work (5 n,), hist, qstat, comom) as views of the flat state
    ``new_online_state`` made: header, pack, dist, row, work, then the windowed Pearson's stream state
    (zero-size arrays for the Euclidean metrics)."""
    n = int(state[0])
    d = int(state[1])
    planes = int(state[2])
    metric = int(state[3])
    w = int(state[4])
    o = HEADER + planes * d * n
    pack = state[HEADER:o].reshape((planes, d, n))
    dist = state[o:o + n]
    row = state[o + n:o + 2 * n]
    work = state[o + 2 * n:o + 7 * n]
    o += 7 * n
    if metric == WINDOWED_PEARSON:
        hist = state[o:o + w * d].reshape((w, d))
        o += w * d
        qstat = state[o:o + 2 * d].reshape((2, d))
        o += 2 * d
        comom = state[o:o + 2 * d * n].reshape((2, d, n))
    else:  # empty views sliced from the pack (a reshape costs a helper call; ~20 ns each per update)
        hist = pack[0, 0:0]
        qstat = pack[0, 0:0]
        comom = pack[0:0]
    return pack, dist, row, work, hist, qstat, comom


@jit
def stream(query, i0, center, pack, metric, w, gamma, hist, qstat, comom, dist, row, work, out):
    """Feed ``query`` (k, d) into a stream whose next step index is ``i0``; argmins into ``out`` (k,)."""
    for i in range(query.shape[0]):
        distance_step(query[i], i0 + i, pack, metric, w, hist, qstat, comom, dist)
        center = dtw_row(dist, row, i0 + i == 0, gamma, True, center, work)
        out[i] = center


def _without_runtime(signature: str) -> Any:
    """``njit(signature, cache=True, error_model="numpy", _nrt=False)``; ``_nrt`` is a private numba option,
    so a numba that no longer knows it compiles the function with its runtime instead (the same results,
    ~0.05-0.3 us more per call)."""
    def wrap(func: Any) -> Any:
        try:
            return njit(signature, cache=True, error_model="numpy", _nrt=False)(func)
        except KeyError as exc:  # numba: "Unrecognized options: {'_nrt'} ..."
            if "_nrt" not in str(exc):
                raise
            return njit(signature, cache=True, error_model="numpy")(func)
    return wrap


# one signature (C-contiguous, writeable float64): an argument of any other type raises TypeError at the
# call instead of compiling another specialisation, so ``OnlineOSDTW.update`` needs no type check of its
# own on the fast path. ``_nrt=False`` (numba's option for compiling without its runtime): the two arrays are
# unboxed without a meminfo each (a malloc and a free per call) and no view of the state is reference-counted
# (atomic increments and decrements, ~0.3 us a call with the windowed Pearson); the call tree allocates nothing
@_without_runtime("int64(float64[::1], float64[::1])")
def online_update(x, state):
    """One step of Algorithm 2 on the flat ``state`` (``new_online_state``); returns the argmin of the new
    (rebased) row, -1 when ``x`` holds a NaN or a magnitude above ``MAX_ABS``, -2 when ``x`` is not of
    shape (d,) (state untouched on both)."""
    pack, dist, row, work, hist, qstat, comom = _state_views(state)
    d = pack.shape[1]
    if x.shape[0] != d:
        return -2
    for k in range(d):
        if not abs(x[k]) <= MAX_ABS:
            return -1
    i = int(state[_STEP])
    distance_step(x, i, pack, int(state[3]), int(state[4]), hist, qstat, comom, dist)
    j = dtw_row(dist, row, i == 0, state[7], True, int(state[_ARGMIN]), work)
    state[_STEP] = i + 1
    state[_ARGMIN] = j
    return j


@jit
def online_stream(query, state, out):
    """``online_update`` for every row of ``query`` (k, d), k >= 1 (validated by the caller); argmins into
    ``out``."""
    pack, dist, row, work, hist, qstat, comom = _state_views(state)
    i0 = int(state[_STEP])
    stream(query, i0, int(state[_ARGMIN]), pack, int(state[3]), int(state[4]), state[7], hist, qstat, comom, dist,
           row, work, out)
    state[_STEP] = i0 + query.shape[0]
    state[_ARGMIN] = out[query.shape[0] - 1]


@_jit_parallel
def batch_open_end(queries, offsets, pack, metric, w, gamma):
    """Open-end argmins of many streams (concatenated in ``queries``, stream s = rows offsets[s]:offsets[s+1])
    against one reference, in parallel across streams."""
    d = queries.shape[1]
    n = pack.shape[2]
    n_streams = offsets.shape[0] - 1
    out = np.empty(queries.shape[0], dtype=np.int64)
    for s in prange(n_streams):
        a = offsets[s]
        b = offsets[s + 1]
        hist, qstat, comom = _new_state(d, n, metric, w)
        # contiguous copies keep `stream` on its one C-layout specialisation (and vectorised)
        q = np.ascontiguousarray(queries[a:b])
        o = np.empty(b - a, dtype=np.int64)
        stream(q, 0, 0, pack, metric, w, gamma, hist, qstat, comom, np.empty(n), np.empty(n),
               np.empty(5 * n), o)
        out[a:b] = o
    return out


# --------------------------------------------------------------------------------------------------
# offline Soft-DTW
# --------------------------------------------------------------------------------------------------
@jit
def soft_dtw_value(query, pack, metric, w, gamma):
    """R[m-1, n-1] with O(n) memory (skewed BLOCK-row sweeps)."""
    last = _skewed_sweep(query, pack, metric, w, gamma, np.empty((1, 0, 3, BLOCK)), False)
    return last[pack.shape[2]]


@jit
def _backward_step(s1, s2, wu1, wd2, wl1, wu0, wd0, wl0, esk_t, sq, lanes):
    """One step of the alignment's backward sweep (see ``soft_dtw_alignment``) over lanes 0 .. lanes-1: each
    cell's E into ``esk_t`` and its outgoing weights E P_x into ``wu0 / wd0 / wl0``; lane ``sq`` is the seed
    E[m-1, n-1] = 1 (-1: none). A function of its own, like ``_soft_step``: LLVM vectorises it better."""
    for q in range(lanes):
        v = (wu1[q + 1] + wd2[q + 1]) + wl1[q]
        # weights below 1e-250 are flushed to 0 so no product ever goes subnormal (slow on x86)
        v = v if v > E_FLUSH else 0.0
        v = 1.0 if q == sq else v
        esk_t[q] = v
        p_diag, p_up, p_left = _decode_probs(s1[q], s2[q])
        wu0[q] = v * p_up
        wd0[q] = v * p_diag
        wl0[q] = v * p_left


@jit
def soft_dtw_alignment(query, pack, metric, w, gamma, prob, e):
    """Expected alignment into ``e`` (m, n); returns the value R[m-1, n-1]. ``prob``: scratch from
    ``alignment_scratch(m, n)`` (buffers come from the caller: NumPy reuses large blocks, where NRT would
    fault in fresh pages).

    The forward sweep stores what gives the probability P_x(i, j) of each predecessor x of every cell
    under the soft minimum (``_decode_probs``; skewed layout: ``prob[b, t, :, q]`` is cell
    (b BLOCK + q, t - q)); Cuturi & Blondel's
    backward recursion is then
    E[i, j] = E[i+1, j] P_up(i+1, j) + E[i+1, j+1] P_diag(i+1, j+1) + E[i, j+1] P_left(i, j+1),
    E[m-1, n-1] = 1, swept backwards over the same skewed blocks (bottom block first, lane q = row
    b BLOCK + q, steps t descending), so a step's BLOCK cells are independent. ``wu / wd / wl`` hold each
    cell's outgoing weights E P_x (index q: lane q; index BLOCK: row 0 of the block below). For gamma = 0
    the probabilities are the hard choices, so E is the 0/1 indicator of the backtracked classic DTW path.
    """
    m = query.shape[0]
    n = pack.shape[2]
    T = n + BLOCK - 1
    last = _skewed_sweep(query, pack, metric, w, gamma, prob, True)
    nb = (m + BLOCK - 1) // BLOCK
    bu = np.zeros(T + BLOCK + 2)  # row below's E P_up at index BLOCK + j (zero outside 0 <= j < n)
    bd = np.zeros(T + BLOCK + 2)
    nu = np.zeros(T + BLOCK + 2)
    nd = np.zeros(T + BLOCK + 2)
    esk = np.empty((T, BLOCK))  # the block's E, skewed like prob[b]
    for b in range(nb - 1, -1, -1):
        i0 = b * BLOCK
        kb = min(BLOCK, m - i0)
        pb = prob[b]
        wu0 = np.zeros(BLOCK + 1)
        wd0 = np.zeros(BLOCK + 1)
        wl0 = np.zeros(BLOCK + 1)
        wu1 = np.zeros(BLOCK + 1)  # step t+1
        wd1 = np.zeros(BLOCK + 1)
        wl1 = np.zeros(BLOCK + 1)
        wd2 = np.zeros(BLOCK + 1)  # step t+2
        wu1[BLOCK] = bu[T]
        wd1[BLOCK] = bd[T]
        wd2[BLOCK] = bd[T + 1]
        seed = n + kb - 2 if b == nb - 1 else -1  # step of cell (m-1, n-1)
        lanes = block_lanes(kb)  # lanes and steps the forward sweep stored (lanes >= kb hold no cell)
        for t in range(n + kb - 2, -1, -1):
            pt = pb[t]
            esk_t = esk[t]
            sq = kb - 1 if t == seed else -1
            _backward_step(pt[0], pt[1], wu1, wd2, wl1, wu0, wd0, wl0, esk_t, sq, lanes)
            wu0[BLOCK] = bu[t]
            wd0[BLOCK] = bd[t]
            nu[BLOCK + t] = wu0[0]
            nd[BLOCK + t] = wd0[0]
            wd2, wd1, wd0 = wd1, wd0, wd2
            wu1, wu0 = wu0, wu1
            wl1, wl0 = wl0, wl1
        for q in range(kb):  # unskew the block into rows of e (contiguous writes)
            eq = e[i0 + q]
            for j in range(n):
                eq[j] = esk[q + j, q]
        bu, nu = nu, bu
        bd, nd = nd, bd
    return last[n]
