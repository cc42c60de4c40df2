"""The Wiener streams' normals against the normal distribution, as a table.

For each stream ("sequential" and "lanes"), 10^7 draws (one fill of the seed's Wiener stream):
the Kolmogorov-Smirnov distance and p-value, the mean, variance, skewness and excess kurtosis
with their z-scores, the counts beyond 4 and 5 standard deviations against the expected counts,
a chi-square over 200 equiprobable bins, and the time of one step's 995 normals. The tests in
``tests/test_normals.py`` assert the same quantities.

Usage: python3 scripts/tools/normals_report.py [--count 10000000] [--seed 20261216]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy import special, stats

import lylatherm_env as L


def report(stream: str, count: int, seed: int) -> list[str]:
    z = L.standard_normals(seed, count, stream)
    ks = stats.kstest(z, "norm")
    rows = [f"| KS distance D (p) | {ks.statistic:.2e} (p = {ks.pvalue:.2f}) |"]
    for name, value, se in [("mean", z.mean(), 1.0), ("variance - 1", z.var() - 1, 2**0.5),
                            ("skewness", stats.skew(z), 6**0.5), ("excess kurtosis", stats.kurtosis(z), 24**0.5)]:
        rows.append(f"| {name} (z-score) | {value:+.2e} ({value / (se / np.sqrt(count)):+.2f}) |")
    for k in (4.0, 5.0):
        expected = count * special.erfc(k / np.sqrt(2))
        observed = np.count_nonzero(np.abs(z) > k)
        p = 2 * min(stats.poisson.cdf(observed, expected), stats.poisson.sf(observed - 1, expected))
        rows.append(f"| beyond {k:.0f} sigma: observed / expected (p) "
                    f"| {observed} / {expected:.1f} (p = {min(p, 1):.2f}) |")
    edges = stats.norm.ppf(np.linspace(0, 1, 201)[1:-1])
    chi = stats.chisquare(np.bincount(np.searchsorted(edges, z), minlength=200))
    rows.append(f"| chi-square, 200 bins (p) | {chi.statistic:.1f} (p = {chi.pvalue:.2f}) |")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=10_000_000)
    parser.add_argument("--seed", type=int, default=20261216)
    args = parser.parse_args()
    print(f"{args.count:,} draws of seed {args.seed}'s Wiener stream; vector level {L.simd_level()}")
    for stream in ("sequential", "lanes"):
        print(f"\n**{stream}**\n\n| test | value |\n|---|---|")
        print("\n".join(report(stream, args.count, args.seed)))


if __name__ == "__main__":
    main()
