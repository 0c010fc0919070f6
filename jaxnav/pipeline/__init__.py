"""The application layer: config -> problem -> solution -> files.

:func:`build_problem` turns a KF-GINS config into a :class:`NavProblem` (each file read once,
units converted once, alignment done); :func:`solve` runs it; :func:`run_config` writes the
outputs (``jaxnav run``); :func:`evaluate` scores a solution against the held-back fixes
(``jaxnav evaluate``); :func:`tune_config` learns noise parameters (``jaxnav tune``);
:func:`simulate_to_files` writes a simulated data set (``jaxnav simulate``); :func:`save_mc` /
:func:`load_mc` and :func:`save_flight` put studies on disk. The CLI commands are thin wrappers
of these.
"""

from ._data import Fixes as Fixes
from ._data import GnssEpochs as GnssEpochs
from ._data import ImuWindow as ImuWindow
from ._data import fixes_used as fixes_used
from ._data import imu_window as imu_window
from ._data import read_gnss as read_gnss
from ._data import read_imu as read_imu
from ._evaluate import HORIZONS as HORIZONS
from ._evaluate import SETTLE as SETTLE
from ._evaluate import Evaluation as Evaluation
from ._evaluate import antenna_errors as antenna_errors
from ._evaluate import evaluate as evaluate
from ._evaluate import outage_windows as outage_windows
from ._evaluate import stats as stats
from ._mc_files import load_mc as load_mc
from ._mc_files import save_mc as save_mc
from ._problem import InitialState as InitialState
from ._problem import NavProblem as NavProblem
from ._problem import align as align
from ._problem import build_problem as build_problem
from ._problem import imu_error_spec as imu_error_spec
from ._problem import initial_state_vector as initial_state_vector
from ._run import NavSolution as NavSolution
from ._run import RunReport as RunReport
from ._run import compare_truth as compare_truth
from ._run import nav_data as nav_data
from ._run import run_config as run_config
from ._run import solve as solve
from ._simulate import DEFAULT_SOW as DEFAULT_SOW
from ._simulate import DEFAULT_WEEK as DEFAULT_WEEK
from ._simulate import simulate_to_files as simulate_to_files
from ._study_files import save_flight as save_flight
from ._tune import DEFAULT_LR as DEFAULT_LR
from ._tune import DEFAULT_STEPS as DEFAULT_STEPS
from ._tune import DEFAULT_WINDOW as DEFAULT_WINDOW
from ._tune import parse_params as parse_params
from ._tune import tune_config as tune_config
from ._tune import write_tuned as write_tuned
