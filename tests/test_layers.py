"""The package's shape, checked on its source: the import contracts in pyproject.toml
([tool.importlinter], run by `lint-imports`), no import cycles, no file over 550 lines, no private
name used across modules, and imports inside functions only for what is slow to import.

The rules here read the source with `ast`; nothing is imported. An import "inside a function" is
any import statement in a function or method body, at any depth (a class body at module level runs
at import time, so it counts as the module's). Each import statement names the most specific
tifluid module it reaches: `from tifluid.x import y` is tifluid.x.y when that is a module, else
tifluid.x; relative imports are resolved the same way.
"""
from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "tifluid"
MAX_LINES = 550
# Imported inside a function only because they are slow to import or start something (Taichi
# starts its runtime, matplotlib its font cache) and many commands never need them. A dotted name
# is that module and its submodules only. Measured with `python -X importtime`, on top of what
# tifluid's CLI has imported already (numpy, scipy.sparse; 2 shared cores, 5 runs):
HEAVY = ("taichi", "manifold3d", "gpytoolbox", "matplotlib",
         "trimesh",  # 0.4-0.6 s (1.3-2 s alone): only mesh files need it, generated meshes don't
         "scipy",  # 0.35 s on top of numpy (scipy.sparse 0.14, scipy.spatial 0.11, scipy.linalg, .special):
                   # `tifluid presets` and the paper's run never need it
         "dask", "distributed", "threadpoolctl", "bokeh",  # Dask's engine: about 1 s (dask alone 0.13 s); only `tifluid sweep` runs it
         )
# The one import made late on purpose: the command's entry point installs its SIGINT/SIGTERM
# handlers first, then imports the CLI (about 1 s), so an interrupt during it is one line, exit 130.
LAUNCHER = ("tifluid.app.launch", "tifluid.app.cli")


def heavy_name(target: str) -> bool:
    """`target` is one of HEAVY or a submodule of one."""
    return any(target == h or target.startswith(h + ".") for h in HEAVY)


@dataclass(frozen=True)
class Import:
    module: str  # the importing module
    target: str  # the module imported: a tifluid module resolved as above, or the dotted external name
    names: tuple  # the names a `from` import binds (their original names), empty for `import x`
    line: int
    lazy: bool  # inside a function


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@cache
def modules() -> dict:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _lazy_nodes(tree) -> set:
    inside = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            inside.update(id(n) for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom)))
    return inside


def _targets(module: str, node) -> list:
    if isinstance(node, ast.Import):
        return [(alias.name, ()) for alias in node.names]
    base = node.module or ""
    if node.level:
        package = module.split(".") if modules()[module].name == "__init__.py" else module.split(".")[:-1]
        package = package[:len(package) - node.level + 1]
        base = ".".join(package + ([base] if base else []))
    out = []
    for alias in node.names:
        sub = f"{base}.{alias.name}"
        out.append((sub, ()) if sub in modules() else (base, (alias.name,)))
    return out


@cache
def imports() -> tuple:
    found = []
    for module, path in modules().items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        lazy = _lazy_nodes(tree)
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target, names in _targets(module, node):
                    found.append(Import(module, target, names, node.lineno, id(node) in lazy))
    return tuple(found)


def internal(target: str) -> bool:
    return target == "tifluid" or target.startswith("tifluid.")


def parents(module: str) -> list:
    """The packages Python imports before `module`: tifluid.a.b -> tifluid, tifluid.a."""
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


@cache
def heavy_modules() -> frozenset:
    """tifluid modules whose import (at module level, through their own module-level imports or
    their parent packages', transitively) imports one of HEAVY."""
    top = {}
    for imp in imports():
        if not imp.lazy:
            top.setdefault(imp.module, set()).add(imp.target)
    heavy = set()
    changed = True
    while changed:
        changed = False
        for module in modules():
            if module in heavy:
                continue
            reached = top.get(module, set()) | set(parents(module))
            if any(heavy_name(t) or t in heavy for t in reached):
                heavy.add(module)
                changed = True
    return frozenset(heavy)


def cycles() -> list:
    """Strongly connected components (more than one module, or a module importing itself) of the
    graph of tifluid imports, lazy ones included."""
    graph = {m: set() for m in modules()}
    for imp in imports():
        if internal(imp.target) and imp.target in graph:
            graph[imp.module].add(imp.target)
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph[v]:
                found.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph)))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def describe(imp: Import) -> str:
    names = f" ({', '.join(imp.names)})" if imp.names else ""
    return f"{modules()[imp.module].relative_to(ROOT)}:{imp.line}: {imp.target}{names}"


# -- the import contracts ------------------------------------------------------------------------

def lint_imports(cwd: Path, *contracts, env=None) -> subprocess.CompletedProcess:
    exe = shutil.which("lint-imports")
    if exe is None:
        pytest.fail("lint-imports not found: install the test extras (pip install -e '.[test]')")
    only = [arg for c in contracts for arg in ("--contract", c)]
    return subprocess.run([exe, "--no-cache", "--no-logo", *only, str(cwd / "pyproject.toml")], cwd=cwd,
                          capture_output=True, text=True, timeout=120, env=env)


def test_the_import_contracts_hold():
    proc = lint_imports(ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr


# (package the probe module goes in, contract it breaks, module it imports, what the report says)
PROBES = [
    # geometry reaching Taichi through another module: the forbidden contract follows the chain
    ("geometry", "no-taichi-below-kernels", "tifluid.kernels.runtime", "tifluid.kernels.runtime -> taichi"),
    ("core", "layers", "tifluid.kernels.runtime", "tifluid.core.probe_ -> tifluid.kernels.runtime"),
    ("models.paper", "models-below-app", "tifluid.app.cli", "tifluid.models.paper.probe_ -> tifluid.app.cli"),
    ("render", "render-without-models", "tifluid.models.registry", "tifluid.render.probe_ -> tifluid.models.registry"),
    ("report", "report-through-registry", "tifluid.models.liquid.flow",
     "tifluid.report.probe_ -> tifluid.models.liquid.flow"),
    ("models.tension", "models", "tifluid.models.liquid", "tifluid.models.tension.probe_ -> tifluid.models.liquid"),
    ("kernels", "facades-for-users", "tifluid.meshes", "tifluid.kernels.probe_ -> tifluid.meshes"),
    # a new module or subpackage must be given a layer
    ("", "layers", "tifluid.core.errors", "- tifluid.probe_\n"),
    ("models", "models", "tifluid.core.errors", "- tifluid.models.probe_\n"),
]


@pytest.mark.parametrize("package, contract, imported, says", PROBES, ids=[f"{c}:{p or 'tifluid'}" for p, c, *_ in PROBES])
def test_a_broken_contract_fails_lint_imports(tmp_path, package, contract, imported, says):
    """lint-imports reads pyproject's contracts and fails on a module that breaks one: here a
    probe module added to a copy of the package."""
    shutil.copytree(PACKAGE, tmp_path / "tifluid", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    probe = tmp_path.joinpath("tifluid", *filter(None, package.split(".")), "probe_.py")
    probe.write_text(f"import {imported}  # noqa: F401\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    where = subprocess.run([sys.executable, "-c", "import tifluid; print(tifluid.__file__)"], cwd=tmp_path,
                           env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert Path(where).parent == tmp_path / "tifluid"  # lint-imports will read the copy
    proc = lint_imports(tmp_path, contract, env=env)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert says in proc.stdout, proc.stdout


def test_every_contract_has_a_probe():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["importlinter"]
    assert {c["id"] for c in config["contracts"]} == {contract for _, contract, *_ in PROBES}


# -- rules read from the source ------------------------------------------------------------------

def test_no_import_cycles():
    found = cycles()
    assert not found, "modules that import each other, round a cycle:\n" + "\n".join(", ".join(c) for c in found)


def test_no_file_over_550_lines():
    long = [f"{p.relative_to(ROOT)}: {n} lines" for p in sorted(PACKAGE.rglob("*.py"))
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES]
    assert not long, f"over {MAX_LINES} lines:\n" + "\n".join(long)


def private_uses() -> list:
    """`from tifluid.x import _y` (relative imports too), and `x._y` where x is a name bound to
    another tifluid module by an import. Dunders (__version__) are public."""
    bad = [describe(imp) for imp in imports() if internal(imp.target) and any(private(n) for n in imp.names)]
    for module, path in modules().items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        bound = {}
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for (target, names), alias in zip(_targets(module, node), node.names):
                    if internal(target) and not names and target != module:
                        as_name = alias.asname or (alias.name if isinstance(node, ast.ImportFrom) else None)
                        if as_name:  # `import tifluid.x.y` binds tifluid, not y: only `as` names count there
                            bound[as_name] = target
        bad += [f"{path.relative_to(ROOT)}:{node.lineno}: {bound[node.value.id]}.{node.attr}"
                for node in ast.walk(tree) if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in bound and private(node.attr)]
    return bad


def test_no_private_name_used_from_another_tifluid_module():
    bad = private_uses()
    assert not bad, "private names of another module:\n" + "\n".join(bad)


def lazy_violations() -> list:
    heavy = heavy_modules()
    return [describe(imp) for imp in imports() if imp.lazy
            and not (heavy_name(imp.target) or (internal(imp.target) and imp.target in heavy))
            and (imp.module, imp.target) != LAUNCHER]


def test_imports_inside_functions_only_for_slow_imports():
    """An import inside a function must import one of HEAVY (or a submodule of one), or a tifluid
    module in heavy_modules(); anything else (the standard library, numpy, the rest of scipy, imageio,
    tqdm, another tifluid module, tifluid_bench) goes at the top of the file, where a cycle or a missing
    dependency shows when the module is imported, not in the middle of a run."""
    bad = lazy_violations()
    assert not bad, "imports inside functions that belong at the top of the file:\n" + "\n".join(bad)


def test_the_source_rules_see_what_they_check(tmp_path):
    """The helpers above on the real tree: every module is found, relative and `from pkg import
    module` imports resolve to modules, and Taichi's importers count as heavy."""
    assert "tifluid.kernels.runtime" in modules() and "tifluid" in modules()
    assert any(imp.module == "tifluid.kernels.runtime" and imp.target == "taichi" for imp in imports())
    assert "tifluid.kernels.runtime" in heavy_modules()
    assert "tifluid.core.errors" not in heavy_modules()
    tree = ast.parse("def f():\n    import os\nclass C:\n    import sys\n")
    lazy = _lazy_nodes(tree)
    kinds = {n.names[0].name: id(n) in lazy for n in ast.walk(tree) if isinstance(n, ast.Import)}
    assert kinds == {"os": True, "sys": False}
