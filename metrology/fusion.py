"""Fusion against plain averaging, on the same vehicles: the multiple-sensor WIM figure.

A station whose ``[station.weighing] method`` is not ``average`` writes, beside its fused
loads (``gvw_kg``, ``axle_loads_kg``), the plain average of the same rows
(``gvw_average_kg``, ``axle_loads_average_kg``; station.weighing).  This compares both with the
truth's static loads on the same matched vehicles (trucks: truth GVW >= ``min_gvw_kg``, axle
count right), so the ratio of their error standard deviations is a paired comparison, and
gives a bootstrap interval of that ratio (vehicles resampled; fixed seed), because a few
hundred trucks over one road realisation leave it uncertain.

    python -m metrology.fusion LOG.mcap [--json] [--min-gvw-kg 3500]
    python -m metrology.fusion --site configs/sites/ms-wim-8.toml --duration 600 --seed 1 [--save RUN.json]

The second form runs the site in one process first (``wim.inprocess``: the same station and
emulator, no zenoh), for measurements on a busy machine; ``--save`` keeps its records and truth
as JSON, which the first form also reads (a ``.json`` path).
"""
from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from metrology.logfile import vehicle_documents
from metrology.matching import match
from metrology.vehicles import from_message


def _std(x: np.ndarray) -> float | None:
    return float(np.std(x, ddof=1)) if x.size >= 2 else None


def compare(records: Sequence[Mapping[str, Any]], truth: Sequence[Mapping[str, Any]],
            min_gvw_kg: float = 3500.0, n_boot: int = 2000, seed: int = 1) -> dict[str, Any]:
    """Errors (% of static) of the fused and the averaged loads on the same vehicles."""
    recs = [r for r in records if r.get("gvw_average_kg") is not None]
    rv = [from_message(r, truth=False) for r in recs]
    tv = [from_message(t, truth=True) for t in truth]
    keep_r = [i for i, v in enumerate(rv) if v is not None]
    keep_t = [j for j, v in enumerate(tv) if v is not None]
    m = match([rv[i] for i in keep_r], [tv[j] for j in keep_t])   # type: ignore[misc]
    gf, ga, af, aa = [], [], [], []
    for i, j in m.pairs:
        r, t = recs[keep_r[i]], truth[keep_t[j]]
        gvw = float(t["gvw_kg"])
        static = list(t["static_axle_loads_kg"])
        if gvw < min_gvw_kg or len(static) != r["axle_count"]:
            continue
        gf.append(100 * (r["gvw_kg"] / gvw - 1))
        ga.append(100 * (r["gvw_average_kg"] / gvw - 1))
        for s, lf, la in zip(static, r["axle_loads_kg"], r.get("axle_loads_average_kg") or []):
            af.append(100 * (lf / s - 1))
            aa.append(100 * (la / s - 1))
    gf_a, ga_a, af_a, aa_a = (np.array(x) for x in (gf, ga, af, aa))
    out: dict[str, Any] = {"vehicles": len(gf), "axles": len(af), "min_gvw_kg": min_gvw_kg,
                           "method": recs[0].get("weighing_method") if recs else None}
    for name, f, a in (("gross", gf_a, ga_a), ("axle", af_a, aa_a)):
        sf, sa = _std(f), _std(a)
        out[name] = {"fused_mean_percent": float(f.mean()) if f.size else None,
                     "fused_std_percent": sf,
                     "average_mean_percent": float(a.mean()) if a.size else None,
                     "average_std_percent": sa,
                     "std_ratio": (sf / sa) if sf is not None and sa else None}
    if gf_a.size >= 5 and out["gross"]["std_ratio"] is not None:
        rng = np.random.default_rng(seed)
        idx = rng.integers(0, gf_a.size, size=(n_boot, gf_a.size))
        ratios = np.std(gf_a[idx], axis=1, ddof=1) / np.std(ga_a[idx], axis=1, ddof=1)
        lo, hi = np.percentile(ratios, [2.5, 97.5])
        out["gross"]["std_ratio_95ci"] = [float(lo), float(hi)]
    return out


def summary_text(rep: Mapping[str, Any]) -> str:
    g = rep["gross"]
    if g["std_ratio"] is None:
        return f"fusion vs averaging: not enough trucks ({rep['vehicles']})"
    ci = g.get("std_ratio_95ci")
    ci_s = f" (95 % bootstrap {ci[0]:.2f}-{ci[1]:.2f})" if ci else ""
    return (f"fusion ({rep['method']}) vs averaging, {rep['vehicles']} trucks >= {rep['min_gvw_kg']:g} kg: "
            f"GVW error std {g['fused_std_percent']:.2f} % vs {g['average_std_percent']:.2f} %, "
            f"ratio {g['std_ratio']:.3f}{ci_s}; mean {g['fused_mean_percent']:+.2f} % vs "
            f"{g['average_mean_percent']:+.2f} %; axle std {rep['axle']['fused_std_percent']:.2f} % vs "
            f"{rep['axle']['average_std_percent']:.2f} %")


def _run_site(path: str, duration_s: float, seed: int | None,
              save: str | None) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    from protocols.site_config import load_site_config
    from wim.inprocess import run_inprocess
    site = load_site_config(path)
    if seed is not None:
        site = site.with_overrides(seed=seed)
    res = run_inprocess(site, duration_s)
    if save:
        with open(save, "w") as fh:
            json.dump({"records": res.records, "truth": res.truth}, fh)
    return res.records, res.truth


def fusion_section(records: Sequence[Mapping[str, Any]], truth: Sequence[Mapping[str, Any]],
                   min_gvw_kg: float = 3500.0) -> dict[str, Any] | None:
    """The ``fusion`` section of ``wim report`` for a log whose records carry the averaged loads
    beside the fused ones; None for a log without them (a station that only averages)."""
    if not any(r.get("gvw_average_kg") is not None for r in records):
        return None
    return compare(records, truth, min_gvw_kg)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m metrology.fusion", description=__doc__.splitlines()[0])
    ap.add_argument("log", nargs="?", help="MCAP log (or saved .json run) with [station.weighing] method other than average")
    ap.add_argument("--site", help="run this site file in one process instead of reading a log")
    ap.add_argument("--duration", type=float, default=600.0, help="with --site: seconds of traffic (site time)")
    ap.add_argument("--seed", type=int, help="with --site: override the site's seed")
    ap.add_argument("--save", help="with --site: write the run's records and truth to this JSON file")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--min-gvw-kg", type=float, default=3500.0)
    a = ap.parse_args(argv)
    if (a.log is None) == (a.site is None):
        print("python -m metrology.fusion: give a log or --site (one of them)", file=sys.stderr)
        return 2
    try:
        if a.site is not None:
            records, truth = _run_site(a.site, a.duration, a.seed, a.save)
        else:
            records, truth = vehicle_documents(a.log)
    except (OSError, ValueError, KeyError) as exc:
        print(f"python -m metrology.fusion: {a.log or a.site}: {exc}", file=sys.stderr)
        return 2
    rep = compare(records, truth, a.min_gvw_kg)
    print(json.dumps(rep, indent=1) if a.json else summary_text(rep))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
