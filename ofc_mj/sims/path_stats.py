r"""Positional variance along a path and the statistics that compare it (notes, sections 4-5).

Readings: the positional variance at step ``t`` is the trace of the 2x2
covariance of the position over trials (``ddof = 1``), ``var_t = Var p_x + Var
p_y``; it is placed along the path by the normalised arc length ``s_t`` of the
trials' mean path (``s`` from 0 at the start to 1 at the end) and resampled on
a uniform grid of ``s`` by linear interpolation.  The modulation index
(section 5) is ``(max - min) / mean`` of that resampled profile over the middle
60% of the path, ``0.2 <= s <= 0.8``.

Used by Sims 3 and 4 (:mod:`ofc_mj.sims.via_points`) and Experiment 2: the
comparisons of two profiles or of conditions (:func:`ratio_modulation`,
:func:`target_dip`, :func:`falling_trend`) and the bound on a variance's
sampling error that their thresholds use (:func:`variance_log_se`).
"""

from __future__ import annotations

import itertools

import numpy as np

from ofc_mj import validation

__all__ = [
    "MIDDLE",
    "arc_length",
    "equal_arc_points",
    "falling_trend",
    "modulation_index",
    "nearest_on_path",
    "positional_variance",
    "profile_along_path",
    "ratio_modulation",
    "target_dip",
    "variance_log_se",
]

#: Middle part of the path (normalised arc length) for the modulation index (section 5).
MIDDLE = (0.2, 0.8)


def arc_length(path) -> np.ndarray:
    """Cumulative arc length of a path (T, 2) -> (T,), starting at 0."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or path.shape[0] < 2:
        raise ValueError(f"path must have shape (T, 2) with T >= 2, got {path.shape}")
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def equal_arc_points(path, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points equally spaced in arc length along ``path`` (T, 2), ends included.

    Returns ``(points (n, 2), steps (n,))``: the points (linear interpolation
    along the path) and the 1-based steps at which the path passes nearest to
    each point (the nearest sampled position).
    """
    path = np.asarray(path, dtype=float)
    s = arc_length(path)
    if n < 2:
        raise ValueError(f"n must be >= 2 (the two ends included), got {n}")
    want = np.linspace(0.0, s[-1], n)
    # interpolate within the segment that contains each arc length
    seg = np.clip(np.searchsorted(s, want, side="right") - 1, 0, len(s) - 2)
    ds = s[seg + 1] - s[seg]
    frac = np.where(ds > 0, (want - s[seg]) / np.where(ds > 0, ds, 1.0), 0.0)
    points = path[seg] + frac[:, None] * (path[seg + 1] - path[seg])
    dist = np.linalg.norm(path[None, :, :] - points[:, None, :], axis=2)
    steps = np.argmin(dist, axis=1) + 1
    return points, steps


def nearest_on_path(path, points) -> np.ndarray:
    """The nearest point of the polyline ``path`` (T, k) to each of ``points`` (K, k)
    (hand paths, k = 2, or any state entries, as the trackers' adjustment uses it)."""
    path = np.asarray(path, dtype=float)
    pts = np.asarray(points, dtype=float)
    k_dim = path.shape[-1]
    if pts.ndim != 2 or pts.shape[1] != k_dim:
        raise ValueError(f"points must have shape (K, {k_dim}), got {pts.shape}")
    a, b = path[:-1], path[1:]
    ab = b - a
    den = np.einsum("sj,sj->s", ab, ab)
    rel = pts[:, None, :] - a[None]
    lam = np.einsum("ksj,sj->ks", rel, ab) / np.where(den > 0, den, 1.0)
    lam = np.clip(np.where(den > 0, lam, 0.0), 0.0, 1.0)
    proj = a[None] + lam[..., None] * ab[None]
    d = np.linalg.norm(proj - pts[:, None, :], axis=2)
    k = np.argmin(d, axis=1)
    return proj[np.arange(pts.shape[0]), k]


def positional_variance(positions) -> np.ndarray:
    """Trace of the positional covariance over trials: (N, T, 2) -> (T,), ddof = 1."""
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 3 or pos.shape[2] != 2 or pos.shape[0] < 2:
        raise ValueError(f"positions must have shape (N, T, 2) with N >= 2, got {pos.shape}")
    return pos.var(axis=0, ddof=1).sum(axis=1)


def profile_along_path(variance, mean_path, grid) -> np.ndarray:
    """The variance (T,) at the normalised arc lengths ``grid`` of ``mean_path`` (T, 2)."""
    s = arc_length(mean_path)
    s = s / s[-1]
    # arc length is non-decreasing; np.interp needs increasing abscissae: keep first of ties
    keep = np.concatenate([[True], np.diff(s) > 0])
    return np.interp(np.asarray(grid, dtype=float), s[keep], np.asarray(variance)[keep])


def modulation_index(profile, grid, window: tuple[float, float] = MIDDLE) -> float:
    """``(max - min) / mean`` of ``profile`` over ``window[0] <= grid <= window[1]`` (section 5)."""
    grid = np.asarray(grid, dtype=float)
    v = np.asarray(profile, dtype=float)[(grid >= window[0]) & (grid <= window[1])]
    if v.size < 2:
        raise ValueError(f"grid has {v.size} points in the window {window}; need >= 2")
    return float((v.max() - v.min()) / v.mean())




def variance_log_se(n_trials: int) -> float:
    """A bound on the standard error of ``log`` of a variance estimate from ``n_trials``.

    The sample variance of one Gaussian coordinate has relative standard error
    ``sqrt(2 / (n - 1))``; the trace of a 2x2 covariance has at most that (equal
    for one dominant direction, ``1 / sqrt(n - 1)`` for two equal ones).
    """
    n = validation.integer("n_trials", n_trials, low=2)
    return float(np.sqrt(2.0 / (n - 1)))


def ratio_modulation(profile_a, profile_b, grid,
                     window: tuple[float, float] = MIDDLE) -> tuple[float, float]:
    """``(modulation, mean)`` of the ratio ``profile_a / profile_b`` over ``window``.

    The modulation is ``(max - min) / mean`` of the ratio (the modulation index
    of the ratio profile): 0 when the two profiles differ by a constant factor
    (a uniform offset on a log scale), large when one is modulated along the
    path and the other is not.
    """
    a = np.asarray(profile_a, dtype=float)
    b = np.asarray(profile_b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"profile_a and profile_b must have one shape, got {a.shape}, {b.shape}")
    grid = np.asarray(grid, dtype=float)
    inside = (grid >= window[0]) & (grid <= window[1])
    if np.any(b[inside] <= 0):
        raise ValueError("profile_b must be positive inside the window")
    ratio = a[inside] / b[inside]
    return modulation_index(ratio, grid[inside], window), float(ratio.mean())


def target_dip(variance, target_steps) -> float:
    """Variance at the targets over the variance midway between them.

    ``mean(var at target_steps) / mean(var at the midpoints of consecutive
    target_steps)`` (1-based steps, increasing, at least two; midpoints
    rounded down): below 1 when the variance dips at the targets and grows
    between them.
    """
    v = np.asarray(variance, dtype=float)
    t = np.asarray(target_steps, dtype=int).reshape(-1)
    if t.size < 2 or np.any(np.diff(t) <= 1) or t[0] < 1 or t[-1] > v.size:
        raise ValueError(
            f"target_steps must be at least two increasing, non-adjacent steps in 1..{v.size}, "
            f"got {t.tolist()}"
        )
    mids = (t[:-1] + t[1:]) // 2
    return float(v[t - 1].mean() / v[mids - 1].mean())


def falling_trend(x, y) -> tuple[float, float | None]:
    """Spearman's rank correlation of ``y`` with ``x`` and its exact one-sided p-value.

    ``p`` is the fraction of the ``n!`` orderings of ``y`` whose rank
    correlation is at most the observed one (a falling trend; no ties
    assumed): the chance of a trend at least this strongly falling if the
    order were random.  ``p`` is None below ``n = 2``; ``n`` at most 8.
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    if x.size != y.size:
        raise ValueError(f"x and y must have one length, got {x.size}, {y.size}")
    n = x.size
    if n > 8:
        raise ValueError(f"falling_trend enumerates n! orderings: n must be <= 8, got {n}")
    if n < 2:
        return float("nan"), None
    rx = np.argsort(np.argsort(x)).astype(float)
    ry = np.argsort(np.argsort(y)).astype(float)

    def rho(r: np.ndarray) -> np.ndarray:
        return 1.0 - 6.0 * ((rx - r) ** 2).sum(axis=-1) / (n * (n * n - 1))

    observed = float(rho(ry))
    every = rho(np.array(list(itertools.permutations(range(n))), dtype=float))
    return observed, float(np.mean(every <= observed + 1e-12))
