"""Autoregressive evaluation of generators (the paper's Tables 1 and 2, Figs. 12 and 17).

Each model follows a reference clip on its own output: the control series of every frame comes
from the dataset, the pose part of the input is the model's previous prediction. Deviation per
frame: mean joint position error (cm, root space) and mean joint rotation error (degrees, the
angle between rotation matrices built from each joint's forward and up axes).
"""

from __future__ import annotations

import fnmatch
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fightdemo.layout import GENERATOR_INPUT, GENERATOR_OUTPUT
from fightdemo.nets import data as D
from fightdemo.skeleton import CANONICAL

CATEGORIES = ("locomotion", "punch", "kick", "other")
_LOCOMOTION = ("walk", "run", "jog", "dash", "sprint", "strafe", "locomotion", "turn", "circl", "step", "move")
EFFECTORS = ("Hand_L", "Hand_R", "Foot_L", "Foot_R")


def category(label: str | None) -> str:
    """Table category of a clip label: punch, kick, locomotion (walk/run-like) or other."""
    s = (label or "").lower()
    if "punch" in s or "jab" in s:
        return "punch"
    if "kick" in s:
        return "kick"
    if any(w in s for w in _LOCOMOTION):
        return "locomotion"
    return "other"


def axes_to_matrix(fwd: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3), columns (x, y=up, z=forward), Gram-Schmidt from the forward axis."""
    z = fwd / np.maximum(np.linalg.norm(fwd, axis=-1, keepdims=True), 1e-9)
    y = up - np.sum(up * z, axis=-1, keepdims=True) * z
    y = y / np.maximum(np.linalg.norm(y, axis=-1, keepdims=True), 1e-9)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def pose_deviation(pred: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame (cm, degrees) deviation of generator outputs ``pred`` from ``ref`` (..., output size)."""
    P, R = GENERATOR_OUTPUT.get(pred, "pose").astype(np.float64), GENERATOR_OUTPUT.get(ref, "pose").astype(np.float64)
    f = GENERATOR_OUTPUT.part("pose").fields
    pos = [f.index(c) for c in ("px", "py", "pz")]
    fwd = [f.index(c) for c in ("fx", "fy", "fz")]
    up = [f.index(c) for c in ("ux", "uy", "uz")]
    cm = 100.0 * np.linalg.norm(P[..., pos] - R[..., pos], axis=-1).mean(-1)
    Ma, Mb = axes_to_matrix(P[..., fwd], P[..., up]), axes_to_matrix(R[..., fwd], R[..., up])
    tr = np.einsum("...ij,...ij->...", Ma, Mb)
    deg = np.degrees(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))).mean(-1)
    return cm, deg


@dataclass
class Rollout:
    clip: int
    pred: np.ndarray  # (T, output size) raw outputs
    ref: np.ndarray  # (T, output size) dataset targets
    gating: np.ndarray | None = None  # (T, K) for the MoE


class EvalModel:
    """A generator under evaluation, a torch checkpoint or an exported ONNX file, stepped one frame at a time.

    ``step(x (m, input size))`` -> (y (m, output size), gating (m, K) or None). The batch may only shrink between
    calls (the clips still running are a prefix); a recurrent model's state follows it. ``reset()`` starts over.
    """

    name: str
    kind: str  # moe, mlp or lstm
    source: str  # "checkpoint" or "onnx"
    path: str
    info: dict  # parameters, epoch, val loss, weights: for the report
    val_fraction: float
    trained_labels: set[str]  # labels of the training data (empty when the file does not say)

    def reset(self) -> None:
        self._state = None

    def step(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        raise NotImplementedError


class TorchModel(EvalModel):
    """A training checkpoint (``best.pt`` or a run folder), run in torch eager."""

    def __init__(self, ck: dict):
        from fightdemo.nets.generator import checkpoint_network, generator_from_state

        if checkpoint_network(ck) != "generator":
            raise ValueError(
                f"{ck['path']} is a {checkpoint_network(ck)} model; `eval generator` evaluates generators only"
            )
        self.gen = generator_from_state(ck)
        self.kind, self.source, self.path = self.gen.kind, "checkpoint", ck["path"]
        self.info = {**self.gen.sizes(), "epoch": ck.get("epoch"), "val_loss": ck.get("val_loss"), "weights": "float32"}
        self.val_fraction = float((ck.get("dataset") or {}).get("val_fraction", 0.08))
        summary = (ck.get("dataset") or {}).get("summary") or {}
        self.trained_labels = {k for k, v in (summary.get("rows_per_label") or {}).items() if v}
        self._state = None

    def step(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        import torch

        with torch.no_grad():
            xt = torch.from_numpy(np.ascontiguousarray(x, np.float32))
            if self.gen.stateful:
                if self._state is not None:
                    self._state = tuple(s[:, : len(x)].contiguous() for s in self._state)
                y, g, self._state = self.gen(xt.unsqueeze(1), self._state)
                y = y[:, 0]
            else:
                y, g, _ = self.gen(xt)
        return y.numpy(), None if g is None else g.numpy()


class OnnxModel(EvalModel):
    """An exported generator (``.onnx`` + sidecar), run through onnxruntime as the game runs it."""

    def __init__(self, path: str | Path, threads: int):
        from fightdemo.nets.runtime import load_model

        self.rt = load_model(path, "generator", threads=threads)
        meta = self.rt.meta
        training = meta.get("training") or {}
        config = training.get("config") or {}
        self.kind, self.source, self.path = self.rt.kind, "onnx", str(path)
        self.info = {
            "parameters": meta["model"].get("parameters"),
            "epoch": training.get("epoch"),
            "val_loss": training.get("val_loss"),
            "weights": meta.get("weights", "float32"),
        }
        self.val_fraction = float(config.get("val_fraction", 0.08))
        summary = training.get("data_summary") or {}
        self.trained_labels = {k for k, v in (summary.get("rows_per_label") or {}).items() if v}
        self._outs = [o.name for o in self.rt.session.get_outputs()]
        self._state = None

    def step(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        x = np.ascontiguousarray(x, np.float32)
        if self.kind != "lstm":
            return self.rt.run(x)
        hs = self.rt.meta["model"]["hidden"]
        if self._state is None:
            self._state = (np.zeros((1, len(x), hs), np.float32), np.zeros((1, len(x), hs), np.float32))
        h, c = (np.ascontiguousarray(s[:, : len(x)]) for s in self._state)
        y, h, c = self.rt.session.run(self._outs, {"x": x, "h": h, "c": c})
        self._state = (h, c)
        return y, None


def load_eval_model(path: str | Path, threads: int) -> EvalModel:
    """An ``.onnx`` file (with its sidecar) or a checkpoint / run folder."""
    if Path(path).suffix in (".onnx", ".json"):
        return OnnxModel(Path(path).with_suffix(".onnx"), threads)
    from fightdemo.nets.generator import load_checkpoint

    return TorchModel(load_checkpoint(path))


def name_models(models: list[EvalModel]) -> None:
    """Column names: the kind (MOE, MLP, LSTM), with "onnx" for exported files; the file or run name where two
    would share one."""
    base = [m.kind.upper() + (" onnx" if m.source == "onnx" else "") for m in models]
    for m, b in zip(models, base, strict=True):
        if base.count(b) == 1:
            m.name = b
        else:
            p = Path(m.path)
            m.name = f"{b} {p.stem if m.source == 'onnx' else p.parent.name}"


def rollout(model: EvalModel, data: D.GeneratorData, clip_ids: list[int], max_frames: int = 0) -> list[Rollout]:
    """Run ``model`` autoregressively over each clip (all clips batched, one frame per step)."""
    if data.network.name != "generator":
        raise ValueError(f"rollout needs a generator dataset (got a {data.network.name} dataset)")
    pin, pout = GENERATOR_INPUT.part("pose"), GENERATOR_OUTPUT.part("pose")
    if pin.shape != pout.shape or pin.fields != pout.fields:
        raise ValueError("generator input and output pose parts differ; cannot feed predictions back")
    clips = data.clips
    lengths = {c: clips[c]["rows"] if max_frames <= 0 else min(max_frames, clips[c]["rows"]) for c in clip_ids}
    order = sorted(clip_ids, key=lambda c: -lengths[c])  # active clips are always a prefix
    starts = np.array([clips[c]["start"] for c in order], np.int64)
    lens = np.array([lengths[c] for c in order])
    T = int(lens.max()) if len(lens) else 0
    preds = np.zeros((len(order), T, GENERATOR_OUTPUT.size), np.float32)
    gates = None
    prev = None
    model.reset()
    for k in range(T):
        m = int((lens > k).sum())
        x = np.array(data.X[starts[:m] + k], dtype=np.float32)
        if prev is not None:
            x[:, pin.slice] = prev[:m, pout.slice]
        prev, g = model.step(x)
        preds[:m, k] = prev
        if g is not None:
            if gates is None:
                gates = np.zeros((len(order), T, g.shape[-1]), np.float32)
            gates[:m, k] = g
    out = []
    for i, c in enumerate(order):
        n = lens[i]
        ref = np.asarray(data.Y[starts[i] : starts[i] + n])
        out.append(Rollout(c, preds[i, :n], ref, None if gates is None else gates[i, :n]))
    return sorted(out, key=lambda r: r.clip)


ARM_JOINTS = ("Shoulder", "UpperArm", "LowerArm", "Hand")
LEG_JOINTS = ("UpperLeg", "LowerLeg", "Foot", "Toes")
# Between-class combinations (Table 2): (name, base clip pattern, donor clip pattern, limbs taken from the donor).
COMBINATIONS = (
    ("walk + punch arms", "*_walk_*", "*punch*", ARM_JOINTS),
    ("run + punch arms", "*_run_*", "*punch*", ARM_JOINTS),
    ("walk + kick legs", "*_walk_*", "*kick*", LEG_JOINTS),
    ("idle + punch arms", "Idle*", "*punch*", ARM_JOINTS),
)


def _parts_of(limbs: tuple[str, ...]) -> tuple[list[int], list[int]]:
    """Key-joint and pose-joint indices of the limbs (both sides)."""
    from fightdemo.skeleton import KEY_JOINTS

    names = [f"{limb}_{side}" for limb in limbs for side in "LR"]
    return [KEY_JOINTS.index(n) for n in names if n in KEY_JOINTS], [CANONICAL.index(n) for n in names]


def layered_rollout(
    model: EvalModel, data: D.GeneratorData, base: int, donor: int, limbs: tuple[str, ...], frames: int
) -> Rollout:
    """Follow a control series layered from two clips: the donor's channels of ``limbs`` over the base clip's.

    The reference pose is the base clip's with the donor's limbs (each in its own root space): a motion
    that exists in neither clip, the paper's between-class case.
    """
    keys_idx, pose_idx = _parts_of(limbs)
    n = min(frames, data.clips[base]["rows"], data.clips[donor]["rows"])
    sa, sb = data.clips[base]["start"], data.clips[donor]["start"]
    xa, xb = np.array(data.X[sa : sa + n], np.float32), np.array(data.X[sb : sb + n], np.float32)
    ref = np.array(data.Y[sa : sa + n], np.float32)
    ka, kb = GENERATOR_INPUT.get(xa, "control_keys"), GENERATOR_INPUT.get(xb, "control_keys")
    ka[:, :, keys_idx] = kb[:, :, keys_idx]
    GENERATOR_INPUT.set(xa, "gating", gating_of(ka))
    pa, pb = GENERATOR_OUTPUT.get(ref, "pose"), GENERATOR_OUTPUT.get(np.array(data.Y[sb : sb + n], np.float32), "pose")
    pa[:, pose_idx] = pb[:, pose_idx]
    pin, pout = GENERATOR_INPUT.part("pose"), GENERATOR_OUTPUT.part("pose")
    pi = GENERATOR_INPUT.get(xa[:1], "pose")
    pi[:, pose_idx] = GENERATOR_INPUT.get(xb[:1], "pose")[:, pose_idx]
    model.reset()
    preds, gates, prev = np.zeros_like(ref), [], None
    for k in range(n):
        x = xa[k : k + 1].copy()
        if prev is not None:
            x[:, pin.slice] = prev[:, pout.slice]
        prev, g = model.step(x)
        preds[k] = prev[0]
        if g is not None:
            gates.append(g[0])
    return Rollout(base, preds, ref, np.array(gates) if gates else None)


def gating_of(keys: np.ndarray) -> np.ndarray:
    """The gating input from control-series key channels (..., 13, 11, 12), as the features compute it."""
    from fightdemo.features import gating

    return gating(keys)


def table2_groups(
    data: D.GeneratorData, val_fraction: float, trained_labels: set[str] | None = None
) -> tuple[list[int], dict[str, list[int]]]:
    """(clips to layer from, {within, outside}): the split's training and held-out clips, or, for clips the model
    never saw (``trained_labels`` given: the labels of its training data), all of them, within where the label
    occurs in training."""
    if trained_labels is not None:
        ids = [i for i, c in enumerate(data.clips) if not c.get("mirrored")]
        return ids, {
            "within": [i for i in ids if data.clips[i]["label"] in trained_labels],
            "outside": [i for i in ids if data.clips[i]["label"] not in trained_labels],
        }
    train, val = D.split_clips(data.clips, val_fraction)
    train = [i for i in train if not data.clips[i].get("mirrored")]
    val = [i for i in val if not data.clips[i].get("mirrored")]
    seen = {data.clips[i]["label"] for i in train}
    return train, {
        "within": [i for i in val if data.clips[i]["label"] in seen],
        "outside": [i for i in val if data.clips[i]["label"] not in seen],
    }


def table2(
    data: D.GeneratorData,
    models: list[EvalModel],
    val_fraction: float,
    max_frames: int,
    trained_labels: set[str] | None = None,
) -> tuple[dict, str]:
    """Within (unseen clips of labels seen in training), between (layered combinations of clips) and outside
    (unseen clips whose label never occurs in training): mean deviation per class and model."""
    layer_from, groups = table2_groups(data, val_fraction, trained_labels)
    names = [m.name for m in models]
    results: dict[str, dict] = {}
    detail: list[str] = []
    for model in models:
        res = {}
        for g, ids in groups.items():
            if ids:
                res[g] = summarise(data, rollout(model, data, ids, max_frames))["total"]
        cm, deg, frames = [], [], 0
        for title, base_pattern, donor_pattern, limbs in COMBINATIONS:
            base = next((i for i in layer_from if fnmatch.fnmatch(data.clips[i]["name"], base_pattern)), None)
            donor = next((i for i in layer_from if fnmatch.fnmatch(data.clips[i]["name"], donor_pattern)), None)
            if base is None or donor is None:
                continue
            r = layered_rollout(model, data, base, donor, limbs, max_frames)
            c, d = pose_deviation(r.pred, r.ref)
            cm.append(float(c.sum()))
            deg.append(float(d.sum()))
            frames += len(c)
            if model is models[0]:
                detail.append(f"{title}: `{data.clips[base]['name']}` + `{data.clips[donor]['name']}`")
        if frames:
            res["between"] = {"cm": sum(cm) / frames, "deg": sum(deg) / frames, "frames": frames, "clips": len(cm)}
        results[model.name] = res
    head = "| class | clips | frames | " + " | ".join(f"{n} cm | {n} deg" for n in names) + " |"
    rows = [head, "| --- | ---: | ---: | " + " | ".join("---: | ---:" for _ in names) + " |"]
    for g in ("within", "between", "outside"):
        first = results[names[0]].get(g)
        if first:
            cells = " | ".join(f"{results[n][g]['cm']:.2f} | {results[n][g]['deg']:.2f}" for n in names)
            rows.append(f"| {g} | {first['clips']} | {first['frames']} | {cells} |")
    outside = ", ".join(f"`{data.clips[i]['name']}` ({data.clips[i]['label']})" for i in groups["outside"]) or "none"
    text = "\n".join(
        rows
        + [
            "",
            "Outside-class clips (labels absent from training): " + outside + ".",
            "Between-class combinations (layered control series; the reference takes the donor's limbs): "
            + ("; ".join(detail) or "none (no clips match the patterns)")
            + ".",
        ]
    )
    return results, text


@dataclass
class EvalConfig:
    data: str | None  # dataset folder; None when ``sources`` are given
    models: list[str]  # checkpoints / run folders and .onnx files
    out: str = "docs/generator_eval"
    clips: list[str] = field(default_factory=list)  # name patterns (fnmatch); empty: the split
    sources: list[str] = field(default_factory=list)  # BVH files/folders or clip libraries, built on the fly
    heldout: bool = False
    mirrored: bool = False
    max_frames: int = 600
    threads: int | None = 2
    plot_clip: str | None = None
    walk_clip: str | None = None
    punch_clip: str | None = None
    combo_clip: str | None = None
    table2: bool = False
    progress: bool = True


def select_clips(data: D.GeneratorData, cfg: EvalConfig, val_fraction: float) -> list[int]:
    clips = data.clips
    if cfg.clips:
        ids = [i for i, c in enumerate(clips) if any(fnmatch.fnmatch(c["name"], p) for p in cfg.clips)]
    elif cfg.sources:
        ids = list(range(len(clips)))
    else:
        train, val = D.split_clips(clips, val_fraction)
        ids = val if cfg.heldout else train
    if not cfg.mirrored:
        ids = [i for i in ids if not clips[i].get("mirrored")]
    if not ids:
        raise ValueError("no clips to evaluate (check --clips / --heldout)")
    return ids


def strike_clips(data: D.GeneratorData, val_fraction: float, mirrored: bool = True) -> list[int]:
    """The punch and kick clips among the training clips, mirrors included unless ``mirrored`` is False."""
    train, _ = D.split_clips(data.clips, val_fraction)
    return [
        i
        for i in train
        if category(data.clips[i].get("label")) in STRIKE_LIMBS and (mirrored or not data.clips[i].get("mirrored"))
    ]


def dataset_from_sources(sources: list[str], work: Path, progress: bool = True) -> Path:
    """A generator dataset in ``work`` from clip libraries (folders with index.json) and/or BVH files and folders:
    BVH files are imported first, then every clip is built (no mirrored copies)."""
    from fightdemo.dataset import build_dataset
    from fightdemo.mocap.library import INDEX, import_library, read_index

    libraries = [Path(s) for s in sources if (Path(s) / INDEX).is_file()]
    bvh = [s for s in sources if Path(s) not in libraries]
    for s in bvh:
        if not Path(s).exists():
            raise FileNotFoundError(f"{s}: no such file or folder (give BVH files/folders or a clip library)")
    if bvh:
        lib = work / "clips"
        entries, errors = import_library(bvh, lib, progress=progress)
        if not entries:
            reasons = "; ".join(f"{e.path}: {e.reason}" for e in errors[:3])
            raise ValueError(f"{', '.join(bvh)}: no BVH clip could be imported" + (f" ({reasons})" if reasons else ""))
        libraries.append(lib)
    if len(libraries) > 1:  # one library of links to the others' clips
        merged = work / "merged"
        merged.mkdir(parents=True, exist_ok=True)
        entries = []
        for n, lib in enumerate(libraries):
            for e in read_index(lib):
                key = f"{n}_{e['key']}"
                (merged / f"{key}.npz").symlink_to((lib / f"{e['key']}.npz").resolve())
                entries.append({**e, "key": key})
        (merged / INDEX).write_text(json.dumps({"version": 1, "clips": entries}))
        libraries = [merged]
    out = work / "dataset"
    build_dataset(libraries[0], out, mirrored=False, progress=progress)
    return out


STRIKE_LIMBS = {"kick": ("Foot_L", "Foot_R"), "punch": ("Hand_L", "Hand_R")}


def strike_extent(pose: np.ndarray, kind: str) -> np.ndarray:
    """Per frame and limb (T, 2) what a strike reaches, from root-space joint positions (T, joints, 3): the foot's
    height for kicks, the hand's horizontal distance from the chest for punches."""
    j = [CANONICAL.index(n) for n in STRIKE_LIMBS[kind]]
    if kind == "kick":
        return pose[:, j, 1]
    d = pose[:, j] - pose[:, CANONICAL.index("Chest"), None]
    return np.hypot(d[..., 0], d[..., 2])


def strike_peaks(data: D.GeneratorData, rolls: list[Rollout]) -> list[dict]:
    """Each punch and kick clip's peak in the rollout against the clip's own: the limb that reaches furthest in the
    clip, the rollout's highest value of that limb over the clip / the clip's. The rollout follows the clip's
    control series (teacher-forced control, its own poses fed back), so a ratio below 1 is what the generator loses
    on its own, before any layering."""
    pose = GENERATOR_OUTPUT.part("pose")
    px = list(pose.fields).index("px")
    rows = []
    for r in rolls:
        clip = data.clips[r.clip]
        kind = category(clip.get("label"))
        if kind not in STRIKE_LIMBS:
            continue
        made, ref = (
            strike_extent(y[:, pose.slice].reshape(len(y), *pose.shape)[..., px : px + 3], kind)
            for y in (r.pred, r.ref)
        )
        limb = int(ref.max(axis=0).argmax())
        rows.append(
            {
                "clip": clip["name"],
                "kind": kind,
                "limb": STRIKE_LIMBS[kind][limb],
                "frames": len(ref),
                "made_cm": round(100 * float(made[:, limb].max()), 1),
                "clip_cm": round(100 * float(ref[:, limb].max()), 1),
                "ratio": round(float(made[:, limb].max() / ref[:, limb].max()), 3),
            }
        )
    return rows


def peaks_summary(rows: list[dict]) -> dict:
    """Per kind: clips and the lowest / median / highest ratio."""
    out = {}
    for kind in STRIKE_LIMBS:
        r = np.array([x["ratio"] for x in rows if x["kind"] == kind])
        if len(r):
            out[kind] = {
                "clips": len(r),
                "ratio_min": float(r.min()),
                "ratio_median": float(np.median(r)),
                "ratio_max": float(r.max()),
            }
    return out


def peaks_table(rows_by_model: dict[str, list[dict]]) -> str:
    """Markdown: one line per strike clip, a ratio column per model, then each model's lowest / median per kind."""
    names = list(rows_by_model)
    first = rows_by_model[names[0]]
    lines = ["| clip | kind | limb | clip cm | " + " | ".join(f"{n} cm | {n} ratio" for n in names) + " |"]
    lines.append("| --- | --- | --- | ---: | " + " | ".join("---: | ---:" for _ in names) + " |")
    for i, row in enumerate(first):
        cells = " | ".join(f"{rows_by_model[n][i]['made_cm']:.1f} | {rows_by_model[n][i]['ratio']:.2f}" for n in names)
        lines.append(f"| {row['clip']} | {row['kind']} | {row['limb']} | {row['clip_cm']:.1f} | {cells} |")
    lines.append("")
    for n in names:
        summ = peaks_summary(rows_by_model[n])
        parts = [f"{k} {v['ratio_min']:.2f} / {v['ratio_median']:.2f} ({v['clips']} clips)" for k, v in summ.items()]
        lines.append(f"- {n}, lowest / median ratio: " + ("; ".join(parts) or "no strike clips"))
    return "\n".join(lines)


def summarise(data: D.GeneratorData, rolls: list[Rollout]) -> dict:
    """Frame-weighted mean deviation per category and in total."""
    acc = {c: [0.0, 0.0, 0, 0] for c in (*CATEGORIES, "total")}
    for r in rolls:
        cm, deg = pose_deviation(r.pred, r.ref)
        for c in (category(data.clips[r.clip].get("label")), "total"):
            a = acc[c]
            a[0] += float(cm.sum())
            a[1] += float(deg.sum())
            a[2] += len(cm)
            a[3] += 1
    return {
        c: {"cm": a[0] / a[2], "deg": a[1] / a[2], "frames": a[2], "clips": a[3]} if a[2] else None
        for c, a in acc.items()
    }


def markdown_table(results: dict[str, dict]) -> str:
    names = list(results)
    head = "| category | clips | frames | " + " | ".join(f"{n} cm | {n} deg" for n in names) + " |"
    sep = "| --- | ---: | ---: | " + " | ".join("---: | ---:" for _ in names) + " |"
    rows = [head, sep]
    first = results[names[0]]
    for c in ("total", *CATEGORIES):
        if first.get(c) is None:
            continue
        cells = []
        for n in names:
            s = results[n].get(c)
            cells.append(f"{s['cm']:.2f} | {s['deg']:.2f}" if s else "- | -")
        rows.append(f"| {c} | {first[c]['clips']} | {first[c]['frames']} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _pick(data: D.GeneratorData, ids: list[int], name: str | None, cat: str | None) -> int | None:
    if name:
        return data.clip_index(name)
    for i in ids:
        if cat is None or category(data.clips[i].get("label")) == cat:
            return i
    return None


def plot_trajectories(path: Path, data: D.GeneratorData, clip: int, rolls: dict[str, Rollout]) -> None:
    """Reference vs generated hand/foot positions (root space) over one clip (cf. the paper's Fig. 12)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(EFFECTORS), 3, figsize=(13, 2.3 * len(EFFECTORS)), sharex=True, squeeze=False)
    fields = GENERATOR_OUTPUT.part("pose").fields
    any_roll = next(iter(rolls.values()))
    t = np.arange(len(any_roll.ref)) / data.fps
    for r, joint in enumerate(EFFECTORS):
        j = CANONICAL.index(joint)
        for c, comp in enumerate(("px", "py", "pz")):
            ax = axes[r, c]
            f = fields.index(comp)
            ax.plot(t, GENERATOR_OUTPUT.get(any_roll.ref, "pose")[:, j, f], color="k", lw=2, label="reference")
            for name, roll in rolls.items():
                ax.plot(t, GENERATOR_OUTPUT.get(roll.pred, "pose")[:, j, f], lw=1.2, label=name)
            ax.set_title(f"{joint} {comp} (m)", fontsize=9)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("s")
    fig.suptitle(f"autoregressive tracking: {data.clips[clip]['name']}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_gating(path: Path, data: D.GeneratorData, named: dict[str, Rollout]) -> None:
    """Gating weights over time for a few clips (cf. the paper's Fig. 17)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(named), 1, figsize=(10, 2.4 * len(named)), squeeze=False)
    for ax, (title, roll) in zip(axes[:, 0], named.items(), strict=True):
        t = np.arange(len(roll.gating)) / data.fps
        ax.stackplot(t, roll.gating.T, labels=[f"expert {k}" for k in range(roll.gating.shape[1])])
        ax.set_ylim(0, 1)
        ax.set_title(f"{title}: {data.clips[roll.clip]['name']}", fontsize=9)
        ax.set_xlabel("s")
    axes[0, 0].legend(fontsize=7, ncol=min(8, named[next(iter(named))].gating.shape[1]), loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def evaluate_generators(cfg: EvalConfig) -> dict:
    """Roll out every model over the selected clips; write README.md (table), results.json and plots to ``cfg.out``.

    With ``cfg.sources`` the clips come from outside the dataset: they are imported and built into a temporary
    dataset first, every clip is evaluated, and Table 2's classes follow the model's training labels."""
    if cfg.sources:
        import tempfile

        with tempfile.TemporaryDirectory(prefix="fightdemo-eval-") as tmp:
            t0 = time.perf_counter()
            path = dataset_from_sources(cfg.sources, Path(tmp), cfg.progress)
            print(f"built {path.name} from {', '.join(cfg.sources)} in {time.perf_counter() - t0:.1f} s")
            return _evaluate(cfg, str(path))
    if not cfg.data:
        raise ValueError("give a dataset (--data) or clips to build one from (--clips PATH)")
    return _evaluate(cfg, cfg.data)


def _evaluate(cfg: EvalConfig, data_path: str) -> dict:
    if cfg.threads and any(Path(m).suffix not in (".onnx", ".json") for m in cfg.models):
        import torch

        torch.set_num_threads(cfg.threads)
    data = D.open_dataset(data_path, "generator")
    models = [load_eval_model(m, cfg.threads or 2) for m in cfg.models]
    name_models(models)
    val_fraction = models[0].val_fraction
    ids = select_clips(data, cfg, val_fraction)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    results, rolls_by_model, timing = {}, {}, {}
    for model in models:
        name = model.name
        t0 = time.perf_counter()
        rolls = rollout(model, data, ids, cfg.max_frames)
        timing[name] = time.perf_counter() - t0
        rolls_by_model[name] = {r.clip: r for r in rolls}
        results[name] = summarise(data, rolls)
        strike_ids = [i for i in strike_clips(data, val_fraction, cfg.mirrored) if i not in rolls_by_model[name]]
        peaks = strike_peaks(data, [*rolls, *rollout(model, data, strike_ids, cfg.max_frames)])
        results[name]["_strikes"] = sorted(peaks, key=lambda x: (x["kind"], x["clip"]))
        results[name]["_model"] = {"file": model.path, "source": model.source, "kind": model.kind, **model.info}
        print(
            f"{name}: total {results[name]['total']['cm']:.2f} cm {results[name]['total']['deg']:.2f} deg "
            f"over {results[name]['total']['frames']} frames ({timing[name]:.1f} s)"
        )
    table = markdown_table({n: {k: v for k, v in r.items() if not k.startswith("_")} for n, r in results.items()})
    plots = []
    pc = _pick(data, ids, cfg.plot_clip, "punch")
    pc = ids[0] if pc is None else pc
    by_name = {m.name: m for m in models}

    def roll_of(n: str, c: int) -> Rollout:
        return rolls_by_model[n][c] if c in rolls_by_model[n] else rollout(by_name[n], data, [c], cfg.max_frames)[0]

    plot_trajectories(out / "trajectories.png", data, pc, {n: roll_of(n, pc) for n in results})
    plots.append("trajectories.png")
    moe = [m for m in models if m.kind == "moe"]
    if moe:
        n = moe[0].name
        named = {}
        wanted = (
            ("walk", cfg.walk_clip, "locomotion"),
            ("punch", cfg.punch_clip, "punch"),
            ("combination", cfg.combo_clip, None),
        )
        for title, nm, cat in wanted:
            c = None if title == "combination" and not nm else _pick(data, ids, nm, cat)
            if c is not None:
                named[title] = roll_of(n, c)
        if "combination" not in named and "walk" in named and "punch" in named:
            # the paper's Fig. 17 combination: the walk's control series with the punch's arm channels layered over it
            named["walk + punch arms (layered)"] = layered_rollout(
                moe[0], data, named["walk"].clip, named["punch"].clip, ARM_JOINTS, cfg.max_frames
            )
        if named:
            plot_gating(out / "gating.png", data, named)
            plots.append("gating.png")
    if cfg.clips:
        split = "clips matching " + ", ".join(cfg.clips)
    elif cfg.sources:
        split = "every clip of " + ", ".join(f"`{s}`" for s in cfg.sources)
    else:
        split = "held-out (validation) clips" if cfg.heldout else "training clips"
    where = "a dataset built from them" if cfg.sources else f"`{data_path}`"
    text = [
        f"# Generator evaluation ({'Table 2 style, unseen motion' if cfg.heldout else 'Table 1 style'})",
        "",
        f"Autoregressive tracking of {split} ({where}; {len(ids)} clips, "
        f"{'with' if cfg.mirrored else 'without'} "
        f"mirrored copies, at most {cfg.max_frames or 'all'} frames each): each model's pose input is its own previous "
        "prediction, the control series is the reference's. Mean per frame over joints: position deviation in cm "
        "(root space), rotation deviation in degrees (angle between the joint frames built from the forward and up "
        "axes). Checkpoints run in torch, `.onnx` files through onnxruntime (as the game runs them).",
        "",
        table,
        "",
        "Models:",
        "",
    ]
    for n, r in results.items():
        mi = r["_model"]
        params = f"{mi['parameters']:,} parameters" if mi.get("parameters") else "parameters unknown"
        text.append(
            f"- {n}: `{mi['file']}` ({mi['source']}, {mi['weights']}), {params}, epoch {mi['epoch']}, val loss "
            f"{mi['val_loss']}"
        )
    text += [""] + [f"![{p}]({p})" for p in plots] + [""]
    peaks_by_model = {n: r["_strikes"] for n, r in results.items()}
    if any(peaks_by_model.values()):
        peaks_text = peaks_table(peaks_by_model)
        text += [
            "## Strike peaks",
            "",
            "Every punch and kick clip the model was trained on (mirrors included), rolled out as above: the peak of "
            "the limb that reaches furthest in the clip (foot height for kicks, hand reach from the chest for punches) "
            "against the clip's own peak.",
            "",
            peaks_text,
            "",
        ]
        for n, r in results.items():
            summ = peaks_summary(r["_strikes"])
            print(
                f"{n} strike peaks / clip's: "
                + "; ".join(f"{k} {v['ratio_min']:.2f} lowest, {v['ratio_median']:.2f} median" for k, v in summ.items())
            )
    if cfg.table2:
        trained = (models[0].trained_labels or set()) if cfg.sources else None
        t2, t2_text = table2(data, models, val_fraction, cfg.max_frames, trained)
        for n in results:
            results[n]["_table2"] = t2[n]
        text += [
            "## Table 2: unseen motion",
            "",
            "Mean deviation on motion outside the training set: unseen clips of "
            "labels seen in training (within), control series layered from two clips (between), unseen "
            "clips of labels never seen in training (outside).",
            "",
            t2_text,
            "",
        ]
        print(t2_text)
    (out / "README.md").write_text("\n".join(text))
    (out / "results.json").write_text(
        json.dumps(
            {
                "config": {**cfg.__dict__, "data": data_path if not cfg.sources else None},
                "clips": [data.clips[i]["name"] for i in ids],
                "results": results,
                "seconds": timing,
            },
            indent=1,
            default=str,
        )
    )
    return results
