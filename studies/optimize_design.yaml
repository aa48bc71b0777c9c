# Passive strut design by NLP: the main gears' strut stiffness ks and damping cs (left = right),
# minimising the ISO 2631 point vibration total value a_v on the paper's 10-s bump case, with the
# strut's own travel (top-out at N/ks, bottom-out at the 0.40 m stroke), tyre contact and the return
# to equilibrium held on every sample. The start is the Fokker 100 of Table 1 (ks 4.08e5 N/m,
# cs 6.25e5 N·s/m per main gear); cs may go from 1e4 to 4× the Fokker's, ks up 4× and down to
# 2.17e5 N/m, just above 2.16e5 where the static load N/ks alone fills the 0.40 m stroke (refused at
# validation): the lower bound is no design choice, so the strut's travel constraint (stroke ≤ 1 on
# every sample) is what stops the spring getting softer. The report says what holds the optimum and
# puts it beside the Fokker values. A linear spring that soft sags over 90 % of its stroke statically:
# a design of this linear model, not of a real strut (docs/model.md, the strut's limits).
name: optimize_design
kind: optimize_design
description: Main-gear strut stiffness and damping minimising a_v on the paper's bump case.
gear: {type: passive}
runway: {type: paper_bumps, speed: 55.5}
simulation: {duration: 10.0, output_dt: 0.001}
windows: {nose: [0.0, 2.6], right: [2.6, 5.0], left: [5.0, 10.0]}
optimize:
  objective: {a_v: 1.0}
  bounds: {ks_main: [2.17e5, 1.6e6], cs_main: [1.0e4, 2.5e6]}
  max_iter: 60
