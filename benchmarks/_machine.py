"""Shared by the benchmark scripts: what machine a figure was measured on, when, under what load,
and writing the results."""

import datetime
import json
import os
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo ("" elsewhere); platform.processor() is often ""."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return ""
    return next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("model name")), "")


def load_average():
    """The 1, 5 and 15 minute load averages (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def stamp() -> dict:
    """Date and load average of a measurement."""
    return dict(date=datetime.datetime.now().isoformat(timespec="seconds"), load_average=load_average())


def write_results(path: Path, out: dict, show=None) -> None:
    """Write ``out`` as JSON to ``path`` (folders made), print ``show`` (a part of it) and where."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    if show is not None:
        print(json.dumps(show, indent=1))
    print(f"wrote {path}")
