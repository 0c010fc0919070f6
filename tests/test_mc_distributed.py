"""A Monte-Carlo study over two local processes (``jax.distributed`` on CPU, gloo collectives):
``jaxnav mc --distributed`` and ``run_mc`` give every process the full result, equal to one
process running the same chunks; only process 0 writes and prints; a missing coordinator is a
clear error."""

import os
import socket
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from jaxnav import nav, pipeline

# What `jaxnav mc static --duration 32` builds (the static scenario's 30 s burn-in).
SETUP = nav.StudySetup(
    scenario="static", preset=nav.SCENARIO_DEFAULTS["static"][0], duration=32.0, q_includes_turn_on=True
)
FILTERS = ("ackf",)  # the filter whose round-off depends on the batch size
SEEDS = np.arange(3, 8)  # 5 runs: chunks of 3 (one process's share), process 0 runs 3, process 1 runs 2

WORKER = textwrap.dedent("""
    import sys
    import jax
    import numpy as np
    from jaxnav import nav
    from jaxnav.cli import main

    out, pid = sys.argv[1], int(sys.argv[2])
    shutdown = jax.distributed.shutdown
    jax.distributed.shutdown = lambda: None  # keep the runtime for the library calls below
    code = main(["mc", "static", "--filters", "ackf", "--runs", "5", "--seed", "3",
                 "--duration", "32", "--out", f"{out}/cli{pid}", "--distributed"])
    assert code == 0, code
    setup = nav.StudySetup(scenario="static", preset="adis16405-calibrated", duration=32.0,
                           q_includes_turn_on=True)
    res = nav.run_mc(setup, ("ackf",), seeds=np.arange(3, 8))  # compiled above: cached
    one = nav.run_mc(setup, ("ackf",), seeds=[3], chunk=3)  # one chunk: process 1 runs nothing
    arrays = {f"{k}/{f}": v for k, r in res.per_filter.items() for f, v in r.arrays().items()}
    arrays |= {f"one/{f}": v for f, v in one.per_filter["ackf"].arrays().items()}
    np.savez(f"{out}/proc{pid}.npz", seeds=res.seeds, process_runs=res.info["process_runs"],
             one_runs=one.info["process_runs"], chunk=res.info["chunk"], **arrays)
    shutdown()
    print("DONE", pid)
""")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(**extra):
    drop = (
        "XLA_FLAGS",
        "JAX_NUM_CPU_DEVICES",
        "JAX_COORDINATOR_ADDRESS",
        "JAX_NUM_PROCESSES",
        "JAX_PROCESS_ID",
    )
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in drop and "_proxy" not in k.lower() and not k.startswith(("SLURM_", "OMPI_", "PMI_"))
    }
    return env | {"JAXNAV_CACHE_DIR": "off"} | extra


@pytest.mark.slow
def test_two_processes_equal_one_process(tmp_path):
    """Both processes return the same full result, bit for bit that of one process running the
    same chunks (chunk 3 on one device): the shares are whole chunks, so every run is computed
    by the same compiled program in the same batch, and the gather moves bytes. (The default
    chunk of one process would be 5 here; the sigma-point filters' round-off depends on the
    batch size, see tests/test_mc.py.) One device per process (``JAX_NUM_CPU_DEVICES=1``), as
    the reference run here has. A hung coordinator fails the test by its timeout."""
    address = f"127.0.0.1:{_free_port()}"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", WORKER, str(tmp_path), str(i)],
            env=_env(
                JAX_COORDINATOR_ADDRESS=address,
                JAX_NUM_PROCESSES="2",
                JAX_PROCESS_ID=str(i),
                JAX_NUM_CPU_DEVICES="1",
            ),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    try:
        ref = nav.run_mc(SETUP, FILTERS, seeds=SEEDS, chunk=3, devices=jax.devices()[:1])  # meanwhile
        outs = [p.communicate(timeout=300) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err[-3000:]
    assert "ACKF" in outs[0][0] and "in 2 processes (runs [3, 2])" in outs[0][0]
    assert "ACKF" not in outs[1][0] and "DONE 1" in outs[1][0]  # process 1: no table
    assert not (tmp_path / "cli1").exists()  # only process 0 writes
    cli = pipeline.load_mc(tmp_path / "cli0")
    assert cli.setup == SETUP and cli.info["process_runs"] == [3, 2]
    for i in range(2):
        with np.load(tmp_path / f"proc{i}.npz") as z:
            got = dict(z)
        assert got["process_runs"].tolist() == [3, 2] and got["one_runs"].tolist() == [1, 0]
        assert int(got["chunk"]) == 3
        np.testing.assert_array_equal(got["seeds"], SEEDS)
        for name in FILTERS:
            for key, value in ref.per_filter[name].arrays().items():
                np.testing.assert_array_equal(got[f"{name}/{key}"], value, err_msg=f"{i} {name} {key}")
                np.testing.assert_array_equal(cli.per_filter[name].arrays()[key], value)
        for key, value in ref.per_filter["ackf"].arrays().items():
            want = value if key == "n_updates" else value[:1]
            np.testing.assert_array_equal(got[f"one/{key}"], want)


def test_missing_coordinator_is_a_clear_error(tmp_path):
    """``--distributed`` with no cluster and no variables, or a malformed one: exit 2, one line;
    a process other than 0 that finds no coordinator: a named error."""
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "jaxnav",
            "mc",
            "static",
            "--runs",
            "2",
            "--out",
            str(tmp_path),
            "--distributed",
        ],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out.stderr[-3000:]
    assert "JAX_COORDINATOR_ADDRESS" in out.stderr and "Traceback" not in out.stderr
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "jaxnav",
            "mc",
            "static",
            "--runs",
            "2",
            "--out",
            str(tmp_path),
            "--distributed",
        ],
        env=_env(JAX_NUM_PROCESSES="two"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and "JAX_NUM_PROCESSES must be an integer" in out.stderr
    # Process 1 with no coordinator listening: an error after the timeout, not JAX's abort.
    code = (
        "from jaxnav.nav._distributed import DistributedError, initialize\n"
        "try:\n    initialize(timeout_s=1)\nexcept DistributedError as e:\n    print(e)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        env=_env(
            JAX_COORDINATOR_ADDRESS=f"127.0.0.1:{_free_port()}", JAX_NUM_PROCESSES="2", JAX_PROCESS_ID="1"
        ),
    )
    assert out.returncode == 0 and "is process 0 running?" in out.stdout, out.stderr[-3000:]


@pytest.mark.parametrize(("n", "p"), [(5, 2), (1, 2), (7, 3), (6, 3)])
def test_chunk_shares_are_contiguous_and_cover_every_chunk(n, p):
    from jaxnav.nav._distributed import chunk_share

    shares = [chunk_share(n, p, i) for i in range(p)]
    assert shares[0][0] == 0 and shares[-1][1] == n
    assert all(a[1] == b[0] for a, b in zip(shares, shares[1:]))
    sizes = [hi - lo for lo, hi in shares]
    assert max(sizes) - min(sizes) <= 1 and sizes == sorted(sizes, reverse=True)
