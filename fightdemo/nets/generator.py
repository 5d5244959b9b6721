"""A trained network (the motion generator, the locomotion module, ...) with its normalisation, and its checkpoint
format.

:class:`Generator` wraps one network (MoE, MLP or LSTM) with the mean/std of the training
inputs and outputs as buffers, so ``forward`` maps raw inputs to raw outputs and the ONNX
export carries the normalisation inside the graph. ``network`` names the entry of
``fightdemo.layout.NETWORKS`` whose layouts its inputs and outputs follow; checkpoints written
before there were several networks carry no name and are the generator's.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import torch
from torch import nn

from fightdemo.layout import DEFAULT_NETWORK, get_network
from fightdemo.nets.baselines import LSTM, MLP, LSTMConfig, MLPConfig
from fightdemo.nets.moe import MoE, MoEConfig

KINDS = ("moe", "mlp", "lstm")
STD_FLOOR = 1e-3  # features whose std is below this are left unscaled (std := 1)


def floor_std(std: np.ndarray) -> np.ndarray:
    """Replace ~0 standard deviations by 1 so constant features stay constant and never blow up."""
    std = np.asarray(std, dtype=np.float32).copy()
    std[~np.isfinite(std) | (std < STD_FLOOR)] = 1.0
    return std


def build_net(kind: str, config: dict) -> nn.Module:
    if kind == "moe":
        cfg = dict(config)
        cfg["gating_slice"] = tuple(cfg["gating_slice"])
        return MoE(MoEConfig(**cfg))
    if kind == "mlp":
        return MLP(MLPConfig(**config))
    if kind == "lstm":
        return LSTM(LSTMConfig(**config))
    raise ValueError(f"unknown model kind {kind!r} (expected one of {KINDS})")


class Generator(nn.Module):
    """Network plus normalisation. ``forward(x_raw, state=None)`` -> (y_raw, gating or None, state or None)."""

    def __init__(
        self,
        kind: str,
        config: dict,
        x_mean: np.ndarray,
        x_std: np.ndarray,
        y_mean: np.ndarray,
        y_std: np.ndarray,
        network: str = DEFAULT_NETWORK,
    ):
        super().__init__()
        net = get_network(network)
        if (np.size(x_mean), np.size(y_mean)) != (net.input.size, net.output.size):
            raise ValueError(
                f"{network} takes {net.input.size} inputs and gives {net.output.size} outputs; the normalisation "
                f"has {np.size(x_mean)} and {np.size(y_mean)}"
            )
        self.kind, self.config, self.network = kind, dict(config), network
        self.net = build_net(kind, config)
        for name, v in (
            ("x_mean", x_mean),
            ("x_std", floor_std(x_std)),
            ("y_mean", y_mean),
            ("y_std", floor_std(y_std)),
        ):
            self.register_buffer(name, torch.as_tensor(np.asarray(v, dtype=np.float32)).clone())

    @property
    def stateful(self) -> bool:
        return self.kind == "lstm"

    def normalise(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.x_mean) / self.x_std

    def normalise_y(self, y: torch.Tensor) -> torch.Tensor:
        return (y - self.y_mean) / self.y_std

    def denormalise(self, yn: torch.Tensor) -> torch.Tensor:
        return yn * self.y_std + self.y_mean

    def forward_normalised(self, xn: torch.Tensor, state=None):
        """Normalised in, normalised out: what training optimises."""
        if self.stateful:
            yn, state = self.net(xn, state)
            return yn, None, state
        yn, gating = self.net(xn)
        return yn, gating, None

    def forward(self, x: torch.Tensor, state=None):
        yn, gating, state = self.forward_normalised(self.normalise(x), state)
        return self.denormalise(yn), gating, state

    def sizes(self) -> dict:
        n_params = sum(p.numel() for p in self.net.parameters())
        return {"kind": self.kind, **self.config, "parameters": n_params}


def atomic_save(obj, path: str | os.PathLike) -> None:
    """torch.save to a temporary file in the same folder, then rename over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        torch.save(obj, tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def generator_state(gen: Generator, **extra) -> dict:
    """What a checkpoint needs to rebuild ``gen``: kind, network config and state (normalisation included)."""
    return {
        "format": "fightdemo.generator/1",
        "network": gen.network,
        "kind": gen.kind,
        "config": gen.config,
        "model": {k: v.detach().cpu() for k, v in gen.state_dict().items()},
        **extra,
    }


def checkpoint_network(ck: dict) -> str:
    """Network name of a checkpoint: its ``network``, else its training config's, else the generator (older
    checkpoints)."""
    return ck.get("network") or (ck.get("train") or {}).get("network") or DEFAULT_NETWORK


def generator_from_state(ck: dict) -> Generator:
    sd = ck["model"]
    gen = Generator(
        ck["kind"],
        ck["config"],
        sd["x_mean"].numpy(),
        sd["x_std"].numpy(),
        sd["y_mean"].numpy(),
        sd["y_std"].numpy(),
        network=checkpoint_network(ck),
    )
    gen.load_state_dict(sd)
    return gen.eval()


def load_checkpoint(path: str | os.PathLike) -> dict:
    """Read a checkpoint file; a run folder means its best.pt."""
    p = Path(path)
    if p.is_dir():
        p = p / "best.pt"
    if not p.exists():
        raise FileNotFoundError(f"no checkpoint at {p}")
    ck = torch.load(p, map_location="cpu", weights_only=False)
    if not isinstance(ck, dict) or ck.get("format") != "fightdemo.generator/1":
        raise ValueError(f"{p} is not a fightdemo generator checkpoint")
    ck["path"] = str(p)
    return ck


def load_generator(path: str | os.PathLike) -> Generator:
    """Generator (eval mode, CPU) from a checkpoint file or run folder, whatever its network."""
    return generator_from_state(load_checkpoint(path))
