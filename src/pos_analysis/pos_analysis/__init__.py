"""Analysis of POS recordings, ROS-free: what a run did, computed from its recording alone.

- :mod:`pos_analysis.metrics` — tracking, steps, staircases, hysteresis loops, frequency
  responses;
- :mod:`pos_analysis.settings` — which metrics an experiment reports, and their settings;
- :mod:`pos_analysis.signals` — a recording's per-step signals, whole or in blocks of steps;
- :mod:`pos_analysis.summary` — a recording's summary read in blocks (or as arrays), and the
  printed table;
- :mod:`pos_analysis.deadline` — a real-time run's deadline statistics;
- :mod:`pos_analysis.envelope` — long signals decimated for plots: min/max per column;
- :mod:`pos_analysis.plots` — PNG plots of a run;
- :mod:`pos_analysis.comparison` — two recordings compared step by step (``rerun``);
- :mod:`pos_analysis.report` — the reproduction report's tables and figures;
- :mod:`pos_analysis.summarize` — the ``summarize`` command.
"""
