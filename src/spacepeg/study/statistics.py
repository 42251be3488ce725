"""The study's statistics: paired differences and rank correlations with seeded
percentile-bootstrap 95 % intervals, and the verdict rule that reads a claim off an interval."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._io import strict_json
from ..errors import ConfigurationError

VERDICT_RULE = (
    "Verdicts come from the 95 % bootstrap interval [lo, hi] of our figure. For a reduction "
    "the paper quotes as p: 'contradicted' if hi < 0 (an increase), 'not shown' if the interval "
    "contains 0, 'reproduces' if lo > 0 and hi >= p, 'same direction, smaller' if lo > 0 and "
    "hi < p; without a figure (direction only) 'reproduces' replaces the last two. For a fall "
    "from 1 to 2 to 3, the same rule on both mean differences (2 - 1 and 3 - 2; a fall is a "
    "difference below 0), the worse verdict counting. For a level (a peak above 100 N): "
    "'reproduces' if lo > 100 N, 'contradicted' if hi < 100 N, else 'not shown'."
)


# --------------------------------------------------------------------------- statistics
@dataclass(frozen=True)
class PairedComparison:
    """Treated minus reference over the seeds both have finite values for.

    Attributes:
        n: the seeds compared.
        mean, mean_ci: the mean difference and its 95 % interval [unit of the metric].
        median, median_ci: the median of the differences and its 95 % interval.
        share_improved: the share of seeds whose treated value is lower [-].
        reduction, reduction_ci: 1 - mean(treated) / mean(reference) and its interval [-]
            (the paper's arithmetic: on peak - F_d for the sudden change, raw peaks otherwise).
        treated_mean, reference_mean: the two means.
    """

    n: int
    mean: float
    mean_ci: tuple[float, float]
    median: float
    median_ci: tuple[float, float]
    share_improved: float
    reduction: float
    reduction_ci: tuple[float, float]
    treated_mean: float
    reference_mean: float

    def as_json(self) -> dict:
        """JSON-ready (NaN becomes None)."""
        return strict_json(self.__dict__)


def _interval(samples: np.ndarray) -> tuple[float, float]:
    ok = samples[np.isfinite(samples)]
    if ok.size == 0:
        return (float("nan"), float("nan"))
    lo, hi = np.percentile(ok, [2.5, 97.5])
    return (float(lo), float(hi))


def paired_comparison(
    treated: ArrayLike, reference: ArrayLike, *, seed: int = 0, resamples: int = 2000
) -> PairedComparison:
    """Paired statistics of treated - reference with percentile-bootstrap 95 % intervals.

    Args:
        treated, reference: one value per seed, same seed order, shape (n,); pairs with a
            NaN on either side are left out.
        seed: seeds the bootstrap's resampling of the seeds.
        resamples: bootstrap resamples (>= 100).
    """
    t, r = np.asarray(treated, float), np.asarray(reference, float)
    if t.shape != r.shape or t.ndim != 1:
        raise ConfigurationError(
            f"treated {t.shape} and reference {r.shape} must be vectors of the same length"
        )
    if int(resamples) < 100:
        raise ConfigurationError(f"resamples = {resamples} must be >= 100")
    ok = np.isfinite(t) & np.isfinite(r)
    t, r = t[ok], r[ok]
    n = int(t.size)
    if n == 0:
        nan, pair = float("nan"), (float("nan"), float("nan"))
        return PairedComparison(0, nan, pair, nan, pair, nan, nan, pair, nan, nan)
    d = t - r
    idx = np.random.default_rng(int(seed)).integers(0, n, (int(resamples), n))
    with np.errstate(divide="ignore", invalid="ignore"):
        red = 1.0 - t[idx].mean(axis=1) / r[idx].mean(axis=1)
        reduction = 1.0 - t.mean() / r.mean()
    return PairedComparison(
        n=n,
        mean=float(d.mean()),
        mean_ci=_interval(d[idx].mean(axis=1)),
        median=float(np.median(d)),
        median_ci=_interval(np.median(d[idx], axis=1)),
        share_improved=float(np.mean(d < 0)),
        reduction=float(reduction),
        reduction_ci=_interval(red),
        treated_mean=float(t.mean()),
        reference_mean=float(r.mean()),
    )


def _ranks(x: np.ndarray) -> np.ndarray:
    from scipy.stats import rankdata

    return rankdata(x, axis=-1)


def rank_correlation(
    x: ArrayLike, y: ArrayLike, *, seed: int = 0, resamples: int = 2000
) -> tuple[float, tuple[float, float], int]:
    """Spearman's rank correlation of x and y and its bootstrap 95 % interval (pairs resampled).

    Returns:
        (rho, (lo, hi), n): NaN pairs are left out.
    """
    xs, ys = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(xs) & np.isfinite(ys)
    xs, ys = xs[ok], ys[ok]
    n = int(xs.size)
    if n < 3:
        return float("nan"), (float("nan"), float("nan")), n

    def rho(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        ra, rb = _ranks(a), _ranks(b)
        ra = ra - ra.mean(axis=-1, keepdims=True)
        rb = rb - rb.mean(axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.sum(ra * rb, axis=-1) / np.sqrt(np.sum(ra**2, -1) * np.sum(rb**2, -1))

    idx = np.random.default_rng(int(seed)).integers(0, n, (int(resamples), n))
    return float(rho(xs, ys)), _interval(rho(xs[idx], ys[idx])), n


def verdict(ci: tuple[float, float], paper_figure: float | None = None) -> str:
    """`VERDICT_RULE` for a reduction (or, with ``paper_figure=None``, a direction).

    Args:
        ci: the 95 % interval (lo, hi) of our reduction [-] (positive: lower than the reference).
        paper_figure: the paper's reduction p [-], or None for a claim of direction only.
    """
    lo, hi = ci
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "not shown"
    if hi < 0:
        return "contradicted"
    if lo <= 0:
        return "not shown"
    if paper_figure is None or hi >= paper_figure:
        return "reproduces"
    return "same direction, smaller"


def _level_verdict(ci: tuple[float, float], level: float) -> str:
    lo, hi = ci
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "not shown"
    if lo > level:
        return "reproduces"
    if hi < level:
        return "contradicted"
    return "not shown"


_ORDER = ["reproduces", "same direction, smaller", "not shown", "contradicted"]


def _worse(*verdicts: str) -> str:
    return max(verdicts, key=_ORDER.index)
