"""Independent numpy versions of the suite's per-step arithmetic (the paper's equations as
matrices), against which the compiled kernels are checked one step at a time."""
