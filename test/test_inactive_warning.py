"""The controller warns about a parameter set away from its default that does nothing in its
configuration, and only about those: a healthy start on the shipped file logs no WARN for the
parameters that are inactive at their defaults (the fuzzy sets in pid mode), one INFO line."""

import subprocess

from ros2_cli import executable, ros_env
from ros_helpers import AUTOPILOT_YAML, params_args, stop_processes


def _start_log(domain_id, tmp_path, overrides):
    log = tmp_path / 'ctl.log'
    with open(log, 'w') as out:
        p = subprocess.Popen([executable('auv_depth_control', 'depth_controller')]
                             + params_args(AUTOPILOT_YAML, overrides=overrides),
                             env=ros_env(domain_id), stdout=out, stderr=subprocess.STDOUT)
        try:
            # Output is line-buffered in the log; the lines come at configure time.
            for _ in range(600):
                if 'active: armed' in log.read_text():
                    break
                try:
                    p.wait(timeout=0.1)
                    break
                except subprocess.TimeoutExpired:
                    pass
        finally:
            stop_processes([p])
    return log.read_text()


def test_a_set_but_inactive_parameter_is_warned_and_defaults_are_not(domain_id, tmp_path):
    text = _start_log(domain_id, tmp_path, [])
    assert 'active: armed' in text, text
    assert 'inactive in this configuration' not in ''.join(
        line for line in text.splitlines() if '[WARN]' in line), text
    assert 'parameters at their defaults are inactive' in text
    text = _start_log(domain_id, tmp_path, ['depth_controller:lead.gain:=1.1'])
    warn = [line for line in text.splitlines() if '[WARN]' in line and 'set but inactive' in line]
    assert len(warn) == 1 and 'lead.gain' in warn[0] and 'fuzzy.e_gain' not in warn[0], text
