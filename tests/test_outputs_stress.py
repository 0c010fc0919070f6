"""Real ``jaxnav run`` processes interrupted at random instants, and two real runs into one
folder (slow tier). No patching: each trial is a fresh process of the command line.

After every interrupted run and the next run's recovery, the folder holds the complete earlier
set or the complete new one; two runs started together into one folder either both finish
(one after the other) or one is refused by the lock, and the folder holds one run's whole set.
"""

import json
import os
import random
import signal
import subprocess
import sys
import time

import pytest

from jaxnav import pipeline

from .test_outputs_cli import AIDED, _config, data  # noqa: F401  (the fixture)

pytestmark = pytest.mark.slow

TRIALS = 12  # at most; and at most BUDGET_S seconds of trials
BUDGET_S = 150.0


def _jaxnav(*args):
    env = dict(os.environ, JAXNAV_CACHE_DIR=os.environ.get("JAX_COMPILATION_CACHE_DIR", "off"))
    return subprocess.Popen(
        [sys.executable, "-c", "import sys; from jaxnav.cli import main; sys.exit(main())", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _fill_old(folder):
    folder.mkdir(parents=True, exist_ok=True)
    for n in AIDED:
        (folder / n).write_bytes(f"earlier {n}\n".encode() * 100)


def _state(folder):
    """ "old" or "new" for a complete set and nothing else in the folder, else the listing."""
    entries = {p.name: (p.read_bytes() if p.is_file() else None) for p in folder.iterdir()}
    if entries == {n: f"earlier {n}\n".encode() * 100 for n in AIDED}:
        return "old"
    if sorted(entries) == ["navresult.nav", "summary.json"]:
        summary = json.loads(entries["summary.json"])
        rows = entries["navresult.nav"].decode().strip().splitlines()
        if summary["outputs"] == ["navresult.nav", "summary.json"] and summary["samples"] == len(rows):
            return "new"
    return sorted(entries)


def test_random_interrupts_of_real_runs_never_lose_a_file(data, tmp_path):  # noqa: F811
    """SIGKILL, SIGINT or SIGTERM at a random instant: over the whole run (a quarter of the
    trials), or a random 0-20 ms after the staging folder appears (the write and the swap)."""
    rng = random.Random(1)
    out = tmp_path / "out"
    cfg = _config(data, tmp_path, out)
    outcomes = []
    start = time.monotonic()
    for trial in range(TRIALS):
        if time.monotonic() - start > BUDGET_S:
            break
        _fill_old(out)
        sig = rng.choice([signal.SIGKILL, signal.SIGINT, signal.SIGTERM])
        proc = _jaxnav("run", str(cfg), "--no-gnss")
        if trial % 4 == 0:
            time.sleep(rng.uniform(0.0, 8.0))
        else:  # wait for the staging folder, then a little more
            t0 = time.monotonic()
            while proc.poll() is None and time.monotonic() - t0 < 120:
                if any(p.name.startswith(".jaxnav-new-") for p in out.iterdir()):
                    break
                time.sleep(0.0005)
            time.sleep(rng.uniform(0.0, 0.02))
        proc.send_signal(sig)  # nothing if it has finished
        _, err = proc.communicate(timeout=120)
        status = proc.returncode
        if sig != signal.SIGKILL and status != 0:
            # a handled signal: one line, 128 + N, and the folder already whole
            assert status in (-sig, 128 + sig), (status, err)
            if status == 128 + sig:
                assert "Traceback" not in err and err.strip().splitlines()[-1].startswith(
                    "jaxnav run: interrupted by"
                ), err
            now = _state(out)
            assert now in ("old", "new"), (trial, sig, now, err)
            if "holds what it held before" in err:
                assert now == "old"
        with pipeline.OutputFolder(out):  # the next run's recovery
            pass
        now = _state(out)
        assert now in ("old", "new"), (trial, sig.name, status, now, err)
        outcomes.append((sig.name, status, now))
        for p in out.iterdir():
            p.unlink()
    print("outcomes (signal, exit status, set):", outcomes)
    assert len(outcomes) >= 4


def test_two_runs_into_one_folder_leave_one_whole_set(data, tmp_path):  # noqa: F811
    """Two real runs of different lengths started together into one folder, three times: each
    exits 0 or is refused (exit 1, naming the folder and the lock); the folder holds the whole
    set of one of them (navresult.nav as long as its summary.json says)."""
    out = tmp_path / "out"
    cfgs = [
        _config(data, tmp_path, out, name="full.yaml"),
        _config(data, tmp_path, out, name="half.yaml", endtime=432001.0),
    ]
    refused = 0
    for _ in range(3):
        procs = [_jaxnav("run", str(c), "--no-gnss") for c in cfgs]
        results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
        for p in procs:
            p.stderr.close()
        for status, err in results:
            assert status in (0, 1), err
            if status == 1:
                assert f"outputpath {out} is in use by another jaxnav run" in err, err
                refused += 1
        assert any(status == 0 for status, _ in results)
        assert _state(out) == "new"
    print("runs refused by the lock:", refused, "of 6")
