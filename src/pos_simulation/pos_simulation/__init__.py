"""The lockstep loop without ROS (ROS-free): what the nodes compute, in one process.

- :mod:`pos_simulation.experiment` — experiment files, read and validated into an
  :class:`~pos_simulation.experiment.ExperimentConfig` (the orchestrator runs them through
  the nodes; the loop here runs them without);
- :mod:`pos_simulation.simulation` — the loop: plant, law and reference, step by step as the
  nodes do it;
- :mod:`pos_simulation.loop_kernels` — the loop compiled (numba), plant and law in one loop;
- :mod:`pos_simulation.sweep` — the ``sweep`` tool: a spec's cases (``sweep_spec``) on the
  loop (``sweep_cases``), on Dask (``sweep_dask``), the table in Parquet and CSV
  (``sweep_store``) and its figures (``sweep_plots``) — docs/sweeps.md;
- :mod:`pos_simulation.sweeps` — the report's sweeps over seeds, mount times and perturbed
  stages: the specs of ``config/sweeps/`` run by the tool;
- :mod:`pos_simulation.pid_design` — the offline PID design on the exact ZOH of Eq. 27 (the
  tuner, ``tools/tune_pid.py``, and the report's paper gains).
"""
