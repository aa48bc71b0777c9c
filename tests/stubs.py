"""Small stand-ins shared by tests."""
import numpy as np


class ConstantRunway:
    """A runway whose elevation (m) and its rate (m/s) under each gear never change."""

    def __init__(self, ground, ground_rate):
        self.ground, self.ground_rate = ground, ground_rate

    def elevation(self, t):
        return np.tile(self.ground, (np.size(t), 1))

    def elevation_rate(self, t):
        return np.tile(self.ground_rate, (np.size(t), 1))
