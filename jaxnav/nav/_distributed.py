"""A Monte-Carlo study over several processes or hosts (JAX's multi-process runtime).

After ``jax.distributed.initialize``, :func:`~jaxnav.nav.run_mc` gives each process a contiguous
block of whole chunks (:func:`chunk_share`) to run on its local devices, then gathers the per-run
metrics of every process in seed order (:func:`gather_runs`), so that every process returns the
same full result. The chunks and their padding are the ones a single process with the same chunk
size would run, hence the same compiled program on the same batches: the result is that of
``run_mc(..., chunk=info["chunk"])`` in one process with as many devices as each process has.
The gather moves raw bytes (``process_allgather`` of ``uint8`` rows), so nothing is rounded.
"""

from __future__ import annotations

import dataclasses
import os
import socket
import time

import jax
import numpy as np

__all__: list[str] = []  # internal: used by run_mc and `jaxnav mc --distributed`


class DistributedError(RuntimeError):
    """The multi-process runtime could not be started (missing variables, no coordinator)."""


def initialize(timeout_s: int = 300) -> None:
    """``jax.distributed.initialize`` from the environment: ``JAX_COORDINATOR_ADDRESS``
    (``host:port`` of process 0), ``JAX_NUM_PROCESSES`` and ``JAX_PROCESS_ID``, or whatever JAX
    detects itself (a SLURM step, Open MPI); must run before any JAX computation.

    A process other than 0 first waits up to ``timeout_s`` for the coordinator to accept a
    connection: JAX itself aborts the process (no Python exception) when it cannot register.

    Raises:
        DistributedError: a variable is missing or malformed, JAX is already running, the
            coordinator's port cannot be opened, or it was not reached within ``timeout_s``.
    """
    counts = {}
    for key, name in (("num_processes", "JAX_NUM_PROCESSES"), ("process_id", "JAX_PROCESS_ID")):
        text = os.environ.get(name, "").strip()
        if text:
            try:
                counts[key] = int(text)
            except ValueError:
                raise DistributedError(f"{name} must be an integer; got {text!r}.") from None
    address = os.environ.get("JAX_COORDINATOR_ADDRESS", "").strip()
    if address and counts.get("process_id", 0) != 0:
        _wait_for(address, timeout_s)
    try:
        jax.distributed.initialize(initialization_timeout=timeout_s, **counts)
    except (ValueError, TypeError) as exc:  # JAX's checks of its arguments
        raise DistributedError(
            f"jax.distributed.initialize: {exc} Set JAX_COORDINATOR_ADDRESS (host:port of process "
            "0), JAX_NUM_PROCESSES and JAX_PROCESS_ID in every process, or launch under SLURM "
            "(srun) or Open MPI (mpirun)."
        ) from None
    except RuntimeError as exc:  # JAX already running; the coordinator's port in use
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DistributedError(f"jax.distributed.initialize: {text}") from None


def _wait_for(address: str, timeout_s: float) -> None:
    """Until ``host:port`` accepts a TCP connection, at most ``timeout_s`` seconds."""
    host, _, port = address.rpartition(":")
    try:
        port_n = int(port)
    except ValueError:
        raise DistributedError(f"JAX_COORDINATOR_ADDRESS must be host:port; got {address!r}.") from None
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with socket.create_connection((host.strip("[]"), port_n), timeout=5):
                return
        except OSError as exc:
            if time.monotonic() >= deadline:
                raise DistributedError(
                    f"no coordinator at JAX_COORDINATOR_ADDRESS={address} after "
                    f"{timeout_s:g} s ({exc}); is process 0 running?"
                ) from None
            time.sleep(0.5)


def chunk_share(
    n_chunks: int, process_count: int | None = None, process_index: int | None = None
) -> tuple[int, int]:
    """The chunks ``[lo, hi)`` of process ``process_index``: contiguous blocks, the first
    ``n_chunks % process_count`` processes one chunk more (a process may get none)."""
    p = jax.process_count() if process_count is None else process_count
    i = jax.process_index() if process_index is None else process_index
    base, extra = divmod(n_chunks, p)
    lo = i * base + min(i, extra)
    return lo, lo + base + (i < extra)


def _pack(arrays: dict) -> np.ndarray:
    """``{key: (n, ...)}`` -> ``(n, bytes)`` uint8 rows, keys in sorted order."""
    cols = [
        np.ascontiguousarray(a).reshape(len(a), int(np.prod(a.shape[1:], dtype=int))).view(np.uint8)
        for a in (arrays[k] for k in sorted(arrays))
    ]
    return np.concatenate(cols, axis=1)


def _unpack(rows: np.ndarray, like: dict) -> dict:
    """Inverse of :func:`_pack`: ``like`` gives each key's per-run shape and dtype."""
    out, at = {}, 0
    for k in sorted(like):
        a = like[k]
        width = int(np.prod(a.shape[1:], dtype=int)) * a.dtype.itemsize
        block = np.ascontiguousarray(rows[:, at : at + width])
        out[k] = block.view(a.dtype).reshape((len(rows),) + a.shape[1:])
        at += width
    return out


def gather_runs(per_filter: dict, max_local: int, devices: list, wall_s: float):
    """All processes' per-run metrics, in process (hence seed) order, on every process.

    Args:
        per_filter: ``{filter: McRuns}`` of this process's runs (possibly none; the per-run
            shapes and dtypes are the same on every process).
        max_local: the most runs any process holds (rows are padded to it for the gather).
        devices: this process's devices. wall_s: its time to run its share.

    Returns:
        ``({filter: McRuns}, info)`` over all the runs; ``info`` has the process count, each
        process's runs, device count and wall time, and every device used.
    """
    from jax.experimental.multihost_utils import process_allgather

    local = {
        name: {k: v for k, v in r.arrays().items() if k != "n_updates"} for name, r in per_filter.items()
    }
    n_local = len(next(iter(next(iter(local.values())).values())))
    ids = np.full(jax.local_device_count(), -1, np.int64)
    ids[: len(devices)] = [d.id for d in devices]
    meta = np.concatenate([[n_local, len(devices), round(wall_s * 1e6)], ids]).astype(np.int64)
    metas = process_allgather(meta)  # (P, 3 + local devices)
    counts = metas[:, 0].astype(int)
    out = {}
    for name, arrays in local.items():
        rows = _pack(arrays)
        padded = np.zeros((max_local, rows.shape[1]), np.uint8)
        padded[:n_local] = rows
        every = process_allgather(padded)  # (P, max_local, bytes)
        full = _unpack(np.concatenate([every[p, : counts[p]] for p in range(len(counts))]), arrays)
        out[name] = dataclasses.replace(per_filter[name], **full)
    by_id = {d.id: d for d in jax.devices()}
    used = [str(by_id[int(i)]) for m in metas for i in m[3 : 3 + int(m[1])]]
    info = dict(
        process_count=len(counts),
        process_runs=counts.tolist(),
        process_devices=metas[:, 1].astype(int).tolist(),
        process_wall_s=(metas[:, 2] / 1e6).tolist(),
        devices=used,
    )
    return out, info
