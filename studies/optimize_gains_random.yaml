# Sky-hook damping by NLP, robust over five random runways: the paper's class-E roughness at 5 m/s
# (Table 6's scenario), seeds 1–5, each 4 s, the objective their mean. Objective: the ISO 2631
# Wk-weighted RMS bounce acceleration plus a price on actuator force (1e-6 per N of RMS force:
# 10 kN of RMS force costs as much as 0.01 m/s² of a_w,z), so the optimum is a trade-off and not
# the upper bound. Groups nose / left / right: the mains may differ (the runway's two tracks do).
# Constraints on every sample of every seed: strut travel, tyre contact, stability (no end-offset
# constraint on a rough runway: the struts still move at the end; the verdict's relative return
# test judges each record). Starts: the textbook ζ = 0.7 design (studies/skyhook_bumps.yaml)
# and one seeded random point.
# Bounds: c_sky ≥ 0 is the law itself, named below: a sky-hook damper takes energy out of the body's
# absolute motion; a negative c_sky would push with the body's velocity and put energy in, another
# law (the gear schema refuses it). The report gives the multiplier on that limit, i.e. how much an
# energy-injecting law would still lower the objective.
name: optimize_gains_random
kind: optimize_gains
description: Sky-hook damping per gear, robust over five class-E random runways (mean a_w,z + force price).
gear:
  type: skyhook
  c_sky: {nose: 7.6e4, main: 8.4e4}
groups: nose_left_right
runway: {type: random, class: E, speed: 5.0, seed: 1, mapping: delayed, spacing: 0.05}
simulation: {duration: 4.0, output_dt: 0.001}
optimize:
  objective: {a_w_z: 1.0, force_rms: 1.0e-6}
  seeds: [1, 2, 3, 4, 5]
  random_starts: 1
  seed: 7
  max_iter: 60
  limit_reasons:
    c_sky_nose: {lower: "c_sky ≥ 0 is the sky-hook law: a damper to the sky dissipates; a negative one would inject energy (another law)"}
    c_sky_left: {lower: "c_sky ≥ 0 is the sky-hook law: a damper to the sky dissipates; a negative one would inject energy (another law)"}
    c_sky_right: {lower: "c_sky ≥ 0 is the sky-hook law: a damper to the sky dissipates; a negative one would inject energy (another law)"}
