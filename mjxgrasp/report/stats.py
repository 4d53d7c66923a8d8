"""Small statistics helpers: Wilson score intervals, a paired verdict test, NaN-safe means,
grouping by object size.

Pure numpy/scipy; nothing here simulates.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import binomtest, norm, rankdata

# Sizes (m) are compared after rounding to this many decimals (1e-9 m).
SIZE_DECIMALS = 9


def z_value(confidence: float = 0.95) -> float:
    """Two-sided standard-normal quantile for `confidence` (0.95 -> 1.95996...)."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    return float(norm.ppf(0.5 + confidence / 2.0))


def wilson_interval(successes, n, confidence: float = 0.95):
    """Wilson score interval for a binomial proportion.

    successes, n: counts, scalars or broadcasting arrays with 0 <= successes <= n.
    Returns (low, high), each of the broadcast shape (numpy float64, 0-d for scalar input),
    within [0, 1]; n == 0 gives (0, 1). low is exactly 0 when successes == 0 and high exactly 1
    when successes == n.
    """
    z = z_value(confidence)
    k = np.asarray(successes, dtype=np.float64)
    m = np.asarray(n, dtype=np.float64)
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(m))):
        raise ValueError("successes and n must be finite")
    if np.any(m < 0) or np.any(k < 0) or np.any(k > m):
        raise ValueError("wilson_interval needs 0 <= successes <= n")
    k, m = np.broadcast_arrays(k, m)
    safe = np.where(m > 0, m, 1.0)
    p = k / safe
    z2 = z * z
    denom = 1.0 + z2 / safe
    center = (p + z2 / (2.0 * safe)) / denom
    half = z * np.sqrt(np.maximum(p * (1.0 - p) / safe + z2 / (4.0 * safe * safe), 0.0)) / denom
    low = np.clip(center - half, 0.0, 1.0)
    high = np.clip(center + half, 0.0, 1.0)
    low = np.where((k == 0) | (m == 0), 0.0, low)
    high = np.where((k == m) | (m == 0), 1.0, high)
    return low[()], high[()]


def rate_summary(success, confidence: float = 0.95) -> dict:
    """Success count, rate and Wilson interval of a boolean array (any shape, flattened).

    Returns {"n", "successes", "success_rate" (NaN when n == 0), "ci_low", "ci_high"}.
    """
    s = np.asarray(success).reshape(-1)
    n = int(s.size)
    k = int(np.count_nonzero(s.astype(bool)))
    low, high = wilson_interval(k, n, confidence)
    return {
        "n": n,
        "successes": k,
        "success_rate": k / n if n else float("nan"),
        "ci_low": float(low),
        "ci_high": float(high),
    }


def paired_verdicts(a, b) -> dict:
    """Two engines' verdicts on the same rollouts, a and b (N,) bool, as a paired comparison:
    {"a_only", "b_only"}: the discordant counts (a held, b not; b held, a not), and "p_value":
    McNemar's exact two-sided test of a bias between them (binomial on the discordant pairs at
    1/2; 1.0 without any). A low p says the two engines' success rates differ systematically;
    balanced disagreements on marginal rollouts leave the rates alike."""
    a, b = np.asarray(a, bool).reshape(-1), np.asarray(b, bool).reshape(-1)
    if a.shape != b.shape:
        raise ValueError(f"paired_verdicts needs verdicts of the same rollouts, got {a.shape} "
                         f"and {b.shape}")
    a_only, b_only = int(np.sum(a & ~b)), int(np.sum(b & ~a))
    n = a_only + b_only
    return {"a_only": a_only, "b_only": b_only,
            "p_value": float(binomtest(a_only, n, 0.5).pvalue) if n else 1.0}


def finite_mean(values) -> tuple[float, int]:
    """Mean of the finite entries of `values` (any shape) and the count of non-finite ones.

    The mean is NaN when no entry is finite.
    """
    a = np.asarray(values, dtype=np.float64).reshape(-1)
    ok = np.isfinite(a)
    n_bad = int(a.size - np.count_nonzero(ok))
    mean = float(a[ok].mean()) if n_bad < a.size else float("nan")
    return mean, n_bad


def finite_std(values) -> float:
    """Population standard deviation of the finite entries (NaN when none is finite)."""
    a = np.asarray(values, dtype=np.float64).reshape(-1)
    a = a[np.isfinite(a)]
    return float(a.std()) if a.size else float("nan")


def round_sizes(sizes) -> np.ndarray:
    """Sizes (..., 3) in m as float64 rounded to 1e-9 m, the canonical form used for comparison."""
    return np.round(np.asarray(sizes, dtype=np.float64), SIZE_DECIMALS)


def size_groups(sizes) -> tuple[np.ndarray, np.ndarray]:
    """Distinct object sizes of an (N, 3) array (or (N, P) shape parameters), compared at 1e-9.

    Returns (unique (K, 3) float64, sorted lexicographically by x, y, z; inverse (N,) int with
    unique[inverse] == rounded sizes).
    """
    a = np.asarray(sizes)
    s = round_sizes(a).reshape(-1, a.shape[-1] if a.ndim == 2 else 3)
    if s.shape[0] == 0:
        return np.zeros((0, s.shape[1])), np.zeros((0,), dtype=np.int64)
    unique, inverse = np.unique(s, axis=0, return_inverse=True)
    return unique, inverse.reshape(-1)


def roc_curve(score, label) -> tuple[np.ndarray, np.ndarray]:
    """ROC of `score` (N,) predicting the bool `label` (N,) (higher score = predicted True).

    Returns (false positive rate, true positive rate), both (K,) from (0, 0) to (1, 1), one point
    per distinct score threshold (ties move both rates at once). Non-finite scores are dropped.
    """
    score, label = np.asarray(score, np.float64), np.asarray(label, bool)
    keep = np.isfinite(score)
    score, label = score[keep], label[keep]
    order = np.argsort(-score, kind="stable")
    score, label = score[order], label[order]
    last = np.r_[np.flatnonzero(np.diff(score)), score.size - 1]  # end of each tie group
    tp = np.cumsum(label)[last] if score.size else np.zeros(0)
    fp = (last + 1) - tp
    pos, neg = label.sum(), (~label).sum()
    tpr = np.r_[0.0, tp / pos] if pos else np.full(tp.size + 1, np.nan)
    fpr = np.r_[0.0, fp / neg] if neg else np.full(fp.size + 1, np.nan)
    return fpr, tpr


def auc(score, label) -> float:
    """Area under the ROC curve of `score` for `label`: the probability that a random True row
    scores above a random False row, ties counting one half (the Mann-Whitney U statistic over
    n_true * n_false). NaN when either class is empty."""
    score, label = np.asarray(score, np.float64), np.asarray(label, bool)
    keep = np.isfinite(score)
    score, label = score[keep], label[keep]
    n1, n0 = int(label.sum()), int((~label).sum())
    if n1 == 0 or n0 == 0:
        return float("nan")
    ranks = rankdata(score)
    return float((ranks[label].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))
