"""``jaxnav run`` and its output folder: a second run refused by the lock, inputs inside the
output set refused, broken symbolic links refused before computing, Ctrl-C and SIGTERM while
computing (one line, exit 130/143, nothing changed), a full disk (the path named, no folder
left) and stale staging folders (removed and reported). A short static pure-INS data set."""

import fcntl
import json
import os
import signal

import numpy as np
import pytest

from jaxnav import cli, pipeline
from jaxnav import io as nio

AIDED = ("navresult.nav", "imuerror.txt", "std.txt", "trajectory.png", "errors.png", "summary.json")


_CONFIG = """imupath: imu.txt
gnsspath: gnss.txt
outputpath: output
imudatarate: 50
starttime: 432000.0
initpos: [30.5, 114.3, 20.0]
initvel: [0.0, 0.0, 0.0]
initatt: [0.0, 0.0, 30.0]
initposstd: [1.0, 1.0, 1.0]
initvelstd: [0.5, 0.5, 0.5]
initattstd: [5.0, 5.0, 5.0]
imunoise: {arw: [0.2, 0.2, 0.2], vrw: [0.2, 0.2, 0.2], gbstd: [50.0, 50.0, 50.0],
           abstd: [250.0, 250.0, 250.0], gsstd: [1000.0, 1000.0, 1000.0],
           asstd: [1000.0, 1000.0, 1000.0], corrtime: 1.0}
antlever: [0.0, 0.0, 0.0]
"""


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """2 s at rest at 50 Hz (specific force against gravity, no rotation) and 3 fixes: a pure
    INS run of it is the cheapest run that writes an output set."""
    root = tmp_path_factory.mktemp("static")
    t = 432000.0 + np.arange(1, 101) / 50.0
    dvel = np.tile([0.0, 0.0, -9.7936 / 50.0], (len(t), 1))
    nio.write_imu_text(root / "imu.txt", nio.ImuData(t=t, dtheta=np.zeros((len(t), 3)), dvel=dvel))
    n = 3
    nio.write_gnss_text(
        root / "gnss.txt",
        nio.GnssData(
            t=432000.0 + np.arange(n),
            lat_rad=np.full(n, np.radians(30.5)),
            lon_rad=np.full(n, np.radians(114.3)),
            h=np.full(n, 20.0),
            std_ned=np.full((n, 3), 0.02),
        ),
    )
    (root / "config.yaml").write_text(_CONFIG)
    return root


def _config(data, tmp_path, out, name="config.yaml", **changes):
    cfg = nio.load_config(data / "config.yaml").replace(outputpath=out, **changes)
    path = tmp_path / name
    nio.write_config(path, cfg)
    return path


def _earlier_set(folder):
    """An earlier run's files (an aided set, fake contents): what must survive."""
    folder.mkdir(parents=True, exist_ok=True)
    for n in AIDED:
        (folder / n).write_bytes(f"earlier {n}\n".encode())
    return _listing(folder)


def _listing(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture
def no_computing(monkeypatch):
    monkeypatch.setattr(
        pipeline._run, "build_problem", lambda *a, **k: pytest.fail("computed before refusing")
    )


def test_a_second_run_into_a_locked_folder_is_refused_before_computing(data, tmp_path, capsys, no_computing):
    """Another process holds the folder's lock (flock on OUTPUTPATH/.jaxnav.lock, as a running
    ``jaxnav run`` does): refused with exit 1, naming the folder, before computing."""
    out = tmp_path / "out"
    before = _earlier_set(out)
    cfg = _config(data, tmp_path, out)
    with open(out / ".jaxnav.lock", "w") as other:  # another open file: another lock owner
        other.write("4242\n")
        other.flush()
        fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert cli.main(["run", str(cfg), "--no-gnss"]) == 1
        err = capsys.readouterr().err
        assert f"outputpath {out} is in use by another jaxnav run (process 4242)" in err, err
        assert "nothing was computed" in err and "Traceback" not in err
        assert {k: v for k, v in _listing(out).items() if k != ".jaxnav.lock"} == before


def test_an_input_inside_the_output_set_is_refused_before_computing(data, tmp_path, capsys, no_computing):
    """``--truth OUTPUTPATH/navresult.nav`` (also through a symbolic link), an imupath or
    gnsspath that is an output file, the config file itself among the outputs: exit 1, naming
    the input, nothing computed, nothing changed."""
    out = tmp_path / "out"
    before = _earlier_set(out)
    cfg = _config(data, tmp_path, out)
    (tmp_path / "link.nav").symlink_to(out / "navresult.nav")
    for truth in (out / "navresult.nav", tmp_path / "link.nav"):
        assert cli.main(["run", str(cfg), "--truth", str(truth)]) == 1
        err = capsys.readouterr().err
        assert f"--truth {truth}" in err and "a file of the output set this run replaces" in err
    for key, name in (("imupath", "imuerror.txt"), ("gnsspath", "std.txt")):
        bad = _config(data, tmp_path, out, name=f"{key}.yaml", **{key: out / name})
        assert cli.main(["run", str(bad)]) == 1
        assert f"{key} {out / name} is a file of the output set" in capsys.readouterr().err
    inside = out / "summary.json"  # a YAML config kept under an output name in the folder
    nio.write_config(inside, nio.load_config(cfg))
    before["summary.json"] = inside.read_bytes()
    assert cli.main(["run", str(inside)]) == 1
    assert f"the config {inside} is a file of the output set" in capsys.readouterr().err
    assert _listing(out) == before


@pytest.mark.parametrize("kind", ["dangling", "loop", "dangling parent"])
def test_a_broken_symlink_as_outputpath_is_refused_before_computing(
    data, tmp_path, capsys, no_computing, kind
):
    link = tmp_path / "out"
    if kind == "loop":
        link.symlink_to(link)
    else:
        link.symlink_to(tmp_path / "nowhere")
    out = link / "run1" if kind == "dangling parent" else link
    cfg = _config(data, tmp_path, out)
    assert cli.main(["run", str(cfg), "--no-gnss"]) == 1
    err = capsys.readouterr().err
    expected = (
        "a symbolic link that loops"
        if kind == "loop"
        else f"a symbolic link to {tmp_path / 'nowhere'}, which does not exist"
    )
    assert f"outputpath {out}" in err and expected in err and "Traceback" not in err, err
    assert not (tmp_path / "nowhere").exists()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_computing_exits_with_one_line_and_changes_nothing(
    data, tmp_path, capsys, monkeypatch, sig
):
    """Ctrl-C (SIGINT) or SIGTERM delivered to the process while the filter runs: one line on
    stderr, exit 130 or 143, the earlier set untouched, and a folder that did not exist is not
    made."""
    solve = pipeline._run.solve

    def interrupted_solve(*a, **k):
        if signal.getsignal(sig) in (signal.SIG_DFL, None):
            pytest.fail(f"{sig.name} would end the process here without any cleanup")
        os.kill(os.getpid(), sig)  # acts at the next bytecode: inside the computing
        return solve(*a, **k)

    monkeypatch.setattr(pipeline._run, "solve", interrupted_solve)
    out = tmp_path / "out"
    before = _earlier_set(out)
    for folder in (out, tmp_path / "new" / "out"):
        try:
            status = cli.main(["run", str(_config(data, tmp_path, folder)), "--no-gnss"])
        except KeyboardInterrupt:
            pytest.fail("the interrupt escaped jaxnav run as a traceback")
        err = capsys.readouterr().err
        assert status == 128 + sig, err
        (line,) = err.strip().splitlines()
        assert line.startswith("jaxnav run: interrupted by ") and sig.name in line, line
        assert f"nothing was written; {folder} holds what it held before" in line
    assert _listing(out) == before
    assert not (tmp_path / "new").exists()
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # the handler was put back


def test_a_full_disk_names_the_file_and_leaves_no_folder(data, tmp_path, capsys, monkeypatch):
    """The disk fills while the outputs are written (write() fails with ENOSPC and names no
    file): the message names the file, the earlier set is untouched, a new folder is not left
    behind (nor the parents made for it)."""

    def full(path, *a, **k):
        with open(path, "w") as f:
            f.write("half a line")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(nio, "write_nav", full)
    out = tmp_path / "out"
    before = _earlier_set(out)
    for folder in (out, tmp_path / "a" / "b" / "out"):
        assert cli.main(["run", str(_config(data, tmp_path, folder)), "--no-gnss"]) == 1
        err = capsys.readouterr().err
        assert f"{folder / 'navresult.nav'}: No space left on device" in err, err
        assert f"{folder} is unchanged" in err and "Traceback" not in err
    assert _listing(out) == before
    assert not (tmp_path / "a").exists()


def test_a_stale_staging_folder_is_removed_and_reported(data, tmp_path, capsys):
    """A staging folder left by an interrupted run (2 MB): the next run removes it, says so in
    one line on stderr and in summary.json, and writes its own set."""
    out = tmp_path / "out"
    _earlier_set(out)
    stale = out / ".jaxnav-new-x1y2z3"
    stale.mkdir()
    (stale / "navresult.nav").write_bytes(b"0" * 2_000_000)
    assert cli.main(["run", str(_config(data, tmp_path, out)), "--no-gnss"]) == 0
    err = capsys.readouterr().err
    notes = [line for line in err.splitlines() if str(stale) in line]
    assert len(notes) == 1 and "removed the staging folder" in notes[0] and "2.0 MB" in notes[0]
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["recovered"]) == 1 and str(stale) in summary["recovered"][0]
    assert sorted(p.name for p in out.iterdir()) == ["navresult.nav", "summary.json"]
    assert summary["outputs"] == ["navresult.nav", "summary.json"]
