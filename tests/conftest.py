import os

# The commands' persistent compilation cache stays off in the tests (jaxnav.cli.compilation_cache).
os.environ["JAXNAV_CACHE_DIR"] = "off"

import jax  # noqa: E402
import jax.random as jr  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")


@pytest.fixture
def getkey():
    """A fresh PRNG key per call, deterministic per test."""
    state = {"key": jr.key(0)}

    def _getkey():
        state["key"], sub = jr.split(state["key"])
        return sub

    return _getkey


# Heaviest files first (estimated seconds on the 2-core CI machine, from --durations runs):
# with `--dist loadfile --no-loadscope-reorder` (pyproject) xdist hands out files in this order,
# so the long ones start early and the short ones fill the end instead of one worker idling
# while the other finishes a long file. The order within a file is kept (a stable sort).
_COST = {"tests/test_mc.py": 365, "tests/test_nav.py": 290, "tests/test_cli_reproduce.py": 234,
         "tests/test_sweep.py": 180, "tests/test_motion.py": 120, "tests/test_cli.py": 100,
         "notebooks/02_paper_reproduction.ipynb": 100, "notebooks/06_when_augmented_pays.ipynb": 60,
         "tests/test_ins_aids.py": 60, "tests/test_mc_distributed.py": 45,
         "notebooks/05_real_data.ipynb": 45, "notebooks/04_noise_learning.ipynb": 40,
         "notebooks/03_monte_carlo.ipynb": 40}


def pytest_collection_modifyitems(config, items):
    items.sort(key=lambda it: -_COST.get(it.nodeid.split("::")[0], 0))
