"""Write a :class:`LayerConfig` as the TOML that ``layering.parse_config`` reads back identically.

Saving from the designer panel rewrites only the behaviour keys (priority, gains, blend_in, blend_out, mode, module)
inside the existing file, where they were, so the file's comments (the documentation of the masks) survive.
"""

from __future__ import annotations

import re

import numpy as np

from fightdemo.layering import CHANNELS, GROUPS, BehaviourConfig, LayerConfig

KEYS = ("priority", "gains", "blend_in", "blend_out", "mode", "module")
_HEADER = re.compile(r"^\s*\[([A-Za-z0-9_\-]+)\]\s*(#.*)?$")
_KEY = re.compile(r"^\s*(" + "|".join(KEYS) + r")\s*=")


def _num(v: float, as_float: bool = False) -> str:
    v = float(v)
    return str(int(v)) if v.is_integer() and abs(v) < 2**53 and not as_float else repr(v)


def channel_table(values: np.ndarray, skip: float, as_float: bool = False) -> str:
    """``{ group = v, channel = v }`` for per-channel ``values`` (channels equal to ``skip`` left out): 'all' when every
    channel has one value, else a group where its channels agree, else the single channels."""
    vals = np.asarray(values, float)
    keep = ~(np.isneginf(vals) if np.isneginf(skip) else vals == skip)
    if keep.all() and np.all(vals == vals[0]):
        return f"{{ all = {_num(vals[0], as_float)} }}"
    items = []
    for group, chans in GROUPS.items():
        if group == "all":
            continue
        idx = [CHANNELS.index(c) for c in chans]
        if not keep[idx].any():
            continue
        if keep[idx].all() and np.all(vals[idx] == vals[idx[0]]):
            items.append(f"{group} = {_num(vals[idx[0]], as_float)}")
        else:
            items += [f"{CHANNELS[i]} = {_num(vals[i], as_float)}" for i in idx if keep[i]]
    return "{ " + ", ".join(items) + " }" if items else "{}"


def behaviour_lines(b: BehaviourConfig) -> list[str]:
    lines = [f"priority = {channel_table(b.priorities, -np.inf)}"]
    if np.any(np.asarray(b.gains) != 0):
        lines.append(f"gains = {channel_table(b.gains, 0.0, as_float=True)}")
    lines += [f"blend_in = {_num(b.blend_in)}", f"blend_out = {_num(b.blend_out)}"]
    if b.mode != "override":
        lines.append(f'mode = "{b.mode}"')
    if b.module:
        lines.append(f'module = "{b.module}"')
    return lines


def to_toml(config: LayerConfig, template: str = "") -> str:
    """TOML text of ``config``; with ``template`` (the file's current text) its comments and order are kept and only the
    behaviour keys replaced; behaviours the template lacks are appended, tables the config lacks are dropped."""
    out: list[str] = []
    seen: set[str] = set()
    filled: set[str] = set()  # sections whose keys were written
    section: str | None = None
    wrote_keys = False
    for line in template.splitlines():
        m = _HEADER.match(line)
        if m:
            section, wrote_keys = m.group(1), False
            if section != "defaults" and section not in config.behaviours:
                section = "__dropped__"
                continue
            seen.add(section)
            out.append(line)
            continue
        if section == "__dropped__":
            continue
        if section in config.behaviours and _KEY.match(line):
            if not wrote_keys:
                out += behaviour_lines(config.behaviours[section])
                wrote_keys = True
                filled.add(section)
            continue
        out.append(line)
    text = "\n".join(out).rstrip() + "\n" if out else ""
    for name, b in config.behaviours.items():
        if name in seen:
            if name not in filled:
                text = _insert_keys(text, name, behaviour_lines(b))
            continue
        text += ("\n" if text else "") + f"[{name}]\n" + "\n".join(behaviour_lines(b)) + "\n"
    return text


def _insert_keys(text: str, name: str, keys: list[str]) -> str:
    lines = text.splitlines()
    i = next(k for k, line in enumerate(lines) if (m := _HEADER.match(line)) and m.group(1) == name)
    return "\n".join(lines[: i + 1] + keys + lines[i + 1 :]) + "\n"


def same_config(a: LayerConfig, b: LayerConfig) -> bool:
    """Equal behaviours (masks, gains, ramps, modes, modules); path and mtime ignored."""
    if a.behaviours.keys() != b.behaviours.keys():
        return False
    for name, x in a.behaviours.items():
        y = b.behaviours[name]
        if not (
            np.array_equal(x.priorities, y.priorities)
            and np.array_equal(x.gains, y.gains)
            and x.blend_in == y.blend_in
            and x.blend_out == y.blend_out
            and x.mode == y.mode
            and x.module == y.module
        ):
            return False
    return True
