"""Noise learning: the negative innovation log-likelihood of one or several sequences as a pure
function of unconstrained noise parameters, minimised with optax (Adam by default).

Any :class:`jaxnav.Model`: :class:`Positive`, :func:`constrain`, :func:`trainable_mask`,
:class:`Sequence`, :func:`negative_log_likelihood`, :func:`fit`. The INS parameters (the KF-GINS
config's noise keys) are in :mod:`jaxnav.nav` (``tune_ins``, ``ins_params``, ...).
"""

from ._fit import FitResult as FitResult
from ._fit import default_optimizer as default_optimizer
from ._fit import fit as fit
from ._loss import DEFAULT_CHUNK as DEFAULT_CHUNK
from ._loss import Sequence as Sequence
from ._loss import negative_log_likelihood as negative_log_likelihood
from ._loss import sequence_log_likelihood as sequence_log_likelihood
from ._params import Positive as Positive
from ._params import constrain as constrain
from ._params import trainable_mask as trainable_mask
