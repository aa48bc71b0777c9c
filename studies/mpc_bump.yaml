# Model-predictive control of the active force on a bump (issue 12): every controller of the tool side
# by side on one runway, each scored by the optimal-control bound's comfort objective
# J = (a_w,z)² + (0.40·a_w,pitch)² + (0.63·a_w,roll)² + 1e-6·Σ mean (F/F_max)² (m/s²)².
# The runway is the paper's nose bump (40 mm, one-minus-cosine, 0.8 s at 55.5 m/s: 44 m long) laid
# across the whole runway, so that the main gears meet it (a + b)/V = 0.175 s after the nose: the
# wheelbase preview is then exact (the paper's own bumps are given in time per gear, with no track,
# and allow no preview). Every active law has the default servo's reach (G·l_max², 25 % of the static
# strut load: 10.8 kN nose, 21.6 kN main).
# - pid_zn: the paper's gains; pid_optimised: the gains studies/optimize_gains_bump.yaml finds on the
#   paper's bumps (kp, ki on their latch caps; not re-tuned for this runway);
# - skyhook: the ζ = 0.7 design at the PID's reach;
# - lqr: the infinite-horizon LQR in deviation coordinates with the exact cost and Bryson's weights
#   (optimize/lqr.py exact_lqr, docs/mpc.md), force clipped;
# - mpc_none / mpc_wheelbase: the MPC (optimize/mpc.py), 10 ms interval, 0.1 s horizon, on the exact
#   LQR's state and cost (deviation coordinates, analogue filters, Van Loan cost, Bryson's weights)
#   with its Riccati P as terminal cost, without preview (the runway held at its measured value) and
#   with the wheelbase preview (the mains get what the nose rolled over);
# - the bound: one QP over the whole record with full knowledge of the runway (optimize/bound.py).
# Size: 5 s at 1 ms, 7 cases; the two MPC runs take 1000 QP solves.
name: mpc_bump
kind: compare
description: MPC without and with wheelbase preview against passive, PID, sky-hook, LQR and the optimal-control bound on a full-width bump.
aircraft:
  preset: fokker_paper
runway:
  type: bumps
  speed: 55.5
  bumps: [{position: 20.0, length: 44.4, height: 0.04, track: full}]
simulation:
  duration: 5.0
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
  - name: lqr
    gear: {type: lqr}
  - name: mpc_none
    gear: {type: mpc, horizon: 0.1, preview: none}
  - name: mpc_wheelbase
    gear: {type: mpc, horizon: 0.1, preview: wheelbase}
optimal_control: {enabled: true}
