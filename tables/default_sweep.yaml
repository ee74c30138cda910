# Default micro sweep: produces the committed default tables (DESIGN 5.1/5.2, issue 6).
#   python -m micro.sweep tables/default_sweep.yaml --jobs 2 --resume      (make sweep)
# All columns: kappa(C) with fixed fines, then coupled DEM-PFV transport for lambda, delta, l_f, l_t.
output: default.h5                      # relative to this file -> tables/default.h5
skeletons: [FCC, FCC_star, SC_star, RND]
concentrations:                         # up to ~85-90% of the largest C random insertion reaches
  FCC: [0.0, 0.008, 0.016, 0.024, 0.032, 0.040]              # max reached 0.0485
  FCC_star: [0.0, 0.009, 0.018, 0.027, 0.036, 0.045]          # max reached 0.056
  SC_star: [0.0, 0.024, 0.048, 0.072, 0.096, 0.120]           # max reached 0.135
  RND: [0.0, 0.013, 0.026, 0.039, 0.052, 0.065]               # max reached 0.078
seeds: 3
# Boxes and durations are sized so that the whole sweep (72 points) runs in under an hour on 2 cores
# (docs/default_tables.md records the run); the flow-only sweep tables/flow_sweep.yaml uses larger boxes
# and shows the box-size effect on kappa.
box: {FCC: 2, FCC_star: 2, SC_star: 3, RND: 4.0}   # unit cells per side; RND: box edge in d_c
effects: [flow, transport, trapping]
d_c: 5.0e-3                             # m (seed paper)
fluid: {viscosity: 1.0e-3, density: 1000.0}
forcing: {pressure_gradient: 1.0e4}     # Pa/m (about one hydraulic gradient)
fines: {density: 2650.0, d_over_df: 8.0}
contact: {stiffness: 1.0e3, damping: 0.1}
run: {duration_over_transit: 8.0, dt_safety: 0.2}
# trap detection (micro/statistics.py): a fine is trapped while, over one transit time d_c/v_w, it stays within
# 0.01 |v_p| x (one transit) of where it was, i.e. it moves at less than 1 % of the fines' mean drift.  The value
# sits in the gap of the excursion distributions (docs/trap_detection.md): blocked fines (FCC, RND at high C)
# move 1e-4 - 1e-2 of the drift per transit, the moving population starts at ~0.015 in every skeleton.
# Trapping = stops longer than about one window, marked over their whole length.
statistics: {speed_threshold_over_vp: 0.01, window_over_transit: 1.0, fit_start_fraction: 0.2, n_bootstrap: 200}
skeleton_params:
  FCC_star: {enlargement: 0.02, displacement: 0.9}
  SC_star: {enlargement: 0.02, displacement: 0.9}
quick:                                  # --quick: tiny boxes, two concentrations, two seeds
  box: {FCC: 2, FCC_star: 2, SC_star: 2, RND: 4.0}
  concentrations: [0.0, 0.02]              # the same two for every skeleton
  seeds: 2
  duration_over_transit: 2.0
jobs: 1
