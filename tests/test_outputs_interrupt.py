"""The output swap interrupted at every step boundary, by the real writer in a child process.

A forked child runs :func:`jaxnav.pipeline.write_output_set` (the code ``jaxnav run`` uses) with
a step hook that sends the child SIGKILL or SIGINT at its k-th step boundary, for every k. After
it, and after the next run's recovery (:class:`jaxnav.pipeline.OutputFolder`), the folder must
hold the complete earlier set or the complete new one: the same names, each with the content of
the same run, and nothing of the staging left. A recovery killed at each of its own steps is
recovered by the next one.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from jaxnav import pipeline
from jaxnav.pipeline import _outputs

AIDED = ("navresult.nav", "imuerror.txt", "std.txt", "trajectory.png", "errors.png", "summary.json")
INS = ("navresult.nav", "summary.json")
SMOOTHED = AIDED[:-1] + ("smoothed.nav", "smoothed_std.txt", "smoothed_imuerror.txt", "summary.json")
CASES = {
    "aided over ins": (INS, AIDED),
    "ins over aided": (AIDED, INS),
    "smoothed over aided": (AIDED, SMOOTHED),
    "into an empty folder": ((), AIDED),
}


def _content(run, name):
    return f"{run} {name}\n".encode() * 50


def _writers(names):
    return {n: (lambda p, n=n: p.write_bytes(_content("new", n))) for n in names}


def _fill(folder, names):
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        (folder / n).write_bytes(_content("old", n))


def _state(folder):
    """ "old" or "new" if the folder holds exactly that complete set (and no leftovers)."""
    entries = {p.name: p.read_bytes() if p.is_file() else "folder" for p in folder.iterdir()}
    for run in ("old", "new"):
        names = CASES_NOW[run]
        if entries == {n: _content(run, n) for n in names}:
            return run
    return entries


CASES_NOW = {}


# A small process that loads the real writer (jaxnav/io/_atomic.py, jaxnav/pipeline/_outputs.py,
# without the rest of jaxnav: no JAX to start) and forks one child per request, which writes or
# recovers a folder with the step hook set and is killed by it. Forking this process costs a
# millisecond where forking pytest (JAX loaded) costs a hundred.
_SERVER = r"""
import importlib.util, json, os, signal, sys, types
root = sys.argv[1]
for pkg in ("jaxnav", "jaxnav.io", "jaxnav.pipeline"):
    mod = types.ModuleType(pkg)
    mod.__path__ = [os.path.join(root, *pkg.split("."))]
    sys.modules[pkg] = mod
def load(name):
    spec = importlib.util.spec_from_file_location(name, os.path.join(root, *name.split(".")) + ".py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod
load("jaxnav.io._atomic")
out = load("jaxnav.pipeline._outputs")
for line in sys.stdin:
    req = json.loads(line)
    pid = os.fork()
    if pid == 0:
        code = 0
        try:
            calls = [0]
            def hook(step, what, k=req["k"], sig=req["sig"]):
                calls[0] += 1
                if calls[0] == k:
                    os.kill(os.getpid(), sig)
            if req["at_rename"]:  # before the k-th os.replace instead: any writer's renames
                real_replace, count = os.replace, [0]
                def replace(a, b, k=req["k"], sig=req["sig"]):
                    count[0] += 1
                    if count[0] == k:
                        os.kill(os.getpid(), sig)
                    return real_replace(a, b)
                os.replace = replace
            else:
                out._step_hook = hook
            if req["new"] is None:
                with out.OutputFolder(req["folder"]):
                    pass
            else:
                def writer(name):
                    return lambda p: open(p, "wb").write(f"new {name}\n".encode() * 50)
                out.write_output_set(req["folder"], {n: writer(n) for n in req["new"]})
        except KeyboardInterrupt:
            code = 130
        except BaseException:
            code = 70
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    code = -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)
    print(code, flush=True)
"""


@pytest.fixture
def tmp_path(tmp_path):
    """A folder in memory where there is one (/dev/shm): the writer's fsyncs cost nothing there,
    and a killed process leaves the same files as on a disk."""
    if not os.path.isdir("/dev/shm") or not os.access("/dev/shm", os.W_OK):
        yield tmp_path
        return
    folder = Path(tempfile.mkdtemp(prefix="jaxnav-test-outputs-", dir="/dev/shm"))
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(scope="module")
def child():
    """``child(folder, new, k, sig)``: the exit status of a child that writes ``new`` (or,
    with ``new=None``, recovers the folder) and gets ``sig`` at its k-th step boundary."""
    root = Path(pipeline.__file__).resolve().parents[2]
    server = subprocess.Popen(
        [sys.executable, "-c", _SERVER, str(root)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )

    def run(folder, new, k, sig, at_rename=False):
        server.stdin.write(
            json.dumps(
                dict(
                    folder=str(folder),
                    new=None if new is None else list(new),
                    k=k,
                    sig=int(sig),
                    at_rename=at_rename,
                )
            )
            + "\n"
        )
        server.stdin.flush()
        return int(server.stdout.readline())

    yield run
    server.stdin.close()
    server.wait(timeout=30)
    server.stdout.close()


def _count_steps(tmp_path, old, new):
    """The step boundaries of one uninterrupted write (in this process)."""
    folder = tmp_path / "count"
    _fill(folder, old)
    log = []
    _outputs._step_hook = lambda step, what: log.append(what)
    try:
        pipeline.write_output_set(folder, _writers(new))
    finally:
        _outputs._step_hook = None
    return log


def _recover(folder):
    with pipeline.OutputFolder(folder):
        pass


# The default tier runs three of the eight (an aided set replaced by a pure-INS one: files to
# remove; a smoothed set over an aided one: names in both); the slow tier all of them.
_FAST = {
    ("ins over aided", signal.SIGKILL),
    ("ins over aided", signal.SIGINT),
    ("smoothed over aided", signal.SIGKILL),
}


@pytest.mark.parametrize(
    "case, sig",
    [
        pytest.param(c, s, marks=() if (c, s) in _FAST else pytest.mark.slow, id=f"{c}-{s.name}")
        for c in CASES
        for s in (signal.SIGKILL, signal.SIGINT)
    ],
)
def test_every_step_leaves_the_old_or_the_new_set(tmp_path, child, case, sig):
    old, new = CASES[case]
    CASES_NOW.update(old=old, new=new)
    steps = _count_steps(tmp_path, old, new)
    # stage made, each file staged, journal, each move aside, each placement, commit, cleanup
    assert len(steps) == 1 + len(new) + 1 + len(old) + len(new) + 1 + 2, steps
    seen = set()
    for k in range(1, len(steps) + 1):
        folder = tmp_path / f"k{k}"
        _fill(folder, old)
        status = child(folder, new, k, sig)
        if sig == signal.SIGINT:
            # Ctrl-C acts at once (while staging) or is held back until the swap is undone or
            # committed: never a mixed set, with or without a later recovery
            assert status == 130, (k, steps[k - 1], status)
            now = _state(folder)
            assert now in ("old", "new"), (k, steps[k - 1], now)
            assert now == (
                "new"
                if steps[k - 1] in ("committed", "removed the staging folder", "removed the journal")
                else "old"
            ), k
        else:
            assert status == -signal.SIGKILL
        _recover(folder)  # the next run into the folder
        now = _state(folder)
        assert now in ("old", "new"), (k, steps[k - 1], now)
        seen.add(now)
        # committed (the journal says so) is the new set; anything before, the old one
        committed = steps.index("committed") + 1
        assert now == ("new" if k >= committed else "old"), (k, steps[k - 1])
    assert seen == {"old", "new"} or not old


def test_a_kill_before_any_rename_leaves_the_old_set(tmp_path, child):
    """SIGKILL just before each os.replace the writer makes (counted in the child, whatever the
    writer's own steps are), until a write runs through: after the next run's recovery the
    earlier set, whole (the last rename is the commit)."""
    CASES_NOW.update(old=AIDED, new=INS)
    k = 0
    while True:
        k += 1
        folder = tmp_path / f"r{k}"
        _fill(folder, AIDED)
        status = child(folder, INS, k, signal.SIGKILL, at_rename=True)
        _recover(folder)
        if status == 0:
            assert _state(folder) == "new"
            break
        assert status == -signal.SIGKILL
        assert _state(folder) == "old", (k, _state(folder))
    assert k > len(AIDED) + len(INS)  # every move aside and every placement was a kill point


@pytest.mark.parametrize(
    "every",
    [
        pytest.param(False, id="two swap steps"),
        pytest.param(True, id="every swap step", marks=pytest.mark.slow),
    ],
)
def test_a_recovery_killed_at_every_step_is_recovered(tmp_path, child, every):
    """SIGKILL at a step of the swap that leaves a journal (every such step in the slow tier;
    else half way through placing the new files, and just after the commit), then SIGKILL at
    each step of the next run's recovery: the run after that still finds the complete earlier
    (or, once committed, new) set."""
    old, new = AIDED, INS
    CASES_NOW.update(old=old, new=new)
    steps = _count_steps(tmp_path, old, new)
    committed = steps.index("committed") + 1
    tried = 0
    ks = (
        range(steps.index("wrote the journal") + 1, len(steps))
        if every
        else (steps.index("placed navresult.nav") + 1, committed)
    )
    for k in ks:
        folder = tmp_path / f"k{k}"
        _fill(folder, old)
        assert child(folder, new, k, signal.SIGKILL) == -signal.SIGKILL
        if not (folder / pipeline.JOURNAL_NAME).exists():
            continue
        backup = folder.with_name(folder.name + "-copy")
        os.rename(folder, backup)
        for j in range(1, 64):
            shutil.copytree(backup, folder, symlinks=True)  # the same interrupted state each time
            status = child(folder, None, j, signal.SIGKILL)
            _recover(folder)
            assert _state(folder) == ("new" if k >= committed else "old"), (k, j)
            shutil.rmtree(folder)
            tried += 1
            if status == 0:  # the recovery had fewer than j steps
                break
    assert tried >= len(old) + 1


def test_a_killed_swap_of_the_journal_less_writer_is_put_back(tmp_path):
    """The state that a SIGKILL left with jaxnav before the journal: the earlier files only in
    a hidden ``.jaxnav-new-*/.old``, navresult.nav missing. The next run puts them back."""
    CASES_NOW.update(old=AIDED, new=INS)
    for placed in (0, 1, 3):  # the new files the old writer had placed (navresult.nav first)
        folder = tmp_path / f"placed{placed}"
        stage = folder / ".jaxnav-new-abc123"
        _fill(stage / ".old", AIDED)
        for n in AIDED:  # the staged new set (summary.json last); the first `placed` moved in
            (stage / n).write_bytes(b"staged " + n.encode())
        for n in AIDED[:placed]:
            os.replace(stage / n, folder / n)
        _recover(folder)
        assert _state(folder) == "old", placed
