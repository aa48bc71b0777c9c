# Global sensitivities of the passive Fokker 100 on the paper's three bumps: first-order and total
# Sobol indices (Saltelli sampling and estimators of SALib) of comfort and strut travel to the strut
# stiffness and damping of the nose and main gears (left = right), the main tyre stiffness and the
# fuselage mass, each over ±20 % of its Table 1 value.
# Size: N = 32, 6 parameters: 32 × (6 + 2) = 256 cases of a 6-s record at 1 ms (the left bump ends
# at 5.8 s), one batched Function on both cores (≈ 35 ms a case on one core): ≈ 10 s on a quiet
# 2-core machine, 36 s measured with the machine shared (load 6), after the RK4 block and its
# adjoint are compiled (once per machine, cached). The confidence intervals are wide at this N
# (SALib's bootstrap, ±0.1–0.4 on the largest S1): raise samples (a power of 2) to narrow them.
name: sobol_passive
kind: sensitivity
description: Sobol indices of the passive gear on the paper bumps, strut, tyre and mass parameters at ±20 %.
aircraft:
  preset: fokker_paper
gear:
  type: passive
runway:
  type: paper_bumps
simulation:
  duration: 6.0
  output_dt: 0.001
sensitivity:
  method: sobol
  parameters: [ks_nose, ks_main, cs_nose, cs_main, kt_main, M]
  metrics: [a_w_z, a_w_pitch, strut_travel_rms]
  relative: 0.2
  samples: 32
  seed: 1
