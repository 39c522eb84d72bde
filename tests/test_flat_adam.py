"""FlatAdamStep: torch's clip_grad_norm_ + Adam step over flat buffers, compared bit for bit with torch's own calls."""

from __future__ import annotations

import copy

import pytest
import torch as th
from torch import nn

from harness.algos.flat_adam import FlatAdamStep


def build(seed: int, **adam) -> tuple[list[nn.Module], th.optim.Adam]:
    """Two parameter groups shaped like the policy's (odd sizes included) and the RND predictor's."""
    th.manual_seed(seed)
    policy = nn.ModuleList([nn.Linear(7, 16), nn.Linear(16, 16), nn.Linear(16, 27), nn.Linear(16, 1), nn.Linear(16, 1)])
    predictor = nn.Sequential(nn.Linear(7, 8), nn.Linear(8, 8))
    groups = [{"params": list(policy.parameters())}, {"params": list(predictor.parameters()), "lr": 1e-4}]
    return [policy, predictor], th.optim.Adam(groups, lr=3e-4, eps=1e-5, foreach=True, **adam)


def set_grads(step: int, modules: list[nn.Module]) -> None:
    """Gradients of mixed magnitudes; some tensors have none, as in SIL steps and predictor-free minibatches."""
    gen = th.Generator().manual_seed(step)
    for k, p in enumerate(p for m in modules for p in m.parameters()):
        scale = 10.0 ** th.randint(-6, 2, (1,), generator=gen).item()
        p.grad = th.randn(p.shape, generator=gen) * scale
    policy, predictor = modules
    if step % 3 == 1:  # the intrinsic value head (last Linear) has no gradient
        for p in policy[-1].parameters():
            p.grad = None
    if step % 4 == 2:  # the predictor's group has no gradient at all
        for p in predictor.parameters():
            p.grad = None
    if step < 5:  # a parameter that gets its first gradient late starts its state late
        policy[2].bias.grad = None


def torch_clip_and_step(opt: th.optim.Adam, max_norm: float) -> None:
    for group in opt.param_groups:
        if any(p.grad is not None for p in group["params"]):
            th.nn.utils.clip_grad_norm_(group["params"], max_norm)
    opt.step()


def side_by_side(ref, new, steps: range, step_new) -> None:
    """The same gradients into both; torch's clip-and-step for ``ref``, ``step_new(max_norm)`` for ``new``."""
    for step in steps:
        set_grads(step, ref[0])
        set_grads(step, new[0])
        torch_clip_and_step(ref[1], 0.5)
        step_new(0.5)


def assert_same(ref: tuple[list[nn.Module], th.optim.Adam], new: tuple[list[nn.Module], th.optim.Adam]) -> None:
    for (name, a), b in zip(
        ((n, p) for m in ref[0] for n, p in m.named_parameters()), (p for m in new[0] for p in m.parameters())
    ):
        assert th.equal(a, b), f"parameter {name} differs"
    sa, sb = ref[1].state_dict(), new[1].state_dict()
    assert sa["param_groups"] == sb["param_groups"]
    assert sa["state"].keys() == sb["state"].keys(), "state entries (torch adds one at a parameter's first step)"
    for i, entry in sa["state"].items():
        assert list(entry) == list(sb["state"][i]), "torch's keys, in torch's order"
        for key, value in entry.items():
            assert th.equal(value, sb["state"][i][key]), f"state {i} {key} differs"
            assert value.dtype == sb["state"][i][key].dtype and value.shape == sb["state"][i][key].shape


@pytest.mark.parametrize("threads", [1, 2])
def test_flat_step_is_torchs_bit_for_bit(threads):
    """Many steps with partial gradients, a late-starting parameter, a reload of the state midway."""
    old = th.get_num_threads()
    th.set_num_threads(threads)
    try:
        ref, new = build(0), build(0)
        flat = FlatAdamStep(new[1])
        side_by_side(ref, new, range(150), flat.clip_and_step)
        # resume: torch's load_state_dict makes new state tensors; the flat layout is rebuilt from them
        new[1].load_state_dict(copy.deepcopy(new[1].state_dict()))
        side_by_side(ref, new, range(150, 300), flat.clip_and_step)
        assert_same(ref, new)
    finally:
        th.set_num_threads(old)


def test_parameters_become_aligned_views_of_one_buffer_per_group():
    modules, opt = build(1)
    flat = FlatAdamStep(opt)
    set_grads(11, modules)  # every tensor has a gradient
    flat.clip_and_step(0.5)
    for index, group in enumerate(opt.param_groups):
        buffer = flat._groups[index].params
        for p in group["params"]:
            assert p.untyped_storage().data_ptr() == buffer.untyped_storage().data_ptr()
            assert p.data_ptr() % 64 == 0, "each parameter starts on a 64-byte boundary, as a tensor of its own"


def test_state_dict_loads_into_torchs_adam_and_continues_identically():
    ref, new = build(2), build(2)
    side_by_side(ref, new, range(20), FlatAdamStep(new[1]).clip_and_step)
    plain = build(3)  # other initial values: all of them come from the state dicts
    for m, src in zip(plain[0], new[0]):
        m.load_state_dict(src.state_dict())
    plain[1].load_state_dict(copy.deepcopy(new[1].state_dict()))
    side_by_side(ref, plain, range(20, 40), lambda max_norm: torch_clip_and_step(plain[1], max_norm))
    assert_same(ref, plain)


def test_other_adam_options_go_to_torch():
    """AMSGrad (or weight decay, maximize, ...) is not the formula FlatAdamStep runs: torch steps it, unchanged."""
    ref, new = build(4, amsgrad=True), build(4, amsgrad=True)
    flat = FlatAdamStep(new[1])
    side_by_side(ref, new, range(10), flat.clip_and_step)
    assert not flat._groups, "no flat layout for a group torch must step"
    assert_same(ref, new)
