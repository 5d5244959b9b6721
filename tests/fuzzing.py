"""Shared pieces of the parser fuzz tests: the hypothesis profiles, input mutations, and the contract a parser must
keep on any input (parse into valid data, or raise its own error naming the file; in bounded time and memory).

Profiles: ``ci`` (the default: a few hundred cases per parser) and ``deep`` (thousands), chosen by
``FIGHTDEMO_FUZZ=deep`` or by selecting the fuzz tests alone with ``pytest -m fuzz`` (see tests/conftest.py).
``FIGHTDEMO_FUZZ_EXAMPLES=N`` sets the case count of either.
"""

from __future__ import annotations

import math
import os
import signal
import tracemalloc
from collections.abc import Callable
from contextlib import contextmanager
from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

CASE_LIMIT_S = 5.0  # CPU seconds per case: a hang, not a slow case, is what it catches
CASE_WALL_S = 60.0  # wall seconds per case, for a hang that does not spin (a shared CI machine may be slow)
MEMORY_FACTOR, MEMORY_BASE = 64, 4 << 20  # peak traced allocation <= 64 x the input + 4 MB

_checks = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much]
_checks += [HealthCheck.function_scoped_fixture]
settings.register_profile("ci", max_examples=200, deadline=None, suppress_health_check=_checks, print_blob=True)
settings.register_profile("deep", max_examples=5000, deadline=None, suppress_health_check=_checks, print_blob=True)


def examples(n: int) -> int:
    """Cases for one test: ``n`` in CI, 25 n in the deep pass (or FIGHTDEMO_FUZZ_EXAMPLES)."""
    if os.environ.get("FIGHTDEMO_FUZZ_EXAMPLES"):
        return int(os.environ["FIGHTDEMO_FUZZ_EXAMPLES"])
    return n * 25 if settings().max_examples >= 5000 else n


class CaseTimeout(Exception):
    """A case ran past CASE_LIMIT_S: a hang."""


@contextmanager
def time_limit(cpu_s: float = CASE_LIMIT_S, wall_s: float = CASE_WALL_S):
    """Fail a case after ``cpu_s`` of CPU time (a loop that never ends; a loaded machine does not count) or
    ``wall_s`` of wall time (a read that never returns)."""

    def fire(signum, frame):
        raise CaseTimeout(f"case still running after {cpu_s} s of CPU or {wall_s} s")

    old = {s: signal.signal(s, fire) for s in (signal.SIGPROF, signal.SIGALRM)}
    signal.setitimer(signal.ITIMER_PROF, cpu_s)
    signal.setitimer(signal.ITIMER_REAL, wall_s)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.setitimer(signal.ITIMER_REAL, 0)
        for s, h in old.items():
            signal.signal(s, h)


def parse_or_refuse(parse: Callable[[], Any], error: type[Exception], names: str, size: int) -> Any:
    """``parse()`` -> its result, or None when it raised ``error`` with a message naming ``names`` (the file) and a
    reason; any other exception propagates (a crash). Bounded: CASE_LIMIT_S of CPU time (CASE_WALL_S of wall
    time), and a traced peak of MEMORY_FACTOR x ``size`` + MEMORY_BASE."""
    tracemalloc.start()
    try:
        with time_limit():
            try:
                result = parse()
            except error as e:
                msg = str(e)
                assert names in msg, f"error does not name {names!r}: {msg!r}"
                assert len(msg) > len(names) + 2, f"error names no reason: {msg!r}"
                assert "\n" not in msg.strip() or len(msg) < 4000, f"error message too long: {len(msg)}"
                result = None
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= MEMORY_FACTOR * size + MEMORY_BASE, f"{peak:,} bytes traced for {size:,} bytes of input"
    return result


# ---------------------------------------------------------------------------------------------- mutations

BAD_NUMBERS = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e999",
    "-1e999",
    "1e-999",
    "0x10",
    "",
    "1.2.3",
    "99999999999999999999999",
    "-0",
    "1_0",
    "\u0663",
    "\u00bd",
    "--1",
    "1e",
    "+",
    ".",
    "0" * 400,
]
HUGE = ["0", "-1", "1", "6", "7", "255", "65536", "4294967296", "999999999", "99999999999999999999"]
HUGE += ["9" * 400, "9" * 5000]  # beyond a float; beyond int()'s 4300 digits


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


@st.composite
def mutation(draw, data: bytes) -> bytes:
    """One mutation of ``data``: a byte flip, truncation, duplicated/dropped/swapped line, a bad number or huge count
    in place of a number, or inserted junk."""
    kind = draw(
        st.sampled_from(["flip", "truncate", "dup", "drop", "swap", "number", "count", "insert", "delete", "repeat"])
    )
    n = len(data)
    if kind == "flip" and n:
        i = draw(st.integers(0, n - 1))
        return data[:i] + bytes([draw(st.integers(0, 255))]) + data[i + 1 :]
    if kind == "truncate":
        return data[: draw(st.integers(0, n))]
    if kind == "delete" and n:
        i = draw(st.integers(0, n - 1))
        return data[:i] + data[i + draw(st.integers(1, 16)) :]
    if kind == "insert":
        i = draw(st.integers(0, n))
        junk = draw(st.one_of(st.binary(max_size=16), st.sampled_from([b"{", b"}", b"\n", b"\x00", b"\r\n", b"\t"])))
        return data[:i] + junk + data[i:]
    lines = _lines(data)
    if kind in ("dup", "drop", "swap", "repeat") and lines:
        i = draw(st.integers(0, len(lines) - 1))
        if kind == "dup":
            lines.insert(i, lines[i])
        elif kind == "drop":
            del lines[i]
        elif kind == "repeat":
            lines[i : i + 1] = [lines[i]] * draw(st.integers(2, 50))
        else:
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        return b"\n".join(lines)
    if kind in ("number", "count"):
        spans = _number_spans(data)
        if spans:
            a, b = spans[draw(st.integers(0, len(spans) - 1))]
            new = draw(st.sampled_from(BAD_NUMBERS if kind == "number" else HUGE)).encode()
            return data[:a] + new + data[b:]
    return data


def _number_spans(data: bytes) -> list[tuple[int, int]]:
    spans, i, n = [], 0, len(data)
    while i < n:
        if data[i : i + 1].isdigit() or (data[i : i + 1] in b"-." and data[i + 1 : i + 2].isdigit()):
            j = i + 1
            while j < n and (data[j : j + 1].isdigit() or data[j : j + 1] in b".eE-+"):
                j += 1
            spans.append((i, j))
            i = j
        else:
            i += 1
    return spans


@st.composite
def mutated(draw, seeds: list[bytes], max_mutations: int = 4) -> bytes:
    """A seed input with 0 to ``max_mutations`` mutations applied."""
    data = draw(st.sampled_from(seeds))
    for _ in range(draw(st.integers(0, max_mutations))):
        data = draw(mutation(data))
    return data


# JSON / TOML-like values of every type, for replacing a field of a valid document
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**63), 2**63 - 1),
    st.sampled_from([0, 1, -1, 2**31, 2**53 + 1, 10**18, 10**400, -(10**400)]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["", "all", "punch", "override", "additive", "moe", "root", "generator", "VEC3", "MAT4"]),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=8,
)


def paths_of(doc: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (keys and indices) into a JSON-like document."""
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += paths_of(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += paths_of(v, prefix + (i,))
    return out


def replaced(doc: Any, path: tuple, value: Any) -> Any:
    """A copy of ``doc`` with the node at ``path`` replaced by ``value`` (``...`` deletes it)."""
    if not path:
        return value
    head, rest = path[0], path[1:]
    if isinstance(doc, dict):
        out = dict(doc)
        if rest or value is not ...:
            out[head] = replaced(doc[head], rest, value)
        else:
            del out[head]
        return out
    out = list(doc)
    if rest or value is not ...:
        out[head] = replaced(doc[head], rest, value)
    else:
        del out[head]
    return out


@st.composite
def field_mutated(draw, doc: Any, max_mutations: int = 3, extra: st.SearchStrategy | None = None) -> Any:
    """``doc`` with 1 to ``max_mutations`` nodes replaced by values of any type, deleted, or (for tables) given an
    extra key."""
    for _ in range(draw(st.integers(1, max_mutations))):
        paths = paths_of(doc)[1:]  # not the root: the document itself stays a table
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        choice = draw(st.integers(0, 9))
        if choice == 0:
            doc = replaced(doc, path, ...)
        elif choice == 1:
            doc = replaced(doc, path, draw(extra if extra is not None else values))
        else:
            doc = replaced(doc, path, draw(values))
    return doc


def finite(x: float) -> bool:
    return isinstance(x, float | int) and math.isfinite(x)
