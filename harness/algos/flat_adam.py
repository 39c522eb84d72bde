"""Gradient clipping and Adam steps over one flat buffer per parameter group: torch's numbers, fewer calls.

On CPU, torch's ``foreach`` kernels loop over the tensors in C++: every operation of an Adam
step (``lerp_``, ``mul_``, ``addcmul_``, ``sqrt``, ``div_``, ``add_``, ``addcdiv_``) and of
``clip_grad_norm_``'s scaling is one dispatch per parameter tensor, 20 tensors for this
project's policy. :class:`FlatAdamStep` keeps each group's parameters and Adam moments as
views into one contiguous buffer per group, so each operation is one call on the buffer.
Element-wise float operations give each element the same result however the elements are
batched, so the parameters, moments and step counts are torch's bit for bit
(``tests/test_flat_adam.py`` steps both side by side; ``tests/test_algos.py`` trains both).
The gradient norms are still taken per tensor, as torch takes them (a reduction's result
depends on its extent).

Parameters without a gradient are skipped as torch skips them (the intrinsic value head in a
SIL step, the RND predictor outside its epochs), so step counts can differ within a group; each
run of neighbouring parameters with gradients and one step count is one call per operation.
It steps only the plain case, Adam on CPU float32 tensors, no AMSGrad, weight decay,
``maximize``, ``capturable``, ``differentiable`` or ``fused``. Anything else goes to torch's
``clip_grad_norm_`` and ``optimizer.step()`` unchanged. The flat layout is rebuilt (values
copied) whenever a parameter or a moment is no longer its view, for example after
``optimizer.load_state_dict`` on resume; the optimiser's ``state_dict`` keeps torch's format,
so SB3's ``PPO.load`` reads the files as before.
"""

from __future__ import annotations

import dataclasses

import torch as th

# Each parameter starts on a 64-byte boundary, as a tensor of its own does (torch's CPU allocator aligns to 64 bytes):
# the forward and backward passes are not indifferent to where a parameter lies. Without this, tests/test_algos.py's
# training comparison fails: with the 1x16 value head at a 12-byte offset, a SIL step's gradients changed in the last
# bits (which kernel takes another path was not found: a lone linear layer at such offsets gives the same numbers).
# The gaps hold zeros, which every step leaves zero.
_ALIGN_ELEMENTS = 16  # float32 elements in 64 bytes


def _aligned_zeros(n: int) -> th.Tensor:
    """A zero float32 tensor of ``n`` elements whose data starts on a 64-byte boundary."""
    raw = th.zeros(n + _ALIGN_ELEMENTS, dtype=th.float32)
    skip = (-raw.data_ptr() // 4) % _ALIGN_ELEMENTS
    return raw[skip : skip + n]


# Adam options under which a group's step is the plain formula this module reproduces.
_PLAIN_ADAM = {"amsgrad": False, "maximize": False, "capturable": False, "differentiable": False}


@dataclasses.dataclass
class _FlatGroup:
    """One parameter group's flat buffers and the views handed to its parameters and optimiser state."""

    params: th.Tensor  #: all parameters of the group, each from an aligned offset
    exp_avg: th.Tensor  #: Adam's first moments, same layout
    exp_avg_sq: th.Tensor  #: Adam's second moments, same layout
    steps: th.Tensor  #: one float32 step count per parameter, as torch keeps them
    offsets: list[int]  #: where each parameter starts in the buffers
    spans: list[int]  #: its size rounded up to the alignment (the next one starts there)
    param_ptrs: tuple[int, ...]  #: data pointers of the parameter views, to notice a rebound parameter
    state_views: list[tuple[th.Tensor, th.Tensor, th.Tensor]]  #: (step, exp_avg, exp_avg_sq) views per parameter
    started: list[bool]  #: whether the parameter has optimiser state (torch adds it at its first step)
    gaps: list[th.Tensor]  #: zeros that pad each parameter's gradient to its span

    def state_entry(self, i: int) -> dict[str, th.Tensor]:
        """Parameter ``i``'s Adam state as torch's dict (its key order: step, exp_avg, exp_avg_sq), as views."""
        step, exp_avg, exp_avg_sq = self.state_views[i]
        return {"step": step, "exp_avg": exp_avg, "exp_avg_sq": exp_avg_sq}


class FlatAdamStep:
    """Clip and step a torch ``Adam`` with one kernel call per operation per run of parameters.

    :param optimizer: the optimiser to step; its parameters are rebound (``p.data``) to views
        into a flat buffer at the first step, values unchanged.
    """

    def __init__(self, optimizer: th.optim.Optimizer) -> None:
        self.optimizer = optimizer
        self._groups: dict[int, _FlatGroup] = {}

    # ------------------------------------------------------------------ eligibility and layout
    def _plain(self, group: dict) -> bool:
        """True when ``group`` is stepped by the formula of :meth:`_step_run` (see the module docstring)."""
        if not isinstance(self.optimizer, th.optim.Adam) or group.get("fused"):
            return False
        if any(group.get(k) != v for k, v in _PLAIN_ADAM.items()) or group.get("weight_decay", 0) != 0:
            return False
        if any(isinstance(x, th.Tensor) for x in (group["lr"], *group["betas"])):
            return False
        return all(p.device.type == "cpu" and p.dtype == th.float32 and not p.is_sparse for p in group["params"])

    def _current(self, flat: _FlatGroup, params: list[th.Tensor]) -> bool:
        """True while every parameter and every state entry of the group is still the flat buffers' view."""
        if flat.param_ptrs != tuple(p.data_ptr() for p in params):
            return False
        state = self.optimizer.state
        for p, view, started in zip(params, flat.state_views, flat.started):
            s = state.get(p)
            if s is None:
                if started:
                    return False
            elif not started or s.get("step") is not view[0] or s.get("exp_avg") is not view[1]:
                return False
            elif s.get("exp_avg_sq") is not view[2]:
                return False
        return True

    def _layout(self, index: int, params: list[th.Tensor]) -> _FlatGroup:
        """The group's flat buffers, rebuilt (values copied) when a parameter or state entry is no longer their view."""
        flat = self._groups.get(index)
        if flat is not None and self._current(flat, params):
            return flat
        state = self.optimizer.state
        existing = [state.get(p) for p in params]
        spans = [-(-p.numel() // _ALIGN_ELEMENTS) * _ALIGN_ELEMENTS for p in params]
        offsets = [sum(spans[:i]) for i in range(len(spans))]
        buf_p, buf_m, buf_v = (_aligned_zeros(sum(spans)) for _ in range(3))
        steps = th.zeros(len(params), dtype=th.float32)
        views = []
        with th.no_grad():
            for i, (p, s) in enumerate(zip(params, existing)):
                sl = slice(offsets[i], offsets[i] + p.numel())
                buf_p[sl].copy_(p.detach().reshape(-1))
                if s:
                    buf_m[sl].copy_(s["exp_avg"].reshape(-1))
                    buf_v[sl].copy_(s["exp_avg_sq"].reshape(-1))
                    steps[i].copy_(s["step"])
                p.data = buf_p[sl].view_as(p)
                views.append((steps[i], buf_m[sl].view_as(p), buf_v[sl].view_as(p)))
        zeros = th.zeros(max(spans), dtype=th.float32)
        flat = _FlatGroup(
            buf_p,
            buf_m,
            buf_v,
            steps,
            offsets,
            spans,
            tuple(p.data_ptr() for p in params),
            views,
            [bool(s) for s in existing],
            [zeros[: span - p.numel()] for p, span in zip(params, spans)],
        )
        for i, p in enumerate(params):
            if flat.started[i]:
                state[p] = flat.state_entry(i)
        self._groups[index] = flat
        return flat

    # ------------------------------------------------------------------ the step
    @th.no_grad()
    def clip_and_step(self, max_grad_norm: float) -> None:
        """``clip_grad_norm_(group's params, max_grad_norm)`` for every group with gradients, then ``optimizer.step()``.

        The same numbers as those torch calls (PPO clips the actor-critic's and the RND
        predictor's gradients separately, each to ``max_grad_norm``; a group without gradients,
        such as the predictor's in a SIL step, is neither clipped nor stepped).
        """
        stepped = [
            (index, group)
            for index, group in enumerate(self.optimizer.param_groups)
            if any(p.grad is not None for p in group["params"])
        ]
        if not all(self._plain(group) for _, group in stepped):  # torch's own calls, for every group
            for _, group in stepped:
                th.nn.utils.clip_grad_norm_(group["params"], max_grad_norm)
            self.optimizer.step()
            return
        for index, group in stepped:
            scale = self._clip_scale(group, max_grad_norm)
            self._step_group(group, self._layout(index, group["params"]), scale)

    @staticmethod
    def _clip_scale(group: dict, max_grad_norm: float) -> th.Tensor:
        """``clip_grad_norm_``'s factor for the group's gradients: ``min(max_norm / (total_norm + 1e-6), 1)``."""
        norms = th._foreach_norm([p.grad for p in group["params"] if p.grad is not None], 2.0)
        total_norm = th.linalg.vector_norm(th.stack(list(norms)), 2.0)
        return th.clamp(float(max_grad_norm) / (total_norm + 1e-6), max=1.0)

    def _step_group(self, group: dict, flat: _FlatGroup, scale: th.Tensor) -> None:
        """Scale the group's gradients as ``clip_grad_norm_`` does, then Adam over each run of parameters.

        ``p.grad`` is left unscaled: the scaled gradients are the flat copy the step reads.
        """
        params = group["params"]
        grads = [p.grad for p in params]
        state = self.optimizer.state
        counts = flat.steps.tolist()
        runs: list[list[int]] = []  # neighbouring parameters with gradients and one step count
        for i, grad in enumerate(grads):
            if grad is None:
                continue
            if not flat.started[i]:  # torch creates a parameter's state (zeros, step 0) at its first step
                state[params[i]] = flat.state_entry(i)
                flat.started[i] = True
            if runs and runs[-1][-1] == i - 1 and counts[runs[-1][0]] == counts[i]:
                runs[-1].append(i)
            else:
                runs.append([i])
        for run in runs:
            pieces = [piece for i in run for piece in (grads[i].reshape(-1), flat.gaps[i])]
            self._step_run(group, flat, run[0], run[-1] + 1, th.cat(pieces).mul_(scale))

    @staticmethod
    def _step_run(group: dict, flat: _FlatGroup, first: int, stop: int, grad: th.Tensor) -> None:
        """torch's ``_multi_tensor_adam`` (CPU, non-capturable branch) for parameters ``first:stop``, one call each."""
        beta1, beta2 = group["betas"]
        lr, eps = group["lr"], group["eps"]
        span = slice(flat.offsets[first], flat.offsets[stop - 1] + flat.spans[stop - 1])
        params, exp_avg, exp_avg_sq = flat.params[span], flat.exp_avg[span], flat.exp_avg_sq[span]
        steps = flat.steps[first:stop]
        steps.add_(th.tensor(1.0), alpha=1.0)
        exp_avg.lerp_(grad, 1 - beta1)
        exp_avg_sq.mul_(beta2)
        exp_avg_sq.addcmul_(grad, grad, value=1 - beta2)
        step = steps[0].item()  # the run's common count
        bias_correction1 = 1 - beta1**step
        bias_correction2 = 1 - beta2**step
        step_size = (lr / bias_correction1) * -1
        denom = exp_avg_sq.sqrt()
        denom.div_(bias_correction2**0.5)
        denom.add_(eps)
        params.addcdiv_(exp_avg, denom, value=step_size)
