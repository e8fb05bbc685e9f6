"""The stacked-weight networks (``uavvlc/learn/networks/stacked.py``) against TorchRL's MultiAgentMLP
and plain MLPs on copied weights, LayerNorm included (RLPD's critics)."""

import pytest
import torch
from torch import nn
from torchrl.modules import MLP, MultiAgentMLP

from uavvlc.learn.networks.ddpg import JointMLP, TwinJointValue
from uavvlc.learn.networks.stacked import MultiAgentStackedMLP, StackedMLP, joint_input, substituted_joint_input

F, IN, OUT, CELLS = 3, 5, 4, [7, 6]


def linears(module: nn.Module) -> list[nn.Linear]:
    return [m for m in module.modules() if isinstance(m, nn.Linear)]


def copy_from_multiagent(stacked: MultiAgentStackedMLP, reference: MultiAgentMLP) -> None:
    """Load MultiAgentMLP's (stacked, [G, out, in]) weights into the [G, in, out] layout."""
    params = reference.params
    with torch.no_grad():
        for i, (weight, bias) in enumerate(stacked.net.layers()):
            layer = str(2 * i)  # MLP: Linear, activation, Linear, ...
            ref_weight, ref_bias = params[layer, "weight"], params[layer, "bias"]
            if reference.share_params:
                ref_weight, ref_bias = ref_weight.unsqueeze(0), ref_bias.unsqueeze(0)
            weight.copy_(ref_weight.transpose(-1, -2))
            bias.copy_(ref_bias.unsqueeze(-2))


@pytest.mark.parametrize("centralized", [False, True])
@pytest.mark.parametrize("share_params", [False, True])
def test_multiagent_stacked_mlp_equals_multiagent_mlp(centralized, share_params):
    torch.manual_seed(0)
    kwargs = dict(centralized=centralized, share_params=share_params, num_cells=CELLS, activation_class=nn.ReLU)
    reference = MultiAgentMLP(IN, OUT, F, **kwargs)
    stacked = MultiAgentStackedMLP(IN, OUT, F, **kwargs)
    copy_from_multiagent(stacked, reference)
    x = torch.randn(2, 8, F, IN, requires_grad=True)  # two batch dims
    expected, got = reference(x), stacked(x)
    assert got.shape == expected.shape == (2, 8, F, OUT)
    torch.testing.assert_close(got, expected)
    # same gradients, to the input and to every weight
    upstream = torch.randn_like(expected)
    (grad_in_ref,) = torch.autograd.grad(expected, x, upstream)
    (grad_in,) = torch.autograd.grad(stacked(x), x, upstream)
    torch.testing.assert_close(grad_in, grad_in_ref)
    ref_params = [reference.params[str(2 * i), name] for i in range(len(CELLS) + 1) for name in ("weight", "bias")]
    ref_grads = torch.autograd.grad(reference(x), ref_params, upstream)
    ours = [p for pair in stacked.net.layers() for p in pair]
    our_grads = torch.autograd.grad(stacked(x), ours, upstream)
    for ref_grad, grad in zip(ref_grads, our_grads, strict=True):
        ref_grad = ref_grad.unsqueeze(0) if share_params else ref_grad
        expected_grad = ref_grad.transpose(-1, -2) if ref_grad.dim() == 3 else ref_grad.unsqueeze(-2)  # weight, bias
        torch.testing.assert_close(grad, expected_grad)


def test_stacked_mlp_members_are_independent_linear_stacks():
    torch.manual_seed(1)
    net = StackedMLP(IN, OUT, CELLS, members=2)
    x = torch.randn(2, 10, IN)
    out = net(x)
    for member in range(2):
        h = x[member]
        for i, (weight, bias) in enumerate(net.layers()):
            h = h @ weight[member] + bias[member, 0]
            if i < len(CELLS):
                h = torch.relu(h)
        torch.testing.assert_close(out[member], h)
        torch.testing.assert_close(net.member(x[member], member), h)
    # a shared [N, in] input is every member's input
    torch.testing.assert_close(net(x[0]), net(x[0].expand(2, -1, -1)))


def test_initialization_follows_nn_linear_bounds_per_member():
    torch.manual_seed(2)
    net = StackedMLP(400, 50, [300], members=3)
    for weight, bias in net.layers():
        bound = weight.shape[1] ** -0.5
        for tensor in (weight, bias):
            assert tensor.abs().max() <= bound and tensor.abs().max() > 0.9 * bound
        assert not torch.equal(weight[0], weight[1])  # members drawn independently


def test_detach_stops_weight_gradients_only():
    net = StackedMLP(IN, OUT, CELLS, members=F)
    x = torch.randn(F, 4, IN, requires_grad=True)
    net(x, detach=True).sum().backward()
    assert x.grad is not None and x.grad.abs().sum() > 0
    assert all(p.grad is None for p in net.parameters())
    net.member(x[0], 1, detach=True).sum().backward()
    assert all(p.grad is None for p in net.parameters())


def test_joint_actor_and_twin_value_equal_plain_mlps():
    torch.manual_seed(3)
    actor = JointMLP(IN, OUT, F, CELLS)
    plain = MLP(in_features=F * IN, out_features=F * OUT, num_cells=CELLS, activation_class=nn.ReLU)
    with torch.no_grad():
        for (weight, bias), layer in zip(actor.net.layers(), linears(plain), strict=True):
            layer.weight.copy_(weight[0].t())
            layer.bias.copy_(bias[0, 0])
    obs = torch.randn(6, F, IN)
    torch.testing.assert_close(actor(obs), plain(obs.flatten(-2)).view(6, F, OUT))
    twins = TwinJointValue(IN + 2, F, CELLS)
    action = torch.randn(6, F, 2)
    values = twins(obs, action)  # [6, F, 2]
    assert values.shape == (6, F, 2)
    joint = joint_input(obs, action)
    for k in range(2):
        torch.testing.assert_close(values[..., k], twins.net.member(joint, k).expand(6, F))


def test_substituted_joint_input_rows():
    obs, action, own = torch.randn(5, F, IN), torch.randn(5, F, 2), torch.randn(F, 5, 2)
    rows = substituted_joint_input(obs, action, own)  # [F, 5, F * (IN + 2)]
    for f in range(F):
        expected = action.clone()
        expected[:, f] = own[f]
        torch.testing.assert_close(rows[f], joint_input(obs, expected))


def test_stacked_layer_norm_is_torchrls_mlp_with_layer_norm():
    torch.manual_seed(1)
    stacked = StackedMLP(5, 2, [16, 8], members=3, layer_norm=True)
    x = torch.randn(3, 11, 5)
    for g in range(3):
        reference = MLP(
            in_features=5,
            out_features=2,
            num_cells=[16, 8],
            activation_class=nn.ReLU,
            norm_class=nn.LayerNorm,
            norm_kwargs=[
                {"normalized_shape": 16, "elementwise_affine": False},
                {"normalized_shape": 8, "elementwise_affine": False},
            ],
        )
        linears = [m for m in reference if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for linear, (weight, bias) in zip(linears, stacked.layers(), strict=True):
                linear.weight.copy_(weight[g].T)
                linear.bias.copy_(bias[g, 0])
        torch.testing.assert_close(stacked(x)[g], reference(x[g]))
        torch.testing.assert_close(stacked.member(x[g], g), reference(x[g]))
