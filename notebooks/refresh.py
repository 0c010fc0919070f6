"""Execute the notebooks in full mode and save their outputs in place.

    python notebooks/refresh.py             # every notebook in notebooks/
    python notebooks/refresh.py 02 05       # by number, name or path
    python notebooks/refresh.py --timeout 900 03_monte_carlo

Each notebook runs in a fresh kernel, from notebooks/ as its working directory, in full mode
(``JAXNAV_NOTEBOOK_QUICK`` is forced to ``0``; the tests set it to ``1`` in notebooks/conftest.py
for their short settings), importing jaxnav from this checkout (its root goes first on the
kernel's ``PYTHONPATH``). A cell that raises, or runs past ``--timeout`` seconds, stops the
refresh with a non-zero exit and leaves that notebook's file as it was; each finished notebook is
written to a temporary file next to it and moved over it (``os.replace``). Cell execution times
and the kernel's version details are not stored, so a refresh changes only sources and outputs.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import _nb_heartbeat  # this script's folder is sys.path[0]
import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError, CellTimeoutError

_nb_heartbeat.install()  # a bounded wait for jupyter_client's heartbeat thread at each kernel's end

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
QUICK_ENV = "JAXNAV_NOTEBOOK_QUICK"


def notebooks(names: list[str]) -> list[Path]:
    """The notebooks named (by number prefix, stem, file name or path); all when none."""
    every = sorted(HERE.glob("[0-9]*.ipynb"))
    if not names:
        return every
    out = []
    for name in names:
        path = Path(name)
        if path.suffix == ".ipynb" and path.exists():
            out.append(path.resolve())
            continue
        hits = [
            p
            for p in every
            if p.stem == name
            or p.name == name
            or p.stem.startswith(name + "_")
            or (name.isdigit() and p.stem.split("_")[0] == name.zfill(2))
        ]
        if len(hits) != 1:
            raise SystemExit(
                f"refresh.py: {name!r} matches {len(hits)} notebooks in {HERE}: "
                + ", ".join(p.name for p in hits or every)
            )
        out.append(hits[0])
    return out


def strip_volatile(nb) -> None:
    """Drop what changes on every run without changing what a reader sees."""
    for cell in nb.cells:
        cell.metadata.pop("execution", None)  # nbclient's per-cell timestamps
        cell.metadata.pop("ExecuteTime", None)


def execute(path: Path, timeout: float, quick: bool = False):
    """Run ``path`` in a fresh kernel; returns the executed notebook and the per-cell seconds."""
    nb = nbformat.read(path, as_version=4)
    metadata = nbformat.from_dict(dict(nb.metadata))  # kept: the kernel would add its versions
    os.environ[QUICK_ENV] = "1" if quick else "0"
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    )
    seconds = {}
    started = {}

    def on_start(cell, cell_index):
        started[cell_index] = time.perf_counter()

    def on_done(cell, cell_index, execute_reply):
        seconds[cell_index] = time.perf_counter() - started.get(cell_index, time.perf_counter())

    client = NotebookClient(
        nb,
        timeout=timeout,
        kernel_name="python3",
        record_timing=False,
        resources={"metadata": {"path": str(path.parent)}},
        on_cell_start=on_start,
        on_cell_executed=on_done,
    )
    client.execute()
    nb.metadata = metadata
    strip_volatile(nb)
    return nb, seconds


def write_atomic(nb, path: Path) -> None:
    nbformat.validate(nb)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            nbformat.write(nb, f)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="notebooks to refresh (default: all)")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds per cell (default 600)")
    args = parser.parse_args(argv)
    for path in notebooks(args.names):
        t0 = time.perf_counter()
        print(f"{path.name}: executing (full mode)", flush=True)
        try:
            nb, seconds = execute(path, args.timeout)
        except (CellExecutionError, CellTimeoutError) as e:
            print(f"{path.name}: FAILED, file left unchanged\n{e}", file=sys.stderr)
            return 1
        write_atomic(nb, path)
        slow = ", ".join(f"cell {i} {s:.0f} s" for i, s in sorted(seconds.items()) if s >= 5.0)
        print(
            f"{path.name}: {time.perf_counter() - t0:.0f} s, {path.stat().st_size / 1e3:.0f} kB written"
            + (f" (slowest: {slow})" if slow else ""),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
