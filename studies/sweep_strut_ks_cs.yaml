# Main-gear strut stiffness × damping on the paper's class-E random runway (Table 5: σ 32 mm at
# 5 m/s, one profile under all three gears, 10 s), passive gear, Fokker aircraft of Table 1:
# ks2 = ks3 from 0.6 to 2 × the paper's 4.08e5 N/m, cs2 = cs3 from 0.25 to 1.6 × its 6.25e5 N·s/m
# (left and right main gear tied). Size: 6 × 6 = 36 cases of 10 s on the exact path, ≈ 0.15 s each
# with their metrics (≈ 5 s on 2 cores); the stroke limit is drawn on the contour map where a strut
# would use its whole stroke.
# The grid's best admissible case lies on its softest damper (the low end of cs2): the grid does not
# bracket the optimum. `refine:` is therefore on (docs/sweep.md §1.4): while the best lies on an
# axis end, one log step beyond it (÷ 2 or × 2, every value of the other axis, at most 4 steps,
# ≈ 6 cases a step); then a local NLP from the best case (the optimize_design kind: IPOPT, exact
# gradients, minimising a_v with the stroke and tyre contact held; ≈ 15 s), re-simulated, judged
# by the verdict and reported with what holds it (the constraint and its multiplier).
name: sweep_strut_ks_cs
kind: sweep
description: Main-gear strut stiffness and damping (left = right) on the class-E random runway, passive Fokker.
base:
  name: strut_base
  kind: simulate
  description: Passive Fokker on the paper's class-E random runway at 5 m/s (Table 6 case).
  aircraft: {preset: fokker_paper}
  gear: {type: passive}
  runway: {type: random, class: E, speed: 5.0, seed: 1, mapping: same, spacing: 0.05}
  simulation: {duration: 10.0, output_dt: 0.001, integrator: auto}
sweep:
  axes:
    - {key: aircraft.overrides.ks2, linspace: [2.45e5, 8.16e5, 6]}
    - {key: aircraft.overrides.cs2, logspace: [1.5625e5, 1.0e6, 6]}
  tie:
    - [aircraft.overrides.ks2, aircraft.overrides.ks3]
    - [aircraft.overrides.cs2, aircraft.overrides.cs3]
  metrics: [rms.bounce_acc, rms.pitch_acc, comfort.total.a_v, peaks.bounce_acc_abs_max, stability.stroke_used,
            peaks.tyre_force_min, rms.strut]
  max_cases: 36
refine:
  metric: comfort.total.a_v
  extend: {max_steps: 4, factor: 2.0}
  local: true
