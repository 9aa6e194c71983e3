"""The README and the documentation site: short README, links that resolve, no history."""

from __future__ import annotations

import ast
import builtins
import dataclasses
import functools
import importlib
import importlib.util
import inspect
import pkgutil
import re
import textwrap
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README_MAX_LINES = 150
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
HISTORY = re.compile(r"issue [0-9]|this stop|last stop", re.IGNORECASE)
WORKING_HISTORY = re.compile(
    r"issue [0-9]|issue #?[0-9]|#[0-9]+\b|session|this stop|last stop", re.I
)


def _pages() -> list[Path]:
    """README.md and the site's own pages (not the figure tables and runs it links)."""
    pages = sorted(DOCS.glob("*.md")) + sorted((DOCS / "api").glob("*.md"))
    return [ROOT / "README.md", *pages]


def _relative_links(text: str) -> list[str]:
    text = re.sub(r"```.*?```", "", text, flags=re.DOTALL)  # code blocks hold no links
    links = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # absolute URLs and anchors on the same page
        links.append(target.split("#", 1)[0])
    return links


def test_readme_is_short():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, len(lines)


def test_readme_keeps_the_test_command_that_ci_reads():
    text = (ROOT / "README.md").read_text()
    after = text.split("<!-- test-command -->\n", 1)[1]
    assert after.startswith("```bash\n") and ".venv/bin/python -m pytest" in after.split("```")[1]


@pytest.mark.parametrize("page", _pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_image_exists(page):
    missing = [
        link for link in _relative_links(page.read_text()) if not (page.parent / link).exists()
    ]
    assert not missing, missing


def test_no_working_history_in_readme_docs_or_site_config():
    texts = [ROOT / "README.md", ROOT / "mkdocs.yml", *DOCS.rglob("*.md")]
    found = []
    for path in texts:
        if "runs" in path.relative_to(ROOT).parts or path.name == "changelog.md":
            continue
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if HISTORY.search(line):
                found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not found, found


def test_changelog_names_no_issues_or_sessions():
    text = (DOCS / "changelog.md").read_text()
    assert not WORKING_HISTORY.findall(text)


def test_every_nav_page_exists():
    nav = re.findall(r"^\s*- [^:\n]+: (\S+\.md)$", (ROOT / "mkdocs.yml").read_text(), re.M)
    assert "index.md" in nav and "environment.md" in nav
    assert not [page for page in nav if not (DOCS / page).is_file()]


def test_environment_page_has_the_generated_spec_marker():
    assert "<!-- env-spec -->" in (DOCS / "environment.md").read_text()


@pytest.mark.slow
def test_the_readme_quick_start_runs(tmp_path, monkeypatch):
    pytest.importorskip("onnx")
    text = (ROOT / "README.md").read_text()
    code = text.split("## Quick start", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md quick start", "exec"), {"__name__": "quickstart"})
    assert (tmp_path / "out" / "quickstart" / "manifest.json").is_file()


# --------------------------------------------------------------------------- cross-references
PACKAGE = "tendon_walker_env"
ROLE = re.compile(r":(?:func|class|meth|data|attr|mod|exc|obj):`([^`]+)`")
LITERAL = re.compile(r"(?<!`)``([^`]+)``(?!`)")
DOTTED = re.compile(r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+")
EXTERNAL_PREFIXES = frozenset(
    "np numpy gymnasium gym mujoco torch stable_baselines3 sb3 scipy onnx onnxruntime ort ray "
    "tune yaml matplotlib plt imageio PIL tqdm rich cma tensorboard os sys math json "
    "dataclasses datetime signal ctypes typing collections pathlib multiprocessing concurrent "
    "subprocess shutil fcntl io pickle cloudpickle zipfile hashlib argparse inspect pkgutil "
    "functools itertools threading time random tempfile csv contextlib enum types abc "
    "warnings copy".split()
)
"""First components of external names: never checked."""
FILE_SUFFIXES = frozenset(
    "py c h so onnx yaml yml json zip npz npy pkl pth csv md png gif mp4 txt html log lock "
    "toml".split()
)
"""A literal ending in one of these (``config.yaml``, ``policy.onnx``) is a file name."""
VALUE_NAMES = frozenset({"self", "cls", "env"})
"""First components that name a value, not a module (``env.unwrapped.model``)."""


@dataclasses.dataclass(frozen=True)
class Citation:
    """One name a docstring cites: where, which form, and the scope it resolves in."""

    where: str
    name: str
    form: str  # "role" or "literal"
    module: str
    scope: tuple[str, ...]  # enclosing classes, outermost first
    params: frozenset[str]  # parameters of the documented function (and of __init__)
    imports: Mapping[str, str]


def _package_modules() -> list[str]:
    """Every module of the package that has Python source (compiled cores have no docs)."""
    package = importlib.import_module(PACKAGE)
    names = [PACKAGE]
    for info in pkgutil.walk_packages(package.__path__, PACKAGE + "."):
        spec = importlib.util.find_spec(info.name)
        if spec is not None and (spec.origin or "").endswith(".py"):
            names.append(info.name)
    return sorted(names)


def _params(node: ast.FunctionDef | ast.AsyncFunctionDef | None) -> frozenset[str]:
    if node is None:
        return frozenset()
    args = node.args
    every = [*args.posonlyargs, *args.args, *args.kwonlyargs, args.vararg, args.kwarg]
    return frozenset(arg.arg for arg in every if arg is not None)


def _imports(tree: ast.Module, module: str, is_package: bool) -> dict[str, str]:
    """Name -> what it imports, for every import statement of the module (at any depth:
    ``TYPE_CHECKING`` blocks and function bodies too)."""
    package = module if is_package else module.rpartition(".")[0]
    found: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                first = alias.name.partition(".")[0]
                found[alias.asname or first] = alias.name if alias.asname else first
        elif isinstance(node, ast.ImportFrom):
            origin = node.module or ""
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                origin = ".".join([*base, node.module] if node.module else base)
            for alias in node.names:
                found[alias.asname or alias.name] = f"{origin}.{alias.name}"
    return found


def _citations(module: str) -> list[Citation]:
    """Every role and dotted literal in the docstrings (module, class, function and
    attribute docstrings: every string statement) of ``module``."""
    mod = importlib.import_module(module)
    path = Path(inspect.getfile(mod))
    tree = ast.parse(path.read_text())
    imports = _imports(tree, module, path.name == "__init__.py")
    shown = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
    found: list[Citation] = []

    def visit(node: ast.AST, scope: tuple[str, ...], params: frozenset[str]) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef):
                inits = [n for n in child.body if isinstance(n, ast.FunctionDef)]
                init = next((n for n in inits if n.name == "__init__"), None)
                visit(child, (*scope, child.name), params | _params(init))
            elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                visit(child, scope, params | _params(child))
            elif (
                isinstance(child, ast.Expr)
                and isinstance(child.value, ast.Constant)
                and isinstance(child.value.value, str)
            ):
                text = child.value.value
                cited = [(m, "role") for m in ROLE.finditer(text)]
                cited += [(m, "literal") for m in LITERAL.finditer(text)]
                for match, form in cited:
                    name = match.group(1).strip().lstrip("~!")
                    name = re.sub(r"\(.*\)$", "", name)
                    if form == "literal" and not DOTTED.fullmatch(name):
                        continue
                    line = child.lineno + text[: match.start()].count("\n")
                    found.append(
                        Citation(f"{shown}:{line}", name, form, module, scope, params, imports)
                    )
            else:
                visit(child, scope, params)

    visit(tree, (), frozenset())
    return found


@functools.cache
def _instance_attributes(cls: type) -> frozenset[str]:
    """Names a class (or a base) annotates or assigns as ``self.NAME`` in its source."""
    names: set[str] = set()
    for klass in inspect.getmro(cls):
        names.update(getattr(klass, "__annotations__", {}))
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        for node in ast.walk(ast.parse(source)):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.ctx, ast.Store)
                and isinstance(node.value, ast.Name)
                and node.value.id == "self"
            ):
                names.add(node.attr)
    return frozenset(names)


_UNCHECKED = object()  # an instance attribute or property: what follows it is not checked


def _lookup(path: str) -> bool:
    """Whether the full dotted ``path`` (a module, then attributes) names something."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        break
    else:
        return False
    for name in parts[i:]:
        if obj is _UNCHECKED:
            return True
        if inspect.isclass(obj) and (
            isinstance(inspect.getattr_static(obj, name, None), property)
            or name in _instance_attributes(obj)
        ):
            obj = _UNCHECKED
        elif hasattr(obj, name):
            obj = getattr(obj, name)
        else:
            return False
    return True


@functools.cache
def _definitions() -> dict[str, tuple[str, ...]]:
    """Name -> every ``module.name`` of the package that defines it (class, function or
    module-level assignment), for names cited outside the module that defines them."""
    found: dict[str, list[str]] = {}
    for module in _package_modules():
        tree = ast.parse(Path(inspect.getfile(importlib.import_module(module))).read_text())
        for node in tree.body:
            if isinstance(node, ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                names = [node.name]
            elif isinstance(node, ast.Assign):
                names = [t.id for t in node.targets if isinstance(t, ast.Name)]
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                names = [node.target.id]
            else:
                continue
            for name in names:
                found.setdefault(name, []).append(f"{module}.{name}")
    return {name: tuple(paths) for name, paths in found.items()}


def _candidates(name: str, cite: Citation) -> list[str]:
    """The full paths ``name`` may stand for in ``cite``'s module, in the order tried."""
    if name.startswith("."):
        dots = len(name) - len(name.lstrip("."))
        is_package = Path(inspect.getfile(importlib.import_module(cite.module))).name == (
            "__init__.py"
        )
        base = cite.module.split(".")
        base = base if is_package else base[:-1]
        base = base[: len(base) - dots + 1]
        return [f"{'.'.join(base)}.{name[dots:]}", f"{cite.module}.{name[dots:]}"]
    first, _, rest = name.partition(".")
    tail = f".{rest}" if rest else ""
    scopes = [".".join(cite.scope[:i]) for i in range(len(cite.scope), 0, -1)]
    found = [f"{cite.module}.{scope}.{name}" for scope in scopes]
    found.append(f"{cite.module}.{name}")
    if first in cite.imports:
        found.append(cite.imports[first] + tail)
    found += [f"{PACKAGE}.{name}" if first != PACKAGE else name]
    found += [f"{sub}.{name}" for sub in _subpackages()]
    found += [path + tail for path in _definitions().get(first, ())]
    return found


@functools.cache
def _subpackages() -> tuple[str, ...]:
    modules = _package_modules()
    return tuple(
        m for m in modules if m != PACKAGE and hasattr(importlib.import_module(m), "__path__")
    )


def _checked(cite: Citation) -> bool:
    """Whether ``cite`` is a citation of this package's names (see the test's docstring)."""
    first = cite.name.lstrip(".").partition(".")[0]
    if first in EXTERNAL_PREFIXES or hasattr(builtins, first):
        return False
    target = cite.imports.get(first)
    if target is not None and target.partition(".")[0] != PACKAGE:
        return False  # imported from outside the package
    if cite.form == "role":
        return True
    if cite.name.rpartition(".")[2] in FILE_SUFFIXES or first in VALUE_NAMES | cite.params:
        return False
    return any(_lookup(path) for path in _candidates(first, cite))


def unresolved_references(modules: list[str]) -> list[str]:
    """``path:line: name`` of every checked citation in ``modules`` that names nothing."""
    missing = []
    for module in modules:
        for cite in _citations(module):
            if _checked(cite) and not any(_lookup(p) for p in _candidates(cite.name, cite)):
                missing.append(f"{cite.where}: {cite.name}")
    return missing


def test_every_name_a_docstring_cites_resolves():
    """Every name a docstring of the package cites names something of the package.

    Collected from every module with Python source (``pkgutil.walk_packages``), from every
    docstring in it: the module's, each class's, function's and method's, and each attribute
    docstring (a string statement after an assignment).  Two forms are checked:

    - roles: ``:func:``, ``:class:``, ``:meth:``, ``:data:``, ``:attr:``, ``:mod:``,
      ``:exc:`` and ``:obj:`` with their target (``~`` and ``!`` dropped, a trailing call's
      ``(...)`` too); every one is checked;
    - double-backtick literals that are dotted names, ``a.b`` or ``a.b.c`` (a trailing
      ``(...)`` dropped): checked when the first component names something of the package
      (one of the candidates below resolves for it alone), so ``data.ctrl`` (a value) is
      not; nor are file names (the last component a suffix in :data:`FILE_SUFFIXES`), nor
      names that start with a parameter of the documented function (for a class and its
      methods, also of its ``__init__``) or with ``self``, ``cls`` or ``env``
      (:data:`VALUE_NAMES`: attribute paths of values).

    Not checked in either form: names that start with an external prefix
    (:data:`EXTERNAL_PREFIXES`: ``np.``, ``torch.``, ``gymnasium.``, ``mujoco.``,
    ``stable_baselines3.``, ``sb3.``, ...), with a builtin (``dict.get``) or with a name the
    module imports from outside the package (``PPO.load``).

    A name resolves when one of these full paths exists, tried in order: relative names
    (``.model``) against the module's package, then the module itself; otherwise within the
    enclosing classes (a method's ``:meth:`collect``` is its class's), the module, what the
    module imports under its first component (anywhere in the module: ``TYPE_CHECKING``
    blocks and function bodies too), the package root ``tendon_walker_env``, each
    subpackage (``metrics.NAME`` is ``tendon_walker_env.tasks.metrics.NAME``) and each
    module that defines its first component (a class, function or module-level
    assignment).  Modules are imported to look names up; after a property, an annotated
    field or an attribute a method assigns as ``self.NAME``, the rest of the name is not
    checked (its type is not known without running).
    """
    missing = unresolved_references(_package_modules())
    assert not missing, "\n".join(missing)


PLANTED = '''"""Cites :func:`missing_function`, ``metrics.METRIC_GOALS``,
``config.goals.METRIC_GOALS``, :data:`tendon_walker_env.ENV_ID`,
:mod:`tendon_walker_env.sim.controller`, ``data.ctrl``, ``np.zeros``, ``config.yaml`` and
``controller.SpeedGovernor``."""

LIMIT = 1
"""An attribute docstring citing :data:`LIMIT` and :data:`NO_LIMIT`."""


def walk(model):
    """``model.nu`` is the parameter's; :func:`walk` is this function."""


class Walker:
    """:meth:`go` and ``Walker.speed`` (assigned in ``__init__``) are this class's; so is
    :meth:`stop`, which it lacks."""

    def __init__(self):
        self.speed = 0.0

    def go(self):
        """:meth:`go` again, and ``Walker.speed.real``: not checked after an attribute."""
'''


def test_the_reference_check_reports_exactly_the_names_that_name_nothing(tmp_path, monkeypatch):
    (tmp_path / "planted_docs.py").write_text(PLANTED)
    monkeypatch.syspath_prepend(str(tmp_path))
    found = [entry.split(": ", 1)[1] for entry in unresolved_references(["planted_docs"])]
    assert found == ["missing_function", "metrics.METRIC_GOALS", "NO_LIMIT", "stop"]
