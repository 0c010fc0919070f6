"""pytest (nbmake) runs the notebooks in quick mode: short settings, the same code.

Each notebook's first code cell reads ``JAXNAV_NOTEBOOK_QUICK``; its kernel is a child of the
pytest process and inherits this environment. This file sits beside the notebooks so that it is
loaded whenever one of them is collected (``pytest notebooks/02_paper_reproduction.ipynb``
included). ``JAXNAV_NOTEBOOK_QUICK=0 pytest notebooks`` runs the full settings instead;
``python notebooks/refresh.py`` executes them in full mode and saves their outputs.
"""

import os

os.environ.setdefault("JAXNAV_NOTEBOOK_QUICK", "1")
