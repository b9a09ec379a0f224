"""launch/gib_sim.launch.py without ROS launch (not installable here): it parses, names only
executables setup.py installs, builds both nodes in the ``namespace`` argument, and its
params file resolves in an installed (ament) layout."""
import ast
import os
import sys
import types
from pathlib import Path

import pytest

from children import install_package

REPO = Path(__file__).resolve().parents[2]
LAUNCH = REPO / 'launch' / 'gib_sim.launch.py'


def console_scripts():
    """{name: 'module:function'} from setup.py's entry_points, read with ast."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for k, v in zip(node.keys, node.values):
                if isinstance(k, ast.Constant) and k.value == 'console_scripts':
                    return dict(s.replace(' ', '').split('=') for s in ast.literal_eval(v))
    raise AssertionError('no console_scripts in setup.py')


def test_launch_file_parses_and_names_installed_executables():
    tree = ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))
    consts = {t.id: n.value.value for n in tree.body if isinstance(n, ast.Assign)
              and isinstance(n.value, ast.Constant) for t in n.targets}
    nodes = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and getattr(n.func, 'id', None) == 'Node']
    assert len(nodes) == 2
    scripts = console_scripts()
    for call in nodes:
        kw = {k.arg: k.value for k in call.keywords}
        pkg = kw['package']
        pkg = consts[pkg.id] if isinstance(pkg, ast.Name) else pkg.value
        assert pkg == 'gib_ros'
        exe = kw['executable'].value
        assert exe in scripts, exe
    assert {kw.value.value for call in nodes for kw in call.keywords
            if kw.arg == 'executable'} == {'gib_simulator', 'wiimote_bridge'}


class _Sub:
    """Stand-in for a launch substitution: remembers what it was built from."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _fake_launch_modules():
    """Minimal launch / launch_ros modules whose classes record their arguments."""
    mods = {}
    for name in ('launch', 'launch.actions', 'launch.substitutions', 'launch_ros',
                 'launch_ros.actions', 'launch_ros.substitutions'):
        mods[name] = types.ModuleType(name)

    class LaunchDescription(list):
        pass

    for mod, names in (('launch', ['LaunchDescription']),
                       ('launch.actions', ['DeclareLaunchArgument']),
                       ('launch.substitutions', ['LaunchConfiguration',
                                                 'PathJoinSubstitution']),
                       ('launch_ros.actions', ['Node']),
                       ('launch_ros.substitutions', ['FindPackageShare'])):
        for n in names:
            setattr(mods[mod], n, LaunchDescription if n == 'LaunchDescription'
                    else type(n, (_Sub,), {}))
    return mods


def _evaluate(sub, share_of, config):
    """Perform a recorded substitution: FindPackageShare by ``share_of``, LaunchConfiguration
    from ``config``, PathJoinSubstitution by os.path.join."""
    kind = type(sub).__name__
    if isinstance(sub, str):
        return sub
    if kind == 'FindPackageShare':
        return share_of(sub.args[0])
    if kind == 'LaunchConfiguration':
        return _evaluate(config[sub.args[0]], share_of, config)
    if kind == 'PathJoinSubstitution':
        return os.path.join(*(_evaluate(p, share_of, config) for p in sub.args[0]))
    raise AssertionError('unexpected substitution %s' % kind)


def _load_description(monkeypatch):
    for name, mod in _fake_launch_modules().items():
        monkeypatch.setitem(sys.modules, name, mod)
    ns = {}
    exec(compile(LAUNCH.read_text(), str(LAUNCH), 'exec'), ns)
    return ns['generate_launch_description']()


def test_launch_description_in_the_installed_layout(monkeypatch, tmp_path):
    pytest.importorskip('setuptools')
    ament = pytest.importorskip('ament_index_python.packages')
    prefix = tmp_path / 'install'
    install_package(prefix, tmp_path, timeout=180)
    assert (prefix / 'share' / 'gib_ros' / 'launch' / 'gib_sim.launch.py').is_file()
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    ld = _load_description(monkeypatch)
    args = {a.args[0]: a.kwargs for a in ld if type(a).__name__ == 'DeclareLaunchArgument'}
    assert set(args) == {'namespace', 'params_file', 'source', 'imu_topic'}
    assert args['namespace']['default_value'] == ''
    config = {name: kw['default_value'] for name, kw in args.items()}
    nodes = {a.kwargs['executable']: a.kwargs for a in ld if type(a).__name__ == 'Node'}
    assert set(nodes) == {'gib_simulator', 'wiimote_bridge'}
    for exe, kw in nodes.items():
        assert kw['package'] == 'gib_ros' and kw['name'] == exe
        ns = kw['namespace']
        assert type(ns).__name__ == 'LaunchConfiguration' and ns.args == ('namespace',)
        params = _evaluate(kw['parameters'][0], ament.get_package_share_directory, config)
        # FindPackageShare finds the package where ros2 launch would: the ament index
        assert Path(params) == prefix / 'share' / 'gib_ros' / 'config' / 'params.yaml'
        assert Path(params).is_file()
        assert (prefix / 'lib' / 'gib_ros' / exe).is_file()    # where ros2 run looks
    bridge = nodes['wiimote_bridge']
    assert _evaluate(bridge['parameters'][1]['source'], None, config) == 'imu'
    assert [(a, _evaluate(b, None, config)) for a, b in bridge['remappings']] == \
        [('imu/data', '/imu/data')]
