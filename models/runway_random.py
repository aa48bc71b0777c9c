"""Random runways (docs/model.md §3): the paper's first-order shaping filter (eqs 25–26, Table 5) and
ISO 8608 harmonic superposition, each read by the three gears as `same`, `delayed` or `independent`.
Profiles are generated in memory from a seed; no file I/O here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from activegear.models.parameters import GEARS
from activegear.models.runway import GearTrack, RunwayError, RunwayInput

SHAPING_CLASSES = {"A": 0.002, "B": 0.004, "C": 0.008, "D": 0.016, "E": 0.032}  # σ (m), Table 5
SHAPING_ALPHA = 0.127  # rad/m, Table 5

ISO8608_N0 = 0.1  # cycle/m, reference spatial frequency
ISO8608_CLASSES = {name: gd * 1e-6 for name, gd in
                   zip("ABCDEFGH", (16, 64, 256, 1024, 4096, 16384, 65536, 262144))}  # Gd(n0), m³
ISO8608_BAND = (0.011, 2.83)  # cycle/m

GEAR_MAPPINGS = ("same", "delayed", "independent")

_TRACK_OF_GEAR = {"same": (0, 0, 0), "delayed": (0, 0, 0), "independent": (0, 1, 2)}
_TIME_MARGIN = 0.5  # s of extra profile generated past `duration`
_EVAL_CHUNK = 4_000_000  # harmonic evaluations held in memory at once


def shaping_psd(omega, sigma: float, alpha: float, speed: float):
    """One-sided PSD Φ(ω) (m²·s/rad) of the shaping-filter profile seen at speed V (m/s), at temporal
    angular frequency ω (rad/s): (2σ²αV/π)/(ω² + α²V²); its integral over ω ∈ [0, ∞) is σ²."""
    omega = np.asarray(omega, dtype=float)
    return (2.0 * sigma**2 * alpha * speed / np.pi) / (omega**2 + (alpha * speed) ** 2)


def _check_common(track: GearTrack, mapping: str, seed, duration: float) -> None:
    if mapping not in GEAR_MAPPINGS:
        raise RunwayError("mapping", f"unknown value {mapping!r} (allowed: {', '.join(GEAR_MAPPINGS)})")
    if not track.speed > 0:
        raise RunwayError("speed", f"must be > 0 m/s, got {track.speed}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise RunwayError("seed", f"must be an integer ≥ 0, got {seed!r}")
    if not (np.isfinite(duration) and duration > 0):
        raise RunwayError("duration", f"must be > 0 s, got {duration}")


def _track_seeds(seed: int, mapping: str) -> list:
    """One generator for a single-track mapping; three independent streams (centre, left, right)
    spawned from the seed for `independent`."""
    if mapping == "independent":
        return [np.random.default_rng(child) for child in np.random.SeedSequence(seed).spawn(3)]
    return [np.random.default_rng(seed)]


def _per_gear(track: GearTrack, mapping: str, t, read) -> np.ndarray:
    """(len(t), 3) array of read(ξ, track_index) for nose, left, right at times t (s). The nose is at
    ξ = V t, the mains (a + b) behind it unless the mapping is `same`; each distinct (track, ξ) is
    read once."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    lag = 0.0 if mapping == "same" else track.wheelbase
    out = np.empty((t.size, 3))
    columns = {}
    for i, track_index in enumerate(_TRACK_OF_GEAR[mapping]):
        key = (track_index, 0.0 if i == 0 else lag)
        if key not in columns:
            columns[key] = read(track.speed * t - key[1], track_index)
        out[:, i] = columns[key]
    return out


def _check_duration(duration: float, generated: float) -> None:
    if duration > generated * (1.0 + 1e-12):
        raise RunwayError("duration",
                          f"{duration} s exceeds the {generated} s the random runway was generated for "
                          f"(set the runway's duration to at least the simulation duration)")


def ar1_sequence(decay: float, innovations: np.ndarray, start: float) -> np.ndarray:
    """z_0 = start, z_{k+1} = decay·z_k + innovations_k (0 < decay < 1), vectorised in blocks short
    enough that decay^(-block) stays moderate (relative rounding ~1e-13)."""
    z = np.empty(innovations.size + 1)
    z[0] = start
    block = int(max(1, min(4096, 8.0 / -np.log(decay))))
    powers = decay ** np.arange(1, block + 1)  # decay^1 … decay^block
    for lo in range(0, innovations.size, block):
        e = innovations[lo:lo + block]
        p = powers[:e.size]
        # z_{lo+i} = decay^i · (z_lo + Σ_{j<i} decay^{-(j+1)} e_j),  i = 1 … len(e)
        z[lo + 1:lo + 1 + e.size] = p * (z[lo] + np.cumsum(e / p))
    return z


@dataclass(frozen=True, kw_only=True)
class ShapingFilterRunway(RunwayInput):
    """The paper's random runway (eqs 25–26): dz/dξ = −αz + σ√(2α)η, stationary with variance σ²,
    sampled exactly on a grid of spacing Δξ starting at ξ = −(a + b) and linearly interpolated.

    sigma: standard deviation σ (m); alpha: inverse correlation length α (rad/m); seed: generator
    seed; mapping: same | delayed | independent; spacing: Δξ (m); duration: time span covered (s)."""

    sigma: float
    track: GearTrack
    seed: int
    duration: float
    alpha: float = SHAPING_ALPHA
    mapping: str = "delayed"
    spacing: float = 0.05

    def __post_init__(self):
        _check_common(self.track, self.mapping, self.seed, self.duration)
        if not (np.isfinite(self.sigma) and self.sigma >= 0):
            raise RunwayError("sigma", f"must be ≥ 0 m, got {self.sigma}")
        if not (np.isfinite(self.alpha) and self.alpha > 0):
            raise RunwayError("alpha", f"must be > 0 rad/m, got {self.alpha}")
        if not (np.isfinite(self.spacing) and self.spacing > 0):
            raise RunwayError("spacing", f"must be > 0 m, got {self.spacing}")
        start = -self.track.wheelbase
        end = self.track.speed * (self.duration + _TIME_MARGIN)
        n_intervals = int(np.ceil((end - start) / self.spacing)) + 1
        decay = np.exp(-self.alpha * self.spacing)
        kick = self.sigma * np.sqrt(-np.expm1(-2.0 * self.alpha * self.spacing))
        tracks = []
        for rng in _track_seeds(self.seed, self.mapping):
            draws = rng.standard_normal(n_intervals + 1)
            tracks.append(ar1_sequence(decay, kick * draws[1:], self.sigma * draws[0]))
        knots = np.vstack(tracks)
        knots.setflags(write=False)
        object.__setattr__(self, "_start", start)
        object.__setattr__(self, "_knots", knots)  # (n_tracks, n_intervals + 1), m

    @property
    def knot_distances(self) -> np.ndarray:
        """Grid ξ_k = −(a + b) + kΔξ (m)."""
        return self._start + self.spacing * np.arange(self._knots.shape[1])

    def _locate(self, xi: np.ndarray):
        """Interval index k and fraction in [0, 1) of distances ξ (m) on the grid (right-sided at knots)."""
        u = (xi - self._start) / self.spacing
        last = self._knots.shape[1] - 1
        if np.any(u < -1e-9) or np.any(u > last + 1e-9):
            raise RunwayError("duration",
                              f"random runway read at ξ = {xi.min():g}…{xi.max():g} m outside its generated "
                              f"{self._start:g}…{self._start + last * self.spacing:g} m")
        nearest = np.round(u)
        on_knot = np.abs(u - nearest) < 1e-9  # a knot up to rounding: take the interval to its right
        k = np.minimum(np.where(on_knot, nearest, np.floor(u)).astype(np.int64), last - 1)
        return k, u - k

    def _value(self, xi: np.ndarray, track_index: int) -> np.ndarray:
        z = self._knots[track_index]
        k, frac = self._locate(xi)
        return z[k] + frac * (z[k + 1] - z[k])

    def _slope(self, xi: np.ndarray, track_index: int) -> np.ndarray:
        z = self._knots[track_index]
        k, _ = self._locate(xi)
        return (z[k + 1] - z[k]) / self.spacing

    def profile(self, xi, gear: str = "nose") -> np.ndarray:
        """Elevation z (m) at distances ξ (m) of the track the given gear runs on."""
        xi = np.asarray(xi, dtype=float)
        return self._value(xi.ravel(), _TRACK_OF_GEAR[self.mapping][GEARS.index(gear)]).reshape(xi.shape)

    def elevation(self, t):
        return _per_gear(self.track, self.mapping, t, self._value)

    def elevation_rate(self, t):
        """Exact du_g/dt (m/s): V times the slope of the interval holding each point (right-sided at knots)."""
        return self.track.speed * _per_gear(self.track, self.mapping, t, self._slope)

    def breakpoints(self):
        """Times (s) in [0, duration] at which any gear crosses a grid knot."""
        lags = {0.0} if self.mapping == "same" else {0.0, self.track.wheelbase}
        times = np.concatenate([(self.knot_distances + lag) / self.track.speed for lag in lags])
        times = np.sort(times[(times >= 0.0) & (times <= self.duration)])
        if times.size == 0:
            return times
        keep = np.concatenate([[True], np.diff(times) > 1e-12 * max(1.0, self.duration)])
        return times[keep]

    def check_covers(self, duration):
        _check_duration(duration, self.duration)

    def describe(self):
        return {"type": "random", "sigma_m": self.sigma, "alpha_rad_m": self.alpha, "seed": self.seed,
                "mapping": self.mapping, "spacing_m": self.spacing, "speed_m_s": self.track.speed,
                "wheelbase_m": self.track.wheelbase, "duration_s": self.duration}


def _uniformly_spaced(xi: np.ndarray) -> bool:
    steps = np.diff(xi)
    return bool(steps[0] > 0 and np.max(np.abs(steps - steps[0])) <= 1e-9 * max(1.0, np.max(np.abs(xi))))


def _uniform_harmonic_sum(xi, wavenumbers, weights, phases, derivative):
    """The harmonic sum on a uniform grid ξ_0 + jΔξ, j = m·L + l, by the angle-addition identity
    cos(a_m + b_l) = cos a_m cos b_l − sin a_m sin b_l: trigonometric functions on (M + L) × N points
    and two matrix products instead of cosines on K × N points (K ≈ M·L samples, N harmonics) —
    e.g. 30 001 samples × 2000 harmonics in ≈ 20 ms instead of ≈ 2 s. Same sums, reordered."""
    count = xi.size
    step = (xi[-1] - xi[0]) / (count - 1)
    fine_count = int(np.ceil(np.sqrt(count)))
    coarse_count = int(np.ceil(count / fine_count))
    coarse = np.multiply.outer(xi[0] + step * fine_count * np.arange(coarse_count), wavenumbers) + phases
    fine = np.multiply.outer(step * np.arange(fine_count), wavenumbers)
    cos_a, sin_a, cos_b, sin_b = np.cos(coarse), np.sin(coarse), np.cos(fine), np.sin(fine)
    if derivative:  # Σ w sin(a + b) = Σ w (sin a cos b + cos a sin b)
        total = (sin_a * weights) @ cos_b.T + (cos_a * weights) @ sin_b.T
    else:  # Σ w cos(a + b)
        total = (cos_a * weights) @ cos_b.T - (sin_a * weights) @ sin_b.T
    return total.ravel()[:count]


@dataclass(frozen=True, kw_only=True)
class Iso8608Runway(RunwayInput):
    """ISO 8608 profile by harmonic superposition: z(ξ) = Σ √(2 Gd(n_i) Δn) cos(2π n_i ξ + ϕ_i) with
    Gd(n) = Gd(n0)(n/n0)^−2, n0 = 0.1 cycle/m, N harmonics at the centres of equal bins of the band.

    class_name: A…H, or gd_n0: Gd(n0) (m³), exactly one of them; seed: phase seed; mapping: same |
    delayed | independent; band: (n_min, n_max) (cycle/m); n_harmonics: N; duration: time span (s)."""

    track: GearTrack
    seed: int
    duration: float
    class_name: str | None = None
    gd_n0: float | None = None
    mapping: str = "delayed"
    band: tuple[float, float] = ISO8608_BAND
    n_harmonics: int = 2000

    def __post_init__(self):
        _check_common(self.track, self.mapping, self.seed, self.duration)
        if (self.class_name is None) == (self.gd_n0 is None):
            raise RunwayError("class", "give exactly one of class_name (A…H) and gd_n0 (m³)")
        if self.class_name is not None and self.class_name not in ISO8608_CLASSES:
            raise RunwayError("class", f"unknown value {self.class_name!r} "
                                              f"(allowed: {', '.join(ISO8608_CLASSES)})")
        if self.gd_n0 is not None and not (np.isfinite(self.gd_n0) and self.gd_n0 >= 0):
            raise RunwayError("gd_n0", f"must be ≥ 0 m³, got {self.gd_n0}")
        n_min, n_max = self.band
        if not (np.isfinite(n_max) and 0 < n_min < n_max):
            raise RunwayError("band", f"need 0 < n_min < n_max (cycle/m), got {self.band}")
        if not (isinstance(self.n_harmonics, (int, np.integer)) and self.n_harmonics >= 1):
            raise RunwayError("n_harmonics", f"must be an integer ≥ 1, got {self.n_harmonics}")
        step = (n_max - n_min) / self.n_harmonics
        frequencies = n_min + step * (np.arange(self.n_harmonics) + 0.5)
        amplitudes = np.sqrt(2.0 * self.displacement_psd(frequencies) * step)
        phases = np.vstack([rng.uniform(0.0, 2.0 * np.pi, self.n_harmonics)
                            for rng in _track_seeds(self.seed, self.mapping)])
        for name, value in (("frequencies", frequencies), ("amplitudes", amplitudes), ("phases", phases)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)  # cycle/m, m, rad

    @property
    def reference_psd(self) -> float:
        """Gd(n0) (m³)."""
        return ISO8608_CLASSES[self.class_name] if self.class_name is not None else float(self.gd_n0)

    def displacement_psd(self, n) -> np.ndarray:
        """Gd(n) = Gd(n0)(n/n0)^−2 (m³) at spatial frequency n (cycle/m)."""
        return self.reference_psd * (np.asarray(n, dtype=float) / ISO8608_N0) ** -2

    def band_variance(self) -> float:
        """Variance of the superposition, Σ Gd(n_i) Δn (m²)."""
        return float(np.sum(self.amplitudes**2) / 2.0)

    def _harmonic_sum(self, xi: np.ndarray, track_index: int, derivative: bool) -> np.ndarray:
        """Σ A_i cos(2π n_i ξ + ϕ_i) (m), or its ξ-derivative (m/m), at distances ξ (m)."""
        wavenumbers = 2.0 * np.pi * self.frequencies
        weights = -self.amplitudes * wavenumbers if derivative else self.amplitudes
        phases = self.phases[track_index]
        if xi.size >= 256 and _uniformly_spaced(xi):
            return _uniform_harmonic_sum(xi, wavenumbers, weights, phases, derivative)
        wave = np.sin if derivative else np.cos
        out = np.empty(xi.size)
        rows = max(1, _EVAL_CHUNK // self.n_harmonics)
        for lo in range(0, xi.size, rows):
            arg = np.multiply.outer(xi[lo:lo + rows], wavenumbers) + phases
            out[lo:lo + rows] = wave(arg) @ weights
        return out

    def profile(self, xi, gear: str = "nose") -> np.ndarray:
        """Elevation z (m) at distances ξ (m) of the track the given gear runs on."""
        xi = np.asarray(xi, dtype=float)
        track_index = _TRACK_OF_GEAR[self.mapping][GEARS.index(gear)]
        return self._harmonic_sum(xi.ravel(), track_index, derivative=False).reshape(xi.shape)

    def elevation(self, t):
        return _per_gear(self.track, self.mapping, t, lambda xi, k: self._harmonic_sum(xi, k, False))

    def elevation_rate(self, t):
        """Exact du_g/dt = V dz/dξ (m/s)."""
        return self.track.speed * _per_gear(self.track, self.mapping, t,
                                            lambda xi, k: self._harmonic_sum(xi, k, True))

    def check_covers(self, duration):
        _check_duration(duration, self.duration)

    def describe(self):
        return {"type": "iso8608", "class": self.class_name, "gd_n0_m3": self.reference_psd,
                "seed": self.seed, "mapping": self.mapping, "band_cycle_m": list(self.band),
                "n_harmonics": self.n_harmonics, "band_variance_m2": self.band_variance(),
                "speed_m_s": self.track.speed, "wheelbase_m": self.track.wheelbase,
                "duration_s": self.duration}
