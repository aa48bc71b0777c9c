# The MPC's constrained step under stress (issue 22, item 2): a 0.5-s horizon (50 stages of 10 ms, the
# soft strut and tyre rows at every 2-ms prediction sample: 150 force moves, 2241 soft rows) and a
# stroke limit that binds in most steps. The struts' compression travel is cut to 3 mm from static
# (stroke = static compression N/ks + 3 mm per gear; the stroke does not enter the equations of
# motion, only the limits and the verdict), and the aircraft meets the paper's nose bump (40 mm,
# 0.8 s at 55.5 m/s) across the whole runway, with the wheelbase preview. Without a limit the LQR
# compresses the struts 5–9 mm on this bump; the MPC holds them to 3 mm.
# The controller record (metrics.json `controller`) reports binding_steps and binding_share (the steps
# where a soft or rate row binds: the condensed QP by the dual active-set method), binding_solve_ms
# {median, p95, max}, failed_solves / iteration_cap_hits (a cap hit is not applied: `fallback`).
# Size: 1 s at 1 ms, 2 cases; 100 MPC steps.
name: mpc_stroke_limited
kind: compare
description: MPC with a 0.5-s horizon and strut compression travel cut to 3 mm on a full-width bump, the stroke limit binding in most steps.
aircraft:
  preset: fokker_paper
  overrides: {stroke1: 0.0671367013372957, stroke2: 0.21458823529411766, stroke3: 0.21458823529411766}
runway:
  type: bumps
  speed: 55.5
  bumps: [{position: 2.0, length: 44.4, height: 0.04, track: full}]
simulation:
  duration: 1.0
  output_dt: 0.001
cases:
  - name: passive
    gear: {type: passive}
  - name: mpc_stroke
    gear: {type: mpc, horizon: 0.5, preview: wheelbase}
