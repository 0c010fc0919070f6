"""A bounded stop for jupyter_client's heartbeat thread, for the notebook runs (nbmake, refresh.py).

``jupyter_client.channels.HBChannel.stop`` sets a flag and joins the thread without a timeout,
but the thread's loop may be awaiting a ping or pong on its asyncio zmq socket that never
resolves once the kernel has been shut down. The join then never returns: a ``pytest`` run was
seen stuck there for good after a notebook had passed, in ``NotebookClient._async_cleanup_kernel``
-> ``KernelClient.stop_channels`` -> ``HBChannel.stop`` (jupyter_client 8.10.0, pyzmq 27.3.0,
nbclient 0.11.0; the heartbeat thread in ``EpollSelector.select`` with no timeout). The
heartbeat only watches a kernel that is being shut down at that point, so :func:`install` makes
``stop`` wait at most ``JOIN_S`` seconds, then cancel the thread's pending await from its own
event loop (``call_soon_threadsafe``) and wait again. Without the race, ``stop`` behaves as
before. ``tests/test_notebook_heartbeat.py`` checks both.
"""

from __future__ import annotations

import asyncio

from jupyter_client.channels import HBChannel

#: Seconds ``HBChannel.stop`` waits for the thread before cancelling its loop's tasks (and again
#: after).
JOIN_S = 10.0

# jupyter_client's own stop (for the test), kept on the class so that a second load of this file
# (the test loads it by path) still finds it after install().
if not hasattr(HBChannel, "_jaxnav_original_stop"):
    HBChannel._jaxnav_original_stop = HBChannel.stop
_original_stop = HBChannel._jaxnav_original_stop


def _run(self) -> None:
    """``HBChannel.run`` that keeps its event loop where :func:`_stop` can reach it."""
    loop = asyncio.new_event_loop()
    asyncio.set_event_loop(loop)
    self._jaxnav_loop = loop
    try:
        loop.run_until_complete(self._async_run())
    except asyncio.CancelledError:
        pass  # cancelled by _stop: the kernel is gone
    finally:
        loop.close()


def _cancel_all(loop) -> None:
    for task in asyncio.all_tasks(loop):
        task.cancel()


def _stop(self) -> None:
    """``HBChannel.stop`` with a bounded wait (module docstring)."""
    self._running = False
    self._exit.set()
    self.join(JOIN_S)
    loop = getattr(self, "_jaxnav_loop", None)
    if self.is_alive() and loop is not None:
        try:
            loop.call_soon_threadsafe(_cancel_all, loop)
        except RuntimeError:  # the loop closed meanwhile: the thread is ending
            pass
        self.join(JOIN_S)
    self.close()


def install() -> None:
    """Patch ``HBChannel`` in this process (idempotent)."""
    HBChannel.run = _run
    HBChannel.stop = _stop
