"""A second-order linear-acoustics background participant, for isolating the coupling scheme's
temporal error (benchmarks/coupler/time_convergence.py --background acoustic).

celeris-euler's Lagrange + remap step is first order in time at a fixed grid on the smooth pulse
of configs/acoustic_pulse_slab.yaml (its error halves with dt alone, without any body: 3.9e-4 at
Courant 0.4), which could hide the order of the coupling schemes in the coupled error (it does
not: the coupled differences change by less than 7 % with this participant, docs/coupling.md,
"Time convergence"). This participant takes the
euler role through the adapter (celeris._core.Participant) with the same staggered grid and the
same predictor-corrector, without the remap: linear acoustics about (rho0, 0) on the fixed
grid, p_t = -rho0 c0^2 u_x, rho0 u_t = -p_x + F, where F is the coupler's force:
    p_half = p - rho0 c0^2 dt/2 u_x^n,
    u^{n+1} = u^n + dt (-p_half_x + F) / (M + dM),
    p^{n+1} = p - rho0 c0^2 dt (u^n + u^{n+1})_x / 2,
which is second order in time (pressure at cells, velocity at nodes, M the background's nodal
mass from the densities it reports, dM the coupler's mass change). The grid is one cell thick
between symmetry planes, as in the scene: each of the four nodes of a node plane carries the
column (the coupler mirrors its force and mass change there as for celeris-euler). At the
end it writes its final state to <out>/acoustic_grid.npz (node x, velocity; cell x, pressure).

    python acoustic_grid.py --scene S --endpoint E --out DIR
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import pulse  # noqa: E402

from celeris import _core  # type: ignore[attr-defined]  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", required=True)
    ap.add_argument("--endpoint", required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--amplitude", type=float, default=pulse.AMPLITUDE, help="pulse amplitude, Pa")
    a = ap.parse_args(argv)
    pulse.AMPLITUDE = a.amplitude
    nx = pulse.CELLS
    dx = pulse.LENGTH / nx
    area = dx * dx  # the cell's y-z section (one cell thick, cubic cells)
    vol = dx * area
    K = pulse.RHO0 * pulse.C0**2
    xc = (np.arange(nx) + 0.5) * dx
    xn = np.arange(nx + 1) * dx
    p = pulse.profile(xc).astype(float)
    u = pulse.profile(xn) / pulse.Z_E
    n_nodes = 4 * (nx + 1)

    stress = np.zeros((nx, 6))
    density = np.zeros(nx)
    velocity = np.zeros((n_nodes, 3))
    energy = np.full(nx, 1.0e3)
    mass = np.zeros(n_nodes)
    force = np.zeros(3 * n_nodes)
    dmass = np.zeros(n_nodes)
    fraction = np.zeros(nx)
    pin_w = np.zeros(n_nodes)  # coupling.interface_velocity: pin (zeros when not sent)
    pin_v = np.zeros(3 * n_nodes)

    def publish():
        stress[:, 0] = stress[:, 1] = stress[:, 2] = -p
        density[:] = pulse.RHO0 / (1.0 - p / K)
        m = density * vol
        M = np.empty(nx + 1)
        M[1:-1] = 0.5 * (m[1:] + m[:-1])
        M[0], M[-1] = m[0], m[-1]  # outflow: the ghost cell repeats the boundary cell
        for c in range(4):
            velocity[c * (nx + 1):(c + 1) * (nx + 1), 0] = u
            mass[c * (nx + 1):(c + 1) * (nx + 1)] = M
        return M

    M = publish()
    dt_stable = 0.5 * dx / pulse.C0
    part = _core.Participant("euler", a.scene, 0, 1, a.endpoint)
    part.set_grid([0, 0, 0], [nx, 1, 1])
    part.set_stable_time_step(dt_stable)
    for name, arr in (("cell_stress", stress), ("cell_density", density),
                      ("node_velocity", velocity), ("cell_energy", energy), ("node_mass", mass)):
        part.write_data(name, arr)
    part.initialize()
    steps = 0
    trace = []  # per step: time at the end, u and p around the slab's left face (diagnostics)
    t = 0.0
    while part.ongoing:
        part.read_data("node_force", force)
        part.read_data("node_mass_increment", dmass)
        part.read_data("cell_artificial_fraction", fraction)
        part.read_data("node_pin_weight", pin_w)
        part.read_data("node_pin_velocity", pin_v)
        dt = part.time_step
        F = force.reshape(n_nodes, 3)[: nx + 1, 0]
        dM = dmass[: nx + 1]
        ph = p - 0.5 * K * dt * (u[1:] - u[:-1]) / dx
        pg = np.concatenate(([ph[0]], ph, [ph[-1]]))
        f = (pg[:-1] - pg[1:]) * area
        u_new = u + dt * (f + F) / (M + dM)
        w = pin_w[: nx + 1]
        u_new = u_new + w * (pin_v.reshape(n_nodes, 3)[: nx + 1, 0] - u_new)  # before the corrector
        p = p - K * dt * 0.5 * ((u[1:] + u_new[1:]) - (u[:-1] + u_new[:-1])) / dx
        u = u_new
        M = publish()
        steps += 1
        t += dt
        i0 = int(round(pulse.SLAB[0] / dx))
        trace.append([t, u[i0], u[i0 + 1], u[i0 - 1], p[i0 - 1], p[i0], F[i0], dM[i0]])
        part.advance(dt)
    part.finalize()
    a.out.mkdir(parents=True, exist_ok=True)
    np.savez(a.out / "acoustic_grid.npz", xn=xn, u=u, xc=xc, p=p, steps=steps,
             trace=np.array(trace))
    return 0


if __name__ == "__main__":
    sys.exit(main())
