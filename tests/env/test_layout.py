"""Where the link tensors' axes are and the CPU-friendly masks (``uavvlc/env/layout.py``)."""

import torch

from uavvlc.env.layout import float_mask


def test_float_mask_is_the_comparison_as_floats():
    a = torch.tensor([[1.0, 2.0, 3.0]], dtype=torch.float32)
    b = torch.tensor([[2.0], [3.0]], dtype=torch.float32)
    mask = float_mask(torch.gt, a, b)
    assert mask.dtype == torch.float32 and mask.shape == (2, 3)
    assert torch.equal(mask, (a > b).float())
    assert torch.equal(float_mask(torch.ge, a, 2.0), (a >= 2.0).float())
