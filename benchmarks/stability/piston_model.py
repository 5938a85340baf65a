"""Linear 1D model of one coupled step of celeris (css / css-offset, mIFEM cell quadrature) for
the added-mass stability analysis of docs/stability.md.

The model reproduces the discrete operators of the code on a 1D-like problem (N x 1 x 1 cells,
one body element per background cell, the body's faces on grid nodes), linearised about rest:

* background (solvers/euler, Lagrange phase; no remap, no artificial viscosity): predictor
  p_half = p^n - rho c^2 dt/2 div v^n; v^{n+1} = v^n + dt (f(p_half) + F) / (M + dM);
  corrector p^{n+1} = p^n - rho c^2 dt div (v^n + v^{n+1})/2;
* body (solvers/lagrange): central differences, lumped masses, uniaxial modulus rho_L c_L^2;
* coupler (coupler/mifem_kernels.cpp): traction on the wetted faces from the background
  pressure at the face, linearly extrapolated from the two nearest real cells
  (p_f = 3/2 p_1 - 1/2 p_2); background force per covered cell with the one-point rule:
  inertia (P - v_e M)/dt - M a^L shared by the cell's nodes, stress (sigma^A - sigma^L), mass
  change (rho_L - rho_E) dx shared by the cell's nodes;
* optional added-mass stabilisation (coupler/stabilization.cpp): the body's wetted node sees
  the traction's response to its own velocity change implicitly, dv = dt/(m + m_a) F + ...
* optional strong interface velocity (`interface_velocity="pin"`, coupling.interface_velocity:
  pin; coupler/mifem_kernels.cpp interfaceVelocity, solvers/euler coupling_hook (a')): every
  background node on or inside the body (here the wetted nodes and the covered interior nodes,
  which coincide with the body's nodes) gets a weight w (1 there; `pin_face_weight` lets the
  wetted nodes' weight be < 1, the ramp of a face moved just off its node) and the body's
  velocity at the force's time level as target; after the background's velocity update
  v <- v + w (v_target - v), before the corrector; each node's share of the cells' inertial
  term is multiplied by its w (the stress and mass terms are not). Target level: css the new
  body velocity v^{n+1/2} (the background goes to t^{n+1}); css-offset v^{n-1/2} +
  `offset_shift` dt a^{n-1} (the daemon's is offset_shift = 1, i.e. t^{n+1/2}, the background's
  new level; the model's default 0.5, t^n, is what the relaxed-interface numbers of
  docs/stability.md were computed with). The same shift moves the momentum P of the inertial
  term, as in the daemon (P = M (v + v_shift a)).

The one-step map is linear; its spectral radius rho(beta) > 1 means unstable.

`viscosity="switch"` or `"coded"` makes the step nonlinear (no matrix; use kick_peak /
kick_onset, a time-domain kick like the sweep's kick family): "switch" applies the linear terms
in compression only (the solvers' switch), "coded" the viscosities as the solvers code them in
1D: compression only, the quadratic terms (background rho (c2 |dv| + c1 c) |dv| with c2 = 1,
body rho_L (q2^2 |dv| + q1 c_L) |dv| with q2 = 1.2), the background's floor (no viscosity while
|dv| <= 1e-4 c, solvers/euler/kernels.cpp) and its Christensen limiter.
"""

from __future__ import annotations

import numpy as np


class Model:
    def __init__(self, beta: float, *, courant_e: float = 0.25, courant_l: float = 0.25,
                 n_fluid: int = 40, n_body: int = 10, scheme: str = "css",
                 stabilization: str = "none", extrapolate: bool = True, factor: float = 1.0,
                 q_euler: float = 0.0, q_body: float = 0.0, interface_velocity: str = "relax",
                 pin_face_weight: float = 1.0, offset_shift: float = 0.5,
                 viscosity: str = "linear"):
        # units: rho_E = c_E = dx = 1, dt = courant_e
        self.dt = courant_e
        self.rho_e, self.c_e = 1.0, 1.0
        self.z_e = 1.0
        # beta = Z_E dt / (rho_L h), h = dx = 1
        self.rho_l = self.z_e * self.dt / beta
        self.c_l = courant_l / self.dt
        self.nf, self.nb = n_fluid, n_body
        self.scheme = scheme
        self.stab = stabilization
        self.extrap = extrapolate
        self.factor = factor
        # linearised artificial viscosities (acting in compression and expansion alike):
        # background q = -q_euler rho c dx div v, body q = -q_body rho_L c_L h eps_dot
        self.q_e, self.q_b = q_euler, q_body
        if viscosity not in ("linear", "switch", "coded"):
            raise ValueError(f"viscosity {viscosity!r}: linear, switch or coded")
        self.viscosity = viscosity
        if interface_velocity not in ("relax", "pin"):
            raise ValueError(f"interface_velocity {interface_velocity!r}: relax or pin")
        self.pinned = interface_velocity == "pin"
        self.offset_shift = offset_shift
        # background cells: nf real | nb covered | nf real; nodes 0 .. nc
        self.nc = 2 * n_fluid + n_body
        self.first = n_fluid              # first covered cell
        self.last = n_fluid + n_body - 1  # last covered cell
        # state layout
        n_nodes_e = self.nc + 1
        self.ie_v = np.arange(n_nodes_e)
        self.ie_p = n_nodes_e + np.arange(self.nc)
        o = n_nodes_e + self.nc
        nbn = n_body + 1
        self.il_u = o + np.arange(nbn)
        self.il_v = o + nbn + np.arange(nbn)    # v^{n-1/2}
        self.il_s = o + 2 * nbn + np.arange(n_body)
        self.il_a = o + 2 * nbn + n_body + np.arange(nbn)  # a^{n-1}
        self.il_f = o + 3 * nbn + n_body + np.arange(nbn)  # offset: the previous traction
        self.n = o + 4 * nbn + n_body
        # pin: the nodes' weights (0 off the body) and the last target (set by coupling_force)
        self.w_pin = np.zeros(self.nc + 1)
        if self.pinned:
            self.w_pin[self.first:self.last + 2] = 1.0
            self.w_pin[self.first] = self.w_pin[self.last + 1] = pin_face_weight
        self._target = None  # (CoupledStep of piston_convergence.py has its own pin)

    # --- pieces --------------------------------------------------------------------------------
    def traction(self, p):
        """Traction on the body's nodes (force per area, +x) from the background pressure."""
        f = np.zeros(self.nb + 1)
        a, b = self.first - 1, self.last + 1  # real cells next to the faces
        if self.extrap:
            pl = 1.5 * p[a] - 0.5 * p[a - 1]
            pr = 1.5 * p[b] - 0.5 * p[b + 1]
        else:
            pl, pr = p[a], p[b]
        f[0] = pl
        f[-1] = -pr
        return f

    def body_force_terms(self, xs):
        u, v, s, a, fprev = (xs[self.il_u], xs[self.il_v], xs[self.il_s], xs[self.il_a],
                             xs[self.il_f])
        return u, v, s, a, fprev

    def body_step(self, u, v, s, f_ext, dt):
        m = np.full(self.nb + 1, self.rho_l)
        m[0] = m[-1] = 0.5 * self.rho_l
        f_int = np.zeros(self.nb + 1)
        sv = self.body_stress(s, v)
        f_int[:-1] += sv  # element stress (tension +) pulls its left node to +x
        f_int[1:] -= sv
        if self.stab == "added-mass":
            # the node's added mass m_a = factor Z_E A dt: dv = dt/(m + m_a) [F - m_a/(m+m_a)...]
            ma = np.zeros(self.nb + 1)
            ma[0] = ma[-1] = self.factor * self.z_e * dt
            acc = (f_int + f_ext) / (m + ma)
        else:
            acc = (f_int + f_ext) / m
        v1 = v + dt * acc
        u1 = u + dt * v1
        s1 = s + self.rho_l * self.c_l ** 2 * dt * (v1[1:] - v1[:-1])
        return u1, v1, s1, acc

    def body_stress(self, s, v):
        """Element stress the forces see: elastic plus the bulk viscosity of the strain rate."""
        dv = v[1:] - v[:-1]
        if self.viscosity == "linear":
            return s + self.q_b * self.rho_l * self.c_l * dv
        coef = self.q_b * self.c_l + (1.44 * np.abs(dv) if self.viscosity == "coded" else 0.0)
        return s + np.where(dv < 0, self.rho_l * coef * dv, 0.0)

    def euler_q(self, ve):
        dv = ve[1:] - ve[:-1]
        if self.viscosity == "linear":
            return -self.q_e * self.rho_e * self.c_e * dv
        if self.viscosity == "switch":
            return np.where(dv < 0, -self.q_e * self.rho_e * self.c_e * dv, 0.0)
        comp = dv < -1e-4 * self.c_e  # the floor of kernels.cpp (kNoise)
        th = np.r_[dv[0], dv, dv[-1]]
        with np.errstate(divide="ignore", invalid="ignore"):
            it = np.where(comp, 1.0 / np.where(comp, dv, 1.0), 0.0)
            rl, rr = np.clip(th[:-2] * it, -2, 2), np.clip(th[2:] * it, -2, 2)
        psi = np.maximum(0.0, np.minimum(np.minimum(0.5 * (rl + rr), 1.0),
                                         2.0 * np.minimum(rl, rr)))
        keep = np.where(psi < 1, 1 - psi, 0.0)
        coef = self.q_e * self.c_e + 1.0 * np.abs(dv)
        return np.where(comp, -keep * self.rho_e * coef * dv, 0.0)

    def euler_step(self, ve, p, dt, F, dM):
        k = self.rho_e * self.c_e ** 2
        div = ve[1:] - ve[:-1]
        ph = p - 0.5 * k * dt * div + self.euler_q(ve)
        f = np.zeros(self.nc + 1)
        f[1:] += ph      # cell i pushes its right node (i+1) to +x
        f[:-1] -= ph
        M = np.full(self.nc + 1, self.rho_e)
        M[0] = M[-1] = 0.5 * self.rho_e
        v1 = ve + dt * (f + F) / (M + dM)
        if self.pinned and self._target is not None:
            # coupling_hook (a'): v <- v + w (v_target - v) at the body's nodes
            w = self.w_pin[self.first:self.last + 2]
            seg = v1[self.first:self.last + 2]
            v1[self.first:self.last + 2] = seg + w * (self._target - seg)
        v1[0] = v1[-1] = 0.0  # closed ends
        p1 = p - k * dt * 0.5 * ((ve[1:] + v1[1:]) - (ve[:-1] + v1[:-1]))
        return v1, p1

    def coupling_force(self, ve, p, vl, al, sl, dt):
        self._target = vl  # the body's velocity at the force's level (pin's target)
        F = np.zeros(self.nc + 1)
        dM = np.zeros(self.nc + 1)
        for e in range(self.nb):
            c = self.first + e
            Mc = self.rho_l
            P = Mc * 0.5 * (vl[e] + vl[e + 1])
            va = 0.5 * (ve[c] + ve[c + 1])
            aa = 0.5 * (al[e] + al[e + 1])
            inertia = 0.5 * ((P - va * Mc) / dt - Mc * aa)
            ds = -p[c] - sl[e]   # sigma^A - sigma^L (sigma = -p in the background)
            w0, w1 = (self.w_pin[c], self.w_pin[c + 1]) if self.pinned else (1.0, 1.0)
            F[c] += w0 * inertia - ds      # grad N of the left node is -1
            F[c + 1] += w1 * inertia + ds
            dM[c] += 0.5 * (Mc - self.rho_e)
            dM[c + 1] += 0.5 * (Mc - self.rho_e)
        return F, dM

    # --- the coupled step ------------------------------------------------------------------------
    def step(self, xs):
        dt = self.dt
        ve, p = xs[self.ie_v], xs[self.ie_p]
        u, v, s, a, fprev = self.body_force_terms(xs)
        out = np.zeros_like(xs)
        pq = p + self.euler_q(ve)  # the cell stress the coupler receives: -(p + q)
        if self.scheme == "css":
            f = self.traction(pq)
            u1, v1, s1, a1 = self.body_step(u, v, s, f, dt)
            F, dM = self.coupling_force(ve, pq, v1, a1, self.body_stress(s1, v1), dt)
            ve1, p1 = self.euler_step(ve, p, dt, F, dM)
            f_keep = f
        else:
            # css-offset: background t^{n-1/2} -> t^{n+1/2} driven by the body at t^n
            # (velocity v^{n-1/2} + offset_shift dt a^{n-1}; 0.5: t^n, the daemon's 1: t^{n+1/2}),
            # then the traction at t^{n+1/2}, body n->n+1 loaded by the mean of the two
            # half-step tractions
            vbody_n = v + self.offset_shift * dt * a
            F, dM = self.coupling_force(ve, pq, vbody_n, a, self.body_stress(s, v), dt)
            ve1, p1 = self.euler_step(ve, p, dt, F, dM)
            f_half = self.traction(p1 + self.euler_q(ve1))
            u1, v1, s1, a1 = self.body_step(u, v, s, 0.5 * (fprev + f_half), dt)
            f_keep = f_half
        out[self.ie_v], out[self.ie_p] = ve1, p1
        out[self.il_u], out[self.il_v], out[self.il_s], out[self.il_a] = u1, v1, s1, a1
        out[self.il_f] = f_keep
        return out

    def matrix(self) -> np.ndarray:
        if self.viscosity != "linear":
            raise ValueError("the step is nonlinear with this viscosity: use kick_peak")
        A = np.zeros((self.n, self.n))
        eye = np.eye(self.n)
        for j in range(self.n):
            A[:, j] = self.step(eye[j])
        return A

    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.matrix()))))


def critical_beta(lo: float = 0.02, hi: float = 20.0, tol: float = 1e-3, **kw) -> float:
    """Smallest beta with spectral radius > 1 + 1e-9 (bisection in log beta), or nan."""
    def unstable(b):
        return Model(b, **kw).spectral_radius() > 1 + 1e-9
    if unstable(lo):
        return lo
    if not unstable(hi):
        return float("nan")
    # scan for the first unstable value (the map need not be monotone), then bisect
    grid = np.geomspace(lo, hi, 40)
    prev = lo
    for b in grid:
        if unstable(b):
            hi = b
            lo = prev
            break
        prev = b
    while hi / lo > 1 + tol:
        mid = np.sqrt(lo * hi)
        if unstable(mid):
            hi = mid
        else:
            lo = mid
    return float(np.sqrt(lo * hi))


def kick_peak(beta: float, v0: float = 1.0 / 1414.2, steps: int = 680, **kw) -> float:
    """The sweep's kick in the model: the body given v0 (units of c_E; 1 m/s in water by
    default) in a fluid at rest, on the kick scene's grid (80 fluid cells, 40 body elements, 80
    fluid cells, closed ends), for `steps` steps (8 us at C = 0.169). Returns the energy bound's
    number: the body's largest kinetic energy after 10 % of the steps over its initial one (> 1:
    energy created, unstable)."""
    kw = {"n_fluid": 80, "n_body": 40, **kw}
    m = Model(beta, **kw)
    xs = np.zeros(m.n)
    xs[m.il_v] = v0
    mass = np.full(m.nb + 1, m.rho_l)
    mass[0] = mass[-1] = 0.5 * m.rho_l
    ke0 = 0.5 * np.sum(mass * v0 ** 2)
    peak = 0.0
    for n in range(steps):
        xs = m.step(xs)
        ke = 0.5 * np.sum(mass * xs[m.il_v] ** 2)
        if not np.isfinite(ke) or ke > 1e6 * ke0:
            return float("inf")
        if n + 1 >= steps // 10:
            peak = max(peak, ke)
    return float(peak / ke0)


def kick_onset(lo: float = 0.05, hi: float = 20.0, iters: int = 10, **kw) -> float:
    """Smallest beta whose kick_peak exceeds 1 (geometric scan of 16 points, then bisection),
    lo if lo is unstable, nan if nothing up to hi is."""
    prev = None
    for b in np.geomspace(lo, hi, 16):
        if kick_peak(b, **kw) > 1.0:
            break
        prev = b
    else:
        return float("nan")
    if prev is None:
        return lo
    a, z = prev, b
    for _ in range(iters):
        mid = np.sqrt(a * z)
        if kick_peak(mid, **kw) > 1.0:
            z = mid
        else:
            a = mid
    return float(np.sqrt(a * z))


if __name__ == "__main__":
    import sys
    qe, qb = (float(x) for x in sys.argv[1:3]) if len(sys.argv) > 2 else (0.0, 0.0)
    for sch in ("css", "css-offset"):
        for b in (0.1, 0.3, 0.5, 1.0, 2.0):
            print(sch, b, Model(b, scheme=sch, q_euler=qe, q_body=qb).spectral_radius())
        print(sch, "critical beta", critical_beta(scheme=sch, q_euler=qe, q_body=qb))
