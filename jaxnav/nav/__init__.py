"""RTK/MIMU integrated navigation: step building, the five filters, alignment, metrics, studies
(one run and batched Monte Carlo)."""

from ._align import *  # noqa: F403
from ._mc import *  # noqa: F403
from ._metrics import *  # noqa: F403
from ._problem import *  # noqa: F403
from ._study import *  # noqa: F403
