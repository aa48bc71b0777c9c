# Local sensitivities of the passive Fokker 100 (Table 1) on the paper's bump case: the elasticity
# (p/m)·∂m/∂p of three metrics to every Table 1 parameter and to the taxi speed, by reverse-mode AD
# through the fixed-path RK4 record (docs/sensitivity.md).
# The paper's bumps are given in time; speed needs bumps placed in space, so here they are the same
# three one-minus-cosine bumps as `bumps` at 55.5 m/s: 0.8 s = 44.4 m long, the nose's at 11.1 m
# (0.2 s), the mains' where they reach them at 2.6 s and 5.0 s (position + a + b = 144.3 m, 277.5 m).
# At 55.5 m/s the input equals the paper_bumps input to 1e-15 m.
# Size: one 10-s record at 1 ms (10 000 intervals), 3 adjoint sweeps, one exact-path run: a few
# seconds after the RK4 block and its adjoint are compiled (once per machine, cached).
name: sensitivity_nominal
kind: sensitivity
description: Local elasticities of the passive Fokker on the paper bump case, every Table 1 parameter and speed.
aircraft:
  preset: fokker_paper
gear:
  type: passive
runway:
  type: bumps
  speed: 55.5
  bumps:
    - {position: 11.1, length: 44.4, height: 0.04, track: centre}
    - {position: 134.6, length: 44.4, height: 0.06, track: right}
    - {position: 267.8, length: 44.4, height: 0.10, track: left}
simulation:
  duration: 10.0
  output_dt: 0.001
windows:
  nose: [0.0, 2.6]
  right: [2.6, 5.0]
  left: [5.0, 10.0]
sensitivity:
  method: local
  parameters: [table1, speed]
  metrics: [a_w_z, a_w_pitch, vdv_z, strut_travel_rms]
