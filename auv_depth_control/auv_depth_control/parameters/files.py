"""Where the shipped parameter files are: ``find_config('paper.yaml')``.

Each package installs its own files into its own share directory:
``share/auv_depth_control/config`` has the controller side (``autopilot.yaml``: the
depth_controller, setpoint and nav_adapter defaults), ``share/auv_plant_sim/config`` the
simulator side (``plant_sim.yaml``, ``sim_lockstep.yaml``, the paper's and the studies'
configurations). A file is looked up, in order: in ``$AUV_CONFIG_DIR`` (one directory, or
several separated by ``os.pathsep``); then, for each package that ships configurations
(``CONFIG_PACKAGES``), in its share directory through the ament index; then in its source
folder (``<package>/config`` beside its Python package, for a checkout used without
installing). The simulator's package is located, never imported: with the controller
released alone, its files are simply not found (FileNotFoundError naming where it looked).
"""

import importlib.util
import os

__all__ = ['CONFIG_PACKAGES', 'config_dir', 'find_config']

# The packages that install parameter files into share/<package>/config, searched in order.
CONFIG_PACKAGES = ('auv_depth_control', 'auv_plant_sim')


def _share(package):
    try:
        from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
    except ImportError:
        return None
    try:
        return os.path.join(get_package_share_directory(package), 'config')
    except (PackageNotFoundError, OSError):
        return None   # OSError: no AMENT_PREFIX_PATH (nothing sourced): try the source tree


def _source(package):
    """``<package>/config`` of a checkout: beside the folder that holds the Python package
    (found without importing it; a plain install has no such folder)."""
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    here = os.path.realpath(list(spec.submodule_search_locations)[0])
    return os.path.join(os.path.dirname(here), 'config')


def _candidates():
    env = os.environ.get('AUV_CONFIG_DIR')
    if env:
        yield from (d for d in env.split(os.pathsep) if d)
    for package in CONFIG_PACKAGES:
        share = _share(package)
        if share:
            yield share
    for package in CONFIG_PACKAGES:
        source = _source(package)
        if source:
            yield source


def find_config(name):
    """Absolute path of the shipped parameter file ``name``; FileNotFoundError naming where
    it looked."""
    tried = []
    for root in _candidates():
        path = os.path.join(root, name)
        if os.path.isfile(path):
            return os.path.abspath(path)
        if root not in tried:
            tried.append(root)
    raise FileNotFoundError(f'{name} not found in: {", ".join(tried) or "(nowhere)"} (set '
                            'AUV_CONFIG_DIR, or install the package that ships it: '
                            f'{" or ".join(CONFIG_PACKAGES)})')


def config_dir(name='autopilot.yaml'):
    """The directory that holds the shipped file ``name``."""
    return os.path.dirname(find_config(name))
