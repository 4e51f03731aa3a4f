"""The sweep tool on local clusters of worker processes (marked long: make test-long): the
same table bit for bit as Dask's synchronous scheduler with LocalCluster(n_workers=2,
threads_per_worker=1) and LocalCluster(n_workers=1, threads_per_worker=2), and a worker
process killed mid-sweep loses no case (ROS-free).

Each cluster is started once for the module; the worker this test kills is one of the
cluster's processes, which the test started, found by its PID.
"""

import os
import signal
import threading
import time

import pytest

from pos_simulation.sweep import run_sweep
from pos_simulation.sweep_cases import run_batch
from pos_simulation.sweep_spec import load_spec
from pos_simulation.sweep_store import PARTS
from test_sweep import SPEC, rows_of, write_spec

pytestmark = pytest.mark.long

LONGER = SPEC.replace('duration_s: 0.6', 'duration_s: 2.0')
"""The small spec's 16 cases over 2 s."""


def slow_batch(batch):
    """The sweep's batch, after half a second: the sweep lasts long enough (at least 2 s on
    two workers, however fast the cases) to kill a worker in the middle of it."""
    time.sleep(0.5)
    return run_batch(batch)


def _cluster(n_workers, threads_per_worker):
    from distributed import Client
    from pos_simulation.sweep_dask import local_cluster
    cluster = local_cluster(n_workers, threads_per_worker)
    return cluster, Client(cluster)


@pytest.fixture(scope='module')
def two_workers():
    cluster, client = _cluster(2, 1)
    yield client
    client.close()
    cluster.close()


@pytest.fixture(scope='module')
def two_threads():
    cluster, client = _cluster(1, 2)
    yield client
    client.close()
    cluster.close()


@pytest.fixture(scope='module')
def references(tmp_path_factory):
    """{spec text: its table from the synchronous scheduler}."""
    tables = {}
    for text in (SPEC, LONGER):
        directory = tmp_path_factory.mktemp('reference')
        spec = load_spec(write_spec(directory, text))
        tables[text] = run_sweep(spec, directory / 'out', 'synchronous', progress=False,
                                 plots=False).table
    return tables


@pytest.mark.parametrize('cluster', ['two_workers', 'two_threads'])
def test_if_run_on_a_local_cluster_then_the_table_is_the_synchronous_one_bit_for_bit(
        tmp_path, references, request, cluster):
    client = request.getfixturevalue(cluster)
    addresses = list(client.scheduler_info()['workers'])
    assert addresses and all(a.startswith('tcp://127.0.0.1:') for a in addresses)
    import psutil
    for process in [psutil.Process()] + psutil.Process().children(recursive=True):
        for connection in process.net_connections(kind='inet'):
            if connection.status == psutil.CONN_LISTEN:     # scheduler, nannies, workers
                assert connection.laddr.ip == '127.0.0.1', connection
    spec = load_spec(write_spec(tmp_path))
    outcome = run_sweep(spec, tmp_path / 'out', client, batch_size=3, progress=False,
                        plots=False)
    assert outcome.lost == 0
    assert rows_of(outcome.table) == rows_of(references[SPEC])


def test_if_a_worker_is_killed_mid_sweep_then_no_case_is_lost(tmp_path, references,
                                                               two_workers):
    spec = load_spec(write_spec(tmp_path, LONGER))
    output = tmp_path / 'out'
    outcome = {}
    runner = threading.Thread(target=lambda: outcome.update(result=run_sweep(
        spec, output, two_workers, batch_size=2, progress=False, plots=False,
        function=slow_batch)))
    runner.start()
    deadline = time.monotonic() + 300
    while not list((output / PARTS).glob('part-*.parquet')) and time.monotonic() < deadline:
        time.sleep(0.05)
    busy = [worker for worker, keys in two_workers.processing().items() if keys]
    assert busy, 'no batch running when the first part file was written'
    pid = two_workers.run(os.getpid, workers=busy[:1])[busy[0]]
    parts_before = len(list((output / PARTS).glob('part-*.parquet')))
    os.kill(pid, signal.SIGKILL)
    runner.join(timeout=600)
    assert not runner.is_alive()
    assert parts_before < 8          # killed mid-sweep: 8 batches of 2 in all
    result = outcome['result']
    assert result.lost == 0 and result.computed == 16
    assert result.table.column('status').to_pylist() == ['ok'] * 16
    assert rows_of(result.table) == rows_of(references[LONGER])
