"""The package's layers point one way: a module imports only from layers below its own (or
from its own subpackage), at module level or inside a function alike, and no two modules
import each other.  Reading a run directory or loading an export never imports the trainer.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "tendon_walker_env"

LAYERS = {
    "_validate": 0,
    "analysis": 1,
    "config": 2,
    "sim": 3,
    "tasks": 4,
    "envs": 5,
    "runs": 6,
    "evaluation": 7,
    "training": 8,
    "export": 8,
    "cli": 9,
}
"""Rank of every top-level part of the package, lowest first.  A part may import the package
root (``ENV_ID``, which imports nothing of the package), any part of a lower rank and itself;
parts of the same rank (the trainer and the export) are independent of each other."""


def _modules() -> dict[str, Path]:
    modules = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = path
    return modules


def _imports(name: str, path: Path) -> set[str]:
    """Every ``tendon_walker_env`` module that ``name`` imports, anywhere in its body."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            found.add(module)
            found.update(f"{module}.{alias.name}" for alias in node.names)
    return {m for m in found if m == "tendon_walker_env" or m.startswith("tendon_walker_env.")}


def _part(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


MODULES = _modules()
GRAPH = {name: _imports(name, path) & set(MODULES) for name, path in MODULES.items()}


def test_every_part_of_the_package_has_a_layer():
    parts = {_part(name) for name in MODULES} - {None}
    assert parts == set(LAYERS), "a new subpackage needs a rank in LAYERS"


def _upward(name: str, imports: set[str]) -> list[str]:
    """The imports of module ``name`` that point to a layer not below its own."""
    part = _part(name)
    wrong = []
    for imported in sorted(imports):
        target = _part(imported)
        if part is None or target is None or target == part:
            continue
        if LAYERS[target] >= LAYERS[part]:
            wrong.append(f"{imported} (layer {target}, rank {LAYERS[target]})")
    return wrong


@pytest.mark.parametrize("name", sorted(n for n in MODULES if _part(n)))
def test_a_module_imports_only_lower_layers(name):
    assert _upward(name, GRAPH[name]) == [], f"{name} (rank {LAYERS[_part(name)]}) imports"


def test_the_check_finds_an_upward_import_even_inside_a_function(tmp_path):
    fake = tmp_path / "fake.py"
    fake.write_text(
        "from tendon_walker_env.analysis import scaling\n"
        "def f():\n    from tendon_walker_env.training import trainer\n"
        "def g():\n    from tendon_walker_env.export import load_export\n"
    )
    imports = _imports("tendon_walker_env.sim.fake", fake)
    assert _upward("tendon_walker_env.sim.fake", imports) == [
        "tendon_walker_env.export (layer export, rank 8)",
        "tendon_walker_env.export.load_export (layer export, rank 8)",
        "tendon_walker_env.training (layer training, rank 8)",
        "tendon_walker_env.training.trainer (layer training, rank 8)",
    ]
    assert _upward("tendon_walker_env.training.fake", imports) == [
        "tendon_walker_env.export (layer export, rank 8)",
        "tendon_walker_env.export.load_export (layer export, rank 8)",
    ]


def test_the_package_root_imports_nothing_of_the_package():
    assert GRAPH["tendon_walker_env"] == set()


def test_no_import_cycle():
    state: dict[str, int] = {}

    def visit(name: str, trail: list[str]) -> None:
        state[name] = 1
        for other in sorted(GRAPH[name]):
            # a package's __init__ re-exporting its own modules is not a cycle of theirs
            if other == name or other.startswith(name + "."):
                continue
            if state.get(other) == 1:
                pytest.fail("import cycle: " + " -> ".join([*trail, name, other]))
            if other not in state:
                visit(other, [*trail, name])
        state[name] = 2

    for name in sorted(GRAPH):
        if name not in state:
            visit(name, [])


@pytest.mark.parametrize(
    "statement",
    [
        "import tendon_walker_env.runs.run_dir",
        "import tendon_walker_env.runs.config_file",
        "import tendon_walker_env.runs.metadata",
        "import tendon_walker_env.runs.results",
        "import tendon_walker_env.runs.checkpoints",
        "import tendon_walker_env.export",
        "import tendon_walker_env.evaluation.evaluator",
    ],
)
def test_reading_runs_and_exports_imports_no_trainer(statement):
    code = (
        f"{statement}\nimport sys\n"
        "bad = sorted(m for m in sys.modules if m.startswith('tendon_walker_env.training')"
        " or m.split('.')[0] in ('torch', 'stable_baselines3'))\n"
        "print(','.join(bad))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    loaded = [m for m in done.stdout.strip().split(",") if m]
    assert not [m for m in loaded if m.startswith("tendon_walker_env.training")], loaded
    if statement.endswith("export"):
        assert not loaded, f"loading an export imports {loaded}"
