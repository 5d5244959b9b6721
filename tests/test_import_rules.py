"""The package map's import rules, read from the source (every import statement, module level or inside a function).

Imports run down the loop's stages: the runtime never reaches torch; ``game`` never imports ``app`` or ``render``;
``render``, ``input``, ``control``, ``layering`` and ``character`` never import ``game``; nothing but the CLI and
the measurement package itself imports ``evals``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "fightdemo"

# The runtime: what `fightdemo play`, `run` and `record` execute. Training, export and measurement are not in it.
RUNTIME = ("game", "app", "render", "input", "control", "layering", "character", "nets.runtime", "mocap")


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Every module an import statement in ``path`` names (absolute; relative imports resolved)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, base]) if base else ".".join(up)
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return found


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}
GRAPH = {m: {i for i in imports_of(p) if i in MODULES or not i.startswith("fightdemo")} for m, p in MODULES.items()}


def in_part(module: str, part: str) -> bool:
    full = f"fightdemo.{part}"
    return module == full or module.startswith(full + ".")


def reachable(start: str) -> dict[str, str]:
    """Modules reachable from ``start`` through imports, each with the module that first imported it."""
    seen = {start: ""}
    todo = [start]
    while todo:
        m = todo.pop()
        for i in sorted(GRAPH.get(m, ())):
            if i not in seen:
                seen[i] = m
                todo.append(i)
    return seen


def chain(seen: dict[str, str], end: str) -> str:
    out = [end]
    while seen.get(out[-1]):
        out.append(seen[out[-1]])
    return " <- ".join(out)


def test_the_package_map_is_read():
    assert len(MODULES) > 60
    assert "fightdemo.evals.cli" in MODULES and "fightdemo.game.sim" in MODULES
    assert "fightdemo.game.sim" in GRAPH["fightdemo.app.session"]


@pytest.mark.parametrize("part", RUNTIME)
def test_runtime_never_reaches_torch(part):
    for m in [m for m in MODULES if in_part(m, part)]:
        seen = reachable(m)
        bad = [i for i in seen if i == "torch" or i.startswith("torch.")]
        assert not bad, f"runtime module reaches torch: {chain(seen, bad[0])}"


@pytest.mark.parametrize(
    "importer, forbidden",
    [
        ("game", "app"),
        ("game", "render"),
        ("game", "evals"),
        ("render", "game"),
        ("render", "app"),
        ("input", "game"),
        ("control", "game"),
        ("layering", "game"),
        ("character", "game"),
        ("nets", "game"),
        ("nets", "app"),
        ("nets", "render"),
    ],
)
def test_stage_rules(importer, forbidden):
    bad = [
        f"{m} imports {i}" for m, deps in GRAPH.items() if in_part(m, importer) for i in deps if in_part(i, forbidden)
    ]
    assert not bad, bad


def test_only_the_cli_and_evals_import_evals():
    bad = [
        f"{m} imports {i}"
        for m, deps in GRAPH.items()
        if not (m == "fightdemo.cli" or in_part(m, "evals"))
        for i in deps
        if in_part(i, "evals")
    ]
    assert not bad, bad


def test_a_headless_run_loads_no_torch(tmp_path):
    """The same rule at run time: a short headless match through the CLI never imports torch."""
    code = (
        "import sys\n"
        "from fightdemo.cli import main\n"
        "assert main(['run', '--random', '2', '--frames', '10']) == 0\n"
        "bad = [m for m in sys.modules if m == 'torch' or m.startswith('torch.')]\n"
        "assert not bad, bad\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=PACKAGE.parent)
    assert r.returncode == 0, r.stderr[-2000:]
