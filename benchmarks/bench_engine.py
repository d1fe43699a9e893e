"""Start-up, compile time and speed of the compiled engine, side by side with the engine as it landed.

    python benchmarks/bench_engine.py [--against 7d4b216 ...] [--only NAME ...] [--quick]

Each commit is checked out into a temporary git worktree and run from it (``PYTHONPATH``) in fresh
processes with their own empty cache directories, as a new user meets it; "now" is this working
tree. Prints one table: a row per measurement, a column per tree, and each tree's ratio to the first.
Not a test: run it by hand on an otherwise idle machine and read the table.

Rows (``--only``): first_run (``rfnoc run paper``, empty cache, compile included),
more_kinds (then the UKF's, the PF's and dead reckoning's first run, where the tree has them),
warm_run, version (``rfnoc --version``; floor: ``import typer``), engine (EKF, paper scenario,
metrics only, 1,000 runs on one core), pf (1,000 particles), radio (log-distance against the
quartic), sweep (``--range 4 --seeds 10000 --workers 2 --logs none``), dask (a fresh Dask worker,
as on another machine: a LocalCluster worker with an empty cache directory, its first EKF kernel).
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LANDED = "7d4b216"  # the compiled engine as it landed
ROWS = ("first_run", "more_kinds", "warm_run", "version", "engine", "pf", "radio", "sweep", "dask")

FRESH_WORKER = """
import sys, tempfile, time
from dask.distributed import Client, LocalCluster

def first_kernel():
    t0 = time.perf_counter()
    from rfnoc import engine
    try:
        engine.warm_up("ekf")
    except TypeError:  # the landed engine: one kind
        engine.warm_up()
    return time.perf_counter() - t0

cache = tempfile.mkdtemp()
env = {"RFNOC_CACHE_DIR": cache, "PYTHONPATH": sys.argv[1]}
with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, env=env, dashboard_address=None) as cluster:
    with Client(cluster) as client:
        print(client.submit(first_kernel, pure=False).result())
"""

THROUGHPUT = """
import sys, time
import numpy as np
from rfnoc import engine
from rfnoc.experiment import prepare
from rfnoc.scenario import load_scenario
sc = load_scenario(sys.argv[1])
if len(sys.argv) > 3:
    sc = sc.override(dict(o.split("=") for o in sys.argv[3:]))
p = prepare(sc)
kw = {"estimator": p.estimator, "controller": p.controller} if hasattr(p, "estimator") else {}
seeds = [np.random.SeedSequence([1, i]) for i in range(int(sys.argv[2]))]
engine.simulate(p.model, p.plan, p.start, seeds[:2], **kw)  # compiled or loaded
best = float("inf")
for _ in range(3):
    t0 = time.perf_counter()
    engine.simulate(p.model, p.plan, p.start, seeds, **kw)
    best = min(best, time.perf_counter() - t0)
print(len(seeds) / best)
"""


def tree_of(commit: str | None) -> Path:
    """The working tree (None) or a temporary worktree checked out at ``commit``."""
    if commit is None:
        return ROOT
    where = Path(tempfile.mkdtemp(prefix=f"rfnoc-{commit}-"))
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-f", str(where), commit], check=True,
                   capture_output=True)  # fmt: skip
    return where


def seconds(cmd: list[str], env: dict[str, str], cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env, cwd=cwd)
    return time.perf_counter() - t0


class Tree:
    def __init__(self, name: str, path: Path) -> None:
        self.name, self.path = name, path
        self.cache = tempfile.mkdtemp(prefix="rfnoc-bench-cache-")
        self.env = {**os.environ, "PYTHONPATH": str(path), "RFNOC_CACHE_DIR": self.cache}
        self.env.pop("NUMBA_CACHE_DIR", None)
        self.out = tempfile.mkdtemp(prefix="rfnoc-bench-out-")

    def scenario(self, name: str) -> str:
        """A shipped scenario's file in this tree (configs/ before they were package data)."""
        shipped = self.path / "rfnoc" / "scenarios" / name
        return str(shipped if shipped.exists() else self.path / "configs" / name)

    def rfnoc(self, *args: str) -> float:
        return seconds([sys.executable, "-m", "rfnoc", *args], self.env, self.path)

    def run(self, *extra: str) -> float:
        return self.rfnoc("run", self.scenario("paper.yaml"), "--out", self.out, "--force", *extra)

    def has(self, kind: str) -> bool:
        schema = self.path / "rfnoc" / "scenario" / "schema.py"
        return f'"{kind}"' in (schema if schema.exists() else self.path / "rfnoc" / "scenario.py").read_text()

    def throughput(self, runs: int, *overrides: str, config: str = "paper.yaml") -> float | None:
        """Runs/s of the engine alone on one core (None: the tree cannot run it)."""
        script = [sys.executable, "-c", THROUGHPUT, self.scenario(config), str(runs), *overrides]
        env = {**self.env, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        done = subprocess.run(script, capture_output=True, text=True, env=env, cwd=self.path)
        return float(done.stdout.split()[-1]) if done.returncode == 0 else None


def measure(tree: Tree, rows: tuple[str, ...], quick: bool) -> dict[str, float | None]:
    got: dict[str, float | None] = {}
    repeat = 1 if quick else 3
    if "first_run" in rows:
        got["first run, empty cache (s)"] = tree.run()
    if "more_kinds" in rows:
        tree.run()  # the EKF's kernel compiled
        for kind in ("ukf", "pf", "dead_reckoning"):
            ok = tree.has(kind)
            got[f"  then the {kind}'s first run (s)"] = tree.run("--set", f"estimator.kind={kind}") if ok else None
    if "warm_run" in rows:
        tree.run()
        got["warm run (s)"] = min(tree.run() for _ in range(repeat))
    if "version" in rows:
        try:
            got["rfnoc --version (s)"] = min(tree.rfnoc("--version") for _ in range(repeat + 2))
        except subprocess.CalledProcessError:  # the landed engine's CLI had no --version
            got["rfnoc --version (s)"] = None
        got["rfnoc --help (s)"] = min(tree.rfnoc("--help") for _ in range(repeat + 2))
        typer = [sys.executable, "-c", "import typer"]
        got["  floor: import typer (s)"] = min(seconds(typer, tree.env, tree.path) for _ in range(repeat + 2))
    if "engine" in rows:
        got["engine, EKF, 1 core (runs/s)"] = tree.throughput(200 if quick else 1000)
    if "pf" in rows:
        got["engine, PF 1,000 particles (runs/s)"] = tree.throughput(20 if quick else 100, "estimator.kind=pf")
    if "radio" in rows:
        got["engine, log-distance radio (runs/s)"] = tree.throughput(200 if quick else 1000, config="radio.yaml")
    if "sweep" in rows:
        seeds = 2000 if quick else 10000
        cmd = ["sweep", tree.scenario("paper.yaml"), "--range", "4", "--seeds", str(seeds),
               "--workers", "2", "--logs", "none"]  # fmt: skip
        tree.rfnoc(*cmd, "--out", tempfile.mkdtemp() + "/s")  # compiled, planned once
        got[f"sweep {seeds} seeds, 2 workers (runs/s)"] = seeds / min(
            tree.rfnoc(*cmd, "--out", tempfile.mkdtemp() + "/s") for _ in range(repeat)
        )
    if "dask" in rows:
        script = [sys.executable, "-c", FRESH_WORKER, str(tree.path)]
        try:
            done = subprocess.run(script, check=True, capture_output=True, text=True, env=tree.env, cwd=tree.path)
            got["a fresh Dask worker's first kernel (s)"] = float(done.stdout.split()[-1])
        except subprocess.CalledProcessError:
            got["a fresh Dask worker's first kernel (s)"] = None
    return got


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--against", nargs="*", default=[LANDED], help="commits to compare with the working tree")
    ap.add_argument("--only", nargs="*", choices=ROWS, default=list(ROWS))
    ap.add_argument("--quick", action="store_true", help="fewer runs and repeats")
    args = ap.parse_args()
    trees = [Tree(c, tree_of(c)) for c in args.against] + [Tree("now", ROOT)]
    try:
        results = [measure(t, tuple(args.only), args.quick) for t in trees]
    finally:
        for t in trees[:-1]:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(t.path)], check=False)
    cpu = next((line.split(":")[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "?")
    print(f"# {platform.node()}: {cpu}, {os.cpu_count()} cores, python {platform.python_version()}")
    print(f"| {'':42s} | " + " | ".join(f"{t.name:>9s}" for t in trees) + " | " + " | ".join(
        f"{t.name + ' / ' + trees[0].name:>12s}" for t in trees[1:]) + " |")  # fmt: skip
    print("|" + "---|" * (1 + 2 * len(trees) - 1))
    for row in results[-1]:
        values = [r.get(row) for r in results]
        cells = [f"{v:9.2f}" if v is not None else f"{'—':>9s}" for v in values]
        base = values[0]
        ratios = [f"{v / base:12.2f}" if v is not None and base else f"{'—':>12s}" for v in values[1:]]
        print(f"| {row:42s} | " + " | ".join(cells) + " | " + " | ".join(ratios) + " |")


if __name__ == "__main__":
    main()
