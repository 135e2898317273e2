"""The attitude study's table (configs/studies/attitude.toml, docs/model/sensing.md "Attitude") from a sweep's
landings.csv.

``python benchmarks/attitude_study.py runs/attitude [--out table.md]``

Per scenario ``<cell>-true`` / ``<cell>-estimated``: landed and diverged counts, r50 and r95 of the landed samples'
touchdown radius (m), the median touchdown speed (m/s), P(safe) with its Wilson 95 % interval; for "estimated"
against "true" of the same cell (the same samples, common random numbers): the paired difference of P(safe)
(Newcombe's hybrid score interval for paired data) and a paired bootstrap 95 % interval of the r95 difference
(2000 resamples of the sample indices landed in both; seed 0), as benchmarks/sensing_study.py does.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # this checkout's package
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from sensing_study import _f, read  # noqa: E402

from landing_jax.analysis.statistics import paired_difference_interval, wilson_interval  # noqa: E402


def _columns(rs: dict[int, dict], idx: list[int]) -> tuple[np.ndarray, ...]:
    status = np.array([rs[i]["status"] for i in idx])
    return (status == "landed", status == "diverged", np.array([_f(rs[i], "radius") for i in idx]),
            np.array([_f(rs[i], "touchdown_speed") for i in idx]), np.array([rs[i]["safe"] == "true" for i in idx]))


def table(rows: dict[str, dict[int, dict]]) -> str:
    rng = np.random.default_rng(0)
    out = ["| scenario | landed | diverged | r50 m | r95 m | speed m/s | P(safe) [95 %] | dP(safe) vs true [95 %] |"
           " dr95 vs true m [95 %] |", "|---|---|---|---|---|---|---|---|---|"]
    for name in sorted(rows):
        rs = rows[name]
        idx = sorted(rs)
        landed, diverged, radius, speed, safe = _columns(rs, idx)
        r50, r95 = (np.quantile(radius[landed], q) if landed.any() else float("nan") for q in (0.5, 0.95))
        lo, hi = wilson_interval(int(safe.sum()), len(idx))
        dp = dr = "-"
        ref = rows.get(name.rsplit("-", 1)[0] + "-true")
        if name.endswith("-estimated") and ref is not None:
            rlanded, _, rradius, _, rsafe = _columns(ref, idx)
            both, first = int((safe & rsafe).sum()), int((safe & ~rsafe).sum())
            second, neither = int((~safe & rsafe).sum()), int((~safe & ~rsafe).sum())
            d, dlo, dhi = paired_difference_interval(both, first, second, neither)
            dp = f"{d:+.2f} [{dlo:+.2f}, {dhi:+.2f}]"
            pair = landed & rlanded
            if pair.sum() >= 10:
                a, b = radius[pair], rradius[pair]
                boots = []
                for _ in range(2000):
                    k = rng.integers(0, len(a), len(a))
                    boots.append(np.quantile(a[k], 0.95) - np.quantile(b[k], 0.95))
                blo, bhi = np.quantile(boots, [0.025, 0.975])
                dr = f"{np.quantile(a, 0.95) - np.quantile(b, 0.95):+.3f} [{blo:+.3f}, {bhi:+.3f}] (n={pair.sum()})"
        v = np.nanmedian(speed[landed]) if landed.any() else float("nan")
        out.append(f"| {name} | {landed.sum()}/{len(idx)} | {diverged.sum()} | {r50:.3f} | {r95:.3f} | {v:.2f} | "
                   f"{safe.mean():.2f} [{lo:.2f}, {hi:.2f}] | {dp} | {dr} |")
    return "\n".join(out) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    text = table(read(os.path.join(args.run, "landings.csv")))
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
