# Taxi speed from 5 to 80 m/s on two runways: physical one-minus-cosine bumps (a 30-mm, 2-m bump
# across the runway at 5 m and a 20-mm, 1-m bump under the left main gear at 15 m: each gear meets
# them at its own time, the mains (a + b)/V after the nose) and the paper's class-E random runway
# (shaping filter, Table 5, one profile under all three gears). Passive Fokker gear, 8 s each.
# Size: 2 runways × 6 speeds = 12 cases of 8 s on the exact path (≈ 0.15 s each with their
# metrics, ≈ 2 s on 2 cores).
name: sweep_speed
kind: sweep
description: Taxi speed 5–80 m/s over physical bumps and the class-E random runway, passive Fokker gear.
base:
  name: speed_base
  kind: simulate
  description: Passive Fokker over two physical bumps at 55.5 m/s (the paper's bump speed).
  aircraft: {preset: fokker_paper}
  gear: {type: passive}
  runway:
    type: bumps
    speed: 55.5
    bumps:
      - {position: 5.0, length: 2.0, height: 0.03, track: full}
      - {position: 15.0, length: 1.0, height: 0.02, track: left}
  simulation: {duration: 8.0, output_dt: 0.001, integrator: auto}
sweep:
  axes:
    - key: runway
      labels: [bumps, random_E]
      values:
        - type: bumps
          bumps:
            - {position: 5.0, length: 2.0, height: 0.03, track: full}
            - {position: 15.0, length: 1.0, height: 0.02, track: left}
        - {type: random, class: E, seed: 1, mapping: same, spacing: 0.05}
    - {key: runway.speed, linspace: [5.0, 80.0, 6]}
  metrics: [rms.bounce_acc, rms.pitch_acc, rms.roll_acc, comfort.total.a_v, peaks.bounce_acc_abs_max,
            stability.stroke_used, peaks.tyre_force_min]
  max_cases: 12
