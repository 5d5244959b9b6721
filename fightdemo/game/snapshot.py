"""The whole match as bytes: ``save_state`` / ``load_state`` for rollback, sync tests and netplay.

A snapshot holds everything a match's next frames depend on: the match (round, timer, health, hit-stop, the input
buffer), both fighters (character, history, foot locks, locomotion springs, blends, idle, strikes, plays, random
streams, AI) and the rules. Everything else the step reads (networks, clips, layer masks) is loaded, not simulated,
and stays out: a snapshot only makes sense with the models it was saved with, which its header names.

Format (version :data:`VERSION`), no pickle: ``MAGIC``, a little-endian u16 version and u32 header length, a UTF-8
JSON header, then every array's raw bytes. The header's values are tagged so that tuples, lists, frozensets, dicts,
arrays, numpy random streams and the project's own dataclasses and named tuples come back as they were. Only classes
from ``fightdemo`` modules that are dataclasses or named tuples are saved or rebuilt; a field set that differs from the
class's (a snapshot from other code) is refused with the class and field named. Dataclass fields with ``init=False``
are caches (``History._ring``), and fields marked ``metadata={"snapshot": False}`` are labels that do not move anything
(``Strike.origin``, a path as the working folder shows it): neither is saved; both get their default on load.

The bytes are deterministic (same state, same bytes), so their hash is the state's checksum (:func:`checksum`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import json
import math
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np

from fightdemo import __version__
from fightdemo.evolve import evolve

MAGIC = b"FDSNAP\x00"
VERSION = 1
_HEAD = struct.Struct("<HI")
MAX_HEADER = 16 * 2**20  # bytes: a match's header is ~20 kB; anything near this is not a snapshot


class SnapshotError(ValueError):
    """Bytes that are not a snapshot this code can load; the message says what is wrong."""


@dataclass
class GameState:
    """What a snapshot holds: the match (None without rules), the fighters, the rules (None without rules)."""

    match: Any
    fighters: list
    rules: Any = None


def capture(state: GameState) -> GameState:
    """A copy of ``state`` that later steps cannot change, for rollback within one process (no bytes, ~100x cheaper
    than :func:`save_state` + :func:`load_state`); restore by capturing the capture again.

    The game's state is immutable by convention: every step builds new dataclasses, arrays and containers rather than
    changing the old ones. The random streams are the exception (a draw advances them in place), so they are copied
    and everything else is shared. The sync test restores such captures and checks every re-simulated frame against
    the serialised snapshot's checksum, so a step that broke the convention would show up there.
    """
    return GameState(state.match, [_fresh_streams(f) for f in state.fighters], state.rules)


def _fresh_streams(obj: Any) -> Any:
    streams = {k: _copy_stream(v) for k, v in vars(obj).items() if isinstance(v, np.random.Generator)}
    return evolve(obj, **streams) if streams else obj


def _copy_stream(g: np.random.Generator) -> np.random.Generator:
    bits = type(g.bit_generator)()
    bits.state = g.bit_generator.state
    return np.random.Generator(bits)


def save_state(state: GameState, models_id: str = "") -> bytes:
    """The state as snapshot bytes; ``models_id`` (e.g. :func:`fightdemo.net.probe.models_id`) goes in the header."""
    arrays: list[np.ndarray] = []
    body = _encode(state, arrays, "state")
    table, offset = [], 0
    for a in arrays:
        table.append([a.dtype.str, list(a.shape), offset])
        offset += a.nbytes
    header = json.dumps(
        {"fightdemo": __version__, "models": models_id, "arrays": table, "state": body},
        separators=(",", ":"),
        allow_nan=True,
    ).encode()
    return b"".join([MAGIC, _HEAD.pack(VERSION, len(header)), header, *(a.tobytes() for a in arrays)])


def load_state(data: bytes, models_id: str | None = None) -> GameState:
    """The :class:`GameState` in ``data``; refuses (:class:`SnapshotError`) other formats, versions, truncated bytes,
    unknown classes and, given ``models_id``, a snapshot saved with other models."""
    header, blob = _split(data)
    if models_id is not None and header.get("models") != models_id:
        raise SnapshotError(f"snapshot saved with models {header.get('models')!r}, these are {models_id!r}")
    arrays = []
    if not isinstance(header["arrays"], list):
        raise SnapshotError("snapshot array table is not a list")
    for entry in header["arrays"]:
        try:
            dtype, shape, offset = np.dtype(entry[0]), tuple(int(s) for s in entry[1]), int(entry[2])
        except (TypeError, ValueError, IndexError, KeyError) as e:
            raise SnapshotError(f"snapshot array table entry {entry!r}: {e}") from None
        if dtype.hasobject:
            raise SnapshotError(f"snapshot array of dtype {dtype}: only plain numbers are loaded")
        if any(d < 0 for d in shape) or dtype.itemsize == 0:
            raise SnapshotError(f"snapshot array {len(arrays)}: shape {shape} of {dtype}")
        count = math.prod(shape)
        n = dtype.itemsize * count
        if offset < 0 or offset + n > len(blob):
            raise SnapshotError(f"snapshot truncated: array {len(arrays)} needs bytes {offset}..{offset + n}")
        arrays.append(np.frombuffer(blob, dtype, count, offset).reshape(shape).copy())  # aligned, writable
    state = _decode(header["state"], arrays, "state")
    if not isinstance(state, GameState):
        raise SnapshotError("snapshot does not hold a GameState")
    return state


def checksum(data: bytes) -> str:
    """A short hash of snapshot bytes (16 hex digits): equal states, equal checksums."""
    return hashlib.blake2b(data, digest_size=8).hexdigest()


def digest(value: Any) -> str:
    """A short hash (16 hex digits) of any value a snapshot can hold (rules, layer masks, strikes), by its bytes."""
    arrays: list[np.ndarray] = []
    body = json.dumps(_encode(value, arrays, "value"), separators=(",", ":"), allow_nan=True).encode()
    h = hashlib.blake2b(body, digest_size=8)
    for a in arrays:
        h.update(a.dtype.str.encode() + repr(a.shape).encode() + a.tobytes())
    return h.hexdigest()


def snapshot_info(data: bytes) -> dict:
    """The header's metadata (version of the code that saved it, models) without rebuilding the state."""
    header, blob = _split(data)
    return {"fightdemo": header.get("fightdemo"), "models": header.get("models"), "bytes": len(data)}


def _split(data: bytes) -> tuple[dict, memoryview]:
    if not data.startswith(MAGIC):
        raise SnapshotError("not a fightdemo snapshot (wrong magic bytes)")
    if len(data) < len(MAGIC) + _HEAD.size:
        raise SnapshotError("snapshot truncated in its header")
    version, size = _HEAD.unpack_from(data, len(MAGIC))
    if version != VERSION:
        raise SnapshotError(f"snapshot format version {version}; this code reads version {VERSION}")
    start = len(MAGIC) + _HEAD.size
    if size > MAX_HEADER or start + size > len(data):
        raise SnapshotError(f"snapshot header of {size} bytes does not fit in {len(data)} bytes")
    try:
        header = json.loads(bytes(data[start : start + size]))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise SnapshotError(f"snapshot header is not JSON: {e}") from None
    if not isinstance(header, dict) or not {"arrays", "state"} <= header.keys():
        raise SnapshotError("snapshot header lacks its array table or state")
    return header, memoryview(data)[start + size :]


def _class_name(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


Path = Any  # where a value sits: "state", or (parent path, ".field" / "[index]") built lazily, formatted on error


def _where(path: Path) -> str:
    """``path`` as text (``state.fighters[1].character``); only errors need it, so the walk never formats it."""
    parts = []
    while isinstance(path, tuple):
        path, key = path
        parts.append(key)
    return str(path) + "".join(str(k) for k in reversed(parts))


@functools.cache
def _plan(cls: type) -> tuple[tuple[str, ...], frozenset[str], tuple[dataclasses.Field, ...]]:
    """A dataclass's saved field names (in order, as a set) and the fields it leaves out (:func:`_saved`)."""
    fields = dataclasses.fields(cls)
    saved = tuple(f.name for f in fields if _saved(f))
    return saved, frozenset(saved), tuple(f for f in fields if not _saved(f))


def _encode(v: Any, arrays: list[np.ndarray], path: Path) -> Any:
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, np.ndarray):
        if v.dtype.hasobject:
            raise TypeError(f"{_where(path)}: object arrays are not saved")
        arrays.append(np.ascontiguousarray(v))
        return {"a": len(arrays) - 1}
    if isinstance(v, np.generic):
        return {"s": [v.dtype.str, v.item()]}
    if isinstance(v, np.random.Generator):
        return {"g": v.bit_generator.state}
    if isinstance(v, tuple) and hasattr(v, "_fields"):
        name = _allowed(type(v), path)
        return {"n": name, "v": [_encode(x, arrays, (path, f".{k}")) for k, x in zip(v._fields, v, strict=True)]}
    if isinstance(v, tuple):
        return {"t": [_encode(x, arrays, (path, f"[{i}]")) for i, x in enumerate(v)]}
    if isinstance(v, list):
        return {"l": [_encode(x, arrays, (path, f"[{i}]")) for i, x in enumerate(v)]}
    if isinstance(v, frozenset):
        return {"f": [_encode(x, arrays, path) for x in sorted(v, key=repr)]}
    if isinstance(v, dict):
        return {"d": [[_encode(k, arrays, path), _encode(x, arrays, (path, f"[{k!r}]"))] for k, x in v.items()]}
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        name = _allowed(type(v), path)
        return {"o": name, "v": {f: _encode(getattr(v, f), arrays, (path, "." + f)) for f in _plan(type(v))[0]}}
    raise TypeError(
        f"{_where(path)}: a {type(v).__name__} is not part of a snapshot (only data and fightdemo dataclasses)"
    )


def _saved(f: dataclasses.Field) -> bool:
    """Whether a dataclass field goes in a snapshot: not caches (``init=False``), not fields marked
    ``metadata={"snapshot": False}`` (labels that do not change the motion); those get their default on load."""
    return f.init and f.metadata.get("snapshot", True)


def _allowed(cls: type, path: Path) -> str:
    if not (cls.__module__ == "fightdemo" or cls.__module__.startswith("fightdemo.")):
        raise TypeError(f"{_where(path)}: {_class_name(cls)} is not a fightdemo class")
    return _class_name(cls)


@functools.cache
def _resolve(name: Any) -> type:
    if not isinstance(name, str) or ":" not in name:
        raise SnapshotError(f"snapshot class name {name!r} is malformed")
    module, qualname = name.split(":", 1)
    if not (module == "fightdemo" or module.startswith("fightdemo.")):
        raise SnapshotError(f"snapshot names {name}, not a fightdemo class")
    try:
        obj: Any = importlib.import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError):
        raise SnapshotError(f"snapshot names {name}, which this code does not have") from None
    if not isinstance(obj, type) or not (dataclasses.is_dataclass(obj) or issubclass(obj, tuple)):
        raise SnapshotError(f"snapshot names {name}, which is not a dataclass or named tuple")
    return obj


def _decode(v: Any, arrays: list[np.ndarray], path: Path) -> Any:
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if not isinstance(v, dict) or len(v) not in (1, 2):
        raise SnapshotError(f"snapshot value at {_where(path)} is malformed")
    try:
        if "a" in v:
            return arrays[v["a"]]
        if "o" in v:
            return _dataclass(_resolve(v["o"]), v["v"], arrays, path)
        if "t" in v:
            return tuple([_decode(x, arrays, (path, f"[{i}]")) for i, x in enumerate(v["t"])])
        if "l" in v:
            return [_decode(x, arrays, (path, f"[{i}]")) for i, x in enumerate(v["l"])]
        if "d" in v:
            return {_decode(k, arrays, path): _decode(x, arrays, (path, f"[{k!r}]")) for k, x in v["d"]}
        if "f" in v:
            return frozenset(_decode(x, arrays, path) for x in v["f"])
        if "s" in v:
            return np.array(v["s"][1], dtype=np.dtype(v["s"][0]))[()]
        if "g" in v:
            return _generator(v["g"], path)
        if "n" in v:
            cls = _resolve(v["n"])
            return cls(*(_decode(x, arrays, (path, f".{k}")) for k, x in zip(cls._fields, v["v"], strict=True)))
    except SnapshotError:
        raise
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, RecursionError) as e:
        raise SnapshotError(f"snapshot value at {_where(path)} is malformed: {e}") from None
    raise SnapshotError(f"snapshot value at {_where(path)} has an unknown tag {sorted(v)}")


def _dataclass(cls: type, saved: dict, arrays: list[np.ndarray], path: Path) -> Any:
    order, names, left_out = _plan(cls)
    if not isinstance(saved, dict) or saved.keys() != names:
        got = set(saved) if isinstance(saved, dict) else set()
        diff = sorted(names ^ got)
        raise SnapshotError(
            f"snapshot {_where(path)}: {cls.__qualname__} fields differ from this code's ({', '.join(diff)})"
        )
    obj = object.__new__(cls)  # frozen dataclasses too; no __post_init__ re-run (the saved values were valid)
    values = {f: _decode(saved[f], arrays, (path, "." + f)) for f in order}
    for f in left_out:
        if f.default is not dataclasses.MISSING:
            values[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            values[f.name] = f.default_factory()
        else:
            values[f.name] = None
    obj.__dict__.update(values)
    return obj


def _generator(state: Any, path: Path) -> np.random.Generator:
    if not isinstance(state, dict) or state.get("bit_generator") not in ("PCG64", "PCG64DXSM", "Philox", "SFC64"):
        raise SnapshotError(f"snapshot random stream at {_where(path)} is malformed")
    bits = getattr(np.random, state["bit_generator"])()
    bits.state = state
    return np.random.Generator(bits)


def first_difference(a: bytes, b: bytes) -> str | None:
    """The path of the first field that differs between two snapshots (``state.fighters[1].character.root_pos[2]``
    and both values), or None when they hold the same state."""
    (ha, ba), (hb, bb) = _split(a), _split(b)
    return _diff(ha["state"], hb["state"], (ha["arrays"], ba), (hb["arrays"], bb), "state")


def _array(ref: Any, table: tuple[list, memoryview]) -> np.ndarray:
    dtype, shape, offset = table[0][ref]
    n = int(np.prod(shape))
    return np.frombuffer(table[1], np.dtype(dtype), n, int(offset)).reshape(shape)


def _diff(x: Any, y: Any, ta: tuple[list, memoryview], tb: tuple[list, memoryview], path: str) -> str | None:
    if isinstance(x, dict) and isinstance(y, dict) and x.keys() == y.keys():
        if "a" in x:
            p, q = _array(x["a"], ta), _array(y["a"], tb)
            if p.shape != q.shape or p.dtype != q.dtype:
                return f"{path}: shape {p.shape} {p.dtype} vs {q.shape} {q.dtype}"
            rows = p.size, p.dtype.itemsize
            bad = np.flatnonzero(
                (p.reshape(-1).view(np.uint8).reshape(rows) != q.reshape(-1).view(np.uint8).reshape(rows)).any(1)
            )
            if len(bad) == 0:
                return None
            i = np.unravel_index(int(bad[0]), p.shape)
            return f"{path}[{', '.join(map(str, i))}]: {p[i]!r} vs {q[i]!r} ({len(bad)} of {p.size} differ)"
        if "o" in x:
            if x["o"] != y["o"]:
                return f"{path}: {x['o']} vs {y['o']}"
            for k in x["v"]:
                d = _diff(x["v"][k], y["v"].get(k), ta, tb, f"{path}.{k}")
                if d:
                    return d
            return None
        for tag in ("t", "l", "f", "n", "d"):
            if tag in x:
                xs, ys = x[tag] if tag != "n" else x["v"], y[tag] if tag != "n" else y["v"]
                if len(xs) != len(ys):
                    return f"{path}: {len(xs)} items vs {len(ys)}"
                for i, (p, q) in enumerate(zip(xs, ys, strict=True)):
                    d = _diff(p, q, ta, tb, f"{path}[{i}]")
                    if d:
                        return d
                return None
    return None if x == y else f"{path}: {json.dumps(x)[:120]} vs {json.dumps(y)[:120]}"
