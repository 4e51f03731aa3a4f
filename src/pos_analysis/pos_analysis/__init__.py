"""Analysis of POS recordings, ROS-free: what a run did, computed from its recording alone.

- :mod:`pos_analysis.metrics` — tracking, steps, staircases, hysteresis loops, frequency
  responses;
- :mod:`pos_analysis.settings` — which metrics an experiment reports, and their settings;
- :mod:`pos_analysis.summary` — a recording as arrays, its summary and the printed table;
- :mod:`pos_analysis.plots` — PNG plots of a run;
- :mod:`pos_analysis.report` — the reproduction report's tables and figures;
- :mod:`pos_analysis.summarize` — the ``summarize`` command.
"""
