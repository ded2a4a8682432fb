"""Where a campaign's cases run: local processes by default, or a Dask cluster.

    map_cases(fn, cases, scheduler=None, workers=None, chunksize=1) -> [fn(case) ...]

The results come back in the order of ``cases`` and do not depend on where the cases ran
(``fn`` is a module-level function of the case alone: the same computation in any process, so
the same bits). ``scheduler``:

- ``None`` (default): the ``AUV_DASK_SCHEDULER`` environment variable when set, else local
  processes: ``workers`` of them (default: the machine's cores; 1 = in this process), forked.
- an address (``tcp://host:8786``) of a running ``dask.distributed`` scheduler: the cases
  are submitted to its workers (``Client.map`` then ``gather``). The workers must have this
  project installed (the same versions: same results) and reach the parameter files the cases
  name (a shared path, or the same checkout at the same place).
- a ``distributed.Client`` or a ``LocalCluster`` (tests, notebooks).

On a real cluster (see docs/campaigns.md): ``dask scheduler`` on one host, ``dask worker
tcp://SCHEDULER:8786 --nworkers N --nthreads 1`` on each machine with the workspace sourced,
then ``AUV_DASK_SCHEDULER=tcp://SCHEDULER:8786 robustness_study ...``.
"""

import multiprocessing
import os

__all__ = ['map_cases', 'SCHEDULER_ENV']

SCHEDULER_ENV = 'AUV_DASK_SCHEDULER'


def map_cases(fn, cases, scheduler=None, workers=None, chunksize=1):
    """``[fn(c) for c in cases]``, run where ``scheduler`` says (see the module docstring)."""
    cases = list(cases)
    if scheduler is None:
        scheduler = os.environ.get(SCHEDULER_ENV) or None
    if scheduler is not None:
        return _on_dask(fn, cases, scheduler)
    workers = max(1, workers or os.cpu_count() or 1)
    if workers == 1 or len(cases) <= 1:
        return [fn(c) for c in cases]
    with multiprocessing.get_context('forkserver').Pool(min(workers, len(cases))) as pool:
        return pool.map(fn, cases, chunksize)


def _on_dask(fn, cases, scheduler):
    from distributed import Client
    if isinstance(scheduler, Client):
        client, own = scheduler, False
    else:   # an address or a cluster object
        client, own = Client(scheduler), True
    try:
        # pure=False: every case runs (two equal cases are still two runs, as locally).
        return client.gather(client.map(fn, cases, pure=False))
    finally:
        if own:
            client.close()
