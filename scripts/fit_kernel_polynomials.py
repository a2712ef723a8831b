"""Minimax coefficients of the soft-DTW kernels' exponential and logarithm (``pace_twin/dtw/_kernels.py``).

    .venv/bin/python scripts/fit_kernel_polynomials.py    # the kernels' coefficients (exp degree 10, log 6)

A weighted Remez exchange in float64 (numpy only), for two relative-error approximations:

- ``exp_neg``: exp(x) = 1 + x + x**2 q(x) on |x| <= ln2 / 2 (the range left by a reduction by whole powers of
  two); the relative error is x**2 e**-x (q(x) - g(x)) with g(x) = (e**x - 1 - x) / x**2, so the weight is
  x**2 e**-x and the target g. The first two coefficients stay exactly 1: the error vanishes like x**2 at
  0, so a product of many factors exp(-z) with small z (the prefix sum of the online row) does not gather
  the polynomial's error factor by factor.
- the logarithm: log(y) = 2 u P(u**2) with u = (y - 1) / (y + 1), y in [1/sqrt2, sqrt2] (u**2 <= W =
  ((sqrt2 - 1) / (sqrt2 + 1))**2); P(w) = 1 + w Q(w) approximates g(w) = atanh(sqrt w) / sqrt w, whose
  relative error is w (Q(w) - h(w)) / g(w) with h = (g - 1) / w; so the weight is w / g and the target h.
  P(0) = 1 exactly: near y = 1 (most cells' sum is close to 1) the error vanishes like u**2.

Targets are summed from their Taylor series (exact to an ulp on these short ranges; no cancellation), so
float64 is enough for the errors fitted here (>= 1e-16: the degrees are chosen for the kernels' 1e-12
equivalence budget, see the module docstring of ``_kernels``). Chebyshev-like initial references, then
the exchange until the levelled error and the grid maximum agree to 1 %. The coefficients are printed
as ``repr`` floats (what the kernels hold); the errors printed are of the rounded coefficients, evaluated
in float64 (``tests/test_dtw_kernels_accuracy.py`` measures the compiled kernels themselves).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

LN2 = math.log(2.0)
SQRT2 = math.sqrt(2.0)
W_MAX = ((SQRT2 - 1.0) / (SQRT2 + 1.0)) ** 2


def exp_target(x: np.ndarray) -> np.ndarray:
    """g(x) = (e**x - 1 - x) / x**2 = sum_k x**k / (k + 2)!."""
    out = np.zeros_like(x)
    for k in range(30, -1, -1):
        out = out * x + 1.0 / math.factorial(k + 2)
    return out


def exp_weight(x: np.ndarray) -> np.ndarray:
    return x * x * np.exp(-x)


def log_target(w: np.ndarray) -> np.ndarray:
    """h(w) = (atanh(sqrt w) / sqrt w - 1) / w = sum_{k >= 1} w**(k - 1) / (2k + 1)."""
    out = np.zeros_like(w)
    for k in range(40, 0, -1):
        out = out * w + 1.0 / (2 * k + 1)
    return out


def log_weight(w: np.ndarray) -> np.ndarray:
    return w / (1.0 + w * log_target(w))


def remez(target, weight, lo: float, hi: float, degree: int, grid: int = 200_001, iters: int = 40):
    """Coefficients c[0..degree] (monomials in x) of the q minimising max |weight (q - target)| on [lo, hi],
    and that maximum on a dense grid (float64, the rounded coefficients)."""
    scale = max(abs(lo), abs(hi))
    m = degree + 2
    xs = np.linspace(lo, hi, grid)
    xs = xs[weight(xs) > 0.0]  # the weight vanishes at 0 (the error is exactly 0 there)
    ref = 0.5 * (lo + hi) + 0.5 * (hi - lo) * np.cos(np.pi * (m - 1 - np.arange(m)) / (m - 1))
    ref = np.clip(ref, xs[0], xs[-1])
    ref[np.abs(ref) < 1e-3 * scale] = 1e-3 * scale
    coef = np.zeros(degree + 1)
    for _ in range(iters):
        s = ref / scale
        a = np.empty((m, m))
        a[:, : degree + 1] = s[:, None] ** np.arange(degree + 1)
        a[:, degree + 1] = (-1.0) ** np.arange(m) / weight(ref)
        sol = np.linalg.solve(a, target(ref))
        coef = sol[: degree + 1] / scale ** np.arange(degree + 1)
        level = abs(sol[-1])
        err = weight(xs) * (np.polynomial.polynomial.polyval(xs, coef) - target(xs))
        # alternating extrema: one per run of equal sign, the largest of each run
        sign = np.sign(err)
        runs = np.flatnonzero(np.diff(sign) != 0) + 1
        bounds = np.concatenate([[0], runs, [len(xs)]])
        ext = np.array([b0 + int(np.argmax(np.abs(err[b0:b1]))) for b0, b1 in zip(bounds[:-1], bounds[1:])])
        ext = list(ext)
        while len(ext) > m:  # drop the smallest extremum, then merge neighbours of one sign (keep the larger)
            del ext[int(np.argmin(np.abs(err[ext])))]
            k = 0
            while k + 1 < len(ext):
                if sign[ext[k]] == sign[ext[k + 1]]:
                    del ext[k if abs(err[ext[k]]) < abs(err[ext[k + 1]]) else k + 1]
                else:
                    k += 1
        peak = float(np.abs(err).max())
        if len(ext) == m:
            ref = xs[ext]
        if peak <= 1.01 * level:
            break
    coef = np.array([float(c) for c in coef])
    err = weight(xs) * (np.polynomial.polynomial.polyval(xs, coef) - target(xs))
    return coef, float(np.abs(err).max())


def fit_exp(degree: int):
    """exp(x) ~ 1 + x + x**2 (c[0] + c[1] x + ...) on |x| <= ln2 / 2; ``degree`` is the total degree."""
    a = 0.5 * LN2
    return remez(exp_target, exp_weight, -a, a, degree - 2)


def fit_log(degree: int):
    """atanh(u) / u ~ 1 + w (c[0] + c[1] w + ...) on w = u**2 in [0, W_MAX]; ``degree`` in w."""
    return remez(log_target, log_weight, 0.0, W_MAX, degree - 1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--exp-degree", type=int, default=10, help="total degree of exp's polynomial (default 10)")
    ap.add_argument("--log-degree", type=int, default=6, help="degree in u**2 of the logarithm's (default 6)")
    args = ap.parse_args(argv)
    coef, err = fit_exp(args.exp_degree)
    print(f"exp(x), |x| <= ln2/2, degree {args.exp_degree}: 1 + x + x**2 q(x), max relative error {err:.3g}")
    for k, c in enumerate(coef):
        print(f"  x**{k + 2}: {float(c)!r}")
    coef, err = fit_log(args.log_degree)
    print(f"atanh(u)/u, u**2 <= {W_MAX:.6f}, degree {args.log_degree} in w = u**2: 1 + w Q(w), "
          f"max relative error {err:.3g}")
    for k, c in enumerate(coef):
        print(f"  w**{k + 1}: {float(c)!r}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
