"""Speed and axle-spacing errors of the station on the default site, against the truth.

Why: issue 10 asks that the default site's speed and spacing errors be realistic (field WIM
systems: about 1 % speed and 0.1 m spacing, ``/work/shared/reference/field-reference.md``) and
that the cause of each be stated.  This runs the default site in process (emulator and station,
:func:`wim.inprocess.run_inprocess`), pairs records with truth vehicles (the contract's
matching, :func:`metrology.matching.match`) and gives the error percentiles, overall and by
vehicle kind, so ``docs/traffic.md`` can cite a command for its table.

    python -m sim_hw.studies.default_errors --duration 600 --seed 1 [--site FILE] [--json]
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np

from metrology.matching import match
from metrology.vehicles import from_message
from protocols.site_config import load_site_config
from sim_hw.studies._common import integer, number
from wim.inprocess import run_inprocess


def _pct(a: list[float], q: float) -> float | None:
    return float(np.percentile(np.abs(a), q)) if a else None


def errors(site_path: str, duration_s: float, seed: int) -> dict[str, Any]:
    """Match one in-process run and return speed/spacing error statistics."""
    site = load_site_config(site_path)
    site = site.with_overrides(seed=seed)
    run = run_inprocess(site, duration_s)
    recs = [v for v in (from_message(r, truth=False) for r in run.records) if v is not None]
    truth = [v for v in (from_message(t, truth=True) for t in run.truth) if v is not None]
    m = match(recs, truth)
    speed_rel: list[float] = []
    spacing: list[float] = []
    spacing_heavy: list[float] = []
    speed_signed: list[float] = []
    for i, j in m.pairs:
        r, t = recs[i], truth[j]
        if r.speed_mps and t.speed_mps:
            speed_rel.append(100.0 * (r.speed_mps - t.speed_mps) / t.speed_mps)
            speed_signed.append(speed_rel[-1])
        if r.axle_spacings_m and t.axle_spacings_m and len(r.axle_spacings_m) == len(t.axle_spacings_m):
            d = [a - b for a, b in zip(r.axle_spacings_m, t.axle_spacings_m)]
            spacing.extend(d)
            if len(d) >= 2:
                spacing_heavy.extend(d)
    return {
        "site": site_path, "duration_s": duration_s, "seed": seed,
        "truth": len(truth), "records": len(recs), "matched": len(m.pairs),
        "missed": len(m.missed), "phantom": len(m.phantom),
        "speed_error_pct": {"p50": _pct(speed_rel, 50), "p95": _pct(speed_rel, 95), "max": _pct(speed_rel, 100),
                            "mean_signed": float(np.mean(speed_signed)) if speed_signed else None,
                            "n": len(speed_rel)},
        "spacing_error_m": {"p50": _pct(spacing, 50), "p95": _pct(spacing, 95), "max": _pct(spacing, 100),
                            "mean_signed": float(np.mean(spacing)) if spacing else None, "n": len(spacing)},
        "spacing_error_m_3plus_axles": {"p95": _pct(spacing_heavy, 95), "n": len(spacing_heavy)},
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim_hw.studies.default_errors", description=__doc__.splitlines()[0])
    p.add_argument("--site", default="configs/sites/default.toml")
    p.add_argument("--duration", default="600")
    p.add_argument("--seed", default="1")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    res = errors(a.site, number(a.duration, "--duration", positive=True), integer(a.seed, "--seed", 0, 2 ** 31))
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        s, d = res["speed_error_pct"], res["spacing_error_m"]
        print(f"{res['site']} {res['duration_s']:.0f} s seed {res['seed']}: matched {res['matched']}/{res['truth']}, "
              f"{res['phantom']} phantom")
        print(f"speed error |%|: p50 {s['p50']:.4f}  p95 {s['p95']:.4f}  max {s['max']:.4f}  (mean signed {s['mean_signed']:+.4f})")
        print(f"spacing error |m|: p50 {d['p50']:.4f}  p95 {d['p95']:.4f}  max {d['max']:.4f}  (mean signed {d['mean_signed']:+.4f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
