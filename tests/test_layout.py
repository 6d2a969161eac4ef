# The layout rules of the package (README, "Map of the code"): modules of at most 500 lines,
# no import cycle between modules, pure-UFL forms, a documented __init__ per package, and only
# the packages and the ground modules at the top of fsi_dlm/. The layered contract itself
# (which package may import which) is import-linter's (`lint-imports`, run by `make lint`);
# test_layers_contract_matches_the_packages checks that it names every package.
#
# Pure static checks of the source files (no MPI collective): the same on every rank.

import ast
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fsi_dlm"
FORMS = ROOT / "forms"
MAX_LINES = 500
#: The modules allowed at the top of fsi_dlm/ besides the packages.
TOP_LEVEL = {"__init__.py", "__main__.py", "errors.py", "timing.py", "petsc_garbage.py"}


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for fsi_dlm (with fsi_dlm.forms from forms/)."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    for path in sorted(FORMS.glob("*.py")):
        name = "fsi_dlm.forms" if path.stem == "__init__" else f"fsi_dlm.forms.{path.stem}"
        out[name] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The fsi_dlm modules that ``name`` imports, at any level (function bodies included)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("fsi_dlm"))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if not module.startswith("fsi_dlm"):
                continue
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                found.add(sub if sub in MODULES else module)
    return {m for m in found if m in MODULES and m != name}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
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
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


@pytest.mark.parametrize("name", sorted(MODULES))
def test_module_at_most_500_lines(name):
    lines = len(MODULES[name].read_text().splitlines())
    assert lines <= MAX_LINES, f"{MODULES[name].relative_to(ROOT)}: {lines} lines > {MAX_LINES}"


def test_no_import_cycle():
    graph = {name: _imports(name, path) for name, path in MODULES.items()}
    assert _cycles(graph) == []


def test_cycle_finder_finds_a_cycle():
    # the checker itself: a -> b -> c -> a is found, d -> a is not part of it
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]


def test_forms_are_pure_ufl():
    allowed_roots = {"ufl", "basix", "fsi_dlm", "math", "collections", "typing", "dataclasses"}
    for path in sorted(FORMS.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                roots = {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and not node.level:
                roots = {(node.module or "").split(".")[0]}
            else:
                continue
            assert roots <= allowed_roots, f"{path.name} imports {roots - allowed_roots}"


def test_top_level_holds_the_packages_and_the_ground_modules():
    files = {p.name for p in PACKAGE.iterdir() if p.is_file() and p.suffix == ".py"}
    assert files == TOP_LEVEL
    packages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    assert {"cli", "engine", "physics", "problems", "reference", "studies"} <= packages


@pytest.mark.parametrize(
    "package", sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists())
)
def test_package_docstring_says_what_it_holds_and_may_import(package):
    doc = ast.get_docstring(ast.parse((PACKAGE / package / "__init__.py").read_text()))
    assert doc and "May import" in doc, f"fsi_dlm/{package}/__init__.py"


def test_layers_contract_matches_the_packages():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    (layers,) = [c for c in config["contracts"] if c["type"] == "layers"]
    named = {m.strip() for layer in layers["layers"] for m in layer.split("|")}
    packages = {f"fsi_dlm.{p.name}" for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    ground = {f"fsi_dlm.{f[:-3]}" for f in TOP_LEVEL - {"__init__.py", "__main__.py"}}
    assert named == packages | ground


def test_pyproject_lists_every_package():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = {".".join(p.parent.relative_to(ROOT).parts) for p in PACKAGE.rglob("__init__.py")}
    assert set(config["packages"]) == packages | {"fsi_dlm.forms"}
    assert config["package-dir"]["fsi_dlm.forms"] == "forms"
