"""Installable by rosdep: every import of every package has its key in that package's manifest.

Families:
- imports vs keys: each module of a package (its code: exec_depend; its tests: exec_depend or
  test_depend) is parsed with ast, every imported top-level module is mapped to its rosdep
  key, and the key must be declared. An import this test does not know fails too (add it to
  ``KEYS`` with its rosdep key). The cross-package tests at the root may use the keys of any
  package.
- layering: the simulator exec_depends on the controller package, never the reverse.
- manifests: catkin_pkg (what colcon and rosdep read) accepts each package.xml, and the pip
  keys that the rosdep database may lack are defined in rosdep/auv_depth_autopilot.yaml.
"""

import ast
import os
import sys
import xml.etree.ElementTree as ET

import pytest
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ('auv_depth_control', 'auv_plant_sim')

# Top-level module -> rosdep key. ROS packages are their own key.
KEYS = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib', 'rosbags': 'python3-rosbags-pip',
    'mcap': 'python3-mcap-pip', 'mcap_ros2': 'python3-mcap-ros2-support-pip',
    'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis',
    'catkin_pkg': 'python3-catkin-pkg-modules', 'ruamel': 'python3-ruamel.yaml',
    'distributed': 'python3-distributed', 'dask': 'python3-dask',
}
ROS_PACKAGES = {'rclpy', 'std_msgs', 'diagnostic_msgs', 'rosgraph_msgs', 'rcl_interfaces',
                'ament_index_python', 'nav_msgs', 'sensor_msgs', 'geometry_msgs',
                'builtin_interfaces', 'composition_interfaces', 'auv_interfaces',
                'rosidl_parser',
                'auv_depth_control', 'auv_plant_sim'}
# The repository's own tools (tools/*.py), which root tests import from the checkout.
TOOLS = {os.path.splitext(f)[0] for f in os.listdir(os.path.join(REPO, 'tools'))
         if f.endswith('.py')}
# Keys that the rosdep database of an older rosdistro may lack: defined in our rosdep source.
PIP_KEYS = {'python3-rosbags-pip', 'python3-mcap-pip', 'python3-mcap-ros2-support-pip'}

# Gaps known today, each with what closes it. The test fails when one appears or disappears
# (then update this table), so it never hides a new one.
KNOWN_GAPS = {}


def manifest(pkg):
    root = ET.parse(os.path.join(REPO, pkg, 'package.xml')).getroot()

    def tags(*names):
        return {e.text.strip() for n in names for e in root.findall(n)}
    return {'run': tags('depend', 'exec_depend'),
            'test': tags('depend', 'exec_depend', 'test_depend')}


def imported_modules(path):
    """Top-level names of every absolute import in the file (function-level ones too)."""
    with open(path) as f:
        tree = ast.parse(f.read(), path)
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split('.')[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split('.')[0])
    return names


def python_files(folder):
    for base, dirs, files in os.walk(folder):
        dirs[:] = [d for d in dirs if d != '__pycache__']
        for f in sorted(files):
            if f.endswith('.py'):
                yield os.path.join(base, f)


def key_of(module):
    if module in sys.stdlib_module_names:
        return None
    if module in ROS_PACKAGES:
        return module
    if module in KEYS:
        return KEYS[module]
    raise LookupError(module)


def required_keys(folder):
    """{key: [files]} for the imports under ``folder``; local modules of a folder (a test
    helper beside the tests) need no key."""
    need, unknown = {}, []
    for path in python_files(folder):
        local = {os.path.splitext(f)[0] for f in os.listdir(os.path.dirname(path))} | TOOLS
        for mod in imported_modules(path):
            if mod in local:
                continue
            try:
                key = key_of(mod)
            except LookupError:
                unknown.append(f'{os.path.relpath(path, REPO)}: {mod}')
                continue
            if key is not None:
                need.setdefault(key, []).append(os.path.relpath(path, REPO))
    return need, unknown


def gaps():
    found, unknown = {}, []
    for pkg in PACKAGES:
        declared = manifest(pkg)
        for part, folder, kind in (('code', os.path.join(REPO, pkg, pkg), 'run'),
                                   ('test', os.path.join(REPO, pkg, 'test'), 'test')):
            need, unk = required_keys(folder)
            unknown += unk
            for key, files in need.items():
                if key != pkg and key not in declared[kind]:
                    found[(pkg, part, key)] = sorted(set(files))
    # The root tests may use what any package declares.
    union = set().union(*(manifest(p)['test'] for p in PACKAGES), PACKAGES)
    need, unk = required_keys(os.path.join(REPO, 'test'))
    unknown += unk
    for key, files in need.items():
        if key not in union:
            found[('test/', 'test', key)] = sorted(set(files))
    return found, unknown


def test_every_import_has_a_known_rosdep_key():
    """No module imports something that KEYS cannot map to a rosdep key."""
    _, unknown = gaps()
    assert not unknown, 'imports without a known rosdep key (add them to KEYS):\n' + \
        '\n'.join(unknown)


def test_every_import_is_declared_in_its_package_xml():
    """Each package declares the key of everything its code and its tests import."""
    found, _ = gaps()
    new = {k: v for k, v in found.items() if k not in KNOWN_GAPS}
    assert not new, 'imports whose key the package.xml lacks (package, part, key): files\n' + \
        '\n'.join(f'{k}: {v}' for k, v in sorted(new.items()))
    closed = set(KNOWN_GAPS) - set(found)
    assert not closed, f'known gaps now closed, remove them from KNOWN_GAPS: {sorted(closed)}'


def test_the_checker_sees_a_missing_key(tmp_path):
    """The walk finds imports inside functions and maps them (a checker that found nothing
    would pass everything)."""
    (tmp_path / 'm.py').write_text('import os\n\ndef f():\n    import yaml.constructor\n'
                                   '    from rosbags.rosbag2 import Writer\n'
                                   '    from . import sibling\n')
    need, unknown = required_keys(str(tmp_path))
    assert set(need) == {'python3-yaml', 'python3-rosbags-pip'} and not unknown


def test_simulator_stands_on_the_controller():
    """auv_plant_sim exec_depends on auv_depth_control; auv_depth_control names no
    auv_plant_sim dependency of any kind (the controller deploys alone)."""
    assert 'auv_depth_control' in manifest('auv_plant_sim')['run']
    root = ET.parse(os.path.join(REPO, 'auv_depth_control', 'package.xml')).getroot()
    assert not [e.tag for e in root.iter() if (e.text or '').strip() == 'auv_plant_sim']


@pytest.mark.parametrize('pkg', PACKAGES + ('auv_interfaces',))
def test_catkin_pkg_accepts_the_manifest(pkg):
    """The manifest parses and validates as colcon and rosdep read it (format 3)."""
    from catkin_pkg.package import parse_package
    p = parse_package(os.path.join(REPO, pkg, 'package.xml'))
    p.validate()
    assert p.name == pkg and p.licenses == ['Apache-2.0']


def test_pip_keys_are_defined_in_our_rosdep_source():
    """Every *-pip key a manifest uses resolves through rosdep/auv_depth_autopilot.yaml on
    Ubuntu and Debian, to the PyPI name requirements.txt pins."""
    with open(os.path.join(REPO, 'rosdep', 'auv_depth_autopilot.yaml')) as f:
        defs = yaml.safe_load(f)
    with open(os.path.join(REPO, 'requirements.txt')) as f:
        pinned = {line.split('==')[0].strip().lower() for line in f if '==' in line}
    used = {k for p in PACKAGES for k in manifest(p)['test'] if k.endswith('-pip')}
    assert used <= PIP_KEYS and set(defs) == PIP_KEYS
    for key in PIP_KEYS:
        for os_name in ('ubuntu', 'debian'):
            (name,) = defs[key][os_name]['pip']['packages']
            assert name.lower() in pinned, f'{key}: {name} is not pinned in requirements.txt'
