"""Inertial navigation: WGS-84 Earth, rotations, strapdown mechanization, IMU error model, the
paper's 22-state RTK/MIMU model, trajectory and sensor simulation."""

from . import _earth as earth  # noqa: F401
from . import _rotation as rotation  # noqa: F401
from ._earth import *  # noqa: F403
from ._imu import *  # noqa: F403
from ._model import *  # noqa: F403
from ._rotation import *  # noqa: F403
from ._sensors import *  # noqa: F403
from ._space import *  # noqa: F403
from ._strapdown import *  # noqa: F403
from ._trajectory import *  # noqa: F403
