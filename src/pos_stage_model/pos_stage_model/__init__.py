"""What is known about the stage of Shao et al. (2020), ROS-free (numpy and scipy only).

- :mod:`pos_stage_model.model` — Eq. 27, its exact ZOH, Eq. 28 as printed, the loaded stage,
  the measured range;
- :mod:`pos_stage_model.model_file` — the stage-model file (identify's output) and
  :func:`~pos_stage_model.model_file.nominal_stage`, the stage a setting names (Eq. 27 for
  ''), which the plant, MVSTC's fit and the PID tuning take;
- :mod:`pos_stage_model.response` — frequency responses of the sampled paths;
- :mod:`pos_stage_model.carma` — the CARMA model MVSTC starts from (fitted or as printed);
- :mod:`pos_stage_model.hysteresis_ratio` — the one definition of the hysteresis ratio;
- :mod:`pos_stage_model.units` — the microradian.

The lowest layer of the suite above the messages: it imports no other package of the suite.
"""
