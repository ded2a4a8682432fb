"""Console scripts that end quietly on a SIGINT while they are still starting (issue 18).

setuptools' entry script imports ``importlib.metadata`` and then the package (0.1-0.4 s, more
on a loaded machine) before any of the package's code runs; a SIGINT in that time printed a
KeyboardInterrupt traceback. The scripts written here install a SIGINT handler first that ends
the process as an uncaught SIGINT would (killed by the signal, no traceback), and give SIGINT
back to Python (KeyboardInterrupt, which every ``main`` handles) once the package is loaded.
Used by setup.py as ``cmdclass`` for both ways colcon installs scripts: ``develop``
(--symlink-install) and ``install_scripts``. Kept identical in auv_depth_control/ and
auv_plant_sim/ (each package builds on its own).
"""

import re

from setuptools.command.develop import develop
from setuptools.command.install_scripts import install_scripts

__all__ = ['CMDCLASS', 'quiet_sigint']

_GUARD = """import os as _os
import signal as _signal


def _interrupted(*_):   # SIGINT while starting: end as an uncaught SIGINT does, quietly
    _signal.signal(_signal.SIGINT, _signal.SIG_DFL)
    _os.kill(_os.getpid(), _signal.SIGINT)


_signal.signal(_signal.SIGINT, _interrupted)
"""
_CALL = re.compile(r'^( *)sys\.exit\((load_entry_point\(.*\))\(\)\)$', re.M)


def quiet_sigint(contents):
    """The entry script ``contents`` with the SIGINT guard (unchanged if it is not one)."""
    if not _CALL.search(contents) or '_interrupted' in contents:
        return contents
    lines = contents.split('\n')
    at = next(i for i, line in enumerate(lines) if line.startswith('import '))
    contents = '\n'.join(lines[:at] + _GUARD.split('\n') + lines[at:])
    return _CALL.sub(r'\1_main = \2\n\1_signal.signal(_signal.SIGINT, _signal.default_int_handler)'
                     r'\n\1sys.exit(_main())', contents)


class _Develop(develop):
    def write_script(self, script_name, contents, mode='t', *args, **kwargs):
        super().write_script(script_name, quiet_sigint(contents), mode, *args, **kwargs)


class _InstallScripts(install_scripts):
    def write_script(self, script_name, contents, mode='t', *args, **kwargs):
        super().write_script(script_name, quiet_sigint(contents), mode, *args, **kwargs)


CMDCLASS = {'develop': _Develop, 'install_scripts': _InstallScripts}
