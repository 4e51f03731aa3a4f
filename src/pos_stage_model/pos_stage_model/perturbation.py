"""A switch that imitates another CPU: the loop's starting numbers perturbed in their last bits.

The numbers a run starts from — the plant's discretised coefficients and the initial model
MVSTC fits — are computed here without BLAS, so they are the same on every x86-64 CPU. A
test suite must still not depend on their last bits: an adaptive loop near its edge of
stability amplifies a last-bit difference into another outcome. ``POS_PERTURB_LAST_BITS=r``
(e.g. ``1e-12``) multiplies each of those numbers by (1 + r·δ), δ uniform in [−1, 1] from a
stream of its own per quantity (so a perturbed run is itself reproducible), as a CPU whose
libraries round differently would; the ROS-free test tier passes with it on as well as off
(``make test-perturbed``, run by CI). Unset, empty or 0: off.
"""

import math
import os
import zlib

import numpy as np

from pos_stage_model.errors import StageModelError

__all__ = ['PERTURB_VARIABLE', 'MAX_PERTURBATION', 'perturbation', 'perturb_last_bits']

PERTURB_VARIABLE = 'POS_PERTURB_LAST_BITS'
MAX_PERTURBATION = 1e-6
"""Largest relative perturbation the switch accepts: it imitates rounding, not a model error."""


def perturbation() -> float:
    """The relative perturbation asked for by ``POS_PERTURB_LAST_BITS`` (0: off).

    Raises
    ------
    StageModelError
        The value is not a number in [0, MAX_PERTURBATION].
    """
    text = os.environ.get(PERTURB_VARIABLE, '').strip()
    if not text:
        return 0.0
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value <= MAX_PERTURBATION:
        raise StageModelError(f'environment {PERTURB_VARIABLE} = {text!r}: must be a number '
                              f'in [0, {MAX_PERTURBATION:g}] (a relative perturbation)')
    return value


def perturb_last_bits(values: np.ndarray, quantity: str) -> np.ndarray:
    """``values`` (any shape) perturbed as :func:`perturbation` says; the same array object
    when the switch is off. ``quantity`` names the stream (the same name, the same δ)."""
    relative = perturbation()
    if relative == 0.0:
        return values
    values = np.asarray(values, dtype=float)
    rng = np.random.default_rng(zlib.crc32(quantity.encode()))
    return values * (1.0 + relative * rng.uniform(-1.0, 1.0, size=values.shape))
