"""The package's imports run one way: the layers its docstring documents, no cycle.

Every import statement counts, a lazy one inside a function too: a cycle that
only closes at run time is still a cycle for a reader.
"""

import ast
import re
from pathlib import Path

import pytest

import locustjump

PACKAGE = Path(locustjump.__file__).parent


def documented_layers(doc: str) -> dict[str, int]:
    """{top-level module: layer number} from lines like '  3. controllers, runs: why'."""
    layers = {}
    for number, names in re.findall(r"^\s+(\d+)\.\s+([a-z_]+(?:,\s*[a-z_]+)*)\s*:", doc, flags=re.M):
        for name in names.split(","):
            layers[name.strip()] = int(number)
    return layers


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def resolve(name: str) -> str:
    """The most specific module of the package that `name` names."""
    while name != "locustjump":
        rel = Path(*name.split(".")[1:])
        if (PACKAGE / rel).with_suffix(".py").exists() or (PACKAGE / rel / "__init__.py").exists():
            return name
        name = name.rsplit(".", 1)[0]
    return name


def imports_of(path: Path, source: str | None = None) -> set[str]:
    """The package's modules that a file (or `source`, read as that file) imports, anywhere in it."""
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(source or path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found |= {resolve(a.name) for a in node.names if a.name.split(".")[0] == "locustjump"}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the file's package upward
                base = ".".join(
                    package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else [])
                )
            if base.split(".")[0] != "locustjump":
                continue
            found |= {resolve(f"{base}.{a.name}") for a in node.names}
    found.discard(here)
    return found


def graph() -> dict[str, set[str]]:
    return {module_name(p): imports_of(p) for p in sorted(PACKAGE.rglob("*.py"))}


def layer_of(module: str, layers: dict[str, int]) -> int:
    parts = module.split(".")
    return 1 if len(parts) == 1 else layers[parts[1]]  # the package root (__version__, gl) is ground


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m):
        state[m] = 1
        path.append(m)
        for n in sorted(edges.get(m, ())):
            if state.get(n) == 1:
                return path[path.index(n) :] + [n]
            if n not in state and (found := visit(n)):
                return found
        state[m] = 2
        path.pop()
        return None

    for m in sorted(edges):
        if m not in state and (found := visit(m)):
            return found
    return None


LAYERS = documented_layers(locustjump.__doc__)


def test_the_docstring_documents_every_module():
    tops = {module_name(p).split(".")[1] for p in PACKAGE.rglob("*.py") if module_name(p) != "locustjump"}
    assert tops, "no modules found"
    assert tops == set(LAYERS), f"undocumented: {sorted(tops - set(LAYERS))}; gone: {sorted(set(LAYERS) - tops)}"


def test_no_module_imports_a_higher_layer():
    upward = [
        f"{m} (layer {layer_of(m, LAYERS)}) imports {n} (layer {layer_of(n, LAYERS)})"
        for m, targets in graph().items()
        for n in targets
        if layer_of(n, LAYERS) > layer_of(m, LAYERS)
    ]
    assert not upward, "\n".join(upward)


def test_the_imports_have_no_cycle():
    cycle = find_cycle(graph())
    assert cycle is None, " -> ".join(cycle)


# ----- the checker itself, on hand-made cases ------------------------------------------------


def test_the_checker_finds_a_cycle_and_passes_a_chain():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_checker_sees_lazy_aliased_and_relative_imports():
    src = (
        "import numpy\nfrom locustjump import config as c, __version__\n\n"
        "def f():\n    from locustjump.backends.batch import BatchBackend\n    import locustjump.train\n"
        "    from . import reference\n    from ..optim import rcga\n"
    )
    got = imports_of(PACKAGE / "backends" / "batch.py", src)  # a real file: its place resolves the relative imports
    assert got == {
        "locustjump",
        "locustjump.config",
        "locustjump.train",
        "locustjump.backends.reference",
        "locustjump.optim.rcga",
    }


@pytest.mark.parametrize(
    "line, expect", [("  3. controllers, runs: why", {"controllers": 3, "runs": 3}), ("  7. cli: thin", {"cli": 7})]
)
def test_the_docstring_parser(line, expect):
    assert documented_layers(f"Layers\n{line}\n") == expect
