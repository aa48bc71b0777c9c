# PID gains by NLP on the paper's 10-s bump case (Table 4's scenario: one bump under each gear in
# turn, 55.5 m/s). Objective: the ISO 2631 Wk-weighted RMS bounce acceleration (a_w,z) plus the
# We-weighted pitch and roll with their seated factors, i.e. the point vibration total value a_v.
# Constraints on every sample: strut travel, tyre contact, return to equilibrium (end offset and
# drift within 1 mm), and the loop's spectral abscissa ≤ 0 at equilibrium and at full valve
# (describing function). Solved on the smooth valve limit (≤ 1 % of the limit from the hard one),
# re-simulated with the hard limit and CVODES. Starts: the paper's gains (Tables 2–3), the model's
# own Ziegler–Nichols gains where its loop has an ultimate gain (with valve sign +1 it has none: the
# start is skipped, and said so) and two seeded random points (the problem is not convex: starts
# end at different local optima).
# Bounds: kp and ki may go negative, down to the model's own latch caps. With valve sign +1 a
# negative kp is a damper of −N·kp on the strut and a negative ki a spring of −N·ki (N the describing
# gain of F = G l|l| at full valve, 8 G l_max / (3π)): below −0.9 cs/N or −0.9 ks/N the strut's net
# damping or stiffness at full valve is negative and it latches (issue 8; optimize.pid
# sign_minus_caps gives the values for the Fokker and the default servo). Those caps are physical
# limits, named below; every other bound is the law's default box and is limiting if the optimum
# sits on it (then the report calls the point bound-limited).
name: optimize_gains_bump
kind: optimize_gains
description: PID gains minimising the ISO 2631 point vibration total value on the paper's bump case.
gear:
  type: pid
  gains: zn_paper
runway: {type: paper_bumps, speed: 55.5}
simulation: {duration: 10.0, output_dt: 0.001}
windows: {nose: [0.0, 2.6], right: [2.6, 5.0], left: [5.0, 10.0]}
optimize:
  objective: {a_v: 1.0}
  starts: [zn_paper, zn_model]
  random_starts: 2
  max_iter: 60
  bounds: {kp_nose: [-14.0, 100], kp_main: [-30.7, 100], ki_nose: [-66.1, 1000], ki_main: [-20.0, 1000]}
  limit_reasons:
    kp_nose: {lower: "negative-damper cap −0.9 cs1/N at full valve: below it the nose strut's net damping is negative at full valve and it latches"}
    kp_main: {lower: "negative-damper cap −0.9 cs2/N at full valve: below it the main struts' net damping is negative at full valve and they latch"}
    ki_nose: {lower: "negative-spring cap −0.9 ks1/N at full valve: below it the nose strut's net stiffness is negative at full valve and it latches"}
    ki_main: {lower: "negative-spring cap −0.9 ks2/N at full valve: below it the main struts' net stiffness is negative at full valve and they latch"}
