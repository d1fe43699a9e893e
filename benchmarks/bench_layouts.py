"""Maps and designed layouts on the paper's scenario: how fast, how much the design lowers the single-fix
bound along the nominal against the 5 x 5 grid, how few sensors it needs, and whether the closed loop
agrees (a sweep of both layouts, paired by repetition).

    python benchmarks/bench_layouts.py [--seeds 200] [--figures DIR]

Not a test. Speed: a 0.1 m map of the paper's field, and a design of 25 sensors out of the 400
candidates of ``grid:1.0`` (best of 3 each, the plan cached). The bounds are the worst single-fix bound
along the nominal (readings and heard set; the paper's hard edge gives the heard set none), at d = 3 and
4 m. The sweep: E_nominal of the grid and of the layout designed at 3 m, at 2.5, 3 and 3.5 m.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import rfnoc
from rfnoc import layouts

GRID = {"grid": {"x": [-8.0, 8.0], "y": [-8.0, 8.0], "count": 5}}


def best_of(f, n: int = 3) -> float:
    best = np.inf
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def blind(v: np.ndarray) -> str:
    return f"{100 * np.mean(~np.isfinite(v)):.0f} % of the path without a fix"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--figures", type=Path, default=None)
    a = ap.parse_args()
    paper = rfnoc.load("paper")
    layouts.field_map(paper, 0.5)  # the plan, cached
    m = layouts.field_map(paper, 0.1)
    print(f"speed: a {m.x.size} x {m.y.size} map at 0.1 m {best_of(lambda: layouts.field_map(paper, 0.1)):.2f} s; "
          f"25 of {layouts.design(paper, 25).candidates.shape[0]} candidates "
          f"{best_of(lambda: layouts.design(paper, 25)):.2f} s")  # fmt: skip
    designed = {}
    for r in (3.0, 4.0):
        sc = paper.override({"sensing.range": r})
        L = layouts.design(sc, 25)
        designed[r] = L
        v, pb = L.values, L.path_bounds
        g = pb["grid"]
        print(f"d = {r:g} m, worst single-fix bound along the nominal: grid {v['grid']:.4g} m ({blind(g)}), designed "
              f"{v['designed']:.4g} m ({blind(pb['designed'])}), every candidate {v['every candidate']:.4g} m; the "
              f"grid's median along the path {np.median(g):.3g} m")  # fmt: skip
        fewest = {}
        for n in range(3, 26):
            worst = layouts.design(sc, n).values["designed"]
            targets = {"a fix along the whole path": np.inf, "the grid's median along the path": float(np.median(g))}
            if np.isfinite(v["grid"]):
                targets["the grid's worst"] = v["grid"]
            for name, target in targets.items():
                if name not in fewest and worst < target:
                    fewest[name] = (n, worst)
        print("  fewest designed sensors for " + "; ".join(f"{k}: {n} ({w:.3g} m)" for k, (n, w) in fewest.items()))
    if a.figures is not None:
        from rfnoc import figures

        sc = paper.override({"sensing.range": 3.0})
        figures.save(figures.map_figure(layouts.field_map(sc, 0.1)), a.figures / "layout-map.png", True)
        designed_map = layouts.field_map(sc.override({"sensors": designed[3.0].sensors_block()}), 0.1,
                                         designed[3.0].bounds)  # fmt: skip
        figures.save(figures.design_figure(designed[3.0], designed_map), a.figures / "layout-design.png", True)
    with tempfile.TemporaryDirectory() as tmp:
        block = designed[3.0].sensors_block()
        s = rfnoc.sweep(paper, {"sensing.range": [2.5, 3.0, 3.5], "sensors": [GRID, block]}, seeds=a.seeds,
                        out=Path(tmp) / "layouts", logs="none")  # fmt: skip
        rep = rfnoc.api.report([s.directory], baseline=("sensors", GRID)).sweeps[0]
        print(f"closed loop, {a.seeds} seeds per point, E_nominal of the layout designed at 3 m against the grid:")
        for p in rep.points:
            name = "grid" if p["sensors"] == GRID else "designed"
            print(
                f"  d = {p['sensing.range']:g} m {name:9s} diverged {p['diverged']:.1%}, median E_nominal "
                f"{p['E_nominal_median']:.3g} m·s, mean {p['E_nominal']:.3g} ± {p['E_nominal_ci95']:.2g}"
            )
        for e in rep.paired:
            c = e["comparison"]
            print(f"  d = {e['sensing.range']:g} m paired: difference {c.difference:+.3g} m·s [{c.ci[0]:+.3g}, "
                  f"{c.ci[1]:+.3g}], median ratio {c.median_ratio:.3g} [{c.median_ratio_ci[0]:.3g}, "
                  f"{c.median_ratio_ci[1]:.3g}], failed {c.failed_baseline} / {c.failed_setting} "
                  f"(McNemar p {c.failure_p:.2g})")  # fmt: skip


if __name__ == "__main__":
    main()
