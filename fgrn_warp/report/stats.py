"""Small statistics for the reports, in NumPy alone: a paired comparison of two
velocities per run (Table 3's recovery: after the continuation against just after the
failure), by the paired t statistic and the exact Wilcoxon signed-rank test."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Differences within this share of the earlier velocity count as no change: above the spread
# of one genome's velocity between devices (Featherstone CPU against an H100: 0.06 %).
TIE = 1e-3


@dataclass(frozen=True)
class PairedTest:
    n: int  # pairs
    rose: int  # later above earlier by more than TIE
    fell: int
    same: int  # within TIE: left out of the signed-rank test (Wilcoxon's rule)
    mean_difference: float  # later − earlier, m/s
    t: float  # paired t statistic (NaN where every difference is the same)
    df: int
    w_plus: float  # sum of the ranks of the rises
    p: float  # exact two-sided p of the signed-rank statistic (1 where nothing changed)

    def sentence(self) -> str:
        if np.isfinite(self.t):
            t = f"{self.t:.2f} (df {self.df})"
        else:
            t = "undefined (" + ("one pair" if self.n < 2 else "every difference equal") + ")"
        return (
            f"{self.rose} of {self.n} rose, {self.fell} fell, {self.same} unchanged (within {TIE:.1%}); "
            f"mean difference {self.mean_difference:+.4f} m/s, paired t {t}; "
            f"Wilcoxon signed-rank W+ = {self.w_plus:g} over {self.rose + self.fell} changed pairs, "
            f"exact two-sided p = {self.p:.3g}"
        )


def signed_rank_p(differences: np.ndarray) -> tuple[float, float]:
    """W+ and the exact two-sided p of Wilcoxon's signed-rank test of `differences`
    (none zero), tied magnitudes given their average rank: every assignment of signs
    to the ranks, counted by dynamic programming over the doubled ranks (integers)."""
    d = np.asarray(differences, dtype=np.float64)
    if d.size == 0:
        return 0.0, 1.0
    magnitude = np.round(np.abs(d), 12)  # equal up to rounding: tied
    order = np.argsort(magnitude, kind="stable")
    ranks = np.empty(d.size)
    ranks[order] = np.arange(1, d.size + 1)
    for value in np.unique(magnitude):  # ties: the average of their ranks
        ranks[magnitude == value] = ranks[magnitude == value].mean()
    doubled = np.rint(2 * ranks).astype(np.int64)
    counts = np.zeros(doubled.sum() + 1)
    counts[0] = 1.0
    for r in doubled:  # counts[s]: sign assignments whose positive ranks sum to s/2
        counts[r:] = counts[r:] + counts[:-r].copy()
    w_plus = float(ranks[d > 0].sum())
    centre = doubled.sum() / 2
    distance = abs(2 * w_plus - centre)
    sums = np.arange(counts.size)
    p = counts[np.abs(sums - centre) >= distance - 1e-9].sum() / counts.sum()
    return w_plus, float(min(1.0, p))


def paired_test(earlier, later, tie: float = TIE) -> PairedTest:
    """Later against earlier, pair by pair."""
    a, b = np.asarray(earlier, dtype=np.float64), np.asarray(later, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"paired_test: {a.shape} earlier against {b.shape} later values; give one of each per pair")
    d = b - a
    changed = np.abs(d) > tie * np.abs(a)
    n = d.size
    sd = float(np.std(d, ddof=1)) if n > 1 else float("nan")
    t = float(np.mean(d) / (sd / np.sqrt(n))) if n > 1 and sd > 0 else float("nan")
    w_plus, p = signed_rank_p(d[changed])
    return PairedTest(
        n=n,
        rose=int((changed & (d > 0)).sum()),
        fell=int((changed & (d < 0)).sum()),
        same=int((~changed).sum()),
        mean_difference=float(np.mean(d)) if n else float("nan"),
        t=t,
        df=n - 1,
        w_plus=w_plus,
        p=p,
    )


__all__ = ["TIE", "PairedTest", "paired_test", "signed_rank_p"]
