"""Gaussian filters: EKF, CKF, UKF, fifth-degree CKF, plain and augmented."""

from ._filters import CKF as CKF
from ._filters import CKF5 as CKF5
from ._filters import EKF as EKF
from ._filters import UKF as UKF
from ._filters import AbstractFilter as AbstractFilter
from ._filters import SigmaPointFilter as SigmaPointFilter
from ._run import FilterResult as FilterResult
from ._run import clean_inputs as clean_inputs
from ._run import describe_health as describe_health
from ._run import filter_step as filter_step
from ._run import run_filter as run_filter
