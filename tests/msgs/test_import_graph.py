"""The import graph of src/: no cycle between modules, no package importing a higher one.

Every ``import`` and ``from ... import`` of every module counts, wherever it stands: a
function-local import that closes a cycle is still a cycle (it only moves the failure from
import time to the first call). Layers, lowest first: msgs_py < sim < observer < controller <
bringup; a package may import only itself and those below it (docs/architecture.md).
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / 'src'
LAYERS = ('flexbeam_msgs_py', 'flexbeam_sim', 'flexbeam_observer', 'flexbeam_controller',
          'flexbeam_bringup')


def module_files() -> dict[str, Path]:
    """Dotted module name → file, for every module of the five packages."""
    modules = {}
    for pkg in LAYERS:
        for path in sorted((SRC / pkg / pkg).rglob('*.py')):
            parts = path.relative_to(SRC / pkg).with_suffix('').parts
            modules['.'.join(parts[:-1] if parts[-1] == '__init__' else parts)] = path
    return modules


def imported_names(name: str, path: Path) -> set[str]:
    """Absolute dotted names a module imports (relative imports resolved), anywhere in it."""
    package = name if path.name == '__init__.py' else name.rpartition('.')[0]
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                anchor = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join([*anchor, base] if base else anchor)
            # `from a import b` imports a, and a.b if b is a module.
            names.add(base)
            names.update(f'{base}.{alias.name}' for alias in node.names)
    return names


def import_graph() -> dict[str, set[str]]:
    """Module → the flexbeam modules it imports (a name resolves to its longest module)."""
    modules = module_files()
    graph = {}
    for name, path in modules.items():
        edges = set()
        for imported in imported_names(name, path):
            while imported and imported not in modules:
                imported = imported.rpartition('.')[0]
            if imported and imported != name:
                edges.add(imported)
        graph[name] = edges
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for succ in sorted(graph[node]):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_graph_sees_every_package_and_their_imports() -> None:
    graph = import_graph()
    assert {name.split('.')[0] for name in graph} == set(LAYERS)
    # A function-local import is an edge (cli.py imports the design tools only when asked).
    assert 'flexbeam_controller.design.poles' in graph['flexbeam_controller.cli']
    assert 'flexbeam_sim.model' in graph['flexbeam_controller.controller']


def test_cycles_finds_a_cycle_through_a_function_local_import() -> None:
    # The check itself: the controller ↔ damping_design cycle this test was written against.
    graph = {'a.controller': {'a.design'}, 'a.design': {'a.controller', 'a.model'},
             'a.model': set()}
    assert cycles(graph) == [['a.controller', 'a.design']]


def test_no_module_imports_one_that_imports_it_back() -> None:
    assert cycles(import_graph()) == []


@pytest.mark.parametrize('pkg', LAYERS)
def test_no_package_imports_a_higher_one(pkg: str) -> None:
    higher = set(LAYERS[LAYERS.index(pkg) + 1:])
    offenders = sorted(f'{name} imports {target}'
                       for name, targets in import_graph().items() if name.split('.')[0] == pkg
                       for target in targets if target.split('.')[0] in higher)
    assert offenders == []
