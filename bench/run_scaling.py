"""How fit time grows with point count: ours vs FreeCAD approxSurface, on the wave.

    python bench/run_scaling.py [--sizes 1000 3000 ...] [--repeats 3] [--json OUT]

Ours fits to 1e-4 of the points' bbox diagonal (net grown as needed); FreeCAD runs
approxSurface 10x10, Smooth=False (with UVDirs from the points' minimum-area rectangle when
its own PCA axes make it fail). Each time is the median of ``--repeats`` fits; the slope is
a least-squares line through (log N, log t). Ours' max error on 100 x 100 exact samples is
reported beside its time, so a fast but inaccurate fit shows.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

import run_fit  # noqa: F401  (puts bench/ and the checkout on sys.path)
import datasets
import score
from peers import freecad_peer

SPEED_TARGET = (10_000, 0.2)  # issue 2: 10,000 points to 1e-4 of the diagonal in < 0.2 s


def loglog_slope(sizes, times):
    """Slope of log(time) against log(N); nan with fewer than two finite times."""
    pairs = [(n, t) for n, t in zip(sizes, times) if t is not None and np.isfinite(t) and t > 0]
    if len(pairs) < 2:
        return float("nan")
    n, t = np.log(np.array(pairs, dtype=float)).T
    return float(np.polyfit(n, t, 1)[0])


def time_freecad(ds, repeats):
    for variant in freecad_peer.VARIANTS:
        out = freecad_peer.run_subprocess(ds.points, diagonal=ds.diagonal, variants=[variant],
                                          repeats=repeats, score=False)
        if "error" in out:
            return {"status": "failed", "error": out["error"]}
        r = out["results"][0]
        if r["status"] == "ok":
            return {"status": "ok", "seconds": r["seconds"], "seconds_all": r["seconds_all"],
                    "variant": r["variant"]}
    return {"status": "failed", "error": r.get("error")}


def time_ours(fit, ds, repeats):
    try:
        surf, med, alls = score.timed(
            lambda: fit(ds.points, tolerance=1e-4 * ds.diagonal), repeats)
        d = score.distance_to_ours(surf, ds.exact_samples(100))
    except Exception as exc:  # ours is under construction: report, go on
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
    return {"status": "ok", "seconds": med, "seconds_all": alls,
            "net": run_fit._net(surf), "max_rel": float(d.max() / ds.diagonal)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=list(datasets.SCALING_SIZES))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json")
    ap.add_argument("--no-freecad", action="store_true", help="time ours only")
    args = ap.parse_args(argv)

    fit, why = run_fit.load_ours()
    if fit is None:
        print(f"ours: not available ({why})")
    rows = []
    for ds in datasets.scaling_datasets(args.sizes):
        print(f"... N = {len(ds.points)}", file=sys.stderr, flush=True)
        row = {"n": len(ds.points)}
        row["ours"] = time_ours(fit, ds, args.repeats) if fit is not None else None
        row["freecad"] = None if args.no_freecad else time_freecad(ds, args.repeats)
        rows.append(row)

    def t(row, key):
        r = row[key]
        return r["seconds"] if r and r["status"] == "ok" else None

    print(f"\n{'N':>8} {'ours s':>9} {'ours net':>9} {'ours max/diag':>13} "
          f"{'FreeCAD s':>10} {'FC/ours':>8}")
    for row in rows:
        o, f = t(row, "ours"), t(row, "freecad")
        net = "x".join(map(str, row["ours"]["net"])) if o is not None and row["ours"].get("net") else "-"
        err = f"{row['ours']['max_rel']:.2e}" if o is not None else "-"
        ratio = f"{f / o:8.1f}" if o and f else f"{'-':>8}"
        print(f"{row['n']:>8} {o if o is not None else float('nan'):9.4f} {net:>9} {err:>13} "
              f"{f if f is not None else float('nan'):10.3f} {ratio}")
    sizes = [r["n"] for r in rows]
    slopes = {"ours": loglog_slope(sizes, [t(r, "ours") for r in rows]),
              "freecad": loglog_slope(sizes, [t(r, "freecad") for r in rows])}
    print(f"\nlog-log slope of time vs N: ours {slopes['ours']:.2f}, "
          f"FreeCAD {slopes['freecad']:.2f} (1.0 = linear); median of {args.repeats} runs")
    for row in rows:
        if row["n"] == SPEED_TARGET[0] and t(row, "ours") is not None:
            s = t(row, "ours")
            print(f"target: {SPEED_TARGET[0]} points to 1e-4 of the diagonal in "
                  f"< {SPEED_TARGET[1]} s: {s:.3f} s {'PASS' if s < SPEED_TARGET[1] else 'FAIL'}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"rows": rows, "slopes": slopes, "repeats": args.repeats}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
