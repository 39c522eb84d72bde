"""The opt-in numerics of ``harness.algos.numerics`` against torch's: ``algo.fast_tanh`` (numpy's tanh),
``algo.rational_tanh`` (Eigen's rational tanh), ``algo.fast_categorical`` (a log-softmax categorical) and
``algo.inverse_cdf_sampling`` (the rollouts' actions by one uniform a row).

They must compute the same functions (to a few ulp), give the same gradients, train
reproducibly, leave the default path untouched (torch's modules, torch's numbers) and ship as
plain SB3 files.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from test_algos import STEPS, assert_same, policy_state, tiny, train
from torch import nn
from torch.distributions import Categorical
from toy_envs import GoalLineVecEnv

from harness.algos import build_model, export_policy
from harness.algos.numerics import FastCategorical, FastTanh, RationalTanh, sample_inverse_cdf
from harness.algos.ppo import PPORNDSIL
from harness.config import ConfigError, from_mapping

F32_EPS = float(np.finfo(np.float32).eps)


@pytest.mark.parametrize("dtype", [th.float32, th.float64])
def test_fast_tanh_is_tanh_within_an_ulp_with_torchs_gradient(dtype):
    x = th.cat([th.linspace(-12, 12, 4004, dtype=dtype), th.randn(2996, dtype=dtype) * 3]).reshape(-1, 7)
    x = x.t().requires_grad_(True)  # non-contiguous: the numpy path must see the values in order
    y_fast, y_torch = FastTanh()(x), th.tanh(x)
    eps = float(th.finfo(dtype).eps)
    assert th.all((y_fast - y_torch).abs() <= eps * th.clamp(y_torch.abs(), min=1e-3)), "more than an ulp from tanh"
    grad = th.randn_like(y_torch)
    (g_fast,) = th.autograd.grad(y_fast, x, grad)
    # backward is torch's tanh_backward on the (fast) output: grad * (1 - y^2)
    th.testing.assert_close(g_fast, grad * (1 - y_fast.detach() ** 2), rtol=0, atol=4 * eps)
    with th.inference_mode():
        assert th.equal(FastTanh()(x.detach()), y_fast.detach())


@pytest.mark.parametrize("scale", [0.01, 3.0, 40.0])
def test_fast_categorical_is_torchs_categorical_with_the_same_gradients(scale):
    """Up to scale 40 the 27 logits of a confident policy: most exp(logit - max) underflow float32."""
    logits = (th.randn(512, 27, generator=th.Generator().manual_seed(1)) * scale).requires_grad_(True)
    actions = th.randint(0, 27, (512,), generator=th.Generator().manual_seed(2))
    fast, ref = FastCategorical(logits), Categorical(logits=logits)
    exact = Categorical(logits=logits.detach().double())  # float64: the exact values, for float32's purposes
    for name, of in [
        ("normalised logits", lambda d: d.logits),
        ("probs", lambda d: d.probs),
        ("log_prob", lambda d: d.log_prob(actions)),
        ("entropy", lambda d: d.entropy()),
    ]:
        truth = of(exact)
        err_fast = (of(fast).detach().double() - truth).abs().max().item()
        err_torch = (of(ref).detach().double() - truth).abs().max().item()
        # never worse than torch's own rounding (log-softmax is the more precise of the two for large logits)
        assert err_fast <= err_torch + 2 * F32_EPS * max(1.0, truth.abs().max().item()), (name, err_fast, err_torch)
    assert th.equal(fast.probs.argmax(-1), ref.probs.argmax(-1))
    (g_fast,) = th.autograd.grad((fast.log_prob(actions) + 0.01 * fast.entropy()).mean(), logits)
    (g_ref,) = th.autograd.grad((ref.log_prob(actions) + 0.01 * ref.entropy()).mean(), logits)
    logits64 = logits.detach().double().requires_grad_(True)
    exact = Categorical(logits=logits64)
    (g_exact,) = th.autograd.grad((exact.log_prob(actions) + 0.01 * exact.entropy()).mean(), logits64)
    err_fast, err_torch = ((g - g_exact).abs().max().item() for g in (g_fast.double(), g_ref.double()))
    assert err_fast <= err_torch + 2 * F32_EPS * g_exact.abs().max().item(), (err_fast, err_torch)
    th.manual_seed(3)
    drawn = fast.sample((4000,))
    freq = th.stack([(drawn == k).float().mean(0) for k in range(27)], -1)  # (512, 27) sampled frequencies
    assert (freq - fast.probs.detach()).abs().max() < 0.05, "samples do not follow the probabilities"


def test_fast_forms_builds_the_fast_modules_and_the_default_builds_torchs():
    fast = build_model(GoalLineVecEnv(8), tiny(fast_tanh=True, fast_categorical=True), seed=0).policy
    default = build_model(GoalLineVecEnv(8), tiny(), seed=0).policy
    obs = th.zeros(4, *GoalLineVecEnv(8).observation_space.shape)
    assert {type(m) for m in fast.mlp_extractor.modules()} >= {FastTanh}
    assert type(fast.get_distribution(obs).distribution) is FastCategorical
    assert not any(isinstance(m, FastTanh) for m in default.modules())
    assert type(default.get_distribution(obs).distribution) is Categorical
    assert "fast_categorical" not in default._get_constructor_parameters()  # default files stay as they were
    # the same initial weights: only the numerics differ
    assert_same(fast.mlp_extractor.state_dict(), default.mlp_extractor.state_dict())
    cfg = from_mapping(type(tiny()), {"fast_tanh": True, "fast_categorical": False})
    assert cfg.fast_tanh is True and cfg.fast_categorical is False
    # one without the other
    only_cat = build_model(GoalLineVecEnv(8), tiny(fast_categorical=True), seed=0).policy
    assert not any(isinstance(m, FastTanh) for m in only_cat.modules())
    assert type(only_cat.get_distribution(obs).distribution) is FastCategorical
    only_tanh = build_model(GoalLineVecEnv(8), tiny(fast_tanh=True), seed=0).policy
    assert any(isinstance(m, FastTanh) for m in only_tanh.modules())
    assert type(only_tanh.get_distribution(obs).distribution) is Categorical


def test_fast_forms_trains_reproducibly_close_to_torchs_numbers():
    a, b = (
        train(tiny(fast_tanh=True, fast_categorical=True), seed=3),
        train(tiny(fast_tanh=True, fast_categorical=True), seed=3),
    )
    assert_same(policy_state(a), policy_state(b))
    assert_same(a.sil_buffer.state_dict(), b.sil_buffer.state_dict())
    # one iteration from the same seed: the same trajectory, weights within rounding of torch's numbers
    fast, ref = (
        train(tiny(fast_tanh=True, fast_categorical=True), steps=16 * 8, seed=3),
        train(tiny(), steps=16 * 8, seed=3),
    )
    for key, value in policy_state(ref).items():
        th.testing.assert_close(policy_state(fast)[key], value, rtol=1e-4, atol=1e-6, msg=key)


def test_fast_forms_multidiscrete_log_prob_is_the_sum_over_dimensions():
    model = train(tiny(fast_tanh=True, fast_categorical=True), steps=STEPS // 3, multi_discrete=True)
    obs = th.randn(32, *model.observation_space.shape)
    acts = th.stack([th.randint(0, 3, (32,)), th.randint(0, 2, (32,))], 1)
    with th.no_grad():
        _, log_prob, _ = model.policy.evaluate_actions(obs, acts)
        dims = model.policy.get_distribution(obs).distribution
        assert all(type(d) is FastCategorical for d in dims)
        th.testing.assert_close(log_prob, sum(d.log_prob(acts[:, j]) for j, d in enumerate(dims)))


def test_fast_forms_saves_loads_and_exports_as_plain_sb3(tmp_path):
    model = train(tiny(fast_tanh=True, fast_categorical=True), steps=STEPS // 3)
    model.save(tmp_path / "model.zip")
    loaded = PPORNDSIL.load(tmp_path / "model.zip", env=model.env)
    assert loaded.policy.fast_categorical and loaded.algo_config.fast_tanh and loaded.algo_config.fast_categorical
    assert_same(policy_state(loaded), policy_state(model))
    obs = GoalLineVecEnv(8).reset()
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(
        PPO.load(tmp_path / "model.zip", device="cpu").predict(obs, deterministic=True)[0], expected
    )
    shipped = ActorCriticPolicy.load(str(export_policy(model, tmp_path / "policy.pt")), device="cpu")
    assert type(shipped) is ActorCriticPolicy and shipped.activation_fn is nn.Tanh  # plain SB3, torch's tanh
    assert not any(isinstance(m, FastTanh) for m in shipped.modules())
    np.testing.assert_array_equal(shipped.predict(obs, deterministic=True)[0], expected)


# ---- algo.rational_tanh: Eigen's rational tanh by a numba kernel ----


def _ulps_from_exact(y: th.Tensor, x: th.Tensor) -> th.Tensor:
    """Distance of float32 ``y`` from the float64 tanh of ``x``, in float32 ulps of the exact value."""
    exact = th.tanh(x.double())
    ulp = th.from_numpy(np.spacing(exact.abs().float().numpy())).double()
    return (y.double() - exact).abs() / ulp


def test_rational_tanh_is_tanh_within_five_ulp_with_torchs_gradient():
    x = th.cat(
        [
            th.linspace(-12, 12, 240_000),
            th.randn(60_000, generator=th.Generator().manual_seed(0)) * 3,
            th.logspace(-30, 1, 3000),
            -th.logspace(-30, 1, 3000),
        ]
    ).reshape(-1, 12)
    x = x.t().requires_grad_(True)  # non-contiguous: the kernel must see the values in order
    y = RationalTanh()(x)
    ulps = _ulps_from_exact(y.detach(), x.detach())
    assert ulps.max() <= 5.0 and ulps.mean() <= 1.0, (ulps.max().item(), ulps.mean().item())
    assert _ulps_from_exact(th.tanh(x.detach()), x.detach()).max() <= 1.0  # torch's own, for comparison
    assert y.abs().max() <= 1.0
    th.testing.assert_close(RationalTanh()(-x.detach()), -y.detach(), rtol=0, atol=0)  # odd, exactly
    grad = th.randn_like(y)
    (g,) = th.autograd.grad(y, x, grad)
    th.testing.assert_close(g, grad * (1 - y.detach() ** 2), rtol=0, atol=4 * F32_EPS)
    special = RationalTanh()(th.tensor([float("nan"), float("inf"), -float("inf"), 0.0, -0.0]))
    assert th.isnan(special[0]) and special[1:].tolist() == [1.0, -1.0, 0.0, 0.0] and th.signbit(special[4])
    x64 = th.linspace(-5, 5, 101, dtype=th.float64)  # float64 (and any other device): torch's own tanh
    assert th.equal(RationalTanh()(x64), th.tanh(x64))


def test_rational_tanh_builds_trains_reproducibly_and_exports_as_plain_sb3(tmp_path):
    obs = th.zeros(4, *GoalLineVecEnv(8).observation_space.shape)
    policy = build_model(GoalLineVecEnv(8), tiny(rational_tanh=True), seed=0).policy
    assert any(isinstance(m, RationalTanh) for m in policy.mlp_extractor.modules())
    assert not any(isinstance(m, (FastTanh, nn.Tanh)) for m in policy.mlp_extractor.modules())
    assert type(policy.get_distribution(obs).distribution) is Categorical
    with pytest.raises(ConfigError, match="one tanh form at a time"):
        tiny(rational_tanh=True, fast_tanh=True).validate()
    for name in ("rational_tanh", "fast_tanh"):  # a tanh form on another activation would be silently unused
        with pytest.raises(ConfigError, match=f"algo.{name}=True .*unless activation = 'tanh'"):
            tiny(activation="relu", **{name: True}).validate()
    a, b = train(tiny(rational_tanh=True), seed=3), train(tiny(rational_tanh=True), seed=3)
    assert_same(policy_state(a), policy_state(b))
    ref = train(tiny(), steps=16 * 8, seed=3)
    near = train(tiny(rational_tanh=True), steps=16 * 8, seed=3)
    for key, value in policy_state(ref).items():  # one iteration: within rounding of torch's numbers
        th.testing.assert_close(policy_state(near)[key], value, rtol=1e-4, atol=1e-6, msg=key)
    shipped = ActorCriticPolicy.load(str(export_policy(a, tmp_path / "policy.pt")), device="cpu")
    assert shipped.activation_fn is nn.Tanh and not any(isinstance(m, RationalTanh) for m in shipped.modules())
    obs_np = GoalLineVecEnv(8).reset()
    np.testing.assert_array_equal(
        shipped.predict(obs_np, deterministic=True)[0], a.predict(obs_np, deterministic=True)[0]
    )


# ---- algo.inverse_cdf_sampling: one uniform a row for the rollouts' actions ----


def test_inverse_cdf_samples_follow_the_probabilities_and_never_draw_impossible_actions():
    g = th.Generator().manual_seed(4)
    logits = th.randn(48, 27, generator=g) * th.tensor([0.01, 3.0, 40.0]).repeat_interleave(16)[:, None]
    logits[:8, :5] = -float("inf")  # impossible actions
    probs = th.softmax(logits, -1)
    th.manual_seed(5)
    drawn = sample_inverse_cdf(probs.expand(6000, -1, -1))  # (6000, 48): 6000 draws of each row
    assert drawn.shape == (6000, 48) and drawn.dtype == th.int64
    freq = th.stack([(drawn == k).double().mean(0) for k in range(27)], -1)
    assert (freq - probs.double()).abs().max() < 0.025, "samples do not follow the probabilities"
    assert not bool((drawn[:, :8] < 5).any()), "an action of probability 0 was drawn"
    th.manual_seed(5)
    assert th.equal(sample_inverse_cdf(probs.expand(6000, -1, -1)), drawn)  # torch's generator: seeded, reproducible
    with pytest.raises(ValueError, match="not finite"):
        sample_inverse_cdf(th.tensor([[0.5, float("nan")], [0.5, 0.5]]))


@pytest.mark.parametrize("rnd", [True, False])
def test_inverse_cdf_sampling_trains_reproducibly_and_leaves_predict_and_export_as_sb3(rnd, tmp_path):
    cfg = tiny(inverse_cdf_sampling=True, rnd=rnd)
    a, b = train(cfg, seed=3), train(cfg, seed=3)
    assert a.policy.inverse_cdf_sampling and a.policy._get_constructor_parameters()["inverse_cdf_sampling"]
    default = build_model(GoalLineVecEnv(8), tiny(rnd=rnd), seed=0).policy
    assert "inverse_cdf_sampling" not in default._get_constructor_parameters()  # default files stay as they were
    assert_same(policy_state(a), policy_state(b))
    assert not all(th.equal(v, policy_state(a)[k]) for k, v in policy_state(train(tiny(rnd=rnd), seed=3)).items())
    obs = th.as_tensor(GoalLineVecEnv(8).reset())
    with th.no_grad():
        th.manual_seed(0)
        actions, values, values_int, log_prob = a.policy.forward_rollout(obs)
        th.manual_seed(0)
        expected = sample_inverse_cdf(a.policy.get_distribution(obs).distribution.probs)
        assert th.equal(actions, expected) and (values_int is not None) == rnd
        th.testing.assert_close(log_prob, a.policy.get_distribution(obs).log_prob(actions))
        th.testing.assert_close(values, a.policy.predict_values(obs))
    shipped = ActorCriticPolicy.load(str(export_policy(a, tmp_path / "policy.pt")), device="cpu")
    assert type(shipped) is ActorCriticPolicy  # the kwarg is the trainer's, not SB3's
    np.testing.assert_array_equal(
        shipped.predict(obs.numpy(), deterministic=True)[0], a.predict(obs.numpy(), deterministic=True)[0]
    )
