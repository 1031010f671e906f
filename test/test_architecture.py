"""The layer rule of docs/architecture.md, read off the code: every import points down.

Each module's imports are read from its syntax tree (module level and inside
functions alike), so an import added anywhere is checked.
"""

import ast
import os
from pathlib import Path
import re
import subprocess
import sys

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / 'npam_ros'

ALLOWED = {
    'core': {'core'},
    'models': {'core', 'models'},
    'io': {'core', 'io'},
    'estimator': {'core', 'models', 'estimator'},
    'analysis': {'core', 'models', 'io', 'estimator', 'analysis'},
    'cfd': {'core', 'models', 'io', 'estimator', 'analysis', 'cfd'},
    'ros': {'core', 'models', 'io', 'estimator', 'ros'},
    'cli': {'core', 'models', 'io', 'estimator', 'analysis', 'cfd', 'ros', 'cli'},
}
"""Layer → the layers its modules may import (docs/architecture.md)."""
ROS_PACKAGES = {'rclpy', 'rcl_interfaces', 'rosidl_runtime_py', 'ament_index_python',
                'builtin_interfaces', 'std_msgs', 'sensor_msgs', 'geometry_msgs',
                'diagnostic_msgs', 'rosgraph_msgs'}
"""ROS Python packages: imported by the ``ros`` layer only."""
PRIVATE_RCLPY = re.compile(r'\b(implementation_singleton|_parameter_overrides|take_message|'
                           r'_rclpy|WaitSet)\b')
"""Private rclpy API: named in ``ros/pump.py`` only."""


def modules():
    """``{dotted name: path}`` of every module of the package."""
    out = {}
    for path in sorted(PACKAGE.rglob('*.py')):
        parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
        name = '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
        out[name] = path
    return out


def imports(name: str, path: Path):
    """Every module ``name`` imports, as ``(dotted target, line)``."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    package = name if path.name == '__init__.py' else name.rsplit('.', 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')[:len(package.split('.')) - node.level + 1]
                target = '.'.join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            yield target, node.lineno
            for alias in node.names:        # "from npam_ros.x import module"
                yield f'{target}.{alias.name}', node.lineno


def layer(name: str) -> str:
    """``npam_ros.<layer>.…`` → ``<layer>`` (the package root is its own)."""
    parts = name.split('.')
    return parts[1] if len(parts) > 1 else 'root'


MODULES = modules()


def test_every_module_is_in_a_layer():
    stray = [m for m in MODULES if m != 'npam_ros' and layer(m) not in ALLOWED]
    assert stray == []


@pytest.mark.parametrize('name', sorted(m for m in MODULES if m != 'npam_ros'))
def test_imports_point_down_and_ros_stays_in_ros(name):
    own = layer(name)
    bad = []
    for target, line in imports(name, MODULES[name]):
        top = target.split('.')[0]
        if top == 'npam_ros' and target in MODULES or target.rsplit('.', 1)[0] in MODULES \
                and top == 'npam_ros':
            mod = target if target in MODULES else target.rsplit('.', 1)[0]
            if mod != 'npam_ros' and layer(mod) not in ALLOWED[own]:
                bad.append(f'line {line}: {own} imports {mod} ({layer(mod)})')
        elif top in ROS_PACKAGES and own != 'ros':
            bad.append(f'line {line}: {own} imports {target} (ROS: only the ros layer)')
    assert bad == [], f'{name}: ' + '; '.join(bad)


def test_the_package_root_imports_nothing_eagerly():
    tree = ast.parse(MODULES['npam_ros'].read_text(encoding='utf-8'))
    top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert top == []


def test_no_import_cycles():
    graph = {m: set() for m in MODULES}
    for name, path in MODULES.items():
        for target, _ in imports(name, path):
            mod = target if target in MODULES else target.rsplit('.', 1)[0]
            if mod in MODULES and mod != name and not name.startswith(mod + '.') \
                    and mod != 'npam_ros':
                # a package's __init__ importing its own modules is not a cycle with them
                if not (path.name == '__init__.py' and mod.startswith(name + '.')):
                    graph[name].add(mod)
    state, cycle = {}, []

    def visit(m, stack):
        state[m] = 1
        for n in graph[m]:
            if state.get(n) == 1:
                cycle.append(stack[stack.index(n):] + [n] if n in stack else [m, n])
            elif n not in state:
                visit(n, stack + [n])
        state[m] = 2
    for m in graph:
        if m not in state:
            visit(m, [m])
    assert cycle == []


def test_private_rclpy_api_only_in_the_pump_module():
    users = {name for name, path in MODULES.items()
             if PRIVATE_RCLPY.search(path.read_text(encoding='utf-8'))}
    assert users == {'npam_ros.ros.pump'}


def test_the_onboard_node_loads_no_offboard_code():
    """A fresh interpreter importing the estimator node loads no analysis, CFD or plotting."""
    code = ('import sys, npam_ros.ros.estimator; '
            'print("\\n".join(sorted(m for m in sys.modules if m.startswith('
            '("npam_ros.analysis", "npam_ros.cfd", "npam_ros.cli", "matplotlib", '
            '"scipy.signal")))))')
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, env=env,
                         cwd=PACKAGE.parent, check=True).stdout.split()
    assert out == []
    # and the ROS-free estimator loads no ROS either
    code = ('import sys, npam_ros.estimator; '
            'print("\\n".join(sorted(m for m in sys.modules if m.split(".")[0] in '
            f'{sorted(ROS_PACKAGES)!r})))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, env=env,
                         cwd=PACKAGE.parent, check=True).stdout.split()
    assert out == []


def test_the_curated_api_resolves_each_name_from_its_layer():
    import npam_ros
    for name, module in npam_ros._API.items():
        value = getattr(npam_ros, name)
        assert value.__module__.startswith(module.rsplit('.', 1)[0]), name
    with pytest.raises(AttributeError, match='no attribute'):
        npam_ros.not_a_name


@pytest.mark.dds
def test_private_rclpy_api_the_pump_uses_is_present():
    """A ROS upgrade that removes what ros/pump.py relies on fails here, by name."""
    import rclpy
    from rclpy.context import Context
    from sensor_msgs.msg import JointState

    from npam_ros.ros.pump import check_private_api, parameter_override, StateCallbackGroup, \
        SubscriptionWaitSet, take_once
    assert check_private_api() == []
    ctx = Context()
    rclpy.init(args=['--ros-args', '-p', 'rho:=1.5'], context=ctx)
    try:
        node = rclpy.create_node('npam_private_api_check', context=ctx)
        sub = node.create_subscription(JointState, 'npam_private_api_check', lambda m: None, 1,
                                       callback_group=StateCallbackGroup(), raw=True)
        assert check_private_api(node) == []
        assert parameter_override(node, 'rho') == 1.5
        assert parameter_override(node, 'chord') is None
        ws = SubscriptionWaitSet([sub], ctx)
        assert ws.wait(1_000_000) is False and take_once(sub) is None   # nothing published
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
