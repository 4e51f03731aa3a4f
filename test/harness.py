"""Node harness: spawn the installed node executables without ROS launch.

Processes run with the suite's environment (localhost-only discovery, the test run's
ROS_DOMAIN_ID), are waited for by graph matching (a topic's publishers or subscribers seen
from the harness's own node), never by sleeping, and are ended by their PID.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional

import rclpy
import yaml
from ament_index_python.packages import get_package_prefix

ROOT = Path(__file__).resolve().parents[1]


def experiment_copy(tmp_path, name: str, **section) -> Path:
    """``config/experiments/<name>.yaml`` written under ``tmp_path`` with its params files
    made absolute (so it runs from anywhere) and the experiment's ``section`` keys replaced."""
    document = yaml.safe_load((ROOT / 'config' / 'experiments' / f'{name}.yaml').read_text())
    document['experiment'].update(section)
    for node in document['experiment']['nodes'].values():
        files = node['params_file']
        node['params_file'] = ([str(ROOT / f) for f in files] if isinstance(files, list)
                               else str(ROOT / files))
    path = tmp_path / 'experiment.yaml'
    path.write_text(yaml.safe_dump(document))
    return path


def decode_with_rosbags(bag_dir) -> Dict[str, Any]:
    """Per-step arrays of a recording, decoded by rosbags (independent of the suite's own
    reader): ``truth``, ``measured`` (plant sample blocks), ``u`` (controller blocks),
    ``aimed`` (the diagnostics' reference r((k+1) Ts), at each diagnostics step) and
    ``reference`` (the trajectory's chunks, r(k Ts)), each (steps, 2) in step order."""
    import numpy as np
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    columns = {name: {} for name in ('truth', 'measured', 'u', 'aimed', 'reference')}
    with AnyReader([Path(bag_dir)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) \
            as reader:
        for connection, _, raw in reader.messages():
            topic = connection.topic
            if topic not in ('/pos/plant/samples', '/pos/controller/samples',
                             '/pos/reference'):
                continue
            m = reader.deserialize(raw, connection.msgtype)
            if topic == '/pos/plant/samples':
                for i, row in enumerate(zip(m.theta_x_rad, m.theta_y_rad, m.measured_x_rad,
                                            m.measured_y_rad, strict=True)):
                    columns['truth'][m.start_step + i] = row[:2]
                    columns['measured'][m.start_step + i] = row[2:]
            elif topic == '/pos/controller/samples':
                for i, row in enumerate(zip(m.u_x_v, m.u_y_v, strict=True)):
                    columns['u'][m.start_step + i] = row
                for step, rx, ry in zip(m.diagnostics_step, m.reference_x_rad,
                                        m.reference_y_rad, strict=True):
                    columns['aimed'][step] = (rx, ry)
            else:
                for i, row in enumerate(zip(m.theta_x_rad, m.theta_y_rad, strict=True)):
                    columns['reference'][m.start_step + i] = row
    return {name: np.array([values[k] for k in sorted(values)]).reshape(-1, 2)
            for name, values in columns.items()}


FUZZ_SEED = 20261215
"""The seed the property tests draw their cases from under the ``ci`` profile."""


def fuzzed(examples: int):
    """The settings of a property test (a decorator, above ``@given``).

    Under ``make test`` (hypothesis profile ``ci``, test/conftest.py): ``examples`` cases
    drawn from :data:`FUZZ_SEED`, the same every run, so a failure repeats. Under
    ``make soak`` (``HYPOTHESIS_PROFILE=explore``): the explore profile's thousands of cases,
    fresh every run, so over many runs the fuzzing reaches inputs a fixed sample never
    does (a 401-digit ``duration_s`` was one).
    """
    from hypothesis import seed, settings

    def decorate(test):
        if settings.get_current_profile_name() == 'explore':
            return settings(max_examples=max(examples, settings.default.max_examples))(test)
        return seed(FUZZ_SEED)(settings(max_examples=examples)(test))
    return decorate


def executable(package: str, name: str) -> Path:
    return Path(get_package_prefix(package)) / 'lib' / package / name


class Spawned:
    def __init__(self, name: str, process: subprocess.Popen, log_path: Path):
        self.name = name
        self.process = process
        self.log_path = log_path

    @property
    def pid(self) -> int:
        return self.process.pid

    def log(self) -> str:
        return self.log_path.read_text(errors='replace') if self.log_path.exists() else ''

    def wait(self, timeout: float) -> int:
        return self.process.wait(timeout=timeout)


class NodeHarness:
    """See module docstring. One harness per test (fixture ``harness``)."""

    def __init__(self, workdir: Path):
        self.workdir = Path(workdir)
        self.spawned: List[Spawned] = []
        self._context = None
        self._node = None

    # -- processes -------------------------------------------------------------------------
    def start(self, package: str, name: str, *, params_file: Optional[Path] = None,
              params: Optional[Dict] = None, node_name: Optional[str] = None,
              args: Optional[List[str]] = None,
              environment: Optional[Dict[str, str]] = None) -> Spawned:
        command = [str(executable(package, name))]
        if args is not None:
            command += args
        else:
            command += ['--ros-args']
            if node_name:
                command += ['-r', f'__node:={node_name}']
            if params_file is not None:
                command += ['--params-file', str(params_file)]
            if params:
                path = self.workdir / f'{name}-{len(self.spawned)}.params.yaml'
                path.write_text(yaml.safe_dump({node_name or '/**': {'ros__parameters':
                                                                     params}}))
                command += ['--params-file', str(path)]
        return self.run(name, command, environment)

    def run(self, name: str, command: List[str],
            environment: Optional[Dict[str, str]] = None) -> Spawned:
        """Start ``command`` (a process of the test's own, like a foreign tool) with the
        harness's environment; logged and stopped like the nodes."""
        log_path = self.workdir / f'{name}-{len(self.spawned)}.log'
        log = open(log_path, 'wb')
        env = dict(os.environ, PYTHONUNBUFFERED='1', **(environment or {}))
        process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log,
                                   stderr=subprocess.STDOUT, env=env, start_new_session=True)
        log.close()
        spawned = Spawned(name, process, log_path)
        self.spawned.append(spawned)
        return spawned

    def stop(self, spawned: Spawned, grace_s: float = 5.0) -> int:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if spawned.process.poll() is not None:
                break
            os.kill(spawned.pid, sig)
            try:
                spawned.process.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                continue
        return spawned.process.wait()

    def stop_all(self) -> None:
        for spawned in reversed(self.spawned):
            self.stop(spawned)

    def print_logs(self) -> None:
        for spawned in self.spawned:
            sys.stdout.write(f'\n----- log of {spawned.name} (pid {spawned.pid}) -----\n')
            sys.stdout.write(spawned.log())

    # -- graph -----------------------------------------------------------------------------
    @property
    def node(self):
        """The harness's own rclpy node (own context), for graph queries and test I/O."""
        if self._node is None:
            self._context = rclpy.context.Context()
            rclpy.init(context=self._context)
            self._node = rclpy.create_node('test_harness', context=self._context)
            self._executor = rclpy.executors.SingleThreadedExecutor(context=self._context)
            self._executor.add_node(self._node)
        return self._node

    def spin_until(self, condition, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            for spawned in self.spawned:
                code = spawned.process.poll()
                if code is not None and code != 0:
                    raise AssertionError(f'{spawned.name} exited with {code} while waiting '
                                         f'for {what}:\n{spawned.log()}')
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')
            _ = self.node  # creates the harness node on first use
            self._executor.spin_once(timeout_sec=0.02)

    def call(self, client, request, what: str, timeout: float = 30.0,
             resend_after_s: float = 3.0):
        """The response of ``client`` to ``request``, sent again every ``resend_after_s``
        while none came (for requests that may be repeated). A service can answer before it
        has discovered the client's response reader; rmw_fastrtps then drops the response
        ("failed to send response (timeout)") and the client waits for ever."""
        deadline = time.monotonic() + timeout
        while True:
            future = client.call_async(request)
            try:
                self.spin_until(future.done, min(resend_after_s, deadline - time.monotonic()),
                                what)
                return future.result()
            except AssertionError:
                client.remove_pending_request(future)
                if time.monotonic() >= deadline:
                    raise

    def set_parameters(self, client, values: Dict[str, Any], what: str = 'SetParameters'):
        """The results of setting ``values`` (name → value, typed as rclpy infers it) through
        ``client`` (a SetParameters client), one request as ``ros2 param set`` sends; asked
        again if the answer is dropped (setting the same values twice is harmless)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        request = SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in values.items()])
        return self.call(client, request, what).results

    def spin_for(self, seconds: float) -> None:
        """Spin the harness's node(s) for ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        _ = self.node
        while time.monotonic() < deadline:
            self._executor.spin_once(timeout_sec=min(0.01, max(deadline - time.monotonic(), 0)))

    def extra_node(self, name: str):
        """Another node in the harness's context (spun with it), named ``name``."""
        _ = self.node
        node = rclpy.create_node(name, context=self._context)
        self._executor.add_node(node)
        return node

    def wait_for_subscribers(self, topic: str, count: int = 1, timeout: float = 30.0) -> None:
        self.spin_until(lambda: self.node.count_subscribers(topic) >= count, timeout,
                        f'{count} subscriber(s) on {topic}')

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = 30.0) -> None:
        self.spin_until(lambda: self.node.count_publishers(topic) >= count, timeout,
                        f'{count} publisher(s) on {topic}')

    def close(self) -> None:
        if self._node is not None:
            self._executor.shutdown()
            self._node.destroy_node()
            rclpy.try_shutdown(context=self._context)


def child_pids(pid: int) -> List[int]:
    """PIDs whose parent is ``pid`` (e.g. the orchestrator's node processes), from /proc."""
    found = []
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                stat = Path(f'/proc/{entry}/stat').read_text()
            except OSError:
                continue
            if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
                found.append(int(entry))
    return found
