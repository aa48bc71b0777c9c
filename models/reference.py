"""The paper's published results (docs/model.md §9.3), as data with their source, for comparison only:
nothing in the model reads them. No I/O.
"""

SOURCE = "Sivakumar & Haran (2015), J. Vibration and Control 21(2) 229-245"

# Table 4's windows, in its column order: the window of each paper bump.
TABLE4_WINDOWS = ("nose", "right", "left")

# Table 4: paper bumps, peak-to-peak per window.
TABLE4 = {
    "passive": {
        "bounce_acc_p2p": {"nose": 0.9, "right": 2.85, "left": 4.72},
        "bounce_p2p": {"nose": 0.012, "right": 0.0386, "left": 0.0645},
        "strut_travel": {"nose": 0.023, "right": 0.075, "left": 0.125},
    },
    "active": {
        "bounce_acc_p2p": {"nose": 0.52, "right": 1.28, "left": 2.26},
        "bounce_p2p": {"nose": 0.01, "right": 0.0288, "left": 0.050},
        "strut_travel": {"nose": 0.0174, "right": 0.0517, "left": 0.101},
    },
}

# Half a unit of the last printed digit: the rounding band of each Table 4 entry.
TABLE4_ROUNDING = {
    "bounce_acc_p2p": {"nose": 0.05, "right": 0.005, "left": 0.005},
    "bounce_p2p": {"nose": 0.0005, "right": 0.00005, "left": 0.00005},
}

# Table 6: class-E random runway, 5 m/s, 10 s, RMS over the record.
TABLE6 = {
    "passive": {"bounce_acc": 1.0126, "bounce": 0.014, "suspension_travel": 0.0274},
    "active": {"bounce_acc": 0.5298, "bounce": 0.0131, "suspension_travel": 0.0260},
}

# The paper's bump case: which gear each window's bump is under.
BUMPED_GEAR = {"nose": "nose", "right": "right", "left": "left"}

# The paper's claimed changes of its active gear against the passive one, %. The bump-case claims are
# the mean over Table 4's windows of each window's % change (its Table 4 gives −42.2, −55.1, −52.1 %
# for the acceleration: −49.8 %); the random-case claim is the % change of Table 6's RMS.
PAPER_CLAIMS = {"bump_displacement_p2p_change_pct": -21.0, "bump_acceleration_p2p_change_pct": -49.7,
                "settling_time_change_pct": -33.0, "random_acceleration_rms_change_pct": -47.6}
