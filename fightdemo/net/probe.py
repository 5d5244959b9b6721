"""The determinism probe: does this machine play the same motion as another?

Two peers (or a replay made elsewhere) play the same motion only if every network returns the same bits for the same
input and every float kernel around them rounds alike. Instruction sets are where that can break: onnxruntime picks
its integer and float kernels by CPU (AVX2, AVX-512, VNNI, AMX; without VNNI, uint8 x int8 pair sums saturate in int16
unless the weights stay within 7 bits), and numpy dispatches some float functions by CPU too. So the probe runs a fixed
input through each network and a fixed minute of the game from its start marks, and hashes the results, next to the
CPU features those choices depend on. Equal probes: the same motion, as far as a probe can tell; the netplay handshake
refuses a peer whose probe differs and names the part that does.
"""

from __future__ import annotations

import hashlib
import platform
from dataclasses import replace

import numpy as np

from fightdemo import __version__
from fightdemo.game.models import Models
from fightdemo.game.rules import Rules
from fightdemo.game.snapshot import checksum, digest, save_state
from fightdemo.input.command import Command

# CPU flags (Linux /proc/cpuinfo names) that change which kernels onnxruntime and numpy run
KERNEL_FLAGS = ("sse4_1", "avx", "avx2", "fma", "f16c", "avx512f", "avx512bw", "avx512vl", "avx512_vnni",
                "avx_vnni", "avx512_bf16", "amx_int8", "amx_bf16")  # fmt: skip
PROBE_FRAMES = 60  # two seconds of AI vs AI from the start marks: strikes, avoidance and the networks' feedback


def cpu() -> dict:
    """This CPU's model name and the kernel-relevant flags it has."""
    name, flags = platform.processor() or platform.machine(), set()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and name in ("", platform.machine(), platform.processor()):
                    name = value.strip()
                elif key.strip() == "flags":
                    flags = set(value.split())
                    break
    except OSError:
        pass
    return {"model": name, "machine": platform.machine(), "flags": [f for f in KERNEL_FLAGS if f in flags]}


def models_id(models: Models) -> str:
    """A short hash of what the step loads: the networks' files (their sidecars' sha256), the strikes (clips, moves)
    and the layer masks."""
    nets = [models.generator, models.locomotion, models.avoidance_net, models.targeting_net]
    parts = [n.meta.get("sha256", "") if n is not None else "" for n in nets]
    layers = dict(models.layers.behaviours)
    h = hashlib.blake2b(digest_size=8)
    for p in [*parts, digest(models.strikes), digest(layers), str(len(models.clips.clips))]:
        h.update(p.encode() + b"\x00")
    return h.hexdigest()


def network_hashes(models: Models) -> dict[str, str]:
    """Each loaded network's output, for a fixed input of two rows, hashed (16 hex digits)."""
    out = {}
    for name in ("generator", "locomotion", "avoidance_net", "targeting_net"):
        net = getattr(models, name)
        if net is None:
            continue
        x = np.random.default_rng(20261220).standard_normal((2, net.n_in)).astype(np.float32)
        if hasattr(net, "reset"):
            net.reset()
        y, gating = net.run(x)
        h = hashlib.blake2b(np.ascontiguousarray(y, np.float32).tobytes(), digest_size=8)
        if gating is not None:
            h.update(np.ascontiguousarray(gating, np.float32).tobytes())
        out[name.removesuffix("_net")] = h.hexdigest()
        if hasattr(net, "reset"):
            net.reset()
    return out


def game_checksum(models: Models, rules: Rules | None, frames: int = PROBE_FRAMES) -> str:
    """The snapshot checksum after ``frames`` frames of AI vs AI from the start marks (seed 0)."""
    from fightdemo.game.rollback import advance, new_game  # rollback imports the step; the probe's users may not

    state = new_game(models, rules)
    ai = [replace(Command.idle(), ai=True)] * 2
    for _ in range(frames):
        state, _, _ = advance(state, ai, models)
    return checksum(save_state(state))


def probe(models: Models, rules: Rules | None) -> dict:
    """The probe of this machine: versions, CPU features, the models' and rules' ids, network and game hashes."""
    import onnxruntime

    try:
        from numpy._core._multiarray_umath import __cpu_features__ as np_features
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as np_features
    return {
        "fightdemo": __version__,
        "onnxruntime": onnxruntime.__version__,
        "numpy": np.__version__,
        "cpu": cpu(),
        "numpy_simd": sorted(k for k, v in np_features.items() if v and k.startswith(("AVX", "FMA"))),
        "models": models_id(models),
        "rules": digest(rules) if rules is not None else "",
        "networks": network_hashes(models),
        "game": game_checksum(models, rules),
    }


def differences(mine: dict, theirs: dict) -> list[str]:
    """What differs between two probes that changes the motion, most telling first ([] when they agree)."""
    out = []
    for key, what in (("fightdemo", "fightdemo version"), ("models", "models"), ("rules", "match rules")):
        if mine.get(key) != theirs.get(key):
            out.append(f"{what}: {mine.get(key)} here, {theirs.get(key)} there")
    a, b = mine.get("networks", {}), theirs.get("networks", {})
    for name in sorted(set(a) | set(b)):
        if a.get(name) != b.get(name):
            out.append(f"{name} network output: {a.get(name)} here, {b.get(name)} there")
    if mine.get("game") != theirs.get("game"):
        out.append(f"game after {PROBE_FRAMES} frames: {mine.get('game')} here, {theirs.get('game')} there")
    if out:
        ca, cb = mine.get("cpu", {}), theirs.get("cpu", {})
        fa, fb = set(ca.get("flags", [])), set(cb.get("flags", []))
        if fa != fb:
            here, there = " ".join(sorted(fa - fb)) or "-", " ".join(sorted(fb - fa)) or "-"
            out.append(f"CPU features only here: {here}; only there: {there}")
        for key in ("onnxruntime", "numpy"):
            if mine.get(key) != theirs.get(key):
                out.append(f"{key} {mine.get(key)} here, {theirs.get(key)} there")
    return out


def probe_lines(p: dict) -> list[str]:
    """The probe as a few lines for a terminal or a report."""
    c = p["cpu"]
    nets = ", ".join(f"{k} {v}" for k, v in p["networks"].items())
    return [
        f"CPU: {c['model']} ({c['machine']}; {' '.join(c['flags']) or 'no listed SIMD flags'})",
        f"fightdemo {p['fightdemo']}, onnxruntime {p['onnxruntime']}, numpy {p['numpy']}",
        f"models {p['models']}, rules {p['rules'] or '-'}",
        f"networks: {nets}",
        f"game after {PROBE_FRAMES} frames (AI vs AI): {p['game']}",
    ]
