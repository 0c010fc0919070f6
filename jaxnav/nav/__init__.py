"""RTK/MIMU integrated navigation: step building, the five filters, metrics."""

from ._metrics import *  # noqa: F403
from ._problem import *  # noqa: F403
from ._study import *  # noqa: F403
