"""pytest (nbmake) runs the notebooks in quick mode: short settings, the same code.

Each notebook's first code cell reads ``JAXNAV_NOTEBOOK_QUICK``; its kernel is a child of the
pytest process and inherits this environment. This file sits beside the notebooks so that it is
loaded whenever one of them is collected (``pytest notebooks/02_paper_reproduction.ipynb``
included). ``JAXNAV_NOTEBOOK_QUICK=0 pytest notebooks`` runs the full settings instead;
``python notebooks/refresh.py`` executes them in full mode and saves their outputs.
"""

import os

os.environ.setdefault("JAXNAV_NOTEBOOK_QUICK", "1")

# jupyter_client's heartbeat thread can keep a finished notebook's cleanup waiting for good
# (notebooks/_nb_heartbeat.py): bounded here.
import _nb_heartbeat  # noqa: E402  (this folder is on sys.path for its conftest)

_nb_heartbeat.install()
