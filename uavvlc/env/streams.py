"""Random streams per block of a batch: several seeds' scenarios stepped as one batch.

A batched training run (``train.seeds = N``) steps the scenarios of N seeds as one env of
``N * B`` scenarios, seed-major (block k is seed k's ``B``). Each seed keeps the random streams a
run of its own would have: :class:`BlockGenerator` holds one ``torch.Generator`` per block and
draws block k of every tensor from generator k, with the block's own shape, so block k's numbers
are those a single ``torch.Generator`` in the same state gives a tensor of the block's shape.

:func:`rand` and :func:`randn` take either kind of generator (a plain ``torch.Generator`` draws as
``torch.rand`` does), so the physics reads the same with one stream or several.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import torch


class BlockGenerator:
    """One ``torch.Generator`` per block of dimension 0 (``len(generators)`` equal blocks)."""

    def __init__(self, generators: Sequence[torch.Generator]):
        if not generators:
            raise ValueError("BlockGenerator: allowed one generator or more")
        self.generators = list(generators)

    @classmethod
    def global_stream(cls) -> BlockGenerator:
        """One block whose stream is torch's global (CPU) generator: a run of one seed's."""
        return cls([torch.default_generator])

    @classmethod
    def seeded(cls, seeds: Sequence[int], device: str | torch.device = "cpu") -> BlockGenerator:
        """Block k from a fresh generator seeded ``seeds[k]``."""
        generators = []
        for seed in seeds:
            generator = torch.Generator(device=device)
            generator.manual_seed(int(seed))
            generators.append(generator)
        return cls(generators)

    @property
    def blocks(self) -> int:
        return len(self.generators)

    def block_shape(self, shape: Sequence[int]) -> tuple[int, ...]:
        """The shape of one block of a tensor of ``shape`` (dimension 0 split in :attr:`blocks`)."""
        shape = tuple(shape)
        if not shape or shape[0] % self.blocks:
            raise ValueError(f"BlockGenerator: shape {list(shape)} does not split into {self.blocks} blocks on dim 0")
        return (shape[0] // self.blocks, *shape[1:])

    def get_state(self) -> list[torch.Tensor]:
        return [generator.get_state() for generator in self.generators]

    def set_state(self, states: Sequence[torch.Tensor]) -> None:
        if len(states) != self.blocks:
            raise ValueError(f"BlockGenerator: {len(states)} states for {self.blocks} blocks")
        for generator, state in zip(self.generators, states, strict=True):
            generator.set_state(state)

    def rand(self, shape, dtype=None, device=None) -> torch.Tensor:
        block = self.block_shape(shape)
        return _cat([torch.rand(block, generator=g, dtype=dtype, device=device) for g in self.generators])

    def randn(self, shape, dtype=None, device=None) -> torch.Tensor:
        block = self.block_shape(shape)
        return _cat([torch.randn(block, generator=g, dtype=dtype, device=device) for g in self.generators])

    def randn_like(self, like: torch.Tensor) -> torch.Tensor:
        """``torch.randn_like(like)`` block by block (each block in ``like``'s memory layout, as
        ``randn_like`` fills a tensor of that layout)."""
        size = self.block_shape(like.shape)[0]
        blocks = like.split(size)
        return _cat([torch.empty_like(b).normal_(generator=g) for b, g in zip(blocks, self.generators, strict=True)])

    def normal(self, mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
        """``torch.normal(mean, std)`` block by block (``mean``, ``std``: one shape, split on dim 0)."""
        block = self.block_shape(mean.shape)
        means, stds = mean.split(block[0]), std.split(block[0])
        return _cat([torch.normal(m, s, generator=g) for m, s, g in zip(means, stds, self.generators, strict=True)])

    def standard_normal(self, shape, dim: int = 0, dtype=None, device=None) -> torch.Tensor:
        """What ``torch.distributions`` draws for a reparameterized normal sample of ``shape``
        (``torch.empty(shape).normal_()``), block by block along ``dim`` (the batch's first dim
        after a sample shape's)."""
        shape = tuple(shape)
        if dim >= len(shape) or shape[dim] % self.blocks:
            raise ValueError(
                f"BlockGenerator: shape {list(shape)} does not split into {self.blocks} blocks on dim {dim}"
            )
        block = (*shape[:dim], shape[dim] // self.blocks, *shape[dim + 1 :])
        parts = [torch.empty(block, dtype=dtype, device=device).normal_(generator=g) for g in self.generators]
        return parts[0] if len(parts) == 1 else torch.cat(parts, dim)

    @contextmanager
    def as_global(self, block: int) -> Iterator[None]:
        """Torch's global generator in block ``block``'s state while the body runs (for code that
        draws from the global one, as TorchRL's specs and samplers do), that block's stream after
        (a block whose stream is torch's global generator itself: the body runs as it is)."""
        if self.generators[block] is torch.default_generator:
            yield
            return
        saved = torch.get_rng_state()
        torch.set_rng_state(self.generators[block].get_state())
        try:
            yield
        finally:
            self.generators[block].set_state(torch.get_rng_state())
            torch.set_rng_state(saved)


def _cat(parts: list[torch.Tensor]) -> torch.Tensor:
    return parts[0] if len(parts) == 1 else torch.cat(parts)


def rand(generator: torch.Generator | BlockGenerator | None, shape, dtype=None, device=None) -> torch.Tensor:
    """``torch.rand(shape, generator=...)``; block by block for a :class:`BlockGenerator`."""
    if isinstance(generator, BlockGenerator):
        return generator.rand(shape, dtype=dtype, device=device)
    return torch.rand(shape, generator=generator, dtype=dtype, device=device)


def randn(generator: torch.Generator | BlockGenerator | None, shape, dtype=None, device=None) -> torch.Tensor:
    """``torch.randn(shape, generator=...)``; block by block for a :class:`BlockGenerator`."""
    if isinstance(generator, BlockGenerator):
        return generator.randn(shape, dtype=dtype, device=device)
    return torch.randn(shape, generator=generator, dtype=dtype, device=device)
