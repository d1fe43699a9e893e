"""A carried tag without odometry (``estimator.motion: random_walk``) against the bound of that model:
the tag walks a random path at 0.3 m/s through a field of 12 sensors whose packets are lost at 10-20 %
each (the estimators are told 15 %), with 5.5 dB shadowing rounded to 1 dB; each seed its own path,
readings and recording (t, rss_<id>, x, y), replayed by ``rfnoc.replay``.

    python benchmarks/bench_tags.py [--seeds 20] [--minutes 5]

Reports the steady-state RMSE (after the first 30 s) of each estimator against the random walk's
PCRB along the same path (``pcrb.random_walk``), and the particle filter with negative information
when the loss it is told is right and when it is misstated by a factor of two. Not a test. The
readings are per epoch (0.1 s); the packet format of issue 25 is not built yet.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import rfnoc
from rfnoc.core import pcrb

ROOT = Path(__file__).resolve().parent.parent
DT, SPEED, SETTLE = 0.1, 0.3, 30.0
RADIO = {"sensing.model": "log_distance", "sensing.rss_at_ref": -45.0, "sensing.exponent": 2.5,
         "sensing.shadowing_std": 5.5, "sensing.sensitivity": -65.0, "sensing.packet_loss": 0.15,
         "sensing.quantization": 1.0}  # fmt: skip


def field(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-6.0, 6.0, (12, 2))


def walk(rng: np.random.Generator, steps: int) -> np.ndarray:
    """A person's path at 0.3 m/s: the heading wanders (0.5 rad/√s), turned back at the field's edge."""
    p, heading = np.zeros((steps + 1, 2)), rng.uniform(-np.pi, np.pi)
    p[0] = rng.uniform(-4.0, 4.0, 2)
    for k in range(steps):
        heading += 0.5 * np.sqrt(DT) * rng.standard_normal()
        if np.any(np.abs(p[k]) > 6.0):  # head back towards the middle
            heading = np.arctan2(-p[k, 1], -p[k, 0]) + 0.3 * rng.standard_normal()
        p[k + 1] = p[k] + SPEED * DT * np.array([np.cos(heading), np.sin(heading)])
    return p


def recording(sc, path: np.ndarray, rng: np.random.Generator, out: Path) -> Path:
    """Readings along ``path`` by the scenario's radio, each sensor with its own loss in 10-20 %."""
    pl = sc.model().sensing.path_loss
    S = pl.heights.size
    d2 = np.sum((path[:, None, :] - sc.model().sensing.positions[None]) ** 2, axis=-1)
    z = np.round(pl.mean(d2) + pl.shadowing_std * rng.standard_normal(d2.shape))
    loss = rng.uniform(0.1, 0.2, S)
    heard = (z >= pl.sensitivity) & (rng.random(d2.shape) >= loss)
    t = np.arange(path.shape[0]) * DT
    lines = [",".join(["t", *(f"rss_{j}" for j in range(S)), "x", "y"])]
    for k in range(t.size):
        cells = [repr(float(v)) if h else "" for v, h in zip(z[k], heard[k], strict=True)]
        lines.append(",".join([repr(float(t[k])), *cells, repr(float(path[k, 0])), repr(float(path[k, 1]))]))
    out.write_text("\n".join(lines) + "\n")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--motion-std", type=float, default=0.3)
    a = ap.parse_args()
    steps = int(round(a.minutes * 60 / DT))
    base = rfnoc.load(ROOT / "rfnoc" / "scenarios" / "radio.yaml").override(
        {
            **RADIO,
            "sensors": {"positions": field().tolist()},
            "sensing.height": 0.0,
            "time.dt": DT,
            "estimator.motion": "random_walk",
            "estimator.motion_std": a.motion_std,
            "estimator.initial_covariance": [4.0, 4.0],
        }  # fmt: skip
    )
    variants = {"ekf": {"estimator.kind": "ekf"}, "ukf": {"estimator.kind": "ukf"}, "pf": {"estimator.kind": "pf"},
                "pf, negative information": {"estimator.kind": "pf", "estimator.negative_information": True},
                "pf, negative information, loss told 30 %": {"estimator.kind": "pf",
                    "estimator.negative_information": True, "sensing.packet_loss": 0.3},
                "pf, negative information, loss told 7.5 %": {"estimator.kind": "pf",
                    "estimator.negative_information": True, "sensing.packet_loss": 0.075}}  # fmt: skip
    rmse: dict[str, list[float]] = {k: [] for k in variants}
    bound, cost = [], dict.fromkeys(variants, 0.0)
    settle = int(SETTLE / DT)
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(a.seeds):
            rng = np.random.default_rng([5, seed])
            path = walk(rng, steps)
            sc = base.override({"estimator.initial_estimate": (path[0] + rng.normal(0, 2.0, 2)).tolist()})
            rec = recording(sc, path, rng, Path(tmp) / f"tag{seed}.csv")
            B = pcrb.random_walk(sc.model(), path, np.full(steps, DT), np.diag([4.0, 4.0]), a.motion_std)
            bound.append(float(np.sqrt(np.mean((B[:, 0, 0] + B[:, 1, 1])[settle:]))))
            for name, changes in variants.items():
                t0 = time.perf_counter()
                r = rfnoc.replay(rec, scenario=sc.override(changes), out=Path(tmp) / name, seed=seed)
                cost[name] += time.perf_counter() - t0
                e2 = np.sum((r.estimate[:, :2] - path) ** 2, axis=1)
                rmse[name].append(float(np.sqrt(np.mean(e2[settle:]))))
    b = float(np.mean(bound))
    print(f"{a.seeds} tags, {a.minutes:g} min each at {SPEED} m/s, 12 sensors, motion_std {a.motion_std} m/√s; "
          f"steady state (after {SETTLE:g} s): the random walk's PCRB, RMS over time and seeds {b:.3f} m")  # fmt: skip
    for name, v in rmse.items():
        m = float(np.sqrt(np.mean(np.square(v))))
        print(f"  {name:42s} RMSE {m:.3f} m ({m / b:.2f}x the bound), median over seeds {np.median(v):.3f} m, "
              f"{cost[name] / a.seeds:.2f} s per replay")  # fmt: skip


if __name__ == "__main__":
    main()
