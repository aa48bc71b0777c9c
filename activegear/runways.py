"""The study's `runway` section: its schema, the checks that need the aircraft and the duration,
and building the runway object from it (models.runway*). The only place that maps a runway's
parameter (RunwayError.field) to its study key. No physics here; no file I/O but reading a
profile CSV the section names.
"""
from __future__ import annotations

from pathlib import Path

from activegear.models.parameters import GEARS
from activegear.models.runway import (PAPER_BUMP_SPEED, GearTrack, PaperBumps, PhysicalBumps, PlacedBump, RunwayError,
                                      TimedBump, TRACK_GEARS)
from activegear.models.runway_profile import PROFILE_MAPPINGS, MeasuredProfileRunway
from activegear.models.runway_random import (_TIME_MARGIN, GEAR_MAPPINGS, ISO8608_BAND, ISO8608_CLASSES, SHAPING_ALPHA,
                                             SHAPING_CLASSES as SHAPING_SIGMAS, Iso8608Runway, ShapingFilterRunway)

from .formats import ProfileFileError, read_profile_csv
from .schema import Checker, Choice, Integer, ListOf, Number, Pair, Section, Text

# Size limits of a runway, checked before it is built (see activegear.study for the others):
# - random runway: profile points generated, V·(duration + margin)/spacing per track, each a few
#   float arrays (draws, AR(1) values, knot distances, crossing times): 1e7 points ≈ 0.5 GB.
MAX_RUNWAY_POINTS = 10_000_000
# - ISO 8608: harmonics (2e4 over the default band are bins of 1.4e-4 cycle/m: a 7-km wavelength,
#   longer than any runway; 10 × the default), and the harmonic sum's work, harmonics × input
#   samples read (three per output interval, per track read): 1e11 multiply-adds is ≈ 30 s of
#   BLAS, its intermediate arrays (√samples × harmonics) below 2 GB.
MAX_HARMONICS = 20_000
MAX_HARMONIC_EVALUATIONS = 1e11
# Ground speed: 150 m/s (290 kt) is above any aircraft's take-off or landing ground speed.
MAX_SPEED = 150.0
# The allowed values are the models' own (models.runway_random, models.runway_profile).
RANDOM_MAPPINGS = GEAR_MAPPINGS
SHAPING_CLASSES = tuple(SHAPING_SIGMAS)
ISO_CLASSES = tuple(ISO8608_CLASSES)
RUNWAY_TYPES = ("paper_bumps", "bumps", "random", "iso8608", "profile")
# `runway.analysis` of a random runway: simulate it, or its stationary RMS by the covariance
# (Lyapunov) analysis of models.covariance (the simulate kind's own runway, a linear gear only).
ANALYSES = ("simulation", "covariance")

PAPER_BUMP_LIST = [{"gear": b.gear, "height": b.height, "start": b.start, "duration": b.duration}
                   for b in PaperBumps().bumps]


def _speed(default):
    return Number(default, gt=0, le=MAX_SPEED, unit="m/s", doc="ground speed")


RUNWAY = Section(
    fields={"type": Choice("paper_bumps", options=RUNWAY_TYPES)},
    variant_key="type",
    variants={
        "paper_bumps": {
            "speed": _speed(PAPER_BUMP_SPEED),
            "bumps": ListOf(PAPER_BUMP_LIST, item=Section(fields={
                "gear": Choice(options=GEARS), "height": Number(unit="m"),
                "start": Number(ge=0, unit="s"), "duration": Number(gt=0, unit="s")}), min_length=1),
        },
        "bumps": {
            "speed": _speed(PAPER_BUMP_SPEED),
            "bumps": ListOf(item=Section(fields={
                "position": Number(ge=0, unit="m"), "length": Number(gt=0, unit="m"),
                "height": Number(unit="m"), "track": Choice("full", options=tuple(TRACK_GEARS))}), min_length=1),
        },
        "random": {
            "speed": _speed(5.0),
            "class": Choice(None, options=SHAPING_CLASSES, doc="Table 5 class; default E when sigma is not given"),
            "sigma": Number(None, gt=0, unit="m", doc="standard deviation, instead of class"),
            "alpha": Number(SHAPING_ALPHA, gt=0, unit="rad/m"),
            "seed": Integer(1, ge=0),
            "mapping": Choice("delayed", options=RANDOM_MAPPINGS),
            "spacing": Number(0.05, gt=0, unit="m"),
            "analysis": Choice("simulation", options=ANALYSES,
                               doc="covariance: stationary RMS without simulation (kind simulate, linear gear)"),
        },
        "iso8608": {
            "speed": _speed(5.0),
            "class": Choice("C", options=ISO_CLASSES),
            "seed": Integer(1, ge=0),
            "mapping": Choice("delayed", options=RANDOM_MAPPINGS),
            "band": Pair(list(ISO8608_BAND), doc="spatial frequency band, cycle/m"),
            "n_harmonics": Integer(2000, ge=1),
        },
        "profile": {
            "speed": _speed(5.0),
            "file": Text(doc="CSV with header distance_m, elevation_m"),
            "mapping": Choice("delayed", options=PROFILE_MAPPINGS),
            "start_distance": Number(None, ge=0, unit="m", doc="nose position at t = 0; default: first distance + a + b"),
        },
    },
)

def track_for(runway: dict, parameters) -> GearTrack:
    return GearTrack(speed=runway["speed"], wheelbase=parameters["a"] + parameters["b"])


def check_runway_keys(section: dict, parameters, duration: float, checker: Checker, key: str = "runway") -> bool:
    """Keys that would be ignored, and sizes, before the runway is built (False after an error).
    `paper_bumps` are defined in time (eqs 22–24, at 55.5 m/s): another speed would change nothing,
    so it is refused. A random runway takes class or sigma, not both (the class is filled in, E by
    default, when sigma is not given), and at most MAX_RUNWAY_POINTS profile points; ISO 8608 at
    most MAX_HARMONICS harmonics."""
    kind = section["type"]
    ok = True
    if kind == "paper_bumps" and abs(section["speed"] - PAPER_BUMP_SPEED) > 1e-9:
        checker.error(f"{key}.speed", f"the paper's bumps are defined in time at {PAPER_BUMP_SPEED:g} m/s, so another "
                                      f"speed would change nothing (got {section['speed']:g}); use runway.type: bumps "
                                      f"for physical bumps passed at another speed")
        ok = False
    elif kind == "random":
        if section["class"] is not None and section["sigma"] is not None:
            checker.error(f"{key}.sigma", f"give class or sigma, not both (class {section['class']} is σ = "
                                          f"{_shaping_sigma(section['class']):g} m): to set σ, remove class "
                                          f"(--set {key}.class=null)")
            return False
        if section["class"] is None and section["sigma"] is None:
            section["class"] = "E"
        if section.get("analysis") == "covariance" and key != "runway":
            checker.error(f"{key}.analysis", "covariance is the simulate kind's analysis of its own runway; a "
                                             "scenario's runway is simulated (use analysis: simulation)")
            ok = False
        tracks = 3 if section["mapping"] == "independent" else 1
        speed, spacing = section["speed"], section["spacing"]
        points = tracks * ((speed * (duration + _TIME_MARGIN) + parameters["a"] + parameters["b"]) / spacing + 2)
        if not points <= MAX_RUNWAY_POINTS:
            defaults = RUNWAY.variants["random"]
            if spacing < defaults["spacing"].default:
                blame, value = f"{key}.spacing", f"{spacing:g} m"
            elif speed > defaults["speed"].default:
                blame, value = f"{key}.speed", f"{speed:g} m/s"
            else:
                blame, value = key[:-len("runway")] + "simulation.duration", f"{duration:g} s"
            checker.error(blame, f"{value} gives {points:.3g} profile points ({tracks} track(s), {speed:g} m/s "
                                 f"over {duration:g} s + {_TIME_MARGIN:g} s at {spacing:g} m); the limit is "
                                 f"{MAX_RUNWAY_POINTS:.3g}")
            ok = False
    elif kind == "iso8608" and section["n_harmonics"] > MAX_HARMONICS:
        checker.error(f"{key}.n_harmonics", f"{section['n_harmonics']:.3g} harmonics; the limit is {MAX_HARMONICS} "
                                            f"(bins of {(section['band'][1] - section['band'][0]) / MAX_HARMONICS:.2g} "
                                            f"cycle/m already resolve wavelengths longer than any runway)")
        ok = False
    return ok


def _shaping_sigma(name: str) -> float:
    return SHAPING_SIGMAS[name]


def build_runway(section: dict, parameters, duration: float, base_dir: Path, checker: Checker, key: str = "runway"):
    """The runway object for a resolved `runway` section, or None after recording errors."""
    kind = section["type"]
    track = track_for(section, parameters)
    if not check_runway_keys(section, parameters, duration, checker, key):
        return None
    try:
        if kind == "paper_bumps":
            for i, bump in enumerate(section["bumps"]):
                if bump["start"] >= duration:
                    checker.error(f"{key}.bumps[{i}].start", f"the bump starts at {bump['start']:g} s, at or "
                                                              f"after the end of the run ({duration:g} s)")
            runway = PaperBumps(tuple(TimedBump(**b) for b in section["bumps"]))
        elif kind == "bumps":
            runway = PhysicalBumps(tuple(PlacedBump(**b) for b in section["bumps"]), track)
            for i, bump in enumerate(section["bumps"]):
                if bump["position"] / track.speed >= duration:
                    checker.error(f"{key}.bumps[{i}].position",
                                  f"the nose reaches {bump['position']:g} m at {bump['position'] / track.speed:g} s, "
                                  f"after the end of the run ({duration:g} s at {track.speed:g} m/s)")
        elif kind == "random":
            sigma = section["sigma"] if section["class"] is None else SHAPING_SIGMAS[section["class"]]
            runway = ShapingFilterRunway(sigma=sigma, alpha=section["alpha"], track=track, seed=section["seed"],
                                         mapping=section["mapping"], spacing=section["spacing"], duration=duration)
        elif kind == "iso8608":
            runway = Iso8608Runway(class_name=section["class"], track=track, seed=section["seed"],
                                   mapping=section["mapping"], band=tuple(section["band"]),
                                   n_harmonics=section["n_harmonics"], duration=duration)
        else:
            file = Path(section["file"])
            file = file if file.is_absolute() else base_dir / file
            distance, elevation = read_profile_csv(file)
            runway = MeasuredProfileRunway(distance_m=distance, elevation_m=elevation, track=track,
                                           mapping=section["mapping"], start_distance=section["start_distance"])
        runway.check_covers(duration)
        return runway
    except ProfileFileError as exc:
        checker.error(f"{key}.file", str(exc))
    except RunwayError as exc:
        checker.error(runway_key(exc.field, key), exc.problem)
    return None


# The runway objects' parameters (models.runway*, RunwayError.field) that are not named as the
# study's runway keys; every other field is the key of the same name under `runway`.
FIELD_KEYS = {"duration": "simulation.duration", "class_name": "class"}


def runway_key(field: str, key: str = "runway") -> str:
    """The study key of a runway parameter: `simulation.duration` for the run's length (beside a
    scenario's runway in compare: `scenarios[i].simulation.duration`), else `<key>.<field>`."""
    mapped = FIELD_KEYS.get(field, field)
    if mapped.startswith("simulation."):
        return key[:-len("runway")] + mapped
    return f"{key}.{mapped}"


