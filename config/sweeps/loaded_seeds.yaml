# The report's loaded stage over seeds: the circle with the antenna mounted from the start,
# MVSTC as shipped (model switching) and adapting every parameter as the paper (no switching,
# under the loose guard that adaptation needs: it saturates the input for 0.2-0.5 s in a
# row), both hysteresis models, seeds 1-10; the worst max |e| over t in [2, 4] s.
sweep:
  name: loaded_seeds
  experiment: circle_mvstc_loaded
  grid:
    law:
      shipped: {}
      adapt_everything:
        controller.mvstc.model_switching: false
        controller.guard.saturated_steps: 6000
        controller.guard.max_prediction_error_urad: 200.0
        controller.guard.error_steps: 50
    plant.hysteresis_model: [bouc_wen, prandtl_ishlinskii]
  seeds: {from: 1, to: 10}
  metrics:
    max_error_urad: {of: max_abs_error, window_s: [2.0, 4.0]}
