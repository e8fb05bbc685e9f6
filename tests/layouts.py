"""The env's link tensors in both layouts (batch first, batch last) and random links to feed
them: the fast paths are checked against plain formulations on these."""

import torch

DOUBLE = torch.float64


def to_batch_last(x: torch.Tensor) -> torch.Tensor:
    """[B, ...] -> [..., B]."""
    return x.movedim(0, -1).contiguous()


def to_batch_first(x: torch.Tensor) -> torch.Tensor:
    return x.movedim(-1, 0)


def random_links(batch: int, num_uavs: int, num_users: int, seed: int, ties: bool = True):
    """Preferences (with exact ties and clipped values) and gains (with out-of-view zeros and ties)."""
    gen = torch.Generator().manual_seed(seed)
    preference = (torch.rand(batch, num_uavs, num_users, generator=gen, dtype=DOUBLE) * 2.4 - 1.2).clamp(-1, 1)
    gain = torch.rand(batch, num_uavs, num_users, generator=gen, dtype=DOUBLE) * 1e-7
    gain = gain * (torch.rand(batch, num_uavs, num_users, generator=gen) > 0.3)
    if ties:
        preference[:, :, ::2] = preference[:, :, :1]  # equal preferences within a UAV
        gain[:, 1::2] = gain[:, :1]  # equal gains across UAVs (CoMP-off ties)
    return preference, gain
