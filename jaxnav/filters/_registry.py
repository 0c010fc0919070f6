"""The filter registry: the one list of named filters that the config, the CLI, the studies and
the docs use (name -> constructor, display name, description)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from ._filters import CKF, EKF, UKF, AbstractFilter

__all__ = ["FilterEntry", "REGISTRY", "FILTER_NAMES", "make_filter", "display_name"]


@dataclasses.dataclass(frozen=True)
class FilterEntry:
    """One registered filter.

    Attributes:
        name: the key in configs and on the command line (``ackf``).
        display: the name in tables and plots (``ACKF``).
        make: ``() -> AbstractFilter``.
        description: one line for the docs.
    """

    name: str
    display: str
    make: Callable[[], AbstractFilter]
    description: str


# The UKFs use alpha = 1, beta = 2, kappa = 0: points at sqrt(n) like the CKF, a zero-weight
# centre for the mean and weight 2 for the covariance.
REGISTRY: dict[str, FilterEntry] = {e.name: e for e in (
    FilterEntry("ekf", "EKF", lambda: EKF(), "extended Kalman filter (autodiff Jacobians, error state)"),
    FilterEntry("ckf", "CKF", lambda: CKF(), "cubature Kalman filter, noise linearised (G Q G^T)"),
    FilterEntry("ackf", "ACKF", lambda: CKF(augmented=True),
                "augmented cubature Kalman filter (the paper's; points drawn with the noise)"),
    FilterEntry("ukf", "UKF", lambda: UKF(), "unscented Kalman filter (alpha 1, beta 2, kappa 0)"),
    FilterEntry("aukf", "AUKF", lambda: UKF(augmented=True), "augmented unscented Kalman filter"),
)}
#: The registered names, in the order of the docs.
FILTER_NAMES: tuple[str, ...] = tuple(REGISTRY)


def make_filter(name: str) -> AbstractFilter:
    """The registered filter ``name`` (``ekf``, ``ckf``, ``ackf``, ``ukf``, ``aukf``)."""
    if name not in REGISTRY:
        raise ValueError(f"unknown filter {name!r}; expected one of {', '.join(FILTER_NAMES)}.")
    return REGISTRY[name].make()


def display_name(name: str) -> str:
    """``"ackf"`` -> ``"ACKF"``."""
    return REGISTRY[name].display if name in REGISTRY else name.upper()
