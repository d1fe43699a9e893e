"""The second hostile campaign (issue 21), on what rfnoc writes and how it stops: ``--force`` never
replaces what is not a regular file, no file is left truncated under its final name, SIGTERM stops
every command cleanly, a closed pipe is a clean exit. Real files, real processes, real signals."""

import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time

import pytest
from typer.testing import CliRunner

import rfnoc
from rfnoc.cli import app
from rfnoc.errors import FileExists, UnsafeTarget
from rfnoc.files import write_file

from .conftest import CONFIGS

runner = CliRunner()
RFNOC = shutil.which("rfnoc") or f"{sys.executable} -m rfnoc"
PAPER = str(CONFIGS / "paper.yaml")


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """A 10 s run of the paper's scenario (quartic, EKF), its log and its CSV export."""
    from rfnoc import engine

    for for_replay in (False, True):  # compiled (or loaded) here and marked, so that commands started here load it
        engine.warm_up("ekf", for_replay)
    d = tmp_path_factory.mktemp("short")
    res = rfnoc.run(rfnoc.load(PAPER, {"time.horizon": 10.0}), out=d)
    files = {p.name.split(".")[-2]: p for p in rfnoc.export(res.path)}
    return res, files


def special_files(d):
    """What is not a regular file, each made here: a FIFO, a directory, a socket, a dangling symlink, a
    symlink loop and, where this user may make one, a copy of /dev/full's device node."""
    made = {}
    os.mkfifo(d / "fifo")
    made["fifo"] = d / "fifo"
    (d / "dir").mkdir()
    made["dir"] = d / "dir"
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(d / "sock"))
    made["socket"] = d / "sock"
    os.symlink(d / "nowhere", d / "dangling")
    made["dangling"] = d / "dangling"
    os.symlink(d / "loop_b", d / "loop_a")
    os.symlink(d / "loop_a", d / "loop_b")
    made["loop"] = d / "loop_a"
    try:
        os.mknod(d / "full", 0o666 | stat.S_IFCHR, os.makedev(1, 7))
        made["device"] = d / "full"
    except PermissionError:
        pass
    return made


def kind(p):
    st = os.lstat(p)
    return stat.S_IFMT(st.st_mode), (os.readlink(p) if stat.S_ISLNK(st.st_mode) else None)


def test_write_file_replaces_only_a_regular_file_or_a_symlinks_regular_target(tmp_path):
    for name, target in special_files(tmp_path).items():
        before = kind(target)
        for force in (False, True):
            with pytest.raises(UnsafeTarget, match="not a regular file|symlink loop|dangling"):
                write_file(target, "x", force=force)
            assert kind(target) == before, name  # untouched
    regular = tmp_path / "a.yaml"
    regular.write_text("old")
    with pytest.raises(FileExists):
        write_file(regular, "new")
    os.symlink(regular, tmp_path / "link")
    assert write_file(tmp_path / "link", "new", force=True) == regular.resolve()
    assert regular.read_text() == "new" and os.path.islink(tmp_path / "link")  # the link kept, its target written
    assert sorted(p.name for p in tmp_path.glob("*.part")) == []


def test_force_onto_a_special_file_is_refused_by_every_writer(tmp_path, short_run):
    res, files = short_run
    special = special_files(tmp_path)
    for name, target in special.items():
        before = kind(target)
        cases = [
            ["calibrate", str(files["measurements"]), "--sensors", str(files["sensors"]), "--model", "quartic",
             "--out", str(target), "--force"],
            ["report", str(res.path), "--animate", str(target), "--force"],
            ["recover", str(res.path), "--out", str(target), "--force"],
        ]  # fmt: skip
        for args in cases:
            out = runner.invoke(app, args)
            assert out.exit_code == 2 and "Traceback" not in out.output, (name, args, out.output)
            assert "not a regular file" in out.stderr or "symlink" in out.stderr, (name, out.stderr)
            assert kind(target) == before, (name, args)
        os.symlink(target, tmp_path / f"{name}.mcap")  # a log's name, leading to it
        with pytest.raises(UnsafeTarget):
            rfnoc.run(res.scenario, out=tmp_path / f"{name}.mcap", force=True)
        assert kind(target) == before
    # export writes fixed names into a directory: one of them a FIFO
    d = tmp_path / "export"
    d.mkdir()
    os.mkfifo(d / res.path.name.replace(".mcap", ".sensors.csv"))
    out = runner.invoke(app, ["export", str(res.path), "--out", str(d), "--force"])
    assert out.exit_code == 2 and "FIFO" in out.stderr, out.output
    assert sorted(p.name for p in d.iterdir()) == [res.path.name.replace(".mcap", ".sensors.csv")]  # none written


def test_a_dangling_symlink_is_not_replaced_without_force_either(tmp_path, short_run):
    res, files = short_run
    os.symlink(tmp_path / "elsewhere.yaml", tmp_path / "out.yaml")
    out = runner.invoke(app, ["calibrate", str(files["measurements"]), "--sensors", str(files["sensors"]),
                              "--model", "quartic", "--out", str(tmp_path / "out.yaml")])  # fmt: skip
    assert out.exit_code == 2 and "dangling symlink" in out.stderr, out.output
    assert os.path.islink(tmp_path / "out.yaml") and not (tmp_path / "elsewhere.yaml").exists()


def test_a_stop_the_moment_a_part_file_is_created_removes_it(tmp_path, monkeypatch):
    """Python runs a signal's handler right after ``os.open`` returns: a Ctrl-C or SIGTERM there (seen
    once in CI, under load) must not leave the part behind."""
    from rfnoc import files

    real = os.close

    def stopped(fd):
        real(fd)
        raise KeyboardInterrupt

    monkeypatch.setattr(files.os, "close", stopped)
    with pytest.raises(KeyboardInterrupt), files.atomic_path(tmp_path / "out.csv"):
        pass
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_figure_leaves_no_file_under_its_name(tmp_path, short_run):
    """Ctrl-C while a PNG is written: the part is removed and the next run is not refused."""
    from rfnoc import figures

    fig = figures.run_figure(rfnoc.read_log(short_run[0].path))
    real = fig.savefig

    def interrupted(path, **kw):
        with open(path, "wb") as f:
            f.write(b"\x89PNG\r\n\x1a\n" + b"\0" * 100)  # the first bytes of a PNG, then Ctrl-C
        raise KeyboardInterrupt

    fig.savefig = interrupted
    with pytest.raises(KeyboardInterrupt):
        figures.save(fig, tmp_path / "fig.png")
    assert list(tmp_path.iterdir()) == []
    fig.savefig = real
    figures.save(fig, tmp_path / "fig.png")
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and len(list(tmp_path.iterdir())) == 1


def terminate_when_writing(cmd, part_dir, cwd):
    """Start ``cmd``, send it SIGTERM once a part file appears in ``part_dir``: its exit code and stderr."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd)
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and proc.poll() is None and not list(part_dir.glob("*.part*")):
        time.sleep(0.005)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err


@pytest.mark.parametrize("command", ["run", "replay"])
def test_sigterm_while_a_log_is_written_removes_its_part_and_says_so(tmp_path, command, short_run):
    long = ["--set", "time.horizon=600"]  # 60,000 samples: a log that takes seconds to write
    if command == "run":
        cmd = [*RFNOC.split(), "run", PAPER, *long, "--out", str(tmp_path)]
    else:
        subprocess.run([*RFNOC.split(), "run", PAPER, *long, "--out", str(tmp_path / "src"), "--no-viz"], check=True,
                       capture_output=True)  # fmt: skip
        cmd = [*RFNOC.split(), "replay", str(tmp_path / "src" / "paper-seed1.mcap"), "--out", str(tmp_path)]
    code, err = terminate_when_writing(cmd, tmp_path, tmp_path)
    assert code == 143 and "terminated" in err and "Traceback" not in err, err
    assert not list(tmp_path.glob("*.part*")) and not list(tmp_path.glob("*.mcap"))


def test_a_closed_pipe_is_a_clean_exit(tmp_path, short_run):
    """``rfnoc report ... | head -1``: the reader had enough; exit 0 and nothing on stderr."""
    many = tmp_path / "many"
    many.mkdir()
    for i in range(60):  # hard links: 60 logs to report, more output than a pipe holds
        os.link(short_run[0].path, many / f"run{i:03d}.mcap")
    proc = subprocess.Popen([*RFNOC.split(), "report", str(many)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None
    proc.stdout.readline()
    proc.stdout.close()
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0 and stderr == b"", stderr
