"""Faster CPU forms of the policy's tanh and its categorical distribution.

``AlgoConfig.fast_categorical``, ``AlgoConfig.fast_tanh`` and ``AlgoConfig.rational_tanh`` turn
them on, one each (at most one of the two tanh forms). They compute the same functions as torch's
own to within a few units in the last place; none is bit-identical to torch's, so a config that
turns one on trains different runs from the same seed (still reproducible run to run on one
machine).

- :class:`FastTanh`: forward with ``numpy.tanh`` (within 1 ulp of torch's Sleef tanh), backward
  with torch's own ``tanh_backward`` on the saved output (``grad * (1 - y^2)``, as ``nn.Tanh``).
  numpy's kernel runs on one thread where torch's uses all of ``torch_threads``, so whether it
  pays depends on the host and the thread count: on an AVX2 host at 2 threads it was slower
  (``reports/performance/update_parts.py``: ``tanh_numpy_ms`` against ``tanh_torch_ms``) and made
  training slower (README, Performance).
- :class:`RationalTanh`: forward by a numba kernel of the clamped 13/6 rational approximation that
  Eigen (and with it TensorFlow and XLA) uses for float tanh, backward as :class:`FastTanh`.
  Branch-free polynomials with fused multiply-adds and one exact division, so LLVM vectorises
  the loop, where torch's Sleef tanh takes a few nanoseconds an element
  (``reports/performance/update_parts.py``: ``tanh_rational_ms`` against ``tanh_torch_ms``). It
  runs on the calling thread only: numba's OpenMP runtime is not torch's (two thread pools in one
  process), so a parallel kernel between torch's matrix products would compete with torch's
  spinning workers (a parallel form timed no faster in training). Accuracy: at most 5 ulp and a
  mean under 1 ulp from the float64 tanh in float32, where torch's is within 1 ulp
  (``tests/test_numerics.py``); ``|tanh| <= 1`` and NaN propagates. float64 inputs and other
  devices use torch's tanh.
- :class:`FastCategorical`: torch's ``Categorical(logits=z)`` normalises with
  ``z - logsumexp(z)``, whose ``exp`` of very negative numbers (``exp(x)`` for ``x < -87`` is
  denormal or zero in float32) can fall on a slow path for a confident policy's logits.
  ``log_softmax`` gives the same normalised logits (within an ulp or two) on torch's fused
  kernel. Late in training on an AVX2 host the gain was within the run-to-run spread
  (``update_parts.py --init``: ``distribution_ms``; README, Performance).

:func:`sample_inverse_cdf` (``AlgoConfig.inverse_cdf_sampling``) draws the training rollouts'
actions from the same categorical with one uniform number per row where torch's ``sample``
(``multinomial``) draws one exponential per action and row: the same distribution, another use of
the random stream, so other runs from the same seed as well.

Export (:func:`harness.algos.export.export_policy`) writes ``nn.Tanh`` in place of
:class:`FastTanh` and :class:`RationalTanh`, so a shipped file stays plain SB3.
"""

from __future__ import annotations

from typing import Any, Callable

import numba
import numpy as np
import torch as th
import torch.nn.functional as F
from torch import nn
from torch.distributions import Categorical, Distribution


class _KernelTanh(th.autograd.Function):
    """``tanh`` forward by ``kernel(x, out)`` on 1-D arrays of CPU tensors of ``dtypes`` (torch's elsewhere),
    backward by torch's ``tanh_backward`` on the saved output (``grad * (1 - y^2)``, as ``nn.Tanh``)."""

    @staticmethod
    def forward(ctx: Any, x: th.Tensor, kernel: Callable[[np.ndarray, np.ndarray], object], dtypes: tuple) -> th.Tensor:
        if x.device.type == "cpu" and x.dtype in dtypes:
            src = x.detach().contiguous()
            y = th.empty_like(src)
            kernel(src.view(-1).numpy(), y.view(-1).numpy())
        else:
            y = th.tanh(x)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx: Any, grad: th.Tensor) -> tuple[th.Tensor, None, None]:
        (y,) = ctx.saved_tensors
        return th.ops.aten.tanh_backward(grad, y), None, None


def _numpy_tanh(x: np.ndarray, out: np.ndarray) -> None:
    np.tanh(x, out=out)


class FastTanh(nn.Module):
    """``nn.Tanh`` with numpy's forward kernel (see the module docstring); no parameters."""

    def forward(self, x: th.Tensor) -> th.Tensor:
        return _KernelTanh.apply(x, _numpy_tanh, (th.float32, th.float64))


# Eigen's ptanh_float (Eigen/src/Core/MathFunctionsImpl.h): tanh(x) = x p(x^2) / q(x^2) on
# |x| <= 7.9988..., where the float32 result has reached +-1.
_TANH_CLAMP = np.float32(7.99881172180175781)
_P0, _P1, _P2, _P3, _P4, _P5, _P6 = (
    np.float32(c)
    for c in (
        -2.76076847742355e-16,
        2.00018790482477e-13,
        -8.60467152213735e-11,
        5.12229709037114e-08,
        1.48572235717979e-05,
        6.37261928875436e-04,
        4.89352455891786e-03,
    )
)
_Q0, _Q1, _Q2, _Q3 = (
    np.float32(c) for c in (1.19825839466702e-06, 1.18534705686654e-04, 2.26843463243900e-03, 4.89352518554385e-03)
)


# fastmath "contract" only: fused multiply-adds, no reassociation, an exact division, NaN kept
@numba.njit(cache=True, nogil=True, fastmath={"contract"}, error_model="numpy", boundscheck=False)
def rational_tanh_kernel(x: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = tanh(x[i])`` for 1-D float32 arrays, by the clamped rational form (module docstring)."""
    for i in range(x.size):
        v = x[i]
        v = _TANH_CLAMP if v > _TANH_CLAMP else v  # NaN compares false: it passes through
        v = -_TANH_CLAMP if v < -_TANH_CLAMP else v
        v2 = v * v
        p = ((((((_P0 * v2 + _P1) * v2 + _P2) * v2 + _P3) * v2 + _P4) * v2 + _P5) * v2 + _P6) * v
        q = ((_Q0 * v2 + _Q1) * v2 + _Q2) * v2 + _Q3
        out[i] = p / q


class RationalTanh(nn.Module):
    """``nn.Tanh`` with a vectorised rational forward (see the module docstring); no parameters."""

    def forward(self, x: th.Tensor) -> th.Tensor:
        return _KernelTanh.apply(x, rational_tanh_kernel, (th.float32,))


def sample_inverse_cdf(probs: th.Tensor) -> th.Tensor:
    """One action per row of ``probs`` (shape (..., K)), by the inverse CDF of one uniform draw a row.

    Action ``k`` is drawn when ``cdf[k-1] <= u * cdf[K-1] < cdf[k]`` for ``u`` uniform in [0, 1):
    exactly the categorical distribution up to float32's resolution of ``u`` (2^-24), so one
    random number a row where torch's ``multinomial`` takes K exponentials (``argmax(p / e)``:
    about a fifth of a 1,024-aircraft rollout step's policy inference on the AVX2 host of
    ``bench train``'s profile, README, Performance). Uses
    torch's global generator. Raises ``ValueError`` for non-finite probabilities, as
    ``multinomial`` does, so a diverged policy still fails loudly.
    """
    cdf = probs.cumsum(-1)
    total = cdf[..., -1:]
    if not bool(th.isfinite(total).all()):
        raise ValueError("the action probabilities are not finite (a diverged policy?); cannot sample actions")
    u = th.rand(total.shape, dtype=probs.dtype, device=probs.device) * total
    return (cdf <= u).sum(-1).clamp_(max=probs.shape[-1] - 1)


class FastCategorical(Categorical):
    """``Categorical(logits=z)`` normalised by ``log_softmax`` instead of ``z - logsumexp(z)``; no argument checks.

    Everything else (``probs``, ``sample``, ``log_prob``, ``entropy``, ``mode``) is torch's
    ``Categorical`` on the normalised logits.
    """

    def __init__(self, logits: th.Tensor) -> None:
        if logits.dim() < 1:
            raise ValueError("`logits` must be at least one-dimensional")
        self.logits = F.log_softmax(logits, dim=-1)
        self._param = self.logits
        self._num_events = logits.size(-1)
        batch_shape = logits.size()[:-1] if logits.dim() > 1 else th.Size()
        Distribution.__init__(self, batch_shape, validate_args=False)
