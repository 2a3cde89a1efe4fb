"""The package's layering, checked from the source (see docs/architecture.md).

Every module of `modalctl` is parsed with `ast`; every import in it counts, at
module level or inside a function, relative (``from ..loop import plant``) or
absolute (``import modalctl.loop.plant``), and so does a literal
``importlib.import_module("modalctl...")``. The tests fail on

- an import against the table of allowed imports (naming file, line and rule);
- an import cycle between modules (function-level imports included: a cycle
  hidden in a function still ties the two modules together);
- a package attribute that is both a submodule and another object (so that
  ``import modalctl.x.y as m`` always gives the module);
- ``import modalctl`` pulling in dask, pandas, pyarrow or matplotlib.pyplot.
"""

from __future__ import annotations

import ast
import importlib
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "modalctl"

# The allowed imports: layer -> the layers its modules may import (itself
# included). "facade" is modalctl/__init__.py; nothing inside the package may
# import it. Keep this table and the one in docs/architecture.md the same.
BELOW_PAPER = {"_core", "model", "design", "loop", "excitation", "analysis", "io"}
ALLOWED: dict[str, set[str]] = {
    "_core": {"_core"},
    "model": {"_core", "model"},
    "design": {"_core", "model", "design"},
    "loop": {"_core", "model", "design", "loop"},
    "excitation": {"_core", "excitation"},
    "analysis": {"_core", "model", "design", "loop", "excitation", "analysis"},
    "io": {"_core", "model", "design", "loop", "excitation", "io"},
    "paper": BELOW_PAPER | {"paper"},
    "cli": BELOW_PAPER | {"paper", "cli"},
    "facade": BELOW_PAPER | {"paper", "cli"},
}


@dataclass(frozen=True)
class Import:
    source: str          # importing module, e.g. "modalctl.design.controller"
    target: str          # imported module of modalctl, e.g. "modalctl.loop.plant"
    path: Path
    line: int

    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES: dict[str, Path] = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
PACKAGES = {name for name, p in MODULES.items() if p.name == "__init__.py"}


def layer(module: str) -> str:
    parts = module.split(".")
    return "facade" if len(parts) == 1 else parts[1]


def _resolve_relative(source: str, level: int, module: str | None) -> str:
    # The package a relative import is relative to: the module's own package
    # for an __init__.py, its parent otherwise.
    base = source.split(".")
    if source not in PACKAGES:
        base = base[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def _targets(source: str, node: ast.AST) -> list[str]:
    """The modalctl modules an import node loads (a submodule if the imported
    name is one, else the module or package named in the statement)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "modalctl"]
    if isinstance(node, ast.ImportFrom):
        base = (_resolve_relative(source, node.level, node.module) if node.level
                else node.module or "")
        if base.split(".")[0] != "modalctl":
            return []
        out = []
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            out.append(sub if sub in MODULES else base)
        return out
    if (isinstance(node, ast.Call) and node.args
            and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
            and (getattr(node.func, "attr", None) == "import_module"
                 or getattr(node.func, "id", None) in {"import_module", "__import__"})):
        name = node.args[0].value
        return [name] if name.split(".")[0] == "modalctl" else []
    return []


def imports_of(source: str) -> list[Import]:
    path = MODULES[source]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    return [Import(source, target, path, node.lineno)
            for node in ast.walk(tree) for target in _targets(source, node)]


ALL_IMPORTS = [imp for mod in MODULES for imp in imports_of(mod)]


def test_the_parser_sees_relative_absolute_and_function_level_imports():
    """A check that the walker finds what the layer tests rely on."""
    found = {(imp.source, imp.target) for imp in ALL_IMPORTS}
    assert ("modalctl", "modalctl.design.imsc") in found                      # from .design.imsc
    assert ("modalctl.paper.tables", "modalctl.paper.examples") in found       # from . import x
    assert ("modalctl.cli", "modalctl.paper.report") in found                 # inside a function
    assert ("modalctl.model.identify", "modalctl._core.validation") in found  # from .._core import
    src = "def f():\n    import modalctl.loop.plant\n    from modalctl.io import persistence\n"
    tree = ast.parse(src)
    got = [t for node in ast.walk(tree) for t in _targets("modalctl.design.controller", node)]
    assert got == ["modalctl.loop.plant", "modalctl.io.persistence"]


def test_every_module_has_a_layer():
    unknown = sorted(m for m in MODULES if layer(m) not in ALLOWED)
    assert not unknown, f"modules outside every layer of docs/architecture.md: {unknown}"


def test_the_table_is_the_one_in_the_docs():
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    section = text.split("## Allowed imports", 1)[1].split("\n## ", 1)[0]
    documented = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 2 or not cells[0].startswith("`"):
            continue
        name = re.match(r"`([^`]+)`", cells[0]).group(1)
        own = {name} if name != "facade" else set()   # a layer may import itself
        documented[name] = set(re.findall(r"`([^`]+)`", cells[1])) | own
    assert documented == ALLOWED


def test_imports_follow_the_layer_table():
    bad = []
    for imp in ALL_IMPORTS:
        src, dst = layer(imp.source), layer(imp.target)
        if imp.target == "modalctl":
            bad.append(f"{imp.where()}: {imp.source} imports the facade `modalctl` itself "
                       "(import the module that defines the name instead)")
        elif dst not in ALLOWED[src]:
            bad.append(f"{imp.where()}: {imp.source} imports {imp.target}: layer '{src}' "
                       f"may import only {sorted(ALLOWED[src])}, not '{dst}'")
        elif imp.target not in MODULES:
            bad.append(f"{imp.where()}: {imp.source} imports {imp.target}, which does not exist")
    if bad:
        pytest.fail("imports against the layer table:\n" + "\n".join(bad), pytrace=False)


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (or a self-import)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in edges.get(v, ()):
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_cycle_finder_finds_cycles():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    edges: dict[str, set[str]] = {m: set() for m in MODULES}
    where: dict[tuple[str, str], str] = {}
    for imp in ALL_IMPORTS:
        if imp.target in MODULES:
            edges[imp.source].add(imp.target)
            where.setdefault((imp.source, imp.target), imp.where())
    messages = []
    for comp in _cycles(edges):
        links = [f"  {where[(a, b)]}: {a} -> {b}"
                 for a in comp for b in sorted(edges[a]) if b in comp]
        messages.append(f"cycle between {comp}:\n" + "\n".join(links))
    if messages:
        pytest.fail("import cycles:\n" + "\n".join(messages), pytrace=False)


def _bound_names(tree: ast.Module) -> dict[str, int]:
    """Names a module binds at its top level, with their lines."""
    names: dict[str, int] = {}
    for node in tree.body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            for alias in node.names:
                names[(alias.asname or alias.name).split(".")[0]] = node.lineno
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names[node.name] = node.lineno
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                for n in ast.walk(t):
                    if isinstance(n, ast.Name):
                        names[n.id] = node.lineno
    return names


def test_no_package_attribute_is_both_a_submodule_and_an_object_statically():
    bad = []
    for pkg in sorted(PACKAGES):
        path = MODULES[pkg]
        bound = _bound_names(ast.parse(path.read_text(encoding="utf-8")))
        for sub in sorted(m for m in MODULES if m.rpartition(".")[0] == pkg):
            short = sub.rpartition(".")[2]
            if short not in bound:
                continue
            # `from . import sub` binds the submodule itself: that is fine.
            tree = ast.parse(path.read_text(encoding="utf-8"))
            is_module = any(isinstance(n, ast.ImportFrom)
                            and _resolve_relative(pkg, n.level, n.module) == pkg
                            and any(a.name == short and (a.asname or a.name) == short
                                    for a in n.names)
                            for n in tree.body if isinstance(n, ast.ImportFrom) and n.level)
            if not is_module:
                bad.append(f"{path.relative_to(ROOT)}:{bound[short]}: {pkg}.{short} is a "
                           "submodule and the package binds another object to that name")
    if bad:
        pytest.fail("\n".join(bad), pytrace=False)


def test_no_package_attribute_is_both_a_submodule_and_an_object_at_run_time():
    for name in MODULES:
        importlib.import_module(name)
    bad = []
    for sub in sorted(MODULES):
        parent, _, short = sub.rpartition(".")
        if not parent:
            continue
        attr = getattr(sys.modules[parent], short, None)
        if attr is not sys.modules[sub]:
            bad.append(f"{parent}.{short} is {attr!r}, not the submodule {sub}")
    if bad:
        pytest.fail("\n".join(bad), pytrace=False)


def _fresh_python(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_import_modalctl_does_not_import_heavy_dependencies():
    code = ("import sys, modalctl\n"
            "heavy = ('dask', 'pandas', 'pyarrow')\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & set(heavy)))")
    assert _fresh_python(code) == "[]", "import modalctl imported these"


def test_import_modalctl_does_not_import_pyplot_itself():
    # python-control 0.10 imports pyplot itself (control.timeplot), so it is
    # imported first and then forgotten: only an import by modalctl brings
    # it back into sys.modules. Every module is imported, the CLI included.
    modules = ", ".join(sorted(MODULES))
    code = ("import sys, control\n"
            "sys.modules.pop('matplotlib.pyplot', None)\n"
            f"import {modules}\n"
            "print('matplotlib.pyplot' in sys.modules)")
    assert _fresh_python(code) == "False"


def test_lint_configuration_is_in_pyproject_the_test_extra_and_ci():
    import tomllib
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    lint = project["tool"]["ruff"]["lint"]
    assert {"F", "E9", "C90"} <= set(lint["select"])
    assert lint["mccabe"]["max-complexity"] == 15
    assert any(req.startswith("ruff") for req in project["project"]["optional-dependencies"]["test"])
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert ".venv/bin/ruff check modalctl tests benchmarks" in ci


def test_the_code_passes_ruff():
    ruff = pytest.importorskip("ruff", reason="ruff (of the test extra) is not installed")
    from ruff.__main__ import find_ruff_bin
    del ruff
    out = subprocess.run([find_ruff_bin(), "check", "--no-cache", "modalctl", "tests",
                          "benchmarks"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr


def _resolves(dotted: str) -> bool:
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
            break
        except ImportError:
            continue
    for part in parts[i:]:
        if not hasattr(obj, part):
            return False
        obj = getattr(obj, part)
    return True


def test_dotted_names_in_docstrings_and_docs_exist():
    """A module move leaves no stale ``modalctl.x.y`` in the package's text or the docs
    (CHANGELOG.md names the old paths on purpose)."""
    pattern = re.compile(r"(?<![\w.])(modalctl(?:\.[A-Za-z_]\w*)+)")
    texts = list(MODULES.values()) + sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
    bad = [f"{path.relative_to(ROOT)}:{lineno}: {m.group(1)}"
           for path in texts
           for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
           for m in pattern.finditer(line) if not _resolves(m.group(1))]
    if bad:
        pytest.fail("names that do not exist:\n" + "\n".join(bad), pytrace=False)


# Tests use the public facade (`modalctl.x`). A test that reaches a private
# name on purpose (a `_`-prefixed module such as modalctl._core, or a
# `_`-prefixed object) says why with this marker, on the import's line or
# the line above it.
INTERNAL_MARKER = "# internal:"


def _is_private(dotted: str) -> bool:
    return any(part.startswith("_") and not (part.startswith("__") and part.endswith("__"))
               for part in dotted.split("."))


def unmarked_private_imports(source: str) -> list[tuple[int, str]]:
    """(line, dotted name) of each private modalctl name `source` imports
    without INTERNAL_MARKER on the statement's lines or the line above."""
    lines = source.splitlines()
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and (getattr(node.func, "attr", None) == "import_module"
                   or getattr(node.func, "id", None) == "import_module")):
            names = [node.args[0].value]
        else:
            continue
        private = [n for n in names if (n == "modalctl" or n.startswith("modalctl."))
                   and _is_private(n)]
        span = lines[max(node.lineno - 2, 0):node.end_lineno]
        if private and not any(INTERNAL_MARKER in line for line in span):
            found.append((node.lineno, private[-1]))
    return sorted(set(found))


def test_the_private_import_finder_sees_every_form():
    src = ("from modalctl._core.exceptions import DesignError\n"
           "import modalctl._core.signals\n"
           "from modalctl.io.persistence import (FORMAT_NAME,\n    _write_archive)\n"
           "def f():\n    importlib.import_module('modalctl._core.config')\n"
           "# internal: marked on the line above\nfrom modalctl._core import signals\n"
           "from modalctl.analysis.spillover import _psd  # internal: marked on the line\n"
           "from modalctl import __version__, imsc\nfrom modalctl.loop import kernels\n"
           "from control._x import y\n")
    assert unmarked_private_imports(src) == [
        (1, "modalctl._core.exceptions.DesignError"), (2, "modalctl._core.signals"),
        (3, "modalctl.io.persistence._write_archive"), (6, "modalctl._core.config")]


def test_tests_import_private_names_only_with_a_reason():
    """A test file imports a private modalctl name only with an `# internal:`
    comment saying why (the public facade is the default)."""
    bad = [f"tests/{path.name}:{line}: {name}"
           for path in sorted((ROOT / "tests").glob("*.py"))
           for line, name in unmarked_private_imports(path.read_text(encoding="utf-8"))]
    if bad:
        pytest.fail(f"private modalctl names imported without a {INTERNAL_MARKER!r} comment "
                    "(use the facade, or say why on the line or the line above):\n"
                    + "\n".join(bad), pytrace=False)
