# PID gains by NLP: minimise the RMS bounce acceleration over one 30 mm bump under the right main
# gear (3 s), with valve sign −1 — the sign under which the PID loop can act against the strut's
# own spring (with +1 the optimum is no control at all; see the paper_reproduction report). IPOPT on
# the fixed path with exact gradients; every candidate re-simulated with CVODES and judged by the
# stability verdict. With valve sign −1, ki and kp are capped where their negative spring and
# damper would outweigh the strut's at full valve (the uncapped optimum latches). A 60 mm bump
# drives the valve into its limit for much of the record, and the kinks keep L-BFGS from meeting
# its tolerance (250 iterations); this smaller bump converges. A first step towards the
# optimisation issue.
name: optimize_pid_right_bump
kind: optimize_pid
description: PID gains minimising RMS bounce acceleration over one right-main bump (valve sign −1).
gear:
  type: pid
  gains: zn_paper
  actuator: {valve_sign: -1}
runway:
  type: paper_bumps
  bumps: [{gear: right, height: 0.03, start: 0.2, duration: 0.8}]
simulation: {duration: 3.0, output_dt: 0.001}
windows: {right: [0.0, 3.0]}
optimize:
  starts: [zn_paper]
  upper_bounds: {kp: 20, ki: 300, kd: 1}
