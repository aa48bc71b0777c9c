# Your own controller in the loop (docs/own_controller.md): a sampled sky-hook with a dead band,
# in `compare` beside the passive gear and the built-in sky-hook, each with its stability verdict.
import numpy as np
import activegear


class DeadBandSkyhook:  # F = −c·v at each attachment (N), 0 while |v| is within the dead band (m/s)
    def __init__(self, c, dead_band):
        self.c, self.dead_band = np.asarray(c), dead_band

    def step(self, t, measurement, preview):
        v = np.array([measurement[f"attachment_velocity_{g}"] for g in ("nose", "left", "right")])
        return np.where(np.abs(v) > self.dead_band, -self.c * v, 0.0)


activegear.register_law("deadband_skyhook", DeadBandSkyhook, control_interval=0.005, parameters={
    "c": {"per_gear": True, "default": 8e4, "unit": "N·s/m", "ge": 0, "le": 4e5},
    "dead_band": {"default": 0.005, "unit": "m/s", "ge": 0}})
DURATION = 6.0  # s
result = activegear.run(activegear.load({
    "name": "own_controller", "kind": "compare", "simulation": {"duration": DURATION},
    "runway": {"type": "paper_bumps", "bumps": [{"gear": "right", "height": 0.06, "start": 0.2, "duration": 0.8}]},
    "cases": [{"name": "passive", "gear": {"type": "passive"}},
              {"name": "skyhook", "gear": {"type": "skyhook", "c_sky": 8e4, "tau_v": 0}},
              {"name": "deadband", "gear": {"type": "deadband_skyhook"}}]}))
for name, case in result.cases.items():
    print(f"{name:9s} RMS bounce acc {case.metrics['rms']['bounce_acc']:.4f} m/s², "
          f"accepted: {case.metrics['stability']['accepted']}")
