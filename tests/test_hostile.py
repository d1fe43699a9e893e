"""The faults a hostile week of use found (issue 15), each reproduced: bad files, races, corrupt logs."""

import os
import stat

import pytest
from typer.testing import CliRunner

from rfnoc.cli import app
from rfnoc.errors import ScenarioError
from rfnoc.scenario import MAX_FILE_BYTES, load_scenario, read_scenario

from .conftest import CONFIGS

runner = CliRunner()
PAPER_TEXT = (CONFIGS / "paper.yaml").read_text()


def paper_with(old: str, new: str) -> str:
    assert old in PAPER_TEXT, old
    return PAPER_TEXT.replace(old, new, 1)


GRID = "\n".join(PAPER_TEXT.splitlines()[17:21])  # the grid block of sensors:
BAD_FILES = {
    "negative seed": (paper_with("seed: 1", "seed: -1"), "seed: Input should be greater than or equal to 0"),
    "sexagesimal horizon": (paper_with("horizon: 60.0", "horizon: 1:00"), "time.horizon: Input should be a valid"),
    "horizon 1e308": (paper_with("horizon: 60.0", "horizon: 1e308"), "horizon / dt = inf samples"),
    "5000-digit number": (paper_with("seed: 1", "seed: " + "1" * 5000), "invalid YAML: Exceeds the limit"),
    "deep nesting": ("a: " + "[" * 100_000, "invalid YAML: nested too deeply"),
    "duplicate key": (paper_with("  range: 4.0", "  range: 4.0\n  range: 0.5"), "key 'range' on lines 25 and 26"),
    "reversed random bounds": (
        paper_with(GRID, "  random: {x: [8, -8], y: [-8, 8], count: 9}"),
        "sensors.random.x: the lower bound must come first",
    ),
    "negative layout seed": (
        paper_with(GRID, "  random: {x: [-8, 8], y: [-8, 8], count: 9, seed: -3}"),
        "sensors.random.seed: Input should be greater than or equal to 0",
    ),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_scenario_files_are_clear_errors(tmp_path, case):
    text, expected = BAD_FILES[case]
    path = tmp_path / "s.yaml"
    path.write_text(text)
    for command in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "o")]):
        res = runner.invoke(app, command)
        assert res.exit_code == 2, (case, res.output)
        assert expected in res.stderr and str(path) in res.stderr and "Traceback" not in res.output, res.stderr


def test_consecutive_waypoints_must_differ():
    from .conftest import scenario_dict

    data = scenario_dict()
    data["trajectory"] = {"type": "waypoints", "points": [[0, 0], [1, 1], [1, 1], [2, 0]]}
    from rfnoc.scenario import validate_data

    with pytest.raises(ScenarioError, match=r"trajectory.points: points 1 and 2 are the same"):
        validate_data(data)


def test_a_wheel_speed_in_an_error_is_short(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(paper_with("wheel_radius: 0.0825", "wheel_radius: 1.0e-300"))
    res = runner.invoke(app, ["validate", str(path)])
    assert res.exit_code == 2 and "e+299 rad/s" in res.stderr and len(res.stderr) < 400, res.stderr


def test_dev_zero_is_refused_without_reading_it_all():
    with pytest.raises(ScenarioError, match="larger than 1 MiB"):
        load_scenario("/dev/zero")
    assert MAX_FILE_BYTES == 1 << 20


def test_a_fifo_is_read_once_and_its_bytes_attached(tmp_path):
    fifo = tmp_path / "paper.yaml"
    os.mkfifo(fifo)
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    import threading

    writer = threading.Thread(target=lambda: fifo.write_text(PAPER_TEXT))
    writer.start()
    sc, data = read_scenario(fifo)
    writer.join()
    assert sc.name == "paper" and data == PAPER_TEXT.encode()


def test_run_attaches_the_bytes_of_a_pipe(tmp_path):
    import threading

    from rfnoc.log import read_run

    fifo = tmp_path / "paper.yaml"
    os.mkfifo(fifo)
    writer = threading.Thread(target=lambda: fifo.write_text(PAPER_TEXT))
    writer.start()
    res = runner.invoke(app, ["run", str(fifo), "--out", str(tmp_path / "o"), "--no-viz"])
    writer.join()
    assert res.exit_code == 0, res.output
    assert read_run(tmp_path / "o" / "paper-seed1.mcap").attachments == {"paper.yaml": PAPER_TEXT.encode()}


# ---------------------------------------------------------------- logs: writers, CRCs, recover


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    """A 12 s paper run's log (121 samples, several chunks), and its scenario."""
    from rfnoc.experiment import prepare, run

    from .conftest import scenario_dict

    data = scenario_dict()
    data["time"]["horizon"] = 12.0
    from rfnoc.scenario import validate_data

    sc = validate_data(data)
    out = tmp_path_factory.mktemp("short")
    result = run(prepare(sc), 3, out, viz=False)
    return result.path


def test_two_writers_of_one_name_never_share_a_part_and_the_second_does_not_replace_the_first(tmp_path):
    from rfnoc.errors import LogExists
    from rfnoc.log import open_log, read_run

    path = tmp_path / "x.mcap"
    first, second = open_log(path, "t"), open_log(path, "t")
    wa, wb = first.__enter__(), second.__enter__()  # both are writing at once
    parts = sorted(tmp_path.glob("x.mcap.*.part"))
    assert len(parts) == 2  # each its own file
    wa.metadata("rfnoc.model", {"who": "a"})
    wb.metadata("rfnoc.model", {"who": "b"})
    first.__exit__(None, None, None)
    with pytest.raises(LogExists, match="written by another process"):
        second.__exit__(None, None, None)
    assert read_run(path).metadata["rfnoc.model"] == {"who": "a"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.mcap"]


def test_two_run_processes_racing_for_one_log_name_leave_one_valid_log(tmp_path):
    import subprocess
    import sys

    from rfnoc.log import read_run

    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text(PAPER_TEXT)
    b.write_text(paper_with("  range: 4.0", "  range: 3.0"))  # same name, another run
    out = tmp_path / "out"
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "rfnoc", "run", str(p), "--out", str(out), "--no-viz"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for p in (a, b)
    ]
    results = [(p.wait(), p.stderr.read()) for p in procs]
    assert sorted(code for code, _ in results) in ([0, 2], [0, 0]), results  # [0, 0]: one ran after the other
    for code, stderr in results:
        assert code == 0 or ("exists" in stderr or "another process" in stderr), stderr
        assert "Traceback" not in stderr
    log = read_run(out / "paper-seed1.mcap")  # every CRC checks
    assert log.t.size == 601 and [p.name for p in out.iterdir()] == ["paper-seed1.mcap"]


def chunk_spans(data: bytes) -> list[tuple[int, int]]:
    """(start, end) of the body of every Chunk record (opcode 0x06) of an MCAP file's bytes."""
    import struct

    spans, pos = [], 8  # after the magic
    while pos + 9 <= len(data):
        opcode, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        if opcode == 0x06:
            spans.append((pos + 9, min(pos + 9 + length, len(data))))
        pos += 9 + length
    return spans


def flip(data: bytes, bit: int) -> bytes:
    b = bytearray(data)
    b[bit // 8] ^= 1 << (bit % 8)
    return bytes(b)


def test_report_never_computes_on_a_flipped_bit(tmp_path, short_log):
    import numpy as np

    from rfnoc.errors import LogCorrupt
    from rfnoc.log import read_run

    good = read_run(short_log)
    data = short_log.read_bytes()
    rng = np.random.default_rng(0)
    refused = 0
    for bit in rng.integers(0, 8 * len(data), 60):
        path = tmp_path / "flipped.mcap"
        path.write_bytes(flip(data, int(bit)))
        try:
            log = read_run(path)
        except LogCorrupt:
            refused += 1
            continue
        # read: then every number is the original's (the bit was in the index, which is not read)
        for name in ("truth", "estimate", "covariance", "control", "gain_P", "gain_C", "nominal"):
            assert np.array_equal(getattr(log, name), getattr(good, name), equal_nan=True), (bit, name)
        assert log.metadata == good.metadata and log.visible == good.visible
    assert refused >= 40  # most of the file is data, all of it under a CRC
    res = runner.invoke(app, ["report", str(tmp_path / "flipped.mcap"), str(short_log)])
    path.write_bytes(flip(data, 8 * (len(data) // 3)))
    res = runner.invoke(app, ["report", str(path)])
    # the chunk's CRC, or zstd's own check first, as the bit's place in the compressed chunk decides (the
    # log's bytes move with its provenance: a commit, a dirty tree)
    said = "CRC" in res.stderr or "Data corruption detected" in res.stderr
    assert res.exit_code == 2 and said and "Traceback" not in res.output, res.output


def test_recover_keeps_every_sample_of_a_complete_log(tmp_path, short_log):
    import numpy as np

    from rfnoc.log import read_run

    target = tmp_path / "r.mcap"
    res = runner.invoke(app, ["recover", str(short_log), "--out", str(target)])
    assert res.exit_code == 0, res.output
    assert "121 complete samples recovered (up to t = 12 s)" in res.stdout
    a, b = read_run(short_log), read_run(target)
    assert np.array_equal(a.truth, b.truth) and np.array_equal(a.control, b.control) and b.control.shape[0] == 120


def test_recover_stops_at_a_damaged_chunk_with_a_message(tmp_path, paper_prepared):
    import numpy as np

    from rfnoc.experiment import run
    from rfnoc.log import read_run

    data = run(paper_prepared, 3, tmp_path / "full", viz=False).path.read_bytes()  # 16 chunks
    cut = data[: len(data) * 2 // 3]  # a crash: no summary, no footer
    part = tmp_path / "paper-seed3.mcap.0badf00d.part"
    part.write_bytes(cut)
    res = runner.invoke(app, ["recover", str(part)])
    assert res.exit_code == 0, res.output
    clean = read_run(tmp_path / "paper-seed3.recovered.mcap")
    start, end = chunk_spans(cut)[4]  # one bit in the 5th chunk's compressed records
    part.write_bytes(flip(cut, 8 * (start + end) // 2))
    res = runner.invoke(app, ["recover", str(part), "--force"])
    assert res.exit_code == 0 and "salvage stopped after t = " in res.stderr and "damaged" in res.stderr, res.output
    damaged = read_run(tmp_path / "paper-seed3.recovered.mcap")
    kept = damaged.t.size
    assert 0 < kept < clean.t.size and kept < 5 * 50  # no sample of the damaged chunk or after it
    assert np.array_equal(damaged.t, np.arange(kept) * 0.1)  # no jump in time
    assert np.array_equal(damaged.truth, clean.truth[:kept]) and np.array_equal(damaged.control, clean.control[:kept])
    assert "the next chunk is damaged" in damaged.metadata["rfnoc.summary"]["reason"]


# ---------------------------------------------------------------- sweeps: locks, processes, faults, sizes

RFNOC = str(__import__("pathlib").Path(__import__("sys").executable).parent / "rfnoc")  # the console script
PAPER = str(CONFIGS / "paper.yaml")


def descendants(pid: int) -> set[int]:
    """Every process below ``pid``, from /proc."""
    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                ppid = int(open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def alive(pid: int) -> bool:
    try:
        state = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def start_sweep(out, *extra):
    import signal
    import subprocess

    cmd = [RFNOC, "sweep", PAPER, "--out", str(out), "--range", "2:6:1", "--seeds", "2000", "--workers", "2",
           "--chunk", "50", "--logs", "none", *extra]  # fmt: skip
    # Ctrl-C's default disposition, as from a terminal: a background job inherits it ignored, and the
    # interpreter then leaves it so until rfnoc's handler is installed (a Ctrl-C in the imports is lost)
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip


def wait_for_rows(out, proc, rows=2):
    import time

    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        f = out / "results.csv"
        if f.exists() and len(f.read_text().splitlines()) > rows:
            return
        time.sleep(0.02)
    raise AssertionError("the sweep did not start writing rows")


def test_a_second_sweep_on_a_directory_in_use_is_refused_and_a_killed_sweep_leaves_nothing_running(tmp_path):
    import signal
    import time

    out = tmp_path / "s"
    proc = start_sweep(out)
    wait_for_rows(out, proc)
    for args in ([], ["--resume"]):  # the same sweep again, or its own resume, while it runs
        res = runner.invoke(app, ["sweep", PAPER, "--out", str(out), "--range", "2:6:1", "--seeds", "2000", *args])
        assert res.exit_code == 2 and "in use by another rfnoc sweep" in res.stderr and "Traceback" not in res.output
    below = descendants(proc.pid)
    assert len(below) >= 3  # the forkserver, the resource tracker, workers
    proc.send_signal(signal.SIGKILL)  # the parent alone: its workers must not outlive it
    proc.wait()
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(alive(p) for p in below):
        time.sleep(0.05)
    assert not [p for p in below if alive(p)], "processes outlived the killed sweep"
    resume = ["sweep", PAPER, "--out", str(out), "--range", "2:6:1", "--seeds", "2000", "--logs", "none", "--resume"]
    res = runner.invoke(app, resume)  # the lock died with the killed sweep
    assert res.exit_code == 0, res.output
    from rfnoc.sweeps import read_results

    rows, torn = read_results(out / "results.csv")
    assert len(rows) == 10000 and len({r["run_id"] for r in rows}) == 10000 and not torn
    assert not [r for r in rows if r["status"] == "error"]


def test_workers_import_the_parents_rfnoc_whatever_the_working_directory_holds(tmp_path):
    import subprocess

    shadow = tmp_path / "rfnoc"  # e.g. the parent directory of a checkout named rfnoc
    shadow.mkdir()
    (shadow / "__init__.py").write_text("raise ImportError('the shadowing rfnoc')\n")
    cmd = [RFNOC, "sweep", PAPER, "--out", "s", "--range", "3,4", "--seeds", "4", "--workers", "2", "--logs", "none",
           "--chunk", "2"]  # fmt: skip
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    from rfnoc.sweeps import read_results

    rows, _ = read_results(tmp_path / "s" / "results.csv")
    assert len(rows) == 8 and all(r["status"] == "ok" for r in rows)


def test_a_sweep_whose_runs_error_exits_1_with_the_first_cause(tmp_path, monkeypatch):
    from rfnoc import sweeps

    def broken(chunk):
        raise ValueError("boom in the engine")

    monkeypatch.setattr(sweeps, "run_chunk", broken)  # what the executors call
    res = runner.invoke(app, ["sweep", PAPER, "--out", str(tmp_path / "s"), "--range", "3,4", "--seeds", "3",
                              "--workers", "1", "--logs", "none"])  # fmt: skip
    assert res.exit_code == 1, res.output
    assert "6 of 6 runs failed with an error" in res.stderr and "ValueError: boom in the engine" in res.stderr


def test_a_full_disk_while_appending_keeps_the_table_whole_and_resume_completes(tmp_path, monkeypatch):
    import errno

    from rfnoc.sweeps import store as sweep_mod

    args = ["--range", "3,4", "--seeds", "3", "--workers", "1", "--logs", "none", "--chunk", "2"]
    ref = runner.invoke(app, ["sweep", PAPER, "--out", str(tmp_path / "ref"), *args])
    assert ref.exit_code == 0
    calls = {"n": 0}
    real_fsync = os.fsync

    def fsync(fd):
        calls["n"] += 1
        if calls["n"] == 5:  # sweep.json, the first chunk's step sums and rows, the second's step sums, full
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(sweep_mod.os, "fsync", fsync)
    out = tmp_path / "s"
    res = runner.invoke(app, ["sweep", PAPER, "--out", str(out), *args])
    assert res.exit_code == 1 and "no space left on the device holding" in res.stderr, res.output
    assert "Traceback" not in res.output
    text = (out / "results.csv").read_text()
    assert text.endswith("\n") and len(text.splitlines()) == 3  # the header and the first chunk, no torn line
    monkeypatch.setattr(sweep_mod.os, "fsync", real_fsync)
    res = runner.invoke(app, ["sweep", PAPER, "--out", str(out), *args, "--resume"])
    assert res.exit_code == 0, res.output
    strip = lambda p: [line for line in p.read_text().splitlines()]  # noqa: E731
    assert strip(out / "results.csv") == strip(tmp_path / "ref" / "results.csv")


def test_a_real_full_disk_is_reported_as_such(tmp_path):
    """On a 2 MiB tmpfs (where this machine lets root mount one): logs that cannot fit."""
    import subprocess

    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here")
    try:
        res = subprocess.run([RFNOC, "sweep", PAPER, "--out", str(mnt / "s"), "--range", "3,4", "--seeds", "4",
                              "--workers", "1", "--logs", "all"], capture_output=True, text=True)  # fmt: skip
        assert res.returncode == 1 and "no space left on the device holding" in res.stderr, res.stderr
        assert "Traceback" not in res.stderr and not list(mnt.glob("s/logs/*.part"))
        res = subprocess.run([RFNOC, "run", PAPER, "--out", str(mnt / "r")], capture_output=True, text=True)
        assert res.returncode == 1 and "No space left on device" in res.stderr and not list(mnt.glob("r/*"))
    finally:
        subprocess.run(["umount", str(mnt)])


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--seeds", "100000000000"], "100,000,000,000 runs"),
        (["--range", "1:1000000:1"], "1,000,000 grid points"),
        (["--range", "1:1e12:1"], "an axis has at most 1e6"),
        (["--set", "time.horizon=1000000.0"], "steps"),
        (["--set", "seed=1,2"], "'seed' cannot be swept"),
        (["--set", "description=a,b"], "'description' cannot be swept"),
        (["--range", "3,3,3"], "sensing.range: 3.0 is given 3 times"),
        (["--range", ""], "empty"),
        (["--seed", "-1"], "'--seed'"),
        (["--workers", "-1"], "'--workers'"),
        (["--out", "/etc/passwd/x"], "cannot write the sweep directory: Not a directory"),
        (["--out", "/tmp/" + "x" * 300], "cannot write the sweep directory: File name too long"),
    ],
)
def test_sweeps_that_cannot_mean_anything_or_cannot_fit_are_refused(tmp_path, args, expected):
    import time

    out = [] if "--out" in args else ["--out", str(tmp_path / "s")]
    start = time.monotonic()
    res = runner.invoke(app, ["sweep", PAPER, *out, *args])
    assert res.exit_code == 2 and expected in res.output and "Traceback" not in res.output, res.output
    if "grid points" in expected or "runs" in expected:
        assert "--allow-large" in res.stderr and "GiB" in res.stderr
    assert time.monotonic() - start < 30  # refused, not attempted (a generous bound: no timing claim)


def test_a_run_too_long_to_finish_is_refused_with_its_estimate(tmp_path):
    path = tmp_path / "long.yaml"
    path.write_text(paper_with("horizon: 60.0", "horizon: 100000.0"))
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "one run of 1,000,000 steps x 25 sensors: about" in res.stderr, res.output
    assert "--allow-large" in res.stderr and not (tmp_path / "o").exists()
    res = runner.invoke(app, ["validate", str(path)])  # valid, but its solve is not attempted
    assert res.exit_code == 0 and "rfnoc run refuses it unless given --allow-large" in res.stderr, res.output
    path.write_text(paper_with("    count: 5", "    count: 1000"))
    res = runner.invoke(app, ["validate", str(path)])
    assert res.exit_code == 2 and "1,000,000 sensors; rfnoc simulates at most 100,000" in res.stderr


def test_batches_shrink_so_long_runs_fit_in_memory():
    from rfnoc import budget
    from rfnoc.sweeps import chunk_size

    assert chunk_size(10_000, 2) == 1000  # the paper: the engine's best batch
    long = chunk_size(10_000, 2, steps=1_000_000, sensors=25)
    assert long * budget.batch_bytes_per_run(1_000_000, 25) <= budget.BATCH_BYTES and long >= 1


def test_a_description_change_does_not_block_resume(tmp_path):
    args = ["--range", "3,4", "--seeds", "2", "--workers", "1", "--logs", "none"]
    out = tmp_path / "s"
    assert runner.invoke(app, ["sweep", PAPER, "--out", str(out), *args]).exit_code == 0
    before = (out / "results.csv").read_text()
    edited = tmp_path / "paper.yaml"
    edited.write_text(paper_with("description: Section V", "description: Now with a better description. Section V"))
    res = runner.invoke(app, ["sweep", str(edited), "--out", str(out), *args, "--resume"])
    assert res.exit_code == 0, res.output
    assert (out / "results.csv").read_text() == before


def test_report_reads_a_table_with_a_torn_last_line(tmp_path):
    args = ["--range", "3,4", "--seeds", "2", "--workers", "1", "--logs", "none"]
    out = tmp_path / "s"
    assert runner.invoke(app, ["sweep", PAPER, "--out", str(out), *args]).exit_code == 0
    text = (out / "results.csv").read_text()
    (out / "results.csv").write_text(text[: len(text) - 40])
    res = runner.invoke(app, ["report", str(out), "--format", "json"])
    assert res.exit_code == 0 and "cut short" in res.stderr, res.output
    import json

    points = json.loads(res.stdout)["sweeps"][0]["points"]
    assert [p["runs"] for p in points] == [2, 1]


def test_ctrl_c_in_the_first_moments_prints_no_traceback(tmp_path):
    import signal
    import subprocess
    import time

    from rfnoc import engine

    engine.warm_up()  # the kernel in the cache: what is timed below is start-up, not a first compile
    for delay in (0.1, 0.25, 0.4, 0.55, 0.7):
        out = tmp_path / f"s{delay}"
        proc = start_sweep(out)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
        if "init_import_site" in stderr:
            continue  # the signal came before Python itself had started (a loaded machine): Python's to report
        assert proc.returncode == 130 and "Traceback" not in stderr, (delay, stderr)
        assert "interrupted" in stderr, (delay, stderr)
    assert subprocess  # noqa: B018


def test_a_stop_that_cuts_an_object_short_prints_no_finalizer_traceback():
    """A SIGTERM inside a constructor (seen in CI: numpy's ZipFile, reading a cached plan mid-sweep)
    leaves an object whose ``__del__`` fails; Python would print that as 'Exception ignored'."""
    import subprocess
    import sys

    code = (
        "import os, signal\n"
        "from rfnoc import cli\n"
        "class Half:\n"
        "    def __init__(self):\n"
        "        os.kill(os.getpid(), signal.SIGTERM)  # the stop lands here, before ready is set\n"
        "        self.ready = True\n"
        "    def __del__(self):\n"
        "        self.ready  # AttributeError, as ZipFile.__del__ on a ZipFile cut short\n"
        "cli.app = lambda: Half()\n"
        "cli.main()\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 143 and done.stderr.strip() == "terminated", done.stderr


def test_recover_stops_at_a_gap_in_the_time_sequence(tmp_path):
    from rfnoc.log import NS, TOPICS, LogWriter, recover

    part = tmp_path / "gap.mcap.00000000.part"
    with open(part, "wb") as f:
        w = LogWriter(f, "test")
        w.metadata("rfnoc.model", {"dt": "0.1", "horizon": "1.0"})
        for k in (0, 1, 3):  # sample 2 is missing on every topic
            for topic in TOPICS:
                w.message(topic, int(round(k * 0.1 * NS)), {"t": k * 0.1})
        w.finish()
    kept, last, stopped = recover(part, tmp_path / "out.mcap", "test")
    assert kept == 2 and last == 0.1 and "a gap in the time sequence" in stopped and "0.2 s was due" in stopped
