# Quick flow-only sweep for tests and smoke runs (a few seconds to a minute):
#   python -m micro.sweep tables/quick_sweep.yaml --output /tmp/quick.h5
output: quick.h5
skeletons: [FCC, FCC_star, SC_star, RND]
concentrations: [0.0, 0.02]
seeds: 2
box: {FCC: 2, FCC_star: 2, SC_star: 2, RND: 4.0}
effects: [flow]
skeleton_params:
  FCC_star: {enlargement: 0.02, displacement: 0.9}
  SC_star: {enlargement: 0.02, displacement: 0.9}
quick:
  box: {FCC: 2, FCC_star: 2, SC_star: 2, RND: 4.0}
  concentrations: [0.0, 0.02]
  seeds: 2
  duration_over_transit: 1.0
