# The optimal-control bound on the paper's bump case (issue 11, item 3): the force history per gear
# that minimises the ISO 2631 seated comfort objective — (k·a_w)² on bounce (Wk), pitch and roll
# (We), i.e. the point vibration total a_v², plus a small force term that keeps the QP strictly
# convex — with full knowledge of the runway, within the default actuator's reach (G·l_max²: 25 % of
# the static strut load, 10.8 kN nose, 21.6 kN main), the struts' travel and tyre contact. One convex
# QP on the linear plant, forces held over 5 ms (optimize/bound.py, docs/optimal_control.md).
# Beside it, each simulated with CVODES and scored by the same objective: the passive gear, the
# paper's PID gains (Ziegler–Nichols) through the default servo, and the ζ = 0.7 sky-hook at the
# PID's reach (studies/skyhook_bumps.yaml), and the PID with the gains studies/optimize_gains_bump.yaml
# finds for a_v on this case (rounded to 3 digits; tests/test_readme_numbers.py checks they are that
# study's optimum). A further controller is one more entry of `controllers`.
name: optimal_control_bump
kind: optimal_control
description: The optimal-control bound on the paper's bump case, beside passive, PID (paper gains) and sky-hook.
aircraft:
  preset: fokker_paper
runway: {type: paper_bumps, speed: 55.5}
simulation:
  duration: 10.0
  output_dt: 0.001
  integrator: cvodes
bound:
  control_interval: 0.005
  weights: {bounce: 1.0, pitch: 1.0, roll: 1.0, strut: 0.0, force: 1.0e-6}
  solver: hpipm
controllers:
  - name: passive
    gear: {type: passive}
  - name: zn_paper
    gear: {type: pid, gains: zn_paper}
  - name: pid_optimised
    gear:
      type: pid
      gains: {nose: {kp: -14.0, ki: -56.4, kd: 0.0324}, main: {kp: -30.7, ki: -20.0, kd: 0.175}}
  - name: skyhook
    gear:
      type: skyhook
      c_sky: {nose: 7.6e4, main: 8.4e4}
      F_max: {nose: 1.08e4, main: 2.16e4}
