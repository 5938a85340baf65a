# The slides' first example (WCCM 2024, "impedance matched shock wave propagation"): a water-like
# linear Mie-Grueneisen background, 400 x 10 x 10 cells on [-2, 2] x [-0.05, 0.05] x [-0.72, 0.72]
# cm, with a pressure jump of 1e8 Pa across x = 0 (the slides' density jump of 0.05 g/cm^3: here
# rho = rho0 / (1 - 0.05) = 1052.63 kg/m^3, which gives exactly 1e8 Pa with the linear
# Hugoniot form p = rho0 c0^2 (1 - rho0 / rho) of celeris-euler's Mie-Grueneisen EOS); a linear
# elastic slab on x in [0.5, 1.5] cm over the whole y-z section, impedance matched:
# rho_L c_L = rho0 c0 with c_L = sqrt((lambda + 2 mu) / rho_L) = c0 = 1414.2 m/s (rho_L = 1000,
# nu = 0.25: lambda + 2 mu = 1.2 E = rho0 c0^2 = 2e9 Pa). The lateral faces of both domains are
# symmetry planes. Linear acoustics: the jump splits into two waves of dp/2 at +-c0 with the
# particle velocity dp / (2 rho0 c0) = 35.36 m/s between them; the slab transmits the right-going
# wave without reflection, so at t = 12 us (front at x = 1.70 cm) the body and the background
# in the overlap both move at 35.36 m/s behind the front. SI units.
scene: {name: shock_tube_impedance, end_time: 12.0e-6, max_steps: 1000000}
output: {every: 1.0e-6, fields: [velocity, pressure, density, stress]}
euler:
  ranks: 2
  grid: {lower: [-0.02, -0.0005, -0.0072], upper: [0.02, 0.0005, 0.0072], cells: [400, 10, 10]}
  boundary: {x-: outflow, x+: outflow, y-: symmetry, y+: symmetry, z-: symmetry, z+: symmetry}
  dt_growth: 10   # the coupler owns the clock: report the CFL step, not a growth limit
  materials:
    water: {eos: {type: mie-gruneisen, rho0: 1000, c0: 1414.2, s: 0.0, gamma0: 0.0}}
  regions:
    - {material: water, box: {lower: [-0.02, -0.0005, -0.0072], upper: [0.0, 0.0005, 0.0072]},
       density: 1052.6315789, pressure: 1.0e8, velocity: [0, 0, 0]}
    # p = 0 at rho = rho0 whatever e (gamma0 = 0); a positive e keeps round-off off e = 0
    - {material: water, box: {lower: [0.0, -0.0005, -0.0072], upper: [0.02, 0.0005, 0.0072]},
       density: 1000, energy: 1.0e3}
lagrange:
  ranks: 1
  mesh: {generator: box, lower: [0.005, -0.0005, -0.0072], upper: [0.015, 0.0005, 0.0072],
         cells: [100, 1, 10]}
  materials:
    slab: {model: linear-elastic, density: 1000, youngs_modulus: 1.6666667e9, poisson_ratio: 0.25}
  boundary: {y-: symmetry, y+: symmetry, z-: symmetry, z+: symmetry}
# One sample per element (coupling.samples: 1): the slab's elements are one cell long in x and z
# (and uniform in y), and with k = 2 every acceptance number came out the same to 1 % (css-offset:
# L1 1.537e-3 vs 1.549e-3 with k = 1, plateau -0.224 % both, reflection 0.897 % both, momentum
# 2.47e-4 vs 2.49e-4, energy 1.52e-4 vs 1.53e-4; css likewise) at 8 times the samples to deposit.
coupling: {method: mifem, scheme: css-offset, dt_safety: 0.5, samples: 1}
reference: {kind: linear-acoustic-riemann}
