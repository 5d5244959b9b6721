"""Mixture-of-experts motion generator (paper section 4 and 7), expert layers by output blending.

An expert layer holds K weight sets W_k (in, out) and biases c_k. Weight blending (the paper)
computes (sum_k b_k W_k) x + sum_k b_k c_k per sample; output blending computes every expert's
output with one matmul, x @ [W_1 .. W_K] -> (B, K, out), then sum_k b_k (W_k x + c_k). Both are
the same number exactly (linearity); output blending avoids a (B, in, out) weight tensor per
sample and is one large GEMM, far faster on CPU in training and in onnxruntime.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

from fightdemo.nets.layers import Dropout

BLEND_MODES = ("outputs", "weights")


class ExpertLinear(nn.Module):
    """K parallel linear layers blended per sample by weights ``b`` (B, K).

    ``mode="outputs"`` (default) blends the K outputs; ``mode="weights"`` blends the weights first
    (the paper's formulation, kept as the reference for tests and measurements).
    """

    def __init__(self, n_in: int, n_out: int, experts: int, mode: str = "outputs"):
        super().__init__()
        if mode not in BLEND_MODES:
            raise ValueError(f"blend mode {mode!r} not in {BLEND_MODES}")
        self.n_in, self.n_out, self.experts, self.mode = n_in, n_out, experts, mode
        # (in, K, out): x @ weight.view(in, K*out) is one GEMM without a copy.
        self.weight = nn.Parameter(torch.empty(n_in, experts, n_out))
        self.bias = nn.Parameter(torch.empty(experts, n_out))
        bound = 1.0 / math.sqrt(n_in)  # nn.Linear's default range, per expert
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        if self.mode == "weights":
            w = torch.einsum("bk,iko->bio", b, self.weight)
            return torch.bmm(x.unsqueeze(1), w).squeeze(1) + b @ self.bias
        h = (x @ self.weight.view(self.n_in, self.experts * self.n_out)).view(-1, self.experts, self.n_out)
        return torch.bmm(b.unsqueeze(1), h).squeeze(1) + b @ self.bias


@dataclass(frozen=True)
class MoEConfig:
    n_in: int
    n_out: int
    gating_slice: tuple[int, int]  # [start, stop) of the gating input inside x
    experts: int = 8
    hidden: int = 512
    gating_hidden: int = 128
    dropout: float = 0.3
    blend: str = "outputs"

    def to_json(self) -> dict:
        return asdict(self)


class MoE(nn.Module):
    """Gating MLP (gating input -> 128 -> 128 -> K softmax) and K experts (x -> H -> H -> out), ELU, dropout.

    The experts see the whole input vector x (control series, pose and the gating input); the gating
    network sees only the gating part. ``forward`` returns (y, blend weights (B, K)).
    """

    def __init__(self, cfg: MoEConfig):
        super().__init__()
        self.cfg = cfg
        g0, g1 = cfg.gating_slice
        self.g0, self.g1 = g0, g1
        self.gating = nn.ModuleList(
            [
                nn.Linear(g1 - g0, cfg.gating_hidden),
                nn.Linear(cfg.gating_hidden, cfg.gating_hidden),
                nn.Linear(cfg.gating_hidden, cfg.experts),
            ]
        )
        sizes = (cfg.n_in, cfg.hidden, cfg.hidden, cfg.n_out)
        self.layers = nn.ModuleList(
            [ExpertLinear(a, c, cfg.experts, cfg.blend) for a, c in zip(sizes[:-1], sizes[1:], strict=True)]
        )
        self.drop = Dropout(cfg.dropout)

    def gate(self, x: torch.Tensor) -> torch.Tensor:
        h = x[:, self.g0 : self.g1]
        for i, lin in enumerate(self.gating):
            h = lin(self.drop(h))
            if i < len(self.gating) - 1:
                h = F.elu(h)
        return torch.softmax(h, dim=-1)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        b = self.gate(x)
        h = x
        for i, lin in enumerate(self.layers):
            h = lin(self.drop(h), b)
            if i < len(self.layers) - 1:
                h = F.elu(h)
        return h, b
