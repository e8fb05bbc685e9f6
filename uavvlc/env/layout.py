"""Where the UAV and user axes of link tensors are, and the CPU-friendly masks the physics uses.

The public functions of ``channel``, ``allocation`` and ``rates`` take link tensors ``[..., F, M]``
(:data:`LINKS`). The env runs the same functions on ``[..., F, M, B]`` (:data:`BATCH_LAST`): with
the batch as the contiguous last dim, every elementwise op and every reduction over the UAV or
user axis runs over ``B`` contiguous numbers, where the ``[B, F, M]`` layout makes each op
broadcast or reduce over tiny inner dims of 3 or 9, several times slower on CPU.

All dims here are negative (counted from the end), so any leading dims (slots, ...) broadcast.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch


@dataclass(frozen=True)
class LinkDims:
    """Dims of the UAV and the user axis in link tensors ``[..., F, M, *batch]``.

    In per-UAV tensors ``[..., F, *batch]`` (a sum over users) and per-user tensors
    ``[..., M, *batch]`` (a sum over UAVs) the remaining axis sits at :attr:`entity`.
    """

    uav: int
    user: int

    @property
    def entity(self) -> int:
        return self.user

    def uav_index(self, num_uavs: int, like: torch.Tensor) -> torch.Tensor:
        """0 .. F-1 along the UAV axis, shaped to broadcast against link tensors."""
        return torch.arange(num_uavs, device=like.device, dtype=like.dtype).view(-1, *(1,) * (-self.uav - 1))

    def user_index(self, num_users: int, like: torch.Tensor) -> torch.Tensor:
        """0 .. M-1 along the user axis, shaped to broadcast against link tensors."""
        return torch.arange(num_users, device=like.device, dtype=like.dtype).view(-1, *(1,) * (-self.user - 1))


LINKS = LinkDims(uav=-2, user=-1)  # [..., F, M]: the public layout
BATCH_LAST = LinkDims(uav=-3, user=-2)  # [..., F, M, B]: the env's internal layout


def float_mask(compare: Callable, a: torch.Tensor, b) -> torch.Tensor:
    """``compare(a, b)`` (``torch.gt``, ``torch.eq``, ...) as 0/1 in ``a``'s float dtype.

    On CPU a comparison that writes floats is ~4x cheaper than one that writes bools, and the
    0/1 mask then selects with a multiply (a bool operand would be cast first; ``torch.where``
    and ``masked_fill`` are slower still, ~20x a multiply). Multiplying a finite value by 1 or 0
    is exact, so ``x * mask`` is ``where(mask, x, 0)`` (up to the sign of a zero).
    """
    return compare(a, b, out=a.new_empty(0))  # an empty out= takes the broadcast shape


def tracked(*tensors: torch.Tensor) -> bool:
    """Whether autograd records ops on any of ``tensors``: the differentiable path (SPEC 8c).

    The physics then computes out of place where an in-place op would overwrite what a backward
    needs, with the same ops in the same order, so both paths give the same numbers.
    """
    return torch.is_grad_enabled() and any(t.requires_grad for t in tensors)


def mul_(a: torch.Tensor, b) -> torch.Tensor:
    """``a.mul_(b)``, or ``a * b`` when autograd records either (the same numbers)."""
    return a * b if tracked(a, *([b] if isinstance(b, torch.Tensor) else [])) else a.mul_(b)


def add_(a: torch.Tensor, b) -> torch.Tensor:
    """``a.add_(b)``, or ``a + b`` when autograd records either (the same numbers)."""
    return a + b if tracked(a, *([b] if isinstance(b, torch.Tensor) else [])) else a.add_(b)


def log_(x: torch.Tensor) -> torch.Tensor:
    """``x.log_()``, in place; see :func:`log2_`."""
    return _log(x, np.log, 1.0)


def log2_(x: torch.Tensor) -> torch.Tensor:
    """``x.log2_()``, in place. On CPU through numpy's vectorized log, ~3x faster than torch's here
    (the two agree to an ulp or so); elsewhere torch's. When autograd records ``x`` (the
    differentiable path), out of place with the same kernel, and its derivative."""
    return _log(x, np.log2, math.log(2.0))


def _log(x: torch.Tensor, function, nats_per_unit: float) -> torch.Tensor:
    if tracked(x):
        return NumpyLog.apply(x, function, nats_per_unit)
    if _numpy_ok(x):
        return _numpy_in_place(function, x)
    return x.log_() if function is np.log else x.log2_()


class NumpyLog(torch.autograd.Function):
    """``log`` or ``log2`` of a tracked tensor by the kernel the fast path uses (numpy's on CPU,
    torch's elsewhere): the same numbers on both paths; the derivative is ``1 / (x ln b)``."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, function, nats_per_unit: float) -> torch.Tensor:
        ctx.save_for_backward(x)
        ctx.nats_per_unit = nats_per_unit
        out = x.detach().clone()
        if _numpy_ok(out):
            return _numpy_in_place(function, out)
        return out.log_() if function is np.log else out.log2_()

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        (x,) = ctx.saved_tensors
        return grad / (x * ctx.nats_per_unit), None, None


def _numpy_ok(x: torch.Tensor) -> bool:
    return x.device.type == "cpu" and x.dtype in (torch.float32, torch.float64) and not x.requires_grad


def _numpy_in_place(function, x: torch.Tensor) -> torch.Tensor:
    array = x.numpy()  # the tensor's memory, in its strides
    function(array, out=array)
    return x


def batch_last_shape(x: torch.Tensor) -> tuple[int, ...]:
    return (*x.shape[1:], x.shape[0])


def batch_last(x: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
    """``[B, *rest]`` -> contiguous ``[*rest, B]`` (into ``out`` if given).

    As one 2-D transpose of ``[B, prod(rest)]``: torch's blocked 2-D transpose copy is ~2x faster
    than a general permuted copy.
    """
    flat = x.reshape(x.shape[0], -1).t()
    if out is None:
        return flat.contiguous().view(batch_last_shape(x))
    out.view(flat.shape).copy_(flat)
    return out


def batch_first(x: torch.Tensor) -> torch.Tensor:
    """Contiguous ``[*rest, B]`` -> contiguous ``[B, *rest]``, as one 2-D transpose."""
    return x.reshape(-1, x.shape[-1]).t().contiguous().view(x.shape[-1], *x.shape[:-1])
