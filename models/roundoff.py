"""One rule for values at round-off, used by every report and every % change.

A symmetric case's roll acceleration is 1e-11 rad/s² where its bounce acceleration is 1 m/s²; a
seed spread of 1e-16 rad/s² is the arithmetic's noise, not a spread. Such a value is not data:

    x is round-off  ⇔  |x| ≤ RELATIVE · scale

where `scale` is the size of the same physical quantity in the same record (or table): for an
acceleration, the largest of the record's bounce, pitch and roll accelerations (their units differ
by a lever arm of a few metres, which 1e-9 does not notice); for a displacement, the largest of
bounce, pitch, roll and the struts; and so on (`FAMILIES`). Double precision carries ≈ 1e-16 of the
largest term of a sum, and an integrator at reltol 1e-10 (CVODES) or a 0.125 ms RK4 step carries
≈ 1e-10 of the state's scale: 1e-9 is above both and far below any quantity a report discusses.

A round-off value is printed as 0; a % change between two round-off values is undefined (None,
printed "—"), and so is one against a round-off reference.

Part of the data model (models.analysis's comparisons use it; the app imports it as
activegear.roundoff): pure arithmetic, no I/O, no import of the app.
"""
from __future__ import annotations

import math

RELATIVE = 1e-9

# Which quantities share a physical scale. Keys are quantity names as the metrics use them (with or
# without the _p2p suffix); each maps to its family.
FAMILIES = {
    "acceleration": ("bounce_acc", "pitch_acc", "roll_acc"),
    "displacement": ("bounce", "pitch", "roll", "strut", "strut_mean", "wheel", "suspension_travel"),
    "comfort": ("a_w", "k_a_w", "mtvv", "vdv", "a_v"),
}
_FAMILY_OF = {q: f for f, members in FAMILIES.items() for q in members}


def family(quantity: str) -> str | None:
    """The family of a quantity name (`roll_acc_p2p` -> 'acceleration'), None if it has none."""
    base = quantity[:-4] if quantity.endswith("_p2p") else quantity
    return _FAMILY_OF.get(base)


def scale_of(values) -> float:
    """The scale of a set of values of one family: the largest finite magnitude (0 if none)."""
    finite = [abs(float(v)) for v in values if v is not None and math.isfinite(float(v))]
    return max(finite, default=0.0)


def is_roundoff(value, scale: float) -> bool:
    """True if |value| ≤ RELATIVE × scale (and scale > 0): the value is zero to round-off.
    A value with no scale to judge it against (scale 0) is exactly zero or not round-off."""
    if value is None:
        return False
    value = float(value)
    if not math.isfinite(value):
        return False
    if scale is None or scale <= 0:
        return value == 0.0
    return abs(value) <= RELATIVE * scale


def clean(value, scale: float):
    """value, or 0.0 if it is round-off against scale (None stays None)."""
    if value is None:
        return None
    return 0.0 if is_roundoff(value, scale) else float(value)


def change_pct(value, reference, scale: float | None = None) -> float | None:
    """100 (value − reference)/reference, with round-off values taken as zero: None if either is
    missing, if the reference is zero or round-off (the change is undefined), and so if both are."""
    if value is None or reference is None:
        return None
    if scale is None:  # no outside scale: only an exact zero is zero
        scale = 0.0
    value, reference = clean(value, scale), clean(reference, scale)
    if reference == 0.0:
        return None
    return 100.0 * (value - reference) / reference


def cv_pct(mean, std, scale: float) -> float | None:
    """Coefficient of variation (%) of a spread, None where the mean is zero or round-off; a
    round-off std gives 0."""
    mean, std = clean(mean, scale), clean(std, scale)
    if mean is None or std is None or mean <= 0.0:
        return None
    return 100.0 * std / mean
