# The delay-tolerant MVSTC, for the unloaded stage: rho = 300 (docs/latency.md, "MVSTC's rho";
# `python tools/delay_margins.py --adapting ...`, `--measured`). Frozen, its delay margin is
# 157 us (1.57 periods, against the shipped rho = 10's 46 us); adapting, it holds the circle
# at 2.3-2.5 urad on the default stage with the I/O latencies measured here, 3-51 us (the
# shipped law: 8 urad at 27 us, stopped safely at 40 us), and takes 120 us on the linear
# stage, seeds 1-3 (test_delay_margin.py checks 100 us). Not the default: the larger rho
# slows the staircase and the step (the 15 urad staircase's rms error about 1.1 -> 2.7 urad,
# the 200 urad step's settling 4.7 -> 8.1 ms). Not for the loaded stage: there no rho tried
# takes 60 us adapting, and rho = 300 on the unloaded model (3 on the loaded) falls back at
# the mount at 40 us. For an unloaded stage behind a
# latency (a remote stage, a DAQ): list it after controller_mvstc.yaml,
#   params_file: [controller_pid.yaml, controller_mvstc.yaml, controller_mvstc_delay_tolerant.yaml]
/**/controller:
  ros__parameters:
    mvstc:
      rho: 300.0
