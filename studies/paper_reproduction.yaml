# The main job: the paper's passive-versus-PID results (Tables 4 and 6) rebuilt side by side.
# Passive gear against the PID gear with the paper's Ziegler–Nichols gains (Tables 2–3), on the
# paper's bump case and on its class-E random runway. The actuator is the project's documented
# default (G = 25 % of the static strut load at full valve, 40 Hz valve lag, momentum-consistent
# coupling, valve sign +1); the servo-gain sweep shows how the answer depends on G, the valve sign
# and the coupling — nothing is tuned to the paper's numbers.
name: paper_reproduction
kind: compare
description: Passive versus PID-ZN on the paper's bump and class-E random cases (Tables 4 and 6).
aircraft:
  preset: fokker_paper
cases:
  - name: passive
    gear: {type: passive}
  - name: pid_zn
    gear:
      type: pid
      gains: zn_paper
scenarios:
  - name: bump
    runway: {type: paper_bumps, speed: 55.5}
  - name: random
    runway: {type: random, class: E, speed: 5.0, seed: 1, mapping: same}
    # the seeds' reruns on the default integrator (auto): the exact map for the passive gear, RK4 for the PID
    variability: {seeds: 20}
simulation:
  duration: 10.0
  output_dt: 0.001
  # auto: the exact discrete map for the passive gear, the fixed RK4 path for the PID (within 1e-4
  # of CVODES's peak, tested). Measured on this job against integrator: cvodes, every metric with a
  # magnitude above 1e-6 agrees to 4e-6 relative; the run takes a third of the time.
  integrator: auto
# The optimal-control bound on the bump case (optimize/bound.py): what any actuator of the default
# servo's reach could do with full knowledge of the runway; the report's "What optimisation changes".
# Beside it, on the bump case only (not on the random runway's 20 seeds), the LQR and the MPC of the
# active force (optimize/laws.py: 10 ms interval, 0.1 s horizon, no runway preview — the paper's
# bumps are given in time per gear, so the mains' preview is not defined), scored by the same
# objective: the report's "MPC" section (studies/mpc_bump.yaml compares them with the preview).
optimal_control:
  enabled: true
  scenario: bump
  controllers:
    - name: lqr
      gear: {type: lqr}
    - name: mpc
      gear: {type: mpc, horizon: 0.1, preview: none}
servo_gain_sweep:
  enabled: true
  factors: [0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0]
  valve_signs: [1, -1]
  couplings: [consistent, paper]
  integrator: fixed
