"""A solver dummy in Python through celeris._core.Participant: the same participant as
dummy_cpp.cpp (see there for the closed-form checks), with numpy arrays handed to the adapter
without copies (write_data of float64 arrays; view() of the received traction).

    python dummy.py euler|lagrange --scene S --endpoint E --grid lx,ly,lz,ux,uy,uz,nx,ny,nz
                    --body lx,ly,lz,ux,uy,uz,nx,ny,nz [--p P --rho-e R --rho-l R --u ux,uy,uz
                    --dt DT --sleep S]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from celeris import _core  # type: ignore[attr-defined]


def floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def box_mesh(b: list[float]):
    n = [int(b[6]), int(b[7]), int(b[8])]
    i, j, k = np.meshgrid(*(np.arange(m + 1) for m in n), indexing="ij")
    ids = (i + (n[0] + 1) * (j + (n[1] + 1) * k)).transpose(2, 1, 0).ravel()  # x fastest
    x = np.empty((ids.size, 3))
    for d, idx in enumerate((i, j, k)):
        x[:, d] = (b[d] + (b[3 + d] - b[d]) * idx / n[d]).transpose(2, 1, 0).ravel()
    order = np.argsort(ids)
    x = x[order]

    def nid(a, bb, c):
        return a + (n[0] + 1) * (bb + (n[1] + 1) * c)

    hexes, faces = [], []
    local = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    for kk in range(n[2]):
        for jj in range(n[1]):
            for ii in range(n[0]):
                e = [nid(ii, jj, kk), nid(ii + 1, jj, kk), nid(ii + 1, jj + 1, kk),
                     nid(ii, jj + 1, kk), nid(ii, jj, kk + 1), nid(ii + 1, jj, kk + 1),
                     nid(ii + 1, jj + 1, kk + 1), nid(ii, jj + 1, kk + 1)]
                hexes.append(e)
                on = [kk == 0, kk == n[2] - 1, jj == 0, ii == n[0] - 1, jj == n[1] - 1, ii == 0]
                faces += [[e[c] for c in local[f]] for f in range(6) if on[f]]
    return x, np.array(hexes, dtype=np.int64), np.array(faces, dtype=np.int64)


def run_euler(a) -> int:
    g = a.grid
    n = [int(g[6]), int(g[7]), int(g[8])]
    h = [(g[3 + d] - g[d]) / n[d] for d in range(3)]
    cells, nodes = n[0] * n[1] * n[2], (n[0] + 1) * (n[1] + 1) * (n[2] + 1)
    stress = np.zeros((cells, 6))
    stress[:, :3] = -a.p
    density = np.full(cells, a.rho_e)
    energy = np.full(cells, 2.5e5)
    velocity = np.tile(np.array(a.u, dtype=float), (nodes, 1))
    mass = np.full(nodes, a.rho_e * h[0] * h[1] * h[2])
    force, dmass, fraction = np.zeros(3 * nodes), np.zeros(nodes), np.zeros(cells)

    p = _core.Participant("euler", a.scene, 0, 1, a.endpoint)
    p.set_grid([0, 0, 0], n)
    p.set_stable_time_step(a.dt)
    for name, arr in (("cell_stress", stress), ("cell_density", density),
                      ("node_velocity", velocity), ("cell_energy", energy), ("node_mass", mass)):
        p.write_data(name, arr)
    p.initialize()
    b = a.body
    vol = (b[3] - b[0]) * (b[4] - b[1]) * (b[5] - b[2])
    worst_f = worst_v = worst_m = 0.0
    steps = 0
    while p.ongoing:
        p.read_data("node_force", force)
        p.read_data("node_mass_increment", dmass)
        p.read_data("cell_artificial_fraction", fraction)
        worst_f = max(worst_f, float(np.abs(force).max()))
        worst_v = max(worst_v, abs(fraction.sum() * h[0] * h[1] * h[2] - vol) / vol)
        dm_exact = (a.rho_l - a.rho_e) * vol
        worst_m = max(worst_m, abs(dmass.sum() - dm_exact) / dm_exact)
        dt = p.time_step
        if a.sleep:
            time.sleep(a.sleep)
        steps += 1
        p.advance(dt)
    p.finalize()
    scale = a.p * h[0] * h[1]
    print(f"dummy.py euler: {steps} steps; max |F| = {worst_f:.3e} N ({worst_f / scale:.2e} of p h^2);"
          f" artificial volume rel error {worst_v:.2e}; sum dM rel error {worst_m:.2e}")
    return 0 if (worst_f <= 1e-9 * scale and worst_v <= 1e-9 and worst_m <= 1e-9 and steps) else 1


def run_lagrange(a) -> int:
    b = a.body
    x0, hexes, faces = box_mesh(b)
    nn, ne = x0.shape[0], hexes.shape[0]
    x = x0.copy()
    v = np.tile(np.array(a.u, dtype=float), (nn, 1))
    acc = np.zeros((nn, 3))
    stress = np.zeros((ne, 6))
    stress[:, :3] = -a.p
    rho = np.full(ne, a.rho_l)
    mass = np.ones(nn)

    p = _core.Participant("lagrange", a.scene, 0, 1, a.endpoint)
    p.set_mesh(np.arange(nn, dtype=np.int64), np.ones(nn, dtype=np.uint8), hexes,
               np.arange(ne, dtype=np.int64))
    p.set_surface(faces, 1)
    p.set_stable_time_step(a.dt)
    p.set_early_kinematics()  # the kinematics go before the (here trivial) stress update
    for name, arr in (("node_position", x), ("node_velocity", v), ("node_acceleration", acc),
                      ("element_stress", stress), ("element_density", rho), ("node_mass", mass)):
        p.write_data(name, arr)
    p.initialize()
    vol = (b[3] - b[0]) * (b[4] - b[1]) * (b[5] - b[2])
    area = 2 * ((b[3] - b[0]) * (b[4] - b[1]) + (b[4] - b[1]) * (b[5] - b[2])
                + (b[3] - b[0]) * (b[5] - b[2]))
    worst_sum = worst_vir = 0.0
    t, steps = 0.0, 0
    while p.ongoing:
        f = p.view("node_force").reshape(nn, 3)  # the received frame itself, read-only
        assert not f.flags.writeable
        worst_sum = max(worst_sum, float(np.abs(f.sum(axis=0)).max()))
        vir = f.T @ x  # sum_a f_a x_a^T
        worst_vir = max(worst_vir, float(np.abs(vir + a.p * vol * np.eye(3)).max()))
        dt = p.time_step
        if a.sleep:
            time.sleep(a.sleep)
        t += dt
        x[:] = x0 + np.array(a.u) * t  # in place: the adapter reads x at advance()
        p.send_kinematics(x, v, acc)  # early if the coupler asked (docs/protocol.md §4.4)
        steps += 1
        p.advance(dt)
    p.finalize()
    print(f"dummy.py lagrange: {steps} steps; |sum f| = {worst_sum:.3e} N "
          f"({worst_sum / (a.p * area):.2e} of p A); |virial + p V I| = {worst_vir:.3e} N m "
          f"({worst_vir / (a.p * vol):.2e} of p V)")
    return 0 if (worst_sum <= 1e-9 * a.p * area and worst_vir <= 1e-9 * a.p * vol and steps) else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("role", choices=["euler", "lagrange"])
    ap.add_argument("--scene", required=True)
    ap.add_argument("--endpoint", default="")
    ap.add_argument("--grid", type=floats, required=True)
    ap.add_argument("--body", type=floats, required=True)
    ap.add_argument("--p", type=float, default=1e5)
    ap.add_argument("--rho-e", dest="rho_e", type=float, default=1.2)
    ap.add_argument("--rho-l", dest="rho_l", type=float, default=2700)
    ap.add_argument("--u", type=floats, default=[0.0, 0.0, 0.0])
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--sleep", type=float, default=0.0)
    ap.add_argument("--rank", type=int, default=0)
    ap.add_argument("--size", type=int, default=1)
    a = ap.parse_args(argv)
    try:
        return run_euler(a) if a.role == "euler" else run_lagrange(a)
    except _core.CommError as exc:
        print(f"dummy.py {a.role}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
