"""Baselines for the paper's Table 1: an MLP of the generator's width and a stateful LSTM."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

from fightdemo.nets.layers import Dropout


@dataclass(frozen=True)
class MLPConfig:
    n_in: int
    n_out: int
    hidden: int = 512
    dropout: float = 0.3

    def to_json(self) -> dict:
        return asdict(self)


class MLP(nn.Module):
    """x -> H -> H -> out, ELU, dropout before every layer. ``forward`` returns (y, None)."""

    def __init__(self, cfg: MLPConfig):
        super().__init__()
        self.cfg = cfg
        sizes = (cfg.n_in, cfg.hidden, cfg.hidden, cfg.n_out)
        self.layers = nn.ModuleList([nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:], strict=True)])
        self.drop = Dropout(cfg.dropout)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, None]:
        h = x
        for i, lin in enumerate(self.layers):
            h = lin(self.drop(h))
            if i < len(self.layers) - 1:
                h = F.elu(h)
        return h, None


@dataclass(frozen=True)
class LSTMConfig:
    n_in: int
    n_out: int
    hidden: int = 512
    dropout: float = 0.3
    window: int = 16  # consecutive frames per training sequence

    def to_json(self) -> dict:
        return asdict(self)


class LSTM(nn.Module):
    """Sequence model: frame features -> dropout -> LSTM(H) -> linear out.

    ``forward(x (B, T, in), state)`` returns (y (B, T, out), (h, c)); trained on windows of
    consecutive frames from a zero state, run statefully (one frame a step) at evaluation.
    """

    def __init__(self, cfg: LSTMConfig):
        super().__init__()
        self.cfg = cfg
        self.drop = Dropout(cfg.dropout)
        self.lstm = nn.LSTM(cfg.n_in, cfg.hidden, batch_first=True)
        self.out = nn.Linear(cfg.hidden, cfg.n_out)

    def forward(self, x: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor] | None = None):
        h, state = self.lstm(self.drop(x), state)
        return self.out(self.drop(h)), state
