"""Parameter files (issue 10): each of these stops the node before it runs, with exit status 2
and one line naming the file, the parameter and the reason, on stderr and in the ROS log
(before the fix: the first three started the node silently with the defaults in force, the
last two gave a traceback and exit 1).
"""

import os
import subprocess

from ament_index_python.packages import get_package_prefix
import pytest

CASES = {
    'string for a number': ('delta_limit: "0.2"\n', 'delta_limit', 'expected float'),
    'unknown name': ('delta_limitt: 0.2\n', 'delta_limitt', 'unknown parameter'),
    'empty list': ('fuzzy.e.universe: []\n', 'fuzzy.e.universe', 'empty list'),
    'unparsable': (None, 'not a valid YAML file', 'line'),
    'missing': ('missing', 'cannot read the file', 'No such file'),
}


@pytest.mark.parametrize('case', list(CASES))
@pytest.mark.parametrize('node,pkg', [('depth_controller', 'auv_depth_control'),
                                      ('plant_sim', 'auv_plant_sim')])
def test_bad_parameter_file_one_line_exit_2(tmp_path, domain_id, case, node, pkg):
    body, words, reason = CASES[case]
    if node == 'plant_sim' and case in ('string for a number', 'empty list'):
        body = {'string for a number': 'sim.rate_hz: "100"\n',
                'empty list': 'model.A: []\n'}[case]
        words = body.split(':')[0]
    path = tmp_path / 'p.yaml'
    if body is None:
        path.write_text(f'{node}:\n  ros__parameters:\n    a: [b\n')
    elif body != 'missing':
        path.write_text(f'/**/{node}:\n  ros__parameters:\n    {body}')
    log_dir = tmp_path / 'log'
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_LOG_DIR=str(log_dir))
    exe = os.path.join(get_package_prefix(pkg), 'lib', pkg, node)
    r = subprocess.run([exe, '--ros-args', '--params-file', str(path)], env=env,
                       capture_output=True, text=True, timeout=30)
    lines = [ln for ln in r.stderr.splitlines() if 'bad parameter' in ln]
    print(lines)
    assert r.returncode == 2, r.stderr
    assert 'Traceback' not in r.stderr
    assert len(lines) == 1, r.stderr
    assert str(path) in lines[0] and words in lines[0] and reason in lines[0], lines[0]
    logged = ''.join(p.read_text() for p in log_dir.glob('*.log'))
    assert lines[0].split('bad parameter: ')[1] in logged, logged
