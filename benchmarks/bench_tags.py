"""A carried tag without odometry (``estimator.motion: random_walk``) against the bound of that model:
the tag walks a random path at 0.3 m/s through a field of 12 sensors whose packets are lost at 10-20 %
each (the estimators are told 15 %), with 5.5 dB shadowing rounded to 1 dB; each seed its own path,
readings and recording (t, rss_<id>, x, y), replayed by ``rfnoc.replay``.

    python benchmarks/bench_tags.py [--seeds 20] [--minutes 5] [--packets]

Reports the steady-state RMSE (after the first 30 s) of each estimator against the random walk's
PCRB along the same path (``pcrb.random_walk``), and the particle filter with negative information
when the loss it is told is right and when it is misstated by a factor of two. Not a test. The
readings are per epoch (0.1 s), or with ``--packets`` packets at their own times: each sensor
advertises at 10 Hz from its own phase (with 1 ms of jitter), a packet format recording
(``rfnoc.packets``), the bound over the packets sent. ``--speed`` times the replay of 10 minutes of
12 sensors at 10 packets/s (72,000 packets) by the EKF and the PF (1,000 particles), end to end.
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


def packet_recording(sc, rng: np.random.Generator, minutes: float, out: Path,
                     loss: tuple[float, float] = (0.1, 0.2)) -> tuple[Path, np.ndarray, np.ndarray]:  # fmt: skip
    """Packets of every sensor at 10 Hz along a walk (the path sampled at each packet's time), each heard
    with its own shadowing draw and loss; returns the file, the advertising samples' times and which
    sensor sent at each (for the bound)."""
    pl = sc.model().sensing.path_loss
    S = pl.heights.size
    phase = rng.uniform(0.0, 0.1, S)
    sent_t = np.concatenate([phase[j] + 0.1 * np.arange(int(minutes * 600)) for j in range(S)])
    sent_j = np.repeat(np.arange(S), int(minutes * 600))
    sent_t = sent_t + rng.normal(0.0, 0.001, sent_t.size)
    order = np.argsort(sent_t)
    sent_t, sent_j = sent_t[order], sent_j[order]
    grid = walk(rng, int(np.ceil(sent_t[-1] / DT)) + 1)
    at = np.column_stack([np.interp(sent_t, DT * np.arange(grid.shape[0]), grid[:, i]) for i in range(2)])
    d2 = np.sum((at[:, None, :] - sc.model().sensing.positions[None]) ** 2, axis=-1)  # [packets, S]
    mean = pl.mean(d2)[np.arange(sent_j.size), sent_j]
    z = np.round(mean + pl.shadowing_std * rng.standard_normal(mean.size))
    heard = (z >= pl.sensitivity) & (rng.random(z.size) >= rng.uniform(*loss, S)[sent_j])
    rows = zip(sent_t[heard].tolist(), sent_j[heard].tolist(), z[heard].tolist(), at[heard].tolist(), strict=True)
    lines = ["t,sensor,rss,x,y"] + [f"{t!r},{j},{v!r},{x!r},{y!r}" for t, j, v, (x, y) in rows]
    out.write_text("\n".join(lines) + "\n")
    advertising = np.zeros((sent_t.size, S), dtype=bool)
    advertising[np.arange(sent_t.size), sent_j] = True
    return out, np.column_stack([sent_t, at]), advertising


def speed(base) -> None:
    """Replays of 10 minutes of 12 sensors at 10 packets/s, every packet heard, end to end (read, rows,
    replay, log), and the replay alone (the engine)."""
    base = base.override({"sensing.sensitivity": -120.0, "sensing.packet_loss": 0.0})
    with tempfile.TemporaryDirectory() as tmp:
        rec, _, _ = packet_recording(base, np.random.default_rng(9), 10.0, Path(tmp) / "ten.csv", (0.0, 0.0))
        packets = sum(1 for _ in open(rec)) - 1
        for name, changes in (("ekf", {"estimator.kind": "ekf"}),
                              ("pf, 1,000 particles", {"estimator.kind": "pf", "estimator.particles": 1000}),
                              ("pf, 1,000 particles, negative information", {"estimator.kind": "pf",
                               "estimator.negative_information": True})):  # fmt: skip
            sc = base.override(changes)
            rfnoc.replay(rec, scenario=sc, out=Path(tmp) / "warm", force=True)  # compiled, cached
            best, alone = np.inf, np.inf
            for _ in range(3):
                t0 = time.perf_counter()
                r = rfnoc.replay(rec, scenario=sc, out=Path(tmp) / name, force=True)
                t1 = time.perf_counter()
                estimate(sc, rec)
                best, alone = min(best, t1 - t0), min(alone, time.perf_counter() - t1)
            print(f"  {packets:,} packets ({r.t.size:,} samples with the misses), {name}: {best:.2f} s end to end, "
                  f"{alone:.2f} s without writing the log")  # fmt: skip


def estimate(sc, rec: Path) -> None:
    """What ``rfnoc.replay`` of a packet recording does but write its log: read, rows, the engine."""
    import dataclasses

    from rfnoc.core.noise import NoiseModel
    from rfnoc.engine import replay
    from rfnoc.packets import read_packets, rows, windows

    S = len(sc.sensors.id_list())
    p = read_packets(rec, sc.sensors.id_list())
    r = rows(p, S, windows(p, S, None))
    model = dataclasses.replace(sc.model(), actuator_noise=NoiseModel("gaussian", 0.0, sc.estimator.motion_std))
    nan = np.full((r.t.size, 3), np.nan)
    replay(model, sc.estimator_start(), sc.estimator_settings(), np.random.SeedSequence(0), nan, nan, r.truth,
           r.heard, r.readings, np.zeros((r.t.size - 1, 2)), np.diff(r.t), None, r.unknown)  # fmt: skip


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
    ap.add_argument("--packets", action="store_true")
    ap.add_argument("--speed", action="store_true")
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
    if a.speed:
        return speed(base)
    variants = {"ekf": {"estimator.kind": "ekf"}, "ukf": {"estimator.kind": "ukf"}, "pf": {"estimator.kind": "pf"},
                "pf, negative information": {"estimator.kind": "pf", "estimator.negative_information": True},
                "pf, negative information, loss told 30 %": {"estimator.kind": "pf",
                    "estimator.negative_information": True, "sensing.packet_loss": 0.3},
                "pf, negative information, loss told 7.5 %": {"estimator.kind": "pf",
                    "estimator.negative_information": True, "sensing.packet_loss": 0.075},
                "pf, negative information, constant velocity 0.2 m/s²": {"estimator.kind": "pf",
                    "estimator.negative_information": True, "estimator.motion": "constant_velocity",
                    "estimator.motion_std": 0.2}}  # fmt: skip
    rmse: dict[str, list[float]] = {k: [] for k in variants}
    bound, cost = [], dict.fromkeys(variants, 0.0)
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(a.seeds):
            rng = np.random.default_rng([5, seed])
            P0 = np.diag([4.0, 4.0])
            if a.packets:
                rec, sent, advertising = packet_recording(base, rng, a.minutes, Path(tmp) / f"tag{seed}.csv")
                t_b, path = sent[:, 0], sent[:, 1:]
                B = pcrb.random_walk(base.model(), path, np.diff(t_b), P0, a.motion_std, advertising)
            else:
                path = walk(rng, steps)
                t_b = DT * np.arange(path.shape[0])
                B = pcrb.random_walk(base.model(), path, np.full(steps, DT), P0, a.motion_std)
            sc = base.override({"estimator.initial_estimate": (path[0] + rng.normal(0, 2.0, 2)).tolist()})
            if not a.packets:
                rec = recording(sc, path, rng, Path(tmp) / f"tag{seed}.csv")
            bound.append(float(np.sqrt(np.mean((B[:, 0, 0] + B[:, 1, 1])[t_b >= SETTLE]))))
            for name, changes in variants.items():
                t0 = time.perf_counter()
                r = rfnoc.replay(rec, scenario=sc.override(changes), out=Path(tmp) / name, seed=seed)
                cost[name] += time.perf_counter() - t0
                e2 = np.sum((r.estimate[:, :2] - r.truth[:, :2]) ** 2, axis=1)
                rmse[name].append(float(np.sqrt(np.mean(e2[r.t >= SETTLE]))))
    b = float(np.mean(bound))
    print(f"{a.seeds} tags, {a.minutes:g} min each at {SPEED} m/s, 12 sensors, motion_std {a.motion_std} m/√s, "
          f"{'packets at their own times' if a.packets else 'epochs of 0.1 s'}; "
          f"steady state (after {SETTLE:g} s): the random walk's PCRB, RMS over time and seeds {b:.3f} m")  # fmt: skip
    for name, v in rmse.items():
        m = float(np.sqrt(np.mean(np.square(v))))
        print(f"  {name:42s} RMSE {m:.3f} m ({m / b:.2f}x the bound), median over seeds {np.median(v):.3f} m, "
              f"{cost[name] / a.seeds:.2f} s per replay")  # fmt: skip


if __name__ == "__main__":
    main()
