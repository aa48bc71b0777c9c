# Sky-hook against passive and PID on the paper's bump case (Table 4 rebuilt, the paper's metric).
# Each gear's force opposes the fuselage's absolute vertical velocity at its attachment,
# F = −c_sky·v (models/controllers/skyhook.py), through the servo valve's 4 ms lag, no force limit
# (a linear law). c_sky is the textbook sky-hook design from the aircraft's data, not tuned to the
# paper: the sprung mass each gear carries (static strut load / g: 4400 kg nose, 8800 kg per main)
# on its strut spring ks, damped to ζ = 0.7 by the sky-hook alone, c = 2ζ√(ks·m)
# (models.controllers.skyhook.design_damping: 7.62e4 nose, 8.39e4 main, rounded here).
# The unlimited sky-hook needs up to 39 kN on the left main gear; `skyhook_limited` gives it the PID
# servo's reach instead (F_max = G·l_max² of the default actuator, 25 % of the static strut load:
# 10.8 kN nose, 21.6 kN main), so that both active cases have the same actuator authority.
# The PID case is the paper's gains with the default actuator, as in paper_reproduction.
name: skyhook_bumps
kind: compare
description: Passive, PID (paper gains) and sky-hook (ζ = 0.7 design, unlimited and at the PID's reach) on the paper's bump case.
aircraft:
  preset: fokker_paper
cases:
  - name: passive
    gear: {type: passive}
  - name: pid_zn
    gear: {type: pid, gains: zn_paper}
  - name: skyhook
    gear:
      type: skyhook
      c_sky: {nose: 7.6e4, main: 8.4e4}
  - name: skyhook_limited
    gear:
      type: skyhook
      c_sky: {nose: 7.6e4, main: 8.4e4}
      F_max: {nose: 1.08e4, main: 2.16e4}
runway: {type: paper_bumps, speed: 55.5}
simulation:
  duration: 10.0
  output_dt: 0.001
  integrator: cvodes
