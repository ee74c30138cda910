# Steady Darcy flow through a uniform column (verification scene): Q = K A dH / L exactly.
name: column_flow
geometry: {kind: column, axisymmetric: true, length: 0.5, diameter: 0.1, mesh_size: 0.01}
materials:
  column:
    porosity: 0.38
    laws:
      kappa: {constant: 1.0e-9}
boundaries:
  inlet: {head: 1.0}
  outlet: {head: 0.0}
effects: [flow]
