"""Runway inputs: the elevation under each tyre as an exact function of time.

Every runway is an object with ``elevation(t) -> (len(t), 3)`` array in metres, gear order nose, left,
right (docs/model.md §1, §4). The simulator samples it at the points it needs; it never holds it as a
zero-order hold. This module holds the common interface and the deterministic bumps; the random and
measured profiles live in ``models.runway_random`` and ``models.runway_profile``. No file I/O here.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .parameters import GEARS


class RunwayError(ValueError):
    """A runway that cannot be built or cannot cover the requested run (bad input, not a bug).
    `field`: the runway's parameter at fault (its constructor argument, e.g. 'mapping', 'seed',
    'file'), or 'duration' for the run it must cover; `problem`: what is wrong, one line. The app
    layer maps `field` to the study key."""

    def __init__(self, field: str, problem: str):
        super().__init__(f"{field}: {problem}")
        self.field = field
        self.problem = problem


@dataclass(frozen=True)
class GearTrack:
    """Where the gears run: ground speed V (m/s) and the nose-to-main distance a + b (m)."""

    speed: float
    wheelbase: float

    @property
    def main_delay(self) -> float:
        """Time (s) for the main gears to reach a point the nose gear passes at t = 0."""
        return self.wheelbase / self.speed


class RunwayInput:
    """Interface every runway implements."""

    def elevation(self, t: np.ndarray) -> np.ndarray:
        """Runway elevation u_g (m) under nose, left, right tyre at times t (s); shape (len(t), 3)."""
        raise NotImplementedError

    def elevation_rate(self, t: np.ndarray) -> np.ndarray:
        """du_g/dt (m/s), shape (len(t), 3). Default: central difference of `elevation` (only the
        SciPy oracle and plots use this; the integrators differentiate their own interpolant)."""
        t = np.asarray(t, dtype=float)
        step = 1e-7
        return (self.elevation(t + step) - self.elevation(t - step)) / (2 * step)

    def breakpoints(self) -> np.ndarray:
        """Times (s) where u_g or its slope is not smooth (bump ends, interpolation knots)."""
        return np.empty(0)

    def check_covers(self, duration: float) -> None:
        """Raise RunwayError if the runway cannot supply inputs on [0, duration]."""

    def describe(self) -> dict:
        """JSON-ready description for metrics and the report."""
        return {}


def one_minus_cosine(t: np.ndarray, height: float, start: float, length: float) -> np.ndarray:
    """(H/2)(1 - cos(2π(t - t0)/Tb)) on [t0, t0 + Tb], zero elsewhere (docs/model.md §3, shifted reading)."""
    t = np.asarray(t, dtype=float)
    phase = (t - start) / length
    inside = (phase >= 0.0) & (phase <= 1.0)
    # the cosine only where the bump is (a 0.8-s bump on a 10-s grid: a twelfth of the samples)
    out = np.zeros(np.shape(phase))
    out[inside] = 0.5 * height * (1.0 - np.cos(2.0 * np.pi * phase[inside]))
    return out


def one_minus_cosine_rate(t: np.ndarray, height: float, start: float, length: float) -> np.ndarray:
    """Time derivative of `one_minus_cosine` (m/s)."""
    t = np.asarray(t, dtype=float)
    phase = (t - start) / length
    inside = (phase >= 0.0) & (phase <= 1.0)
    omega = 2.0 * np.pi / length
    out = np.zeros(np.shape(phase))
    out[inside] = 0.5 * height * omega * np.sin(omega * (t[inside] - start))
    return out


@dataclass(frozen=True)
class TimedBump:
    """One-minus-cosine bump under one gear, in time: height (m), start (s), duration (s)."""

    gear: str
    height: float
    start: float
    duration: float


PAPER_BUMP_SPEED = 55.5  # m/s: the paper's §7 bumps are given in time, at this ground speed
PAPER_BUMPS = (
    TimedBump("nose", 0.040, 0.2, 0.8),
    TimedBump("right", 0.060, 2.6, 0.8),
    TimedBump("left", 0.100, 5.0, 0.8),
)


@dataclass(frozen=True)
class PaperBumps(RunwayInput):
    """The paper's §7 input (eqs 22–24): each bump applied to one gear at a given time."""

    bumps: tuple[TimedBump, ...] = PAPER_BUMPS

    def elevation(self, t):
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, 3))
        for bump in self.bumps:
            out[:, GEARS.index(bump.gear)] += one_minus_cosine(t, bump.height, bump.start, bump.duration)
        return out

    def elevation_rate(self, t):
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, 3))
        for bump in self.bumps:
            out[:, GEARS.index(bump.gear)] += one_minus_cosine_rate(t, bump.height, bump.start, bump.duration)
        return out

    def breakpoints(self):
        return np.array(sorted({b.start for b in self.bumps} | {b.start + b.duration for b in self.bumps}))

    def describe(self):
        return {"type": "paper_bumps",
                "bumps": [{"gear": b.gear, "height_m": b.height, "start_s": b.start, "duration_s": b.duration}
                          for b in self.bumps]}


TRACK_GEARS = {"centre": ("nose",), "left": ("left",), "right": ("right",), "full": GEARS}


@dataclass(frozen=True)
class PlacedBump:
    """One-minus-cosine bump at a place on the runway: start distance (m), length (m), height (m),
    track centre | left | right | full (full width: met by all three gears)."""

    position: float
    length: float
    height: float
    track: str = "full"


@dataclass(frozen=True)
class PhysicalBumps(RunwayInput):
    """Bumps placed along the runway; the nose meets a point at x/V, the mains (a + b)/V later."""

    bumps: tuple[PlacedBump, ...]
    track: GearTrack = field(default_factory=lambda: GearTrack(PAPER_BUMP_SPEED, 9.7))

    def _timed(self):
        for bump in self.bumps:
            for gear in TRACK_GEARS[bump.track]:
                delay = 0.0 if gear == "nose" else self.track.main_delay
                yield gear, bump.height, bump.position / self.track.speed + delay, bump.length / self.track.speed

    def elevation(self, t):
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, 3))
        for gear, height, start, duration in self._timed():
            out[:, GEARS.index(gear)] += one_minus_cosine(t, height, start, duration)
        return out

    def elevation_rate(self, t):
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, 3))
        for gear, height, start, duration in self._timed():
            out[:, GEARS.index(gear)] += one_minus_cosine_rate(t, height, start, duration)
        return out

    def breakpoints(self):
        return np.array(sorted({s for _, _, s, _ in self._timed()} | {s + d for _, _, s, d in self._timed()}))

    def describe(self):
        return {"type": "bumps", "speed_m_s": self.track.speed, "wheelbase_m": self.track.wheelbase,
                "bumps": [{"position_m": b.position, "length_m": b.length, "height_m": b.height,
                           "track": b.track} for b in self.bumps]}


@dataclass(frozen=True)
class UniformStep(RunwayInput):
    """A smooth ramp of the whole runway under all three gears at once (a test input): rises from 0
    to `height` (m) between `start` and `start + rise` (s) as a half-cosine, then stays."""

    height: float
    start: float = 0.1
    rise: float = 0.2

    def elevation(self, t):
        t = np.asarray(t, dtype=float)
        phase = np.clip((t - self.start) / self.rise, 0.0, 1.0)
        z = 0.5 * self.height * (1.0 - np.cos(np.pi * phase))
        return np.repeat(z[:, None], 3, axis=1)

    def breakpoints(self):
        return np.array([self.start, self.start + self.rise])

    def describe(self):
        return {"type": "uniform_step", "height_m": self.height}
