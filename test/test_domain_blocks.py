"""The tests' ROS domains (test/ros_helpers.py): every test process, serial or a pytest-xdist
worker, takes a block of 10 domains of its own, so that parallel workers never see each
other's DDS traffic; a serial run keeps the domains it always had."""

import importlib.util
import os

import pytest

HELPERS = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'ros_helpers.py')


def _domains(monkeypatch, env, worker=None, n=25):
    """The first ``n`` domains a fresh test process with ``env`` (and xdist ``worker``) takes."""
    for k in ('AUV_TEST_DOMAINS', 'ROS_DOMAIN_ID', 'PYTEST_XDIST_WORKER',
              'PYTEST_XDIST_TESTRUNUID'):
        monkeypatch.delenv(k, raising=False)
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    if worker is not None:
        monkeypatch.setenv('PYTEST_XDIST_WORKER', f'gw{worker}')
    spec = importlib.util.spec_from_file_location('ros_helpers_fresh', HELPERS)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.domain_block_start(), [mod.next_domain_id() for _ in range(n)]


@pytest.mark.parametrize('env, workers', [
    ({'ROS_DOMAIN_ID': '150'}, 2),
    ({'ROS_DOMAIN_ID': '37'}, 4),
    ({'AUV_TEST_DOMAINS': '150,200,210,220'}, 4),
    ({'PYTEST_XDIST_TESTRUNUID': 'abc123'}, 3),
    ({'PYTEST_XDIST_TESTRUNUID': 'f00'}, 10),
])
def test_workers_take_disjoint_blocks_of_ten(monkeypatch, env, workers):
    seen = {}
    for k in range(workers):
        start, got = _domains(monkeypatch, env, k)
        assert start == got[0] and len(set(got)) == 10, (k, got)
        assert all(0 <= d <= 232 for d in got), got
        seen[k] = set(got)
    for a in seen:
        for b in seen:
            assert a == b or not seen[a] & seen[b], (a, b, seen[a] & seen[b])


def test_a_serial_run_keeps_its_domains(monkeypatch):
    """ROS_DOMAIN_ID=D: D..D+9 in turn (mod 233); AUV_TEST_DOMAINS=A,...: A..A+9; nothing
    set: 100..199 from a pid-derived start."""
    assert _domains(monkeypatch, {'ROS_DOMAIN_ID': '150'}, n=12)[1] == \
        [150 + i % 10 for i in range(12)]
    assert _domains(monkeypatch, {'ROS_DOMAIN_ID': '228'}, n=10)[1] == \
        [(228 + i) % 233 for i in range(10)]
    assert _domains(monkeypatch, {'AUV_TEST_DOMAINS': '200,210'}, n=10)[1] == \
        list(range(200, 210))
    start, got = _domains(monkeypatch, {}, n=100)
    assert sorted(got) == list(range(100, 200)) and got[0] == start


def test_too_few_explicit_blocks_is_an_error(monkeypatch):
    with pytest.raises(RuntimeError, match='no block for xdist worker gw2'):
        _domains(monkeypatch, {'AUV_TEST_DOMAINS': '150,200'}, 2)


def test_this_process_takes_its_domains_from_its_block():
    """The fixture's domain lies in this process's block; under xdist the worker's own
    ROS_DOMAIN_ID is the block's first domain (root conftest)."""
    import ros_helpers
    start = ros_helpers.domain_block_start()
    d = ros_helpers.next_domain_id()
    base, first, span, modulo = ros_helpers._BLOCK
    assert d in {base + (first + i) % modulo for i in range(span)}, (d, start)
    if ros_helpers.xdist_worker() is not None:
        assert os.environ['ROS_DOMAIN_ID'] == str(start)
