"""Uncertainty and significance tests for evaluation results (scipy.stats).

* :func:`bootstrap_ci`: percentile bootstrap over cases (seeded) of one statistic;
  :func:`metric_cis`: the 95% intervals of the paper's five metrics from per-episode records
  (rates and reward are means of per-episode values; nav time is the mean time of the successful
  episodes of each resample, so outcome and time are resampled together, ``paired``);
* :func:`seed_interval`: t-interval of per-training-seed means (the spread over seeds);
* :func:`levene_ttest`: Levene's test for equal variances and the t-test for equal means between
  two samples (the paper's Table 2): Student's t when Levene does not reject equal variances at
  ``alpha``, Welch's t otherwise; both p-values are reported.

Every interval is ``(low, high)`` or ``None`` where it is undefined (no data, a single seed, a
nav time without successful episodes).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

#: The metrics of the paper's tables, in their order; ``failure`` = collision + timeout.
METRICS = ("success_rate", "collision_rate", "timeout_rate", "nav_time", "reward")
CONFIDENCE = 0.95
N_RESAMPLES = 2000

Interval = tuple[float, float] | None


def _check_level(confidence: float) -> None:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence: expected a level in (0, 1), got {confidence}")


def bootstrap_ci(
    data: Sequence[np.ndarray] | np.ndarray,
    statistic: Callable[..., np.ndarray],
    *,
    confidence: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
    seed: int = 0,
    paired: bool = True,
) -> Interval:
    """Percentile bootstrap interval of ``statistic`` (``scipy.stats.bootstrap``, seeded).

    ``data``: one array or a sequence of equally long arrays (resampled together when
    ``paired``); ``statistic(*arrays, axis=-1)`` must be vectorised. A degenerate sample (all
    values equal) gives the point interval; resamples where the statistic is NaN are dropped
    (e.g. a nav time of a resample without successes). ``None`` for empty data.
    """
    from scipy import stats

    _check_level(confidence)
    if n_resamples < 1:
        raise ValueError(f"n_resamples: expected >= 1, got {n_resamples}")
    arrays = (
        [np.asarray(data, dtype=np.float64)]
        if isinstance(data, np.ndarray)
        else [np.asarray(a, dtype=np.float64) for a in data]
    )
    n = arrays[0].shape[0]
    if n == 0:
        return None
    if any(a.shape != (n,) for a in arrays):
        raise ValueError(
            f"data: expected 1-d arrays of equal length, got shapes {[a.shape for a in arrays]}"
        )
    if n == 1 or all(np.all(a == a[0]) for a in arrays):
        value = float(statistic(*(a[None, :] for a in arrays), axis=-1)[0])
        return None if math.isnan(value) else (value, value)
    # Resample indices, then evaluate the statistic on the gathered arrays: handles paired data
    # and NaN-valued resamples the same way for every statistic.
    idx = np.arange(n, dtype=np.float64)

    def on_indices(i: np.ndarray, axis: int = -1) -> np.ndarray:
        j = np.asarray(i, dtype=np.int64)
        return statistic(*(a[j] for a in arrays), axis=axis)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = stats.bootstrap(
            (idx,),
            on_indices,
            n_resamples=int(n_resamples),
            vectorized=True,
            paired=paired,
            confidence_level=confidence,
            method="percentile",
            rng=np.random.default_rng(seed),
        )
    dist = np.asarray(res.bootstrap_distribution, dtype=np.float64)
    dist = dist[np.isfinite(dist)]
    if dist.size == 0:
        return None
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(dist, [alpha, 1.0 - alpha])
    return (float(low), float(high))


def _mean(x: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(x, axis=axis)


def masked_mean(mask: np.ndarray, x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Mean of ``x`` where ``mask`` is 1 (mask 0/1, ``x`` finite everywhere), NaN where the mask
    is all 0; a vectorised :func:`bootstrap_ci` statistic over paired ``(mask, x)``: e.g. nav
    time = the mean time of the successful episodes of each resample."""
    count = np.sum(mask, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, np.sum(mask * x, axis=axis) / count, np.nan)


def low_quantile(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """The 5th percentile of ``x`` (numpy's linear interpolation); a :func:`bootstrap_ci`
    statistic (e.g. the near-miss tail of the minimum separation)."""
    return np.quantile(x, 0.05, axis=axis)


def metric_cis(
    records: Iterable[Mapping[str, Any] | Any],
    *,
    confidence: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
    seed: int = 0,
) -> dict[str, Interval]:
    """Bootstrap intervals over cases of the five metrics (and ``failure_rate``).

    ``records``: episode records (``EpisodeRecord`` or their dicts: ``outcome``, ``time``,
    ``reward``). The same resamples (same seed) are used for every metric.
    """
    rows = [r if isinstance(r, Mapping) else r.to_dict() for r in records]
    outcome = np.array([r["outcome"] for r in rows], dtype=object)
    success = (outcome == "success").astype(np.float64)
    collision = (outcome == "collision").astype(np.float64)
    timeout = (outcome == "timeout").astype(np.float64)
    time = np.array([float(r["time"]) for r in rows], dtype=np.float64)
    reward = np.array([float(r["reward"]) for r in rows], dtype=np.float64)
    kw = {"confidence": confidence, "n_resamples": n_resamples, "seed": seed}
    return {
        "success_rate": bootstrap_ci(success, _mean, **kw),
        "collision_rate": bootstrap_ci(collision, _mean, **kw),
        "timeout_rate": bootstrap_ci(timeout, _mean, **kw),
        "failure_rate": bootstrap_ci(collision + timeout, _mean, **kw),
        "nav_time": bootstrap_ci((success, time), masked_mean, **kw) if success.any() else None,
        "reward": bootstrap_ci(reward, _mean, **kw),
    }


def paired_difference(
    a: Sequence[float],
    b: Sequence[float],
    *,
    confidence: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
    seed: int = 0,
) -> dict[str, Any]:
    """Mean of ``b - a`` over paired cases (the same test cases run by two planners) and its
    percentile bootstrap interval over cases; e.g. per-case success indicators give the
    difference in success rate with the case-to-case variation removed."""
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1 or x.size == 0:
        raise ValueError(
            f"samples: expected two non-empty 1-d samples of equal length, got shapes "
            f"{x.shape} and {y.shape}"
        )
    d = y - x
    ci = bootstrap_ci(d, _mean, confidence=confidence, n_resamples=n_resamples, seed=seed)
    return {"difference": float(np.mean(d)), "ci95": None if ci is None else list(ci), "n": d.size}


def paired_cells(base: float, other: float, change: dict[str, Any]) -> str:
    """``"0.930 | 0.952 | +0.022 [+0.004, +0.042]"``: two rates and their paired change
    (:func:`paired_difference`'s ``difference`` and ``ci95``), as three
    markdown cells."""
    ci = change.get("ci95")
    span = "" if ci is None else f" [{ci[0]:+.3f}, {ci[1]:+.3f}]"
    return f"{base:.3f} | {other:.3f} | {change['difference']:+.3f}{span}"


def seed_interval(values: Sequence[float | None], *, confidence: float = CONFIDENCE) -> Interval:
    """t-interval of the mean of per-seed values: ``mean +- t_{k-1} * s / sqrt(k)``.

    ``None`` entries (e.g. a seed without successful episodes for nav time) are dropped; fewer
    than two values give ``None`` (a single seed says nothing about the spread over seeds).
    """
    from scipy import stats

    _check_level(confidence)
    x = np.array([float(v) for v in values if v is not None], dtype=np.float64)
    if x.size < 2:
        return None
    mean = float(np.mean(x))
    sem = float(stats.sem(x))
    if sem == 0.0:
        return (mean, mean)
    low, high = stats.t.interval(confidence, df=x.size - 1, loc=mean, scale=sem)
    return (float(low), float(high))


def levene_ttest(
    a: Sequence[float], b: Sequence[float], *, alpha: float = 0.05, center: str = "mean"
) -> dict[str, Any]:
    """Levene's test and the t-test for equal means between samples ``a`` and ``b``.

    ``center="mean"`` is Levene's original test (``"median"`` = Brown-Forsythe). The t-test is
    Student's when Levene's p >= ``alpha`` (equal variances not rejected), else Welch's; the
    result holds both p-values and which one was used (``t_test``). Identical constant samples
    give p = NaN from scipy; they are reported as None.
    """
    from scipy import stats

    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if x.ndim != 1 or y.ndim != 1 or x.size < 2 or y.size < 2:
        raise ValueError(
            f"samples: expected two 1-d samples with >= 2 values each, got sizes "
            f"{x.size} and {y.size}"
        )
    if center not in ("mean", "median", "trimmed"):
        raise ValueError(f"center: expected 'mean', 'median' or 'trimmed', got {center!r}")

    def _p(v: float) -> float | None:
        return None if not math.isfinite(v) else float(v)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lev = stats.levene(x, y, center=center)
        # Any: scipy builds TtestResult's fields at run time, so checkers cannot see them.
        student: Any = stats.ttest_ind(x, y, equal_var=True)
        welch: Any = stats.ttest_ind(x, y, equal_var=False)
    lev_p = _p(float(lev.pvalue))
    equal_var = lev_p is None or lev_p >= alpha
    chosen = student if equal_var else welch
    return {
        "n": [int(x.size), int(y.size)],
        "mean": [float(np.mean(x)), float(np.mean(y))],
        "std": [float(np.std(x, ddof=1)), float(np.std(y, ddof=1))],
        "levene": {"statistic": _p(float(lev.statistic)), "p": lev_p, "center": center},
        "student_p": _p(float(student.pvalue)),
        "welch_p": _p(float(welch.pvalue)),
        "t_test": "student" if equal_var else "welch",
        "t_statistic": _p(float(chosen.statistic)),
        "p": _p(float(chosen.pvalue)),
        "alpha": alpha,
    }
