"""The package's layering, checked on the source: each folder imports only the folders
below it in README's layout (absolute, ``from quad_psmc import x`` and relative imports alike),
ROS packages only in ros/ and nodes/, no import of the package inside a function unless its line
says why (lazy third-party imports such as matplotlib or dask are allowed: they keep start-up
short), no function longer than 80 lines."""
import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / 'src' / 'quad_psmc' / 'quad_psmc'
#: the layout of README.md, lowest first: a folder may import the folders before it
LAYERS = ['core', 'controllers', 'io', 'analysis', 'campaign', 'tuning', 'envelope', 'study', 'ros', 'live', 'nodes',
          'cli']
ROS_LAYERS = {'ros', 'nodes'}
ROS_PACKAGES = {'rclpy', 'builtin_interfaces', 'std_msgs', 'geometry_msgs', 'diagnostic_msgs', 'sensor_msgs',
                'nav_msgs', 'rcl_interfaces', 'rosgraph_msgs', 'rosbag2_py', 'ament_index_python', 'rmw'}
MAX_FUNCTION_LINES = 80


def _modules():
    return sorted(p for p in PKG.rglob('*.py') if p.name != '__init__.py' or p.parent != PKG)


def _layer(path: Path) -> str:
    return path.relative_to(PKG).parts[0] if len(path.relative_to(PKG).parts) > 1 else ''


def _imports(tree, path: Path):
    """(absolute module imported, node, at the top level) for every import in the tree; relative
    imports are resolved against ``path``, ``from quad_psmc import x`` gives ``quad_psmc.x``."""
    top = set(map(id, tree.body))
    here = ['quad_psmc', *path.relative_to(PKG).with_suffix('').parts]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parent = here[:len(here) - node.level]
                base = '.'.join(parent + ([base] if base else []))
            names = [f'{base}.{a.name}' for a in node.names] if base == 'quad_psmc' else [base]
            for name in names:
                yield name, node, id(node) in top
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node, id(node) in top


def test_the_layout_lists_every_folder():
    folders = {p.name for p in PKG.iterdir() if p.is_dir() and p.name != '__pycache__'}
    assert folders == set(LAYERS)


@pytest.mark.parametrize('path', _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_imports_go_down_the_layers(path):
    layer = _layer(path)
    lines = path.read_text().splitlines()
    tree = ast.parse('\n'.join(lines))
    for name, node, at_top in _imports(tree, path):
        where = f'{path.relative_to(PKG)}:{node.lineno}'
        if name.split('.')[0] in ROS_PACKAGES or name.startswith('rosidl'):
            assert layer in ROS_LAYERS, f'{where}: {name} imported outside ros/ and nodes/'
        if not name.startswith('quad_psmc.'):
            continue
        target = name.split('.')[1]
        if layer and target in LAYERS and target != layer:
            assert LAYERS.index(target) < LAYERS.index(layer), f'{where}: {layer}/ imports {target}/ (above it)'
        assert at_top or 'only when' in lines[node.lineno - 1], \
            f'{where}: import inside a function without a "... only when ..." reason'


@pytest.mark.parametrize('path', _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_no_function_is_longer_than_80_lines(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            n = node.end_lineno - node.lineno + 1
            assert n <= MAX_FUNCTION_LINES, f'{path.relative_to(PKG)}:{node.lineno} {node.name} has {n} lines'


def _module_name(path: Path) -> str:
    parts = ['quad_psmc', *path.relative_to(PKG).with_suffix('').parts]
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def test_no_private_name_is_imported_from_another_module():
    for path in _modules():
        for name, node, _ in _imports(ast.parse(path.read_text()), path):
            if name.startswith('quad_psmc.') and isinstance(node, ast.ImportFrom):
                leaf = name.rsplit('.', 1)[-1] if node.module == 'quad_psmc' else None
                for a in node.names:
                    assert not a.name.startswith('_') and not (leaf or '').startswith('_'), \
                        f'{path.relative_to(PKG)}:{node.lineno} imports the private {a.name} of {node.module}'


def find_cycle(graph: dict) -> list | None:
    """A cycle of ``graph`` ({node: set of nodes}) as a path that ends where it starts, or None."""
    state = {}

    def visit(m, trail):
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                return trail[trail.index(d):] + [d]
            if d not in state:
                found = visit(d, trail + [d])
                if found:
                    return found
        state[m] = 2
        return None
    for m in sorted(graph):
        if m not in state:
            found = visit(m, [m])
            if found:
                return found
    return None


def test_find_cycle_finds_cycles():
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': set()}) is None
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']


def test_the_module_import_graph_has_no_cycle():
    """Imports at module level (a lazy import inside a function is not part of the graph)."""
    graph = {}
    known = {_module_name(p) for p in _modules()} | {'quad_psmc'}
    for path in _modules():
        deps = set()
        for name, _node, at_top in _imports(ast.parse(path.read_text()), path):
            if not at_top:
                continue
            while name and name not in known:
                name = name.rpartition('.')[0]
            if name and name != _module_name(path):
                deps.add(name)
        graph[_module_name(path)] = deps
    assert find_cycle(graph) is None, ' -> '.join(find_cycle(graph))


def test_no_code_or_doc_names_a_tracker_issue():
    """A reader has no tracker: say what, not which issue (generated benchmark outputs included)."""
    import re
    root = PKG.parents[2]
    files = [*root.joinpath('src').rglob('*.py'), *root.joinpath('test').rglob('*.py'),
             *root.joinpath('docs').rglob('*.md'), *root.joinpath('docs').rglob('*.txt'),
             *root.joinpath('tools').rglob('*.py'), root / 'README.md']
    hits = [f'{f.relative_to(root)}:{i}' for f in files for i, line in enumerate(f.read_text().splitlines(), 1)
            if re.search(r'\b[Ii]ssues? #?[0-9]+', line) and f.name != 'test_layout.py']
    assert not hits, hits[:10]
