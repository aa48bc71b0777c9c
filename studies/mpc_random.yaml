# Model-predictive control on the paper's random runway (issue 12): class E (σ = 32 mm) at the paper's
# taxi speed of 5 m/s, one track (`delayed`: the mains roll over the nose's profile (a + b)/V = 1.94 s
# later, so the wheelbase preview is exact), seed 1. The same controllers as studies/mpc_bump.yaml,
# each scored by the optimal-control bound's comfort objective; the bound knows the whole runway.
# Size: 4 s at 1 ms, 7 cases; the two MPC runs take 800 QP solves.
name: mpc_random
kind: compare
description: MPC without and with wheelbase preview against passive, PID, sky-hook, LQR and the optimal-control bound on the class-E random runway at 5 m/s.
aircraft:
  preset: fokker_paper
runway: {type: random, class: E, speed: 5.0, seed: 1, mapping: delayed}
simulation:
  duration: 4.0
  output_dt: 0.001
cases:
  - name: passive
    gear: {type: passive}
  - name: pid_zn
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
  # The LQR's force weight by the rule of optimize/laws.py: the smallest w_F = 0.315²·10^(k/4)
  # (k = 0: Bryson's default) whose clip share on this runway is ≤ 5 % per gear: k = 1 here
  # (k = 0 clips 16–18 % of the steps; tests/optimize/test_lqr_baseline.py checks both).
  - name: lqr
    gear: {type: lqr, weight_force: 0.17645}
  # The MPCs: the exact LQR's state and cost (deviation coordinates, analogue filters, Van Loan cost,
  # Bryson's weights) with its Riccati P as terminal cost, the constraints, and the preview.
  - name: mpc_none
    gear: {type: mpc, horizon: 0.1, preview: none}
  - name: mpc_wheelbase
    gear: {type: mpc, horizon: 0.1, preview: wheelbase}
optimal_control: {enabled: true}
