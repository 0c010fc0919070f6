"""Noise learning: the negative innovation log-likelihood of one or several sequences as a pure
function of unconstrained noise parameters, minimised with optax (Adam by default).

Generic layer (any :class:`jaxnav.Model`): :class:`Positive`, :func:`constrain`,
:func:`trainable_mask`, :class:`Sequence`, :func:`negative_log_likelihood`, :func:`fit`.
INS layer (the paper's 22-state model and the KF-GINS config): :data:`INS_PARAMS`,
:func:`ins_params`, :class:`InsNoiseModel`, :func:`ins_values_to_kfgins`, :func:`tune_ins`.
"""

from ._fit import FitResult as FitResult
from ._fit import default_optimizer as default_optimizer
from ._fit import fit as fit
from ._ins import INS_PARAMS as INS_PARAMS
from ._ins import InsNoiseModel as InsNoiseModel
from ._ins import InsTuneResult as InsTuneResult
from ._ins import ins_params as ins_params
from ._ins import ins_values_to_kfgins as ins_values_to_kfgins
from ._ins import tune_ins as tune_ins
from ._loss import Sequence as Sequence
from ._loss import negative_log_likelihood as negative_log_likelihood
from ._loss import sequence_log_likelihood as sequence_log_likelihood
from ._params import Positive as Positive
from ._params import constrain as constrain
from ._params import trainable_mask as trainable_mask
