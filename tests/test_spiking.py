"""The functional neuron: lif_step, adaptive_tau and the surrogate spike functions."""

import math

import pytest
import torch

from osfd_torchrl.spiking import ATan, Sigmoid, adaptive_tau, get_surrogate, lif_step, safe_cosine

pytestmark = pytest.mark.core


def test_charge_does_not_decay_the_input_and_fires_strictly_above_threshold():
    c = torch.tensor([0.5, 0.5, 0.6, 2.5])
    v = torch.tensor([1.0, 0.0, 0.8, 0.0])
    s, v_next = lif_step(c, v, 0.5, threshold=1.0)
    # u = 0.5*v + c = [1.0, 0.5, 1.0, 2.5]; u == theta does not fire (strict >)
    assert s.tolist() == [0.0, 0.0, 0.0, 1.0]
    assert torch.allclose(v_next, torch.tensor([1.0, 0.5, 1.0, 1.5]))  # soft reset: u - theta * s


def test_tau_broadcasts_per_sample_and_per_neuron():
    c = torch.zeros(2, 3)
    v = torch.ones(2, 3)
    _, per_sample = lif_step(c, v, torch.tensor([[0.1], [0.9]]))
    assert torch.allclose(per_sample, torch.tensor([[0.1] * 3, [0.9] * 3]))
    _, per_neuron = lif_step(c, v, torch.tensor([0.2, 0.4, 0.6]))
    assert torch.allclose(per_neuron, torch.tensor([[0.2, 0.4, 0.6]] * 2))


def test_none_membrane_means_a_fresh_neuron():
    c = torch.tensor([0.3, 1.7])
    s, v = lif_step(c, None, 0.5)
    s0, v0 = lif_step(c, torch.zeros(2), 0.5)
    assert torch.equal(s, s0) and torch.equal(v, v0)


@pytest.mark.parametrize(
    "surrogate, deriv",
    [
        (ATan(2.0), lambda x: 1.0 / (1 + (math.pi / 2 * 2.0 * x) ** 2)),
        (Sigmoid(4.0), lambda x: 4.0 * torch.sigmoid(4.0 * x) * (1 - torch.sigmoid(4.0 * x))),
    ],
)
def test_surrogate_gradient_has_the_documented_shape(surrogate, deriv):
    x = torch.linspace(-2, 2, 41, requires_grad=True)
    s = surrogate(x)
    assert torch.equal(s, (x > 0).float())
    s.sum().backward()
    assert torch.allclose(x.grad, deriv(x.detach()), atol=1e-6)


def test_unknown_surrogate_lists_the_valid_names():
    with pytest.raises(ValueError, match="atan"):
        get_surrogate("relu")


def test_detach_reset_stops_gradient_through_the_reset_term():
    c = torch.tensor([1.2], requires_grad=True)
    _, v = lif_step(c, torch.zeros(1), 0.5, detach_reset=True)
    v.sum().backward()
    assert c.grad.item() == pytest.approx(1.0)
    c.grad = None
    _, v = lif_step(c, torch.zeros(1), 0.5, detach_reset=False)
    v.sum().backward()
    assert c.grad.item() < 1.0  # 1 - theta * surrogate'(0.2)


def test_lif_step_runs_under_vmap_with_grad():
    c = torch.randn(5, 3, 7, requires_grad=True)
    v = torch.randn(5, 3, 7)

    def f(ci, vi):
        return lif_step(ci, vi, 0.5)[0].sum()

    out = torch.vmap(f)(c, v)
    out.sum().backward()
    assert out.shape == (5,) and torch.isfinite(c.grad).all()


def test_adaptive_tau_is_the_midpoint_at_episode_start():
    psi = torch.randn(4, 16)
    tau = adaptive_tau(psi, torch.zeros(4, 16))
    assert tau.shape == (4, 1)
    assert torch.allclose(tau, torch.full((4, 1), 0.5))


def test_adaptive_tau_hits_its_bounds_for_large_beta():
    psi = torch.randn(3, 8)
    lo = adaptive_tau(psi, -psi, tau_min=0.1, tau_max=0.9, beta=100.0)
    hi = adaptive_tau(psi, 2 * psi, tau_min=0.1, tau_max=0.9, beta=100.0)
    assert torch.allclose(lo, torch.full_like(lo, 0.1), atol=1e-6)
    assert torch.allclose(hi, torch.full_like(hi, 0.9), atol=1e-6)


def test_adaptive_tau_follows_eq15():
    a, b = torch.randn(2, 10), torch.randn(2, 10)
    cos = torch.nn.functional.cosine_similarity(a, b, dim=-1).unsqueeze(-1)
    expected = 0.2 + (0.7 - 0.2) * torch.sigmoid(3.0 * cos)
    assert torch.allclose(adaptive_tau(a, b, 0.2, 0.7, 3.0), expected, atol=1e-6)


def test_zero_vectors_give_no_nan_forward_or_backward():
    a = torch.zeros(2, 5, requires_grad=True)
    b = torch.zeros(2, 5, requires_grad=True)
    tau = adaptive_tau(a, b)
    tau.sum().backward()
    assert torch.isfinite(tau).all() and torch.isfinite(a.grad).all() and torch.isfinite(b.grad).all()
    c = torch.randn(2, 5, requires_grad=True)
    adaptive_tau(c, torch.zeros(2, 5)).sum().backward()
    assert torch.isfinite(c.grad).all()


def test_conv_features_give_one_tau_per_sample_or_per_channel():
    a, b = torch.randn(2, 3, 4, 4), torch.randn(2, 3, 4, 4)
    assert adaptive_tau(a, b, feature_dims=3).shape == (2, 1, 1, 1)
    per_channel = adaptive_tau(a, b, feature_dims=2)
    assert per_channel.shape == (2, 3, 1, 1)
    cos0 = safe_cosine(a[:, 0], b[:, 0], 2)
    assert torch.allclose(per_channel[:, 0], 0.1 + 0.8 * torch.sigmoid(5 * cos0), atol=1e-6)


def test_matches_spikingjelly_lif_without_input_decay():
    # SpikingJelly LIFNode(tau=T_sj, decay_input=False, v_reset=None): H = V - V / T_sj + X,
    # spike = H >= theta, V = H - theta * spike. Same neuron with tau = 1 - 1/T_sj (ties aside).
    torch.manual_seed(1)
    t_sj = 2.0
    xs = torch.randn(20, 6)
    v_sj = torch.zeros(6)
    v = torch.zeros(6)
    for x in xs:
        h = v_sj - v_sj / t_sj + x
        s_sj = (h >= 1.0).float()
        v_sj = h - s_sj
        s, v = lif_step(x, v, 1 - 1 / t_sj)
        assert torch.equal(s, s_sj)
        assert torch.allclose(v, v_sj, atol=1e-6)
