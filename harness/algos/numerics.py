"""Faster CPU forms of the policy's tanh and its categorical distribution.

``AlgoConfig.fast_categorical`` and ``AlgoConfig.fast_tanh`` turn them on, one each. Both compute
the same functions as torch's own to within a unit or two in the last place; neither is
bit-identical to torch's, so a config that turns one on trains different runs from the same seed
(still reproducible run to run on one machine).

- :class:`FastTanh`: forward with ``numpy.tanh`` (within 1 ulp of torch's Sleef tanh), backward
  with torch's own ``tanh_backward`` on the saved output (``grad * (1 - y^2)``, as ``nn.Tanh``).
  numpy's kernel runs on one thread where torch's uses all of ``torch_threads``, so whether it
  pays depends on the host and the thread count: on an AVX2 host at 2 threads it was slower
  (``reports/performance/update_parts.py``: ``tanh_numpy_ms`` against ``tanh_torch_ms``) and made
  training slower (README, Performance).
- :class:`FastCategorical`: torch's ``Categorical(logits=z)`` normalises with
  ``z - logsumexp(z)``, whose ``exp`` of very negative numbers (``exp(x)`` for ``x < -87`` is
  denormal or zero in float32) can fall on a slow path for a confident policy's logits.
  ``log_softmax`` gives the same normalised logits (within an ulp or two) on torch's fused
  kernel. Late in training on an AVX2 host the gain was within the run-to-run spread
  (``update_parts.py --init``: ``distribution_ms``; README, Performance).

Export (:func:`harness.algos.export.export_policy`) writes ``nn.Tanh`` in place of
:class:`FastTanh`, so a shipped file stays plain SB3.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
import torch.nn.functional as F
from torch import nn
from torch.distributions import Categorical, Distribution


class _NumpyTanh(th.autograd.Function):
    """``tanh`` forward by numpy on CPU float tensors (torch's elsewhere), backward by ``tanh_backward``."""

    @staticmethod
    def forward(ctx: Any, x: th.Tensor) -> th.Tensor:
        if x.device.type == "cpu" and x.dtype in (th.float32, th.float64):
            src = x.detach().contiguous()
            y = th.empty_like(src)
            np.tanh(src.numpy(), out=y.numpy())
        else:
            y = th.tanh(x)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx: Any, grad: th.Tensor) -> th.Tensor:
        (y,) = ctx.saved_tensors
        return th.ops.aten.tanh_backward(grad, y)


class FastTanh(nn.Module):
    """``nn.Tanh`` with numpy's forward kernel (see the module docstring); no parameters."""

    def forward(self, x: th.Tensor) -> th.Tensor:
        return _NumpyTanh.apply(x)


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
