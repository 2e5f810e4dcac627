"""The package's layers and the direction of their imports.

Order, lowest first: model (with safety) -> hardware -> recording -> analysis -> design -> nodes
-> cli (and the package root ``csea_ros`` / ``csea_ros.paths`` below all of them).  ``safety``
is a folder of the model layer: the supervisor uses the controller's model, and the in-process
loop (``model.simulation``) runs the supervisor.  A module may import its own
layer and the layers below it, never one above (a back-edge).  ``nodes`` sits above
``recording`` and ``analysis`` because the recorder and replay nodes are rclpy shells around
their ROS-free MCAP writing and reading libraries; ``cli`` starts and analyses the graph.

Checked on the source with :mod:`ast` (every ``import`` and ``from ... import`` anywhere in a
module, inside functions too, relative ones resolved), so it needs no ROS and sees imports that
a run would only reach on one code path:
- no back-edge between layers;
- no private name (``_x``) imported from another layer: what another layer uses has a public name;
- the ROS client library (rclpy, rcl_interfaces, the generated message packages) only in
  ``nodes``: everything else runs without ROS;
- every folder of the package is a layer of the order, every executable's module is in ``nodes``
  or ``cli``.
A self-test runs the checker on a small package with one of each defect.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'csea_ros'
LAYERS = ('model', 'hardware', 'recording', 'analysis', 'design', 'nodes', 'cli')
# folders that belong to a layer of the order without being its name
SAME_LAYER = {'safety': 'model', 'gait': 'model'}
FOLDERS = (*LAYERS, *SAME_LAYER)
ROS_FREE = tuple(f for f in FOLDERS if SAME_LAYER.get(f, f) not in ('nodes', 'cli'))
# Importable from every layer: the package root and its path helpers.
BASE = -1
ROS_CLIENT_ROOTS = ('rclpy', 'rcl_interfaces', 'rosidl_runtime_py', 'builtin_interfaces')


def _is_ros_client(module: str) -> bool:
    top = module.split('.')[0]
    return top in ROS_CLIENT_ROOTS or top.endswith(('_msgs', '_srvs'))


def _module_name(path: Path, package_dir: Path) -> str:
    rel = path.relative_to(package_dir.parent).with_suffix('')
    parts = list(rel.parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def _layer_index(module: str, package: str) -> int | None:
    """Index in LAYERS; BASE for the package root and its top-level modules (``paths``);
    None for a module outside the package."""
    parts = module.split('.')
    if parts[0] != package:
        return None
    if len(parts) == 1 or parts[1] not in FOLDERS:
        return BASE
    return LAYERS.index(SAME_LAYER.get(parts[1], parts[1]))


def _imports(path: Path, module: str) -> list[tuple[int, str, list[str]]]:
    """(line, imported module, imported names) of every import statement of a file."""
    is_pkg = path.name == '__init__.py'
    package_parts = module.split('.') if is_pkg else module.split('.')[:-1]
    out: list[tuple[int, str, list[str]]] = []
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), str(path))):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, alias.name, []) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package_parts[:len(package_parts) - (node.level - 1)]
                target = '.'.join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ''
            out.append((node.lineno, target, [alias.name for alias in node.names]))
    return out


def layer_violations(package_dir: Path) -> list[str]:
    """Every breach of the layer rules in the package at ``package_dir``, one line each."""
    package = package_dir.name
    found: list[str] = []
    for sub in sorted(p for p in package_dir.iterdir()
                      if p.is_dir() and (p / '__init__.py').is_file()):
        if sub.name not in FOLDERS:
            found.append(f'{package}.{sub.name}: a folder that is not a layer of {LAYERS}')
    for path in sorted(package_dir.rglob('*.py')):
        module = _module_name(path, package_dir)
        own = _layer_index(module, package)
        assert own is not None
        own_name = 'base' if own == BASE else LAYERS[own]
        for line, target, names in _imports(path, module):
            where = f'{path.relative_to(package_dir.parent)}:{line}'
            if _is_ros_client(target) and own_name != 'nodes':
                found.append(f'{where}: {own_name} imports the ROS client library ({target})')
            # `from csea_ros import cli` imports the layer cli: judge each name as a submodule too
            targets = [target] + [f'{target}.{n}' for n in names] if target == package \
                else [target]
            for t in targets:
                other = _layer_index(t, package)
                if other is not None and other > own:
                    found.append(f'{where}: {own_name} imports {t} ({LAYERS[other]}, a layer '
                                 'above)')
            other = _layer_index(target, package)
            if other is not None and other != own and other != BASE:
                private = [n for n in names if n.startswith('_') and not n.startswith('__')]
                if private:
                    found.append(f'{where}: {own_name} imports private {", ".join(private)} '
                                 f'from {target} ({LAYERS[other]})')
    return found


def test_layer_order_holds_over_every_import():
    assert layer_violations(PACKAGE) == []


def _write(root: Path, rel: str, text: str = '') -> None:
    path = root / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding='utf-8')


def test_checker_finds_each_kind_of_breach(tmp_path: Path):
    pkg = tmp_path / 'csea_ros'
    for init in ('', 'model/', 'hardware/', 'analysis/', 'nodes/', 'cli/', 'extras/'):
        _write(pkg, f'{init}__init__.py')
    _write(pkg, 'paths.py', 'import os\n')
    _write(pkg, 'model/a.py', 'from .. import paths\n\n'
                              'def f():\n    from ..cli.run import main  # lazy back-edge\n')
    _write(pkg, 'analysis/b.py', 'import csea_ros.nodes.common\nfrom ..model import a\n')
    _write(pkg, 'analysis/c.py', 'from csea_ros import cli, model\n')
    _write(pkg, 'cli/d.py', 'from ..model.a import _private, public\nfrom ..nodes import e\n')
    _write(pkg, 'hardware/f.py', 'import rclpy\nfrom sensor_msgs.msg import Imu\n')
    _write(pkg, 'nodes/e.py', 'import rclpy\nfrom ..analysis import b\nfrom .g import _same\n')
    got = layer_violations(pkg)
    expected = [
        "csea_ros.extras: a folder that is not a layer",
        'csea_ros/analysis/b.py:1: analysis imports csea_ros.nodes.common (nodes, a layer above)',
        'csea_ros/analysis/c.py:1: analysis imports csea_ros.cli (cli, a layer above)',
        'csea_ros/cli/d.py:1: cli imports private _private from csea_ros.model.a (model)',
        'csea_ros/hardware/f.py:1: hardware imports the ROS client library (rclpy)',
        'csea_ros/hardware/f.py:2: hardware imports the ROS client library (sensor_msgs.msg)',
        'csea_ros/model/a.py:4: model imports csea_ros.cli.run (cli, a layer above)',
    ]
    assert len(got) == len(expected), got
    for want in expected:
        assert any(g.startswith(want) for g in got), (want, got)


def _executables() -> dict[str, str]:
    tree = ast.parse((ROOT / 'setup.py').read_text(encoding='utf-8'))
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'EXECUTABLES':
            return ast.literal_eval(node.value)
    raise AssertionError('setup.py has no EXECUTABLES table')


def test_every_executable_is_a_node_or_a_command():
    exes = _executables()
    assert exes
    for name, target in exes.items():
        module = target.split(':')[0]
        assert module.split('.')[1] in ('nodes', 'cli'), (name, target)
        layer = module.split('.')[1]
        path = ROOT / (module.replace('.', '/') + '.py')
        assert path.is_file(), (name, target)
        imports = [t for _, t, _ in _imports(path, module)]
        uses_ros = any(_is_ros_client(t) for t in imports)
        # a node is what needs rclpy (itself, or through the node plumbing: the container); a
        # command (cli) that needs it would be a node in disguise
        if layer == 'nodes':
            assert uses_ros or any(t.startswith('csea_ros.nodes.') for t in imports), \
                (name, target)
        else:
            assert not uses_ros, (name, target)


def test_ros_free_layers_import_without_rclpy_at_run_time():
    """The static check above misses imports made by a third-party module: import every module
    of the ROS-free layers (and csea-sim, csea-analyze, csea-design) and look at sys.modules."""
    modules = sorted(_module_name(p, PACKAGE) for layer in ROS_FREE
                     for p in (PACKAGE / layer).rglob('*.py'))
    modules += ['csea_ros.cli.sim', 'csea_ros.cli.analyze', 'csea_ros.cli.design']
    code = ('import importlib, sys\n'
            f'for m in {modules!r}:\n'
            '    importlib.import_module(m)\n'
            'bad = sorted(m for m in sys.modules if m == "rclpy" or m.startswith("rclpy."))\n'
            'print(bad)\n'
            'sys.exit(1 if bad else 0)\n')
    r = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True, text=True,
                       timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
