"""The shipped parameter files are installed into share/auv_depth_control/config and found there.

Families:
- plain build: a non-symlink ``colcon build`` of auv_depth_control, started from an unrelated
  directory into a temporary build and install base, installs every config/*.yaml as a copy;
  ``find_config`` (what paper_experiment and the README's commands use) run from yet another
  directory against that install resolves each file inside its share directory, although the
  source tree is not on the path.
- symlink build: the same with --symlink-install links each file into share/, and
  ``find_config`` answers with the share path although the source tree is importable too.
- this workspace: the --symlink-install build of scripts/setup.sh has them in its share too,
  and ``find_config`` answers from there before the source tree.
"""

import filecmp
import glob
import json
import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = sorted(os.path.basename(p) for p in glob.glob(os.path.join(REPO, 'config', '*.yaml')))
COLCON = [sys.executable, '-c', 'import sys, colcon_core.command as c; sys.exit(c.main())']
LOOKUP = """
import json, sys
from auv_depth_control.parameters import files
print(json.dumps({'module': files.__file__,
                  'found': {n: files.find_config(n) for n in sys.argv[1:]}}))
"""


def _clean_env(**extra):
    env = {k: v for k, v in os.environ.items()
           if k not in ('AUV_CONFIG_DIR', 'PYTHONPATH', 'COLCON_PREFIX_PATH')}
    env.update(extra)
    return env


@pytest.mark.parametrize('symlink', [False, True], ids=['plain', 'symlink'])
def test_build_from_another_directory_installs_and_finds_the_configs(tmp_path, symlink):
    """colcon build from an unrelated cwd: copies (plain) or links (--symlink-install) in
    share/, and find_config run from yet another directory answers from there."""
    assert 'paper.yaml' in CONFIGS and 'sim_lockstep.yaml' in CONFIGS
    elsewhere = tmp_path / 'elsewhere'
    elsewhere.mkdir()
    r = subprocess.run(
        COLCON + ['--log-base', str(tmp_path / 'log'), 'build',
                  '--base-paths', os.path.join(REPO, 'auv_depth_control'),
                  '--build-base', str(tmp_path / 'build'),
                  '--install-base', str(tmp_path / 'install')]
        + (['--symlink-install'] if symlink else []),
        cwd=elsewhere, env=_clean_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    prefix = tmp_path / 'install' / 'auv_depth_control'
    share = prefix / 'share' / 'auv_depth_control' / 'config'
    for name in CONFIGS:
        f = share / name
        assert f.is_file() and f.is_symlink() == symlink, f'{f}: not installed as expected'
        assert filecmp.cmp(f, os.path.join(REPO, 'config', name), shallow=False)

    # As a user would: source the install's local_setup, then run from elsewhere.
    other = tmp_path / 'unrelated'
    other.mkdir()
    ament = os.pathsep.join(p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
                            if p and 'auv_depth_control' not in p)
    script = (f'source {tmp_path / "install" / "local_setup.bash"} && '
              f'exec {sys.executable} -c "$0" "$@"')
    r = subprocess.run(['bash', '-c', script, LOOKUP, *CONFIGS], cwd=other,
                       env=_clean_env(AMENT_PREFIX_PATH=ament), capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    # The package imported is the temporary install's (a symlink install: its build folder).
    assert out['module'].startswith(str(tmp_path / ('build' if symlink else 'install'))), out
    assert out['found'] == {n: str(share / n) for n in CONFIGS}


def test_workspace_install_has_the_configs_and_find_config_prefers_it():
    """In this workspace's (symlink-install) build, find_config answers from share/."""
    from ament_index_python.packages import get_package_share_directory

    from auv_depth_control.parameters.files import find_config
    share = os.path.join(get_package_share_directory('auv_depth_control'), 'config')
    env_dir = os.environ.pop('AUV_CONFIG_DIR', None)
    try:
        for name in CONFIGS:
            assert find_config(name) == os.path.join(share, name)
            assert filecmp.cmp(find_config(name), os.path.join(REPO, 'config', name),
                               shallow=False)
    finally:
        if env_dir is not None:
            os.environ['AUV_CONFIG_DIR'] = env_dir
