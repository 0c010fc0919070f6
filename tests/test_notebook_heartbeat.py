"""The notebook runs' bounded heartbeat stop (notebooks/_nb_heartbeat.py).

A heartbeat thread whose loop awaits a future that never resolves (the state seen when a run
hung after a notebook's kernel had been shut down): jupyter_client's own ``stop`` blocks on it,
the installed one returns within its bound and leaves no thread behind.
"""

import asyncio
import importlib.util
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("jupyter_client")

_PATH = Path(__file__).resolve().parents[1] / "notebooks" / "_nb_heartbeat.py"


@pytest.fixture
def hb(monkeypatch):
    from jupyter_client.channels import HBChannel

    # whatever this worker has installed (notebooks/conftest.py, if it ran a notebook) comes back
    monkeypatch.setattr(HBChannel, "run", HBChannel.run)
    monkeypatch.setattr(HBChannel, "stop", HBChannel.stop)
    spec = importlib.util.spec_from_file_location("_nb_heartbeat_under_test", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setattr(mod, "JOIN_S", 0.5)
    return mod


def _stuck_channel():
    from jupyter_client.channels import HBChannel

    class Stuck(HBChannel):
        async def _async_run(self):
            self._running = True
            await asyncio.get_running_loop().create_future()  # never resolves

    ch = Stuck(address="tcp://127.0.0.1:1")
    ch.start()
    deadline = time.monotonic() + 5
    while not ch._running and time.monotonic() < deadline:
        time.sleep(0.01)
    assert ch._running
    return ch


def test_original_stop_blocks_on_a_stuck_heartbeat_and_the_installed_one_returns(hb):
    from jupyter_client.channels import HBChannel

    hb.install()  # the thread's run must keep its loop for the cancellation
    ch = _stuck_channel()
    # jupyter_client's own stop: still waiting after 1 s (run in a helper thread)
    waiter = threading.Thread(target=hb._original_stop, args=(ch,), daemon=True)
    waiter.start()
    waiter.join(1.0)
    assert waiter.is_alive() and ch.is_alive(), (
        "jupyter_client's HBChannel.stop returned on a stuck heartbeat: the workaround may no longer be needed"
    )
    # the installed stop: returns within its two bounded joins, the thread ended
    t0 = time.monotonic()
    HBChannel.stop(ch)
    assert time.monotonic() - t0 < 2 * hb.JOIN_S + 2
    assert not ch.is_alive()
    waiter.join(2.0)
    assert not waiter.is_alive()  # the original join returned too, once the thread ended


def test_installed_stop_is_prompt_without_the_race(hb):
    from jupyter_client.channels import HBChannel

    hb.install()

    class Quick(HBChannel):
        async def _async_run(self):
            self._running = True
            while self._running:
                await asyncio.sleep(0.01)

    ch = Quick(address="tcp://127.0.0.1:1")
    ch.start()
    time.sleep(0.05)
    t0 = time.monotonic()
    HBChannel.stop(ch)
    assert time.monotonic() - t0 < hb.JOIN_S  # joined before the bound: nothing cancelled
    assert not ch.is_alive()
