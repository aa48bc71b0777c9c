"""Measured runway profile (docs/model.md §3): elevation against distance, interpolated by PCHIP (monotone-
safe, C¹) and read by each gear at its own distance. Works on arrays; reading the CSV is the caller's
job, so no file I/O here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from activegear.models.runway import GearTrack, RunwayError, RunwayInput

PROFILE_MAPPINGS = ("same", "delayed")


def _pchip_end_slope(h0, h1, m0, m1) -> float:
    """One-sided three-point end slope, limited to keep the end interval monotone (Moler, pchiptx)."""
    d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if np.sign(d) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and abs(d) > 3.0 * abs(m0):
        return 3.0 * m0
    return d


def pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Knot slopes dy/dx of the Fritsch–Carlson PCHIP through (x, y), x strictly increasing, with the
    same interior (weighted harmonic mean, 0 at extrema) and end rules as scipy's PchipInterpolator."""
    h = np.diff(x)
    secant = np.diff(y) / h
    if x.size == 2:
        return np.full(2, secant[0])
    slopes = np.zeros_like(y)
    w_left = 2.0 * h[1:] + h[:-1]
    w_right = h[1:] + 2.0 * h[:-1]
    smooth = (np.sign(secant[1:]) == np.sign(secant[:-1])) & (secant[1:] != 0) & (secant[:-1] != 0)
    m_left, m_right = secant[:-1][smooth], secant[1:][smooth]
    slopes[1:-1][smooth] = (w_left[smooth] + w_right[smooth]) / (w_left[smooth] / m_left + w_right[smooth] / m_right)
    slopes[0] = _pchip_end_slope(h[0], h[1], secant[0], secant[1])
    slopes[-1] = _pchip_end_slope(h[-1], h[-2], secant[-1], secant[-2])
    return slopes


@dataclass(frozen=True, kw_only=True, eq=False)
class MeasuredProfileRunway(RunwayInput):
    """A surveyed profile z(x): distance_m (m, strictly increasing) and elevation_m (m), at least two
    points. The nose reads x = V t + start_distance; with mapping `delayed` the mains read (a + b)
    behind it, with `same` all three gears read the nose's point. start_distance (m) defaults to the
    first profile point plus the nose-to-main offset, so every gear starts on the profile."""

    distance_m: np.ndarray
    elevation_m: np.ndarray
    track: GearTrack
    mapping: str = "delayed"
    start_distance: float | None = None

    def __post_init__(self):
        x = np.array(self.distance_m, dtype=float).ravel()
        z = np.array(self.elevation_m, dtype=float).ravel()
        if x.size != z.size:
            raise RunwayError("file", f"distance_m has {x.size} values but elevation_m has {z.size}")
        if x.size < 2:
            raise RunwayError("file", f"a profile needs at least 2 points, got {x.size}")
        for name, values in (("distance_m", x), ("elevation_m", z)):
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                raise RunwayError("file", f"{name} is not finite at row {bad[0]} ({values[bad[0]]})")
        bad = np.flatnonzero(np.diff(x) <= 0)
        if bad.size:
            i = bad[0]
            raise RunwayError("file", f"distance_m must be strictly increasing, but row {i + 1} "
                                             f"({x[i + 1]} m) follows {x[i]} m")
        if self.mapping not in PROFILE_MAPPINGS:
            raise RunwayError("mapping", f"unknown value {self.mapping!r} "
                                                f"(allowed: {', '.join(PROFILE_MAPPINGS)})")
        if not self.track.speed > 0:
            raise RunwayError("speed", f"must be > 0 m/s, got {self.track.speed}")
        start = float(x[0] + self._main_lag if self.start_distance is None else self.start_distance)
        if not np.isfinite(start):
            raise RunwayError("start_distance", f"must be finite, got {self.start_distance}")
        slopes = pchip_slopes(x, z)
        for array in (x, z, slopes):
            array.setflags(write=False)
        object.__setattr__(self, "distance_m", x)
        object.__setattr__(self, "elevation_m", z)
        object.__setattr__(self, "start_distance", start)
        object.__setattr__(self, "_slopes", slopes)

    @property
    def _slack(self) -> float:
        """Rounding allowance (m) at the profile ends."""
        return 1e-9 * max(1.0, abs(self.distance_m[0]), abs(self.distance_m[-1]))

    @property
    def _main_lag(self) -> float:
        return 0.0 if self.mapping == "same" else self.track.wheelbase

    def _gear_offsets(self) -> np.ndarray:
        """Distance (m) of nose, left, right at t = 0."""
        return self.start_distance - np.array([0.0, self._main_lag, self._main_lag])

    def _hermite(self, x: np.ndarray, derivative: bool) -> np.ndarray:
        """PCHIP value (m) or slope (m/m) at distances x (m), which must lie on the profile."""
        knots = self.distance_m
        if np.any(x < knots[0] - self._slack) or np.any(x > knots[-1] + self._slack):
            raise RunwayError("duration",
                              f"profile read at {x.min():g}…{x.max():g} m outside its {knots[0]:g}–{knots[-1]:g} m")
        x = np.clip(x, knots[0], knots[-1])
        k = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, knots.size - 2)
        h = knots[k + 1] - knots[k]
        secant = (self.elevation_m[k + 1] - self.elevation_m[k]) / h
        d0, d1 = self._slopes[k], self._slopes[k + 1]
        c3 = (d0 + d1 - 2.0 * secant) / h**2  # power form about x_k: z_k + d0 s + c2 s² + c3 s³
        c2 = (3.0 * secant - 2.0 * d0 - d1) / h
        s = x - knots[k]
        if derivative:
            return d0 + s * (2.0 * c2 + 3.0 * c3 * s)
        return self.elevation_m[k] + s * (d0 + s * (c2 + s * c3))

    def profile(self, x) -> np.ndarray:
        """Interpolated elevation z (m) at distances x (m)."""
        x = np.asarray(x, dtype=float)
        return self._hermite(x.ravel(), derivative=False).reshape(x.shape)

    def profile_slope(self, x) -> np.ndarray:
        """dz/dx (m/m) of the interpolant at distances x (m)."""
        x = np.asarray(x, dtype=float)
        return self._hermite(x.ravel(), derivative=True).reshape(x.shape)

    def _per_gear(self, t, derivative: bool) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        x = self.track.speed * t[:, None] + self._gear_offsets()
        nose = self._hermite(x[:, 0], derivative)
        mains = nose if self.mapping == "same" else self._hermite(x[:, 1], derivative)
        return np.column_stack([nose, mains, mains])

    def elevation(self, t):
        return self._per_gear(t, derivative=False)

    def elevation_rate(self, t):
        """Exact du_g/dt = V dz/dx (m/s)."""
        return self.track.speed * self._per_gear(t, derivative=True)

    def breakpoints(self):
        """Times (s) ≥ 0 at which a gear crosses a profile point (where d²z/dx² may jump)."""
        offsets = np.unique(self._gear_offsets())
        times = np.sort(np.concatenate([(self.distance_m - offset) / self.track.speed for offset in offsets]))
        times = times[times >= 0.0]
        if times.size == 0:
            return times
        keep = np.concatenate([[True], np.diff(times) > 1e-12 * max(1.0, times[-1])])
        return times[keep]

    def check_covers(self, duration):
        offsets = self._gear_offsets()
        needed = (float(offsets.min()), float(offsets.max() + self.track.speed * duration))
        have = (float(self.distance_m[0]), float(self.distance_m[-1]))
        if needed[0] < have[0] - self._slack or needed[1] > have[1] + self._slack:
            raise RunwayError("duration",
                              f"{duration} s at {self.track.speed} m/s: the run needs the profile from "
                              f"{needed[0]:g} m to {needed[1]:g} m but it covers {have[0]:g}–{have[1]:g} m")

    def describe(self):
        return {"type": "profile", "n_points": int(self.distance_m.size),
                "span_m": [float(self.distance_m[0]), float(self.distance_m[-1])], "mapping": self.mapping,
                "start_distance_m": self.start_distance, "speed_m_s": self.track.speed,
                "wheelbase_m": self.track.wheelbase}
