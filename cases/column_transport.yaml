# Verification column: fines injected at the top (C_in = 0.01) of a clean column under downward seepage,
# advection + dispersion + trapping with constant laws: the breakthrough follows the mobile-immobile closed form.
name: column_transport
geometry: {kind: column, axisymmetric: true, length: 0.5, diameter: 0.05, mesh_size: 0.005}
materials:
  column:
    porosity: 0.4
    laws:
      kappa:  {constant: 1.0e-10}
      lambda: {constant: 0.8}
      delta:  {constant: 2.0e-3}
      l_f:    {constant: 0.5}
      l_t:    {constant: 0.25}
boundaries:
  inlet:  {head: 0.5, C_free: 0.01}
  outlet: {head: 0.0}
effects: [flow, advection, dispersion, trapping]
time: {end: 400.0, output_every: 20.0, dt_initial: 0.5}
output: {profiles: [{name: axis, r: 0.0}]}
