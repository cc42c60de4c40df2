#!/usr/bin/env python3
"""Where the guarantee is real: a search of the configurations for points where ``certify``
reports ``"certified"`` (issue 46, item 3).

The level comes from the package's own ``certify`` (``docs/model.md``, section 3.2): the whole
gain condition ``b0 >= b2 + rho(s0)`` with the network's remainder bound ``rho0``, the set ``S``,
the step condition. Nothing here re-evaluates the condition; the script only chooses the
configurations and reads the certificate's fields (the parts of ``rho(s0)`` it prints are the
certificate's own ``a0, a1, a2``, ``s0`` and ``x_d_bar``, and are checked to add up to its
``remainder_term``).

1. For each architecture (hidden layers x width) and each ``theta_bar`` of a coarse grid, every
   combination of ``ke``, ``sigma``, ``b2`` (``certificate_rate``, as a fraction of
   ``min(ke, sigma)/2``) and ``gamma`` of a grid, under the S2 law at ``kT = 0.03``; then a
   bisection on ``log theta_bar`` between the largest certified and the smallest failing value.
2. Each certified point twice: under the default assumption ``eps_bar = 0`` (the ideal network
   reproduces ``f``), and **honestly**: ``eps_bar`` set to the engine's a-priori bound of
   ``|f|`` over ``Omega = {|x| <= domain_radius + x_d_bar}`` (``drift_bound`` at that
   ``state_bound``), the error of ``theta* = 0``, which bounds the ideal network's error from above.
   Only the honest level is a guarantee without an assumption on the fit.
3. At the best honest point of each architecture, the certified ``kT`` range (bisection on the
   level) under S2 and under S4's law (``ctheta = 0.01``, where ``kT`` enters ``b0``).
4. Tracking there: the certified configurations run (S2, ``kT = 0.03``, the paper's 30 s) on the
   held-out seeds beside the paper preset, with the Kaiming draw scaled into the ball
   ``|theta| <= theta_bar`` (the premise of the certificate's ``|theta~(0)|``).

    nice python3 scripts/studies/certified_search.py [--seeds 16] [--t-f 30] [--short]
        [--out docs/data/certified_search]

Writes ``OUT/certified_search.json``, ``.md`` and ``.png`` together (atomically).
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

import lylatherm_env as L
from lylatherm_env.outputs import atomic_directory, check_destination, write_json
from lylatherm_env.settings import FIRST_HELD_OUT_SEED
from lylatherm_env.statistics import format_summary, summarize

FULL = {"archs": [(0, 10)] + [(h, w) for h in (1, 2, 3, 5, 9) for w in (2, 5, 10)],
        "theta_bars": [0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0], "bisections": 6,
        "k_e": [100.0, 300.0, 1000.0, 3000.0, 9000.0],
        "sigma": [1e-3, 0.1, 1.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0, 9000.0],
        "b2_fraction": [0.01, 0.03, 0.1, 0.3, 0.6], "gamma": [0.3, 1.0, 3.0]}
SHORT = {"archs": [(0, 10), (1, 2), (9, 10)], "theta_bars": [0.1, 1.0, 10.0], "bisections": 2,
         "k_e": [1000.0, 3000.0], "sigma": [1.0, 1000.0, 3000.0], "b2_fraction": [0.1], "gamma": [1.0]}
#: The configuration of ``tests/test_remainder_bound.py`` known to be certified.
TOY = {"hidden_layers": 1, "width": 2, "theta_bar": 1.0, "k_e": 2000.0, "sigma": 2000.0, "certificate_rate": 100.0}
K_T = 0.03


def certificate(params: dict[str, Any], case: str = "S2", k_t: float = K_T, **extra: Any) -> Any:
    return L.certify("paper", case=case, k_t=k_t, **params, **extra)


def parts(c: Any) -> dict[str, float]:
    """The parts of ``rho(s0) = (a2 (s0 + xd)^2 + a1 (s0 + xd) + a0) s0`` and of ``b1``."""
    s, xd = c.whole_argument, c.reference_bound
    rho = {"a0": c.remainder_a0 * s, "a1": c.remainder_a1 * (s + xd) * s, "a2": c.remainder_a2 * (s + xd) ** 2 * s}
    total = sum(rho.values())
    assert math.isclose(total, c.remainder_term, rel_tol=1e-9, abs_tol=1e-300), (total, c.remainder_term)
    return {**{f"rho_{k}": v for k, v in rho.items()}, "b1_known": c.b1_known, "b1_eps": c.b1 - c.b1_known}


def honest(params: dict[str, Any], c: Any, case: str = "S2", k_t: float = K_T) -> tuple[float, Any]:
    """``eps_bar`` = the a-priori bound of ``|f|`` over ``Omega``, and the certificate with it."""
    radius = c.domain_radius + c.reference_bound
    if not math.isfinite(radius):  # no hidden layer: rho = 0, D is the whole space, |f| unbounded on it
        return math.inf, None
    eps_bar = certificate(params, case, k_t, state_bound=radius).drift_bound
    return eps_bar, certificate(params, case, k_t, eps_bar=eps_bar)


def shortfall(c: Any) -> float:
    """``rho(s0) / (b0 - b2)``: certified needs at most 1 (infinite where ``b0 <= b2``)."""
    margin = c.extended_gain_margin
    return c.remainder_term / margin if margin > 0 else math.inf


def record(params: dict[str, Any], c: Any, eps_bar: float, h: Any) -> dict[str, Any]:
    """What the report keeps of a point: the certificate under ``eps_bar = 0`` and, where that is
    certified, the honest one (``h``; none where ``Omega`` is unbounded)."""
    if h is not None:
        honest_level = h.level
    else:
        honest_level = "none: Omega is unbounded and so is |f| on it" if c.level == "certified" else "n/a"
    out = {"params": params, "level": c.level, "honest_level": honest_level, "honest_eps_bar": eps_bar,
           "whole_margin": c.whole_margin, "gain_margin": c.extended_gain_margin, "shortfall": shortfall(c),
           "blocking_term": c.blocking_term, "s0": c.whole_argument,
           "a": [c.remainder_a0, c.remainder_a1, c.remainder_a2], "domain_radius": c.domain_radius,
           "certified_radius": c.certified_radius, "certified_probability": c.certified_probability, **parts(c)}
    if h is not None:
        out["honest"] = {"margin": h.whole_margin, "shortfall": shortfall(h), "blocking_term": h.blocking_term,
                         "s0": h.whole_argument, "certified_radius": h.certified_radius,
                         "certified_probability": h.certified_probability, **parts(h)}
    return out


def best_at(arch: tuple[int, int], theta_bar: float, grid: dict[str, Any]) -> dict[str, Any]:
    """Every grid point at one architecture and ``theta_bar``: the best honest point, else the best
    assumed one, else the least failing (smallest shortfall); and the counts."""
    best, key_best, counts = None, None, {"certified": 0, "honest": 0, "points": 0}
    min_sigma, min_sigma_params = math.inf, None
    for k_e, sigma, fraction, gamma in itertools.product(grid["k_e"], grid["sigma"], grid["b2_fraction"],
                                                        grid["gamma"]):
        params = {"hidden_layers": arch[0], "width": arch[1], "theta_bar": theta_bar, "k_e": k_e, "sigma": sigma,
                  "gamma": gamma, "certificate_rate": fraction * min(k_e, sigma) / 2}
        c = certificate(params)
        counts["points"] += 1
        eps_bar, h = (honest(params, c) if c.level == "certified" else (math.nan, None))
        is_honest = h is not None and h.level == "certified"
        counts["certified"] += c.level == "certified"
        counts["honest"] += is_honest
        if is_honest and sigma < min_sigma:
            min_sigma, min_sigma_params = sigma, params
        # Honest first (the largest relative margin), then certified under the assumption (the
        # smallest honest shortfall), then the least failing.
        key = (-2 if is_honest else -1 if c.level == "certified" else 0,
               -(h.whole_margin / c.extended_gain_margin) if is_honest else shortfall(h) if h is not None
               else shortfall(c))
        if key_best is None or key < key_best:
            best, key_best = record(params, c, eps_bar, h), key
    assert best is not None
    return {"arch": list(arch), "theta_bar": theta_bar, **counts, "min_sigma_honest": min_sigma,
            "min_sigma_params": min_sigma_params, "best": best}


def search(grid: dict[str, Any]) -> list[dict[str, Any]]:
    """Each architecture: the coarse grid of ``theta_bar``, then the bisection on its log."""
    out = []
    for arch in grid["archs"]:
        rows = [best_at(arch, t, grid) for t in grid["theta_bars"]]
        for kind in ("certified", "honest"):
            good = [r["theta_bar"] for r in rows if r[kind] > 0]
            bad = [r["theta_bar"] for r in rows if r[kind] == 0 and (not good or r["theta_bar"] > max(good))]
            if not good or not bad:
                continue
            low, high = max(good), min(bad)
            for _ in range(grid["bisections"]):
                mid = math.sqrt(low * high)
                row = best_at(arch, mid, grid)
                rows.append(row)
                low, high = (mid, high) if row[kind] > 0 else (low, mid)
        rows.sort(key=lambda r: r["theta_bar"])
        out.extend(rows)
        print(f"arch {arch}: done", file=sys.stderr, flush=True)
    return out


def largest(rows: list[dict[str, Any]], kind: str) -> dict[str, Any] | None:
    good = [r for r in rows if r[kind] > 0]
    return max(good, key=lambda r: r["theta_bar"]) if good else None


def certified_k_t_max(params: dict[str, Any], case: str) -> float:
    """The largest ``kT`` with the honest level certified, by bisection (NaN: none; inf: all)."""
    def ok(k_t: float) -> bool:
        c = certificate(params, case, k_t)
        return c.level == "certified" and honest(params, c, case, k_t)[1].level == "certified"

    top = L.admissible_k_t("paper", case=case, **params)
    if not ok(0.0):
        return math.nan
    if not math.isfinite(top):
        return math.inf
    high = top * (1 - 1e-9)
    if ok(high):
        return high
    low = 0.0
    for _ in range(50):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if ok(mid) else (low, mid)
    return low


def summary_table(rows: list[dict[str, Any]], grid: dict[str, Any]) -> list[dict[str, Any]]:
    """Per architecture: the largest certified ``theta_bar`` (assumed, honest) and the first failing
    one of the bisection (the edge), the kT ranges there, the smallest certified ``sigma``, and the
    failures at the next coarse ``theta_bar`` and at the paper's ``theta_bar = 100``."""
    table = []
    for arch in grid["archs"]:
        mine = [r for r in rows if tuple(r["arch"]) == arch]
        top, top_honest = largest(mine, "certified"), largest(mine, "honest")
        limit = top_honest["theta_bar"] if top_honest else 0.0
        edge = [r["theta_bar"] for r in mine if r["theta_bar"] > limit and r["honest"] == 0]
        coarse = [r for r in mine if r["theta_bar"] > limit and r["theta_bar"] in grid["theta_bars"]]
        sigmas = [r for r in mine if r["min_sigma_params"] is not None]
        smallest = min(sigmas, key=lambda r: r["min_sigma_honest"]) if sigmas else None
        entry: dict[str, Any] = {"arch": list(arch), "theta_bar_certified": top["theta_bar"] if top else None,
                                 "theta_bar_honest": top_honest["theta_bar"] if top_honest else None,
                                 "theta_bar_edge": min(edge) if edge else None,
                                 "best": top_honest["best"] if top_honest else None,
                                 "min_sigma_honest": smallest["min_sigma_honest"] if smallest else None,
                                 "min_sigma_params": smallest["min_sigma_params"] if smallest else None,
                                 "fails_at": min(coarse, key=lambda r: r["theta_bar"]) if coarse else None,
                                 "at_paper_ball": next((r for r in mine if r["theta_bar"] == 100.0), None)}
        if top_honest:
            params = top_honest["best"]["params"]
            entry["k_t_max_S2"] = certified_k_t_max(params, "S2")
            entry["k_t_max_S4"] = certified_k_t_max(params, "S4")
        table.append(entry)
    return table


def failure(row: dict[str, Any] | None) -> str:
    """Why the best point of a row is not honestly certified, and by how much."""
    if row is None:
        return "-"
    b = row["best"]
    if b["level"] == "certified" and "honest" not in b:
        return f"{row['theta_bar']:.3g}: honest eps_bar {b['honest_level']}"
    h = b.get("honest", b)
    where = "honest" if "honest" in b else "eps_bar = 0"
    return (f"{row['theta_bar']:.3g} ({where}): {h['shortfall']:.3g}, {h['blocking_term']}; rho parts "
            f"{h['rho_a0']:.2g} / {h['rho_a1']:.2g} / {h['rho_a2']:.2g}; b1 = {h['b1_known']:.3g} + {h['b1_eps']:.3g}")


def initial_weights(params: dict[str, Any], seed: int) -> np.ndarray:
    """The seed's Kaiming draw for the architecture, scaled into the ball ``|theta| <= theta_bar``."""
    draw = np.asarray(L.simulate("paper", "S2", seed=seed, t_f=1e-4, hidden_layers=params["hidden_layers"],
                                 width=params["width"], theta_bar=1e6).initial_weights)
    norm = float(np.linalg.norm(draw))
    return draw * min(1.0, params["theta_bar"] / norm) if norm > 0 else draw


def tracking(configs: dict[str, dict[str, Any] | None], seeds: list[int], t_f: float) -> dict[str, Any]:
    """Each configuration on the same seeds (S2, kT = 0.03): rms_e, rms_f (= RMS |f - Phi|),
    RMS |e| over the last third, max |e| after 1 s, RMS |u|, and each minus the paper's per seed."""
    out: dict[str, Any] = {}
    for name, params in configs.items():
        runs = L.simulate_many([{"preset": "paper", "case": "S2", "seed": s, "t_f": t_f, "k_t": K_T,
                                 "record_stride": 100, **({} if params is None else {
                                     **params, "initial_weights": initial_weights(params, s)})} for s in seeds],
                               progress=f"tracking: {name}")
        metrics: dict[str, list[float]] = {k: [] for k in ("rms_e", "rms_f", "rms_e_last", "max_e_after_1s",
                                                           "rms_u", "rms_u_last", "max_u")}
        for r in runs:
            tr = r.trajectories
            t, e = np.asarray(tr.t), np.linalg.norm(np.asarray(tr.e), axis=1)
            u = np.linalg.norm(np.asarray(tr.u), axis=1)
            bad = r.divergence is not None
            metrics["rms_e"].append(math.nan if bad else r.rms_e)
            metrics["rms_f"].append(math.nan if bad else r.rms_f)
            metrics["rms_e_last"].append(math.nan if bad else float(np.sqrt(np.mean(e[t >= 2 * t_f / 3] ** 2))))
            metrics["max_e_after_1s"].append(math.nan if bad else float(np.max(e[t >= min(1.0, t_f / 2)])))
            metrics["rms_u"].append(math.nan if bad else float(np.sqrt(np.mean(u ** 2))))
            metrics["max_u"].append(math.nan if bad else float(np.max(u)))
            metrics["rms_u_last"].append(math.nan if bad else float(np.sqrt(np.mean(u[t >= 2 * t_f / 3] ** 2))))
        out[name] = {"params": params, "diverged": sum(r.divergence is not None for r in runs), "values": metrics,
                     **{k: summarize(v).as_dict() for k, v in metrics.items()}}
    paper = out["paper preset"]["values"]
    for row in out.values():
        row["minus_paper"] = {k: summarize(np.subtract(row["values"][k], paper[k])).as_dict() for k in paper}
    return out


def markdown(report: dict[str, Any]) -> str:
    p = report["paper"]
    lines = [f"The paper preset (S2, kT = {K_T}): **{p['level']}**, b0 - b2 = {p['gain_margin']:.3g}, "
             f"s0 = {p['s0']:.3g}, rho(s0) = {p['rho_a0'] + p['rho_a1'] + p['rho_a2']:.3g} "
             f"(a0 part {p['rho_a0']:.3g}, a1 part {p['rho_a1']:.3g}, a2 part {p['rho_a2']:.3g}); "
             f"b1 = {p['b1_known']:.3g} (sigma theta_bar^2 / 2) + {p['b1_eps']:.3g} (eps_bar); "
             f"blocking: {p['blocking_term']}, by {-p['whole_margin']:.3g}.", "",
             "Per architecture (S2, kT = 0.03; grid of ke, sigma, b2, gamma): the largest certified theta_bar "
             "under eps_bar = 0 and honestly (eps_bar = the a-priori bound of |f| over Omega), the best honest "
             "point, its certified kT range, and the first failing theta_bar above it with what blocks it.", "",
             "| network | theta_bar (eps_bar = 0) | theta_bar (honest) | best honest point: ke, sigma, b2, gamma "
             "| b0 - b2, rho(s0) | radius, probability (honest) | certified kT, S2 / S4 law | smallest sigma "
             "certified | at the next theta_bar of the grid: rho(s0)/(b0 - b2), blocking term; rho's a0 / a1 / a2 "
             "parts; b1 = sigma theta_bar^2 / 2 + eps_bar part | at theta_bar = 100 |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    fmt = lambda v: "none" if v is None else f"{v:.3g}"  # noqa: E731
    for row in report["table"]:
        b = row["best"]
        if b:
            q, h = b["params"], b["honest"]
            point = f"{q['k_e']:g}, {q['sigma']:g}, {q['certificate_rate']:.3g}, {q['gamma']:g}"
            margins = f"{b['gain_margin']:.3g}, {b['gain_margin'] - h['margin']:.3g}"
            radius = f"{h['certified_radius']:.3g}, {h['certified_probability']:.2g}"
            k_t = f"{row['k_t_max_S2']:.3g} / {row['k_t_max_S4']:.3g}"
            honest_t = f"{row['theta_bar_honest']:.3g} (fails at {fmt(row['theta_bar_edge'])})"
        else:
            point = margins = radius = k_t = "-"
            honest_t = "none"
        paper = row["at_paper_ball"]
        at_100 = (f"{paper['best']['shortfall']:.2g}, {paper['best']['blocking_term'] or paper['best']['honest_level']}"
                  if paper else "-")
        lines.append(f"| {row['arch'][0]} x {row['arch'][1]} | {fmt(row['theta_bar_certified'])} | {honest_t} | "
                     f"{point} | {margins} | {radius} | {k_t} | {fmt(row['min_sigma_honest'])} | "
                     f"{failure(row['fails_at'])} | {at_100} |")
    tr = report["tracking"]
    lines += ["", f"Tracking (S2, kT = {K_T}, {report['t_f']:g} s, {len(report['seeds'])} held-out seeds from "
              f"{report['seeds'][0]}; mean [95% interval], and minus the paper preset per seed):", "",
              "| configuration | rms_e | rms_e, last third | max abs(e) after 1 s | rms_f = RMS abs(f - Phi) "
              "| RMS abs(u) | RMS abs(u), last third | max abs(u) | rms_e minus paper | rms_f minus paper | diverged |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, row in tr.items():
        cells = " | ".join(format_summary(row[k], ".3g") for k in ("rms_e", "rms_e_last", "max_e_after_1s",
                                                                   "rms_f", "rms_u", "rms_u_last", "max_u"))
        diff = " | ".join("-" if name == "paper preset" else format_summary(row["minus_paper"][k], ".3g")
                          for k in ("rms_e", "rms_f"))
        lines.append(f"| {name} | {cells} | {diff} | {row['diverged']} |")
    return "\n".join(lines) + "\n"


def figure(report: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.6))
    widest = {a[0]: a for a in report["archs"] if a[0] > 0}  # swish: rho0 does not depend on the width
    for arch in widest.values():
        rows = sorted((r for r in report["rows"] if r["arch"] == list(arch)), key=lambda r: r["theta_bar"])
        t = [r["theta_bar"] for r in rows]
        q = [max(r["best"].get("honest", r["best"])["shortfall"], 1e-3) for r in rows]
        axes[0].plot(t, q, "o-", ms=3, label=f"{arch[0]} hidden x {arch[1]}")
    axes[0].axhline(1, color="k", lw=0.8)
    axes[0].set(xscale="log", yscale="log", xlabel="theta_bar", ylim=(1e-3, None),
                ylabel="best rho(s0) / (b0 - b2) over the grid",
                title="Honest eps_bar where eps_bar = 0 certifies; below 1: the condition holds")
    axes[0].legend(fontsize=7, ncol=3)
    table = report["table"]
    labels = [f"{r['arch'][0]}x{r['arch'][1]}" for r in table]
    x = np.arange(len(table))
    for offset, key, label in ((-0.2, "theta_bar_certified", "eps_bar = 0 (assumed)"),
                               (0.2, "theta_bar_honest", "eps_bar = sup |f| over Omega")):
        axes[1].bar(x + offset, [r[key] or 0 for r in table], width=0.4, label=label)
    axes[1].axhline(100, color="r", lw=0.8, ls="--", label="the paper's theta_bar = 100")
    axes[1].set(yscale="log", xticks=x, xticklabels=labels, ylabel="largest certified theta_bar",
                title="The largest certified weight ball per network (hidden layers x width)")
    axes[1].tick_params(axis="x", rotation=60)
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=16, help="held-out seeds of the tracking runs (default 16)")
    parser.add_argument("--t-f", type=float, default=30.0, help="tracking runs' length in s (default 30)")
    parser.add_argument("--out", type=Path, default=Path("results/certified_search"))
    parser.add_argument("--short", action="store_true", help="two networks, a tiny grid, 2 seeds of 1 s")
    args = parser.parse_args()
    if args.short:
        args.seeds, args.t_f = 2, 1.0
    if args.seeds < 2:
        parser.error(f"--seeds {args.seeds}: at least 2 (an interval needs two seeds)")
    if not (0 < args.t_f <= 1e4):
        parser.error(f"--t-f {args.t_f}: allowed (0, 1e4] s")
    check_destination(args.out)
    grid = SHORT if args.short else FULL
    seeds = list(range(FIRST_HELD_OUT_SEED, FIRST_HELD_OUT_SEED + args.seeds))
    try:
        paper = L.certify("paper", case="S2", k_t=K_T)
        rows = search(grid)
        table = summary_table(rows, grid)
        configs: dict[str, dict[str, Any] | None] = {
            "paper preset": None,
            "no hidden layer, paper gains (eps_bar = 0 assumed)": {"hidden_layers": 0, "width": 10, "theta_bar": 100.0},
            "certified toy (tests)": TOY}
        for row in table:
            if row["best"] is not None and tuple(row["arch"]) in ((9, 10), (1, 10), (1, 2)):
                configs[f"certified {row['arch'][0]} x {row['arch'][1]}, largest theta_bar"] = row["best"]["params"]
        smallest = [r for r in table if r["min_sigma_params"] is not None]
        if smallest:
            row = min(smallest, key=lambda r: (r["min_sigma_honest"], -r["arch"][0] * r["arch"][1]))
            configs[f"certified {row['arch'][0]} x {row['arch'][1]}, smallest sigma"] = row["min_sigma_params"]
        report = {"grid": {k: v for k, v in grid.items()}, "archs": [list(a) for a in grid["archs"]], "k_t": K_T,
                  "paper": record({}, paper, math.nan, None), "rows": rows, "table": table,
                  "seeds": seeds, "t_f": args.t_f, "tracking": tracking(configs, seeds, args.t_f)}
    except KeyboardInterrupt:
        print("interrupted: nothing written", file=sys.stderr)
        return 130
    with atomic_directory(args.out) as work:
        write_json(work / "certified_search.json", report)
        (work / "certified_search.md").write_text(markdown(report))
        figure(report, work / "certified_search.png")
    print(markdown(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
