"""Small building blocks shared by the generator and the baselines."""

from __future__ import annotations

import torch
from torch import nn


class Dropout(nn.Module):
    """Inverted dropout with a cheaper mask than ``nn.Dropout`` on CPU.

    The mask comes from 16-bit slices of random int64 draws (drop probability ``p`` to 1/65536),
    a quarter of the generator calls of a float mask: about 3x faster than torch's dropout on the
    2-core dev CPU, where the dropout on the 2149-wide input was ~8 ms of a ~120 ms training step.
    Identity in eval mode (nothing in the ONNX graph).
    """

    def __init__(self, p: float):
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout probability {p} not in [0, 1)")
        self.p = p
        self.threshold = round(p * 65536) - 32768

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        n = x.numel()
        bits = torch.randint(-(2**63), 2**63 - 1, ((n + 3) // 4,), dtype=torch.int64, device=x.device)
        keep = bits.view(torch.int16)[:n].view(x.shape) >= self.threshold
        return x * keep * (1.0 / (1.0 - self.p))

    def extra_repr(self) -> str:
        return f"p={self.p}"
