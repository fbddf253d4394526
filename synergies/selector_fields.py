"""What the fields of an automatic selector's model may hold (``SelectorModel``): the
bounds that keep its filter's arithmetic finite, and the checks of its units and
emission arrays. A model read from a database file is untrusted input; every model is
checked (``SelectorModel.__post_init__``), so the fit cannot build a broken one either.
"""

from __future__ import annotations

import numpy as np

from synergies.errors import FdmsError
from synergies.hand import HAND
from synergies.textfile import shown
from synergies.units import parse_unit

N_FINGERS = len(HAND.fingers)

# Bounds that keep the filter's arithmetic finite: the feature log(d + eps) is in
# [-4.6, 710), so with |mean| <= 1e3 and std >= 1e-6 the emission's z^2 stays < 1e19 (a
# subnormal std makes 1/std inf: every sample NaN evidence, dropped, never a switch);
# temperature and penalty <= 1e3 keep log-likelihood x weight far from overflow. The
# window's samples are kept, so a window of hours grows without bound while streaming.
# Fitted values: |mean| < 5, std >= 0.15, temperature <= 0.2, penalty <= 4.
MAX_ABS_MEAN = 1e3
MIN_STD = 1e-6
MAX_TEMPERATURE = 1e3
MAX_PENALTY = 1e3
MAX_WINDOW_S = 5.0
# The numeric parameters: name -> (is it valid, what a valid one is).
PARAMETERS = {
    "stay": (lambda x: 0.0 < x < 1.0, "in (0, 1)"),
    "temperature": (lambda x: 0.0 < x <= MAX_TEMPERATURE, f"in (0, {MAX_TEMPERATURE:g}]"),
    "window_s": (lambda x: 0.0 < x <= MAX_WINDOW_S, f"in (0, {MAX_WINDOW_S:g}] seconds"),
    "activity_rad": (lambda x: x > 0.0, "> 0 radians"),
    "dwell_s": (lambda x: x >= 0.0, ">= 0 seconds"),
    "switch_p": (lambda x: 0.0 < x <= 1.0, "in (0, 1]"),
    "unfitted_penalty": (lambda x: 0.0 <= x <= MAX_PENALTY, f"in [0, {MAX_PENALTY:g}]"),
}


def canonical_unit(unit: object) -> object:
    """``'mmfff'`` -> ``'MMFFF'``; anything else as it is, for :func:`check_unit` to name."""
    try:
        return parse_unit(unit).code if isinstance(unit, str) else unit
    except FdmsError:
        return unit


def check_unit(unit: object, where: str) -> None:
    """A canonical code of the paper's hand (the features are its five fingers) with an M
    finger: all-F has no synergy joints, and activating it would fail mid-stream."""
    if not isinstance(unit, str):
        raise FdmsError(f"selector: {where} must be a unit code like 'MMFFF', got {shown(unit)}")
    try:
        code = parse_unit(unit).code
    except FdmsError as err:
        raise FdmsError(f"selector: {where}: {err}") from None
    if code != unit:
        raise FdmsError(f"selector: {where} {unit!r} is not written as {code!r}")
    if "M" not in code:
        raise FdmsError(
            f"selector: {where} {code!r} fixes every finger; a selectable unit needs an M "
            "finger (its synergy has no joints)"
        )


def emission_array(value: object, name: str, part: str, n_units: int) -> np.ndarray:
    """An emission array ``part`` (mean or std), called ``name`` in messages, checked."""
    # Not np.asarray(value, float): that would read ["0.5"] or [True] as numbers.
    if not isinstance(value, np.ndarray) or value.dtype.kind not in "fiu":
        kind = value.dtype if isinstance(value, np.ndarray) else type(value).__name__
        raise FdmsError(f"selector: {name} is not a numeric array ({kind})")
    if value.shape != (n_units, N_FINGERS):
        raise FdmsError(
            f"selector: {name} has shape {value.shape}, expected {(n_units, N_FINGERS)} "
            "(a row per unit, a column per finger)"
        )
    checked = np.asarray(value, dtype=float)  # no copy of float64 (the grid search)
    if not np.all(np.isfinite(checked)):
        raise FdmsError(f"selector: {name} has a NaN or infinite value")
    if part == "std" and np.any(checked < MIN_STD):
        raise FdmsError(
            f"selector: {name} has {shown(float(checked.min()))}; a std must be at least "
            f"{MIN_STD:g} (the emission divides by it)"
        )
    if part == "mean" and np.any(np.abs(checked) > MAX_ABS_MEAN):
        raise FdmsError(
            f"selector: {name} has a value beyond +-{MAX_ABS_MEAN:g} (a mean of log finger "
            "displacement)"
        )
    return checked
