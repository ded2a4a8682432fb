"""Where the shipped parameter files are: ``find_config('paper.yaml')``.

Looked up, in order: ``$AUV_CONFIG_DIR``; the package's share directory through the ament
index (``share/auv_depth_control/config``, where the build installs them); the source tree
(``config/`` at the repository root, for a checkout used without installing).
"""

import os

__all__ = ['config_dir', 'find_config']


def _candidates():
    env = os.environ.get('AUV_CONFIG_DIR')
    if env:
        yield env
    try:
        from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
        try:
            yield os.path.join(get_package_share_directory('auv_depth_control'), 'config')
        except (PackageNotFoundError, OSError):
            pass   # OSError: no AMENT_PREFIX_PATH (nothing sourced): use the source tree
    except ImportError:
        pass
    here = os.path.dirname(os.path.realpath(__file__))
    yield os.path.normpath(os.path.join(here, '..', '..', '..', 'config'))


def find_config(name):
    """Absolute path of the shipped parameter file ``name``; FileNotFoundError naming where
    it looked."""
    tried = []
    for root in _candidates():
        path = os.path.join(root, name)
        if os.path.isfile(path):
            return os.path.abspath(path)
        tried.append(root)
    raise FileNotFoundError(f'{name} not found in: {", ".join(tried)} (set AUV_CONFIG_DIR)')


def config_dir(name='autopilot.yaml'):
    """The directory that holds the shipped file ``name``."""
    return os.path.dirname(find_config(name))
