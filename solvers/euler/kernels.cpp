#include "solvers/euler/kernels.hpp"

#include "solvers/euler/strength.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

namespace celeris::euler {

// The per-entry helpers must be inlined into the kernels' loops for those to vectorise; GCC's
// heuristics stop doing so as the file grows, so say it.
#define CELERIS_INLINE inline __attribute__((always_inline))

namespace {

/// Call f(index) for every entry of a range, i fastest. Every kernel writes entry i of its
/// outputs from inputs only (an output is never read at another index in the same loop), so the
/// inner loop has no loop-carried dependence: `omp simd` (-fopenmp-simd, no OpenMP runtime)
/// says so. Without it GCC vectorises none of the kernels (the lambdas' captured pointers lose
/// their __restrict).
template <class F>
CELERIS_INLINE void forRange(const Layout& L, const Range3& r, F&& f) {
  const int lo = r.lo[0], hi = r.hi[0];
  for (int k = r.lo[2]; k < r.hi[2]; ++k) {
    for (int j = r.lo[1]; j < r.hi[1]; ++j) {
      const long base = L.idx(0, j, k);
#pragma omp simd
      for (int i = lo; i < hi; ++i) f(base + i);
    }
  }
}

/// forRange for kernels that count bad entries: f returns 0 or 1 per entry; the sum.
template <class F>
CELERIS_INLINE long forRangeCount(const Layout& L, const Range3& r, F&& f) {
  const int lo = r.lo[0], hi = r.hi[0];
  long n       = 0;
  for (int k = r.lo[2]; k < r.hi[2]; ++k) {
    for (int j = r.lo[1]; j < r.hi[1]; ++j) {
      const long base = L.idx(0, j, k);
#pragma omp simd reduction(+ : n)
      for (int i = lo; i < hi; ++i) n += f(base + i);
    }
  }
  return n;
}

/// forRange for a minimum: f returns a value per entry; the smallest.
template <class F>
CELERIS_INLINE double forRangeMin(const Layout& L, const Range3& r, F&& f) {
  const int lo = r.lo[0], hi = r.hi[0];
  double m     = std::numeric_limits<double>::infinity();
  for (int k = r.lo[2]; k < r.hi[2]; ++k) {
    for (int j = r.lo[1]; j < r.hi[1]; ++j) {
      const long base = L.idx(0, j, k);
#pragma omp simd reduction(min : m)
      for (int i = lo; i < hi; ++i) {
        const double t = f(base + i);
        m              = t < m ? t : m;  // not std::min: it takes the reduction by reference
      }
    }
  }
  return m;
}

/// Monotonised-central (van Leer 1977) limited slope from the backward and forward differences.
CELERIS_INLINE double mcSlope(double dm, double dp) noexcept {
  const double mag = std::min(0.5 * std::fabs(dm + dp), 2.0 * std::min(std::fabs(dm), std::fabs(dp)));
  return dm * dp > 0.0 ? std::copysign(mag, dp) : 0.0;
}

/// Christensen's monotonic limiter from the ratios of the neighbours' compression to the cell's.
/// Ratios are clamped to [-2, 2] first, which leaves the value unchanged and maps an overflow
/// (inf, or NaN from inf - inf) to a finite ratio.
CELERIS_INLINE double christensen(double rl, double rr) noexcept {
  rl = std::max(-2.0, std::min(2.0, rl));
  rr = std::max(-2.0, std::min(2.0, rr));
  return std::max(0.0, std::min(std::min(0.5 * (rl + rr), 1.0), 2.0 * std::min(rl, rr)));
}

/// Upwind face value with a limited slope: donor D, the cell upwind of it U, the neighbour N
/// across the face; nu is the fraction of the donor swept through the face.
CELERIS_INLINE double faceValue(double qd, double qu, double qn, double nu) noexcept {
  return qd + 0.5 * (1.0 - nu) * mcSlope(qd - qu, qn - qd);
}

/// Velocity jumps across a cell (node offsets o) per direction: mean over the upper face minus
/// mean over the lower face.
CELERIS_INLINE void jumps(const double* const v[3], long c, const std::array<long, 8>& o, double g[3][3]) {
  #pragma GCC unroll 8
  for (int i = 0; i < 3; ++i) {
    const double* a = v[i];
    const double n0 = a[c + o[0]], n1 = a[c + o[1]], n2 = a[c + o[2]], n3 = a[c + o[3]];
    const double n4 = a[c + o[4]], n5 = a[c + o[5]], n6 = a[c + o[6]], n7 = a[c + o[7]];
    g[i][0] = 0.25 * ((n1 + n3 + n5 + n7) - (n0 + n2 + n4 + n6));
    g[i][1] = 0.25 * ((n2 + n3 + n6 + n7) - (n0 + n1 + n4 + n5));
    g[i][2] = 0.25 * ((n4 + n5 + n6 + n7) - (n0 + n1 + n2 + n3));
  }
}

CELERIS_INLINE double diagJump(const double* a, long c, const std::array<long, 8>& o, int d) {
  if (d == 0) {
    return 0.25 * ((a[c + o[1]] + a[c + o[3]] + a[c + o[5]] + a[c + o[7]]) -
                   (a[c + o[0]] + a[c + o[2]] + a[c + o[4]] + a[c + o[6]]));
  }
  if (d == 1) {
    return 0.25 * ((a[c + o[2]] + a[c + o[3]] + a[c + o[6]] + a[c + o[7]]) -
                   (a[c + o[0]] + a[c + o[1]] + a[c + o[4]] + a[c + o[5]]));
  }
  return 0.25 * ((a[c + o[4]] + a[c + o[5]] + a[c + o[6]] + a[c + o[7]]) -
                 (a[c + o[0]] + a[c + o[1]] + a[c + o[2]] + a[c + o[3]]));
}

CELERIS_INLINE bool evalMixed(const Material& mat, double rho, double e, double phi, double& p,
                      double& c) noexcept {
  if (phi < kPhiMin) {
    p = c = 0.0;
    return true;
  }
  const bool ok = mat.eval(rho / phi, e, p, c);
  p *= phi;
  return ok;
}

template <class Eos>
long eosLoop(const Layout& L, const Range3& r, const Eos& eos, const double* __restrict rho,
             const double* __restrict e, double* __restrict p, double* __restrict c) noexcept {
  return forRangeCount(L, r, [&](long i) -> long {
    double pi, ci;
    const bool ok = eos.eval(rho[i], e[i], pi, ci);
    p[i]          = pi;
    c[i]          = ci;
    // a negative density, or a negative energy of matter, counts too (as Solver::check names
    // them): the EOS may evaluate them
    return !(ok & (rho[i] >= 0.0) & ((e[i] >= 0.0) | (rho[i] == 0.0)));
  });
}

}  // namespace

long eosKernel(const Layout& L, const Range3& r, const Material& mat, const double* rho,
               const double* e, const double* phi, double* p, double* c) noexcept {
  if (phi) {
    return forRangeCount(L, r, [&](long i) -> long {
      return !evalMixed(mat, rho[i], e[i], phi[i], p[i], c[i]);
    });
  }
  switch (mat.kind) {
    case Material::Kind::IdealGas: return eosLoop(L, r, mat.ideal, rho, e, p, c);
    case Material::Kind::MieGruneisen: return eosLoop(L, r, mat.mg, rho, e, p, c);
    case Material::Kind::Tabulated: return eosLoop(L, r, mat.table, rho, e, p, c);
  }
  return 0;
}

void viscosityKernel(const Layout& L, const Range3& r, const ViscosityCoeffs& k,
                     const double* const v[3], const double* rho, const double* c,
                     double* const du[3], double* const q[3]) noexcept {
  const auto o = L.cellNodes();
  #pragma GCC unroll 8
  for (int d = 0; d < 3; ++d) {
    const double* __restrict vd = v[d];
    double* __restrict dud      = du[d];
    forRange(L, L.cells(kHalo), [&](long i) { dud[i] = diagJump(vd, i, o, d); });
  }
  #pragma GCC unroll 8
  for (int d = 0; d < 3; ++d) {
    const double* __restrict dud = du[d];
    double* __restrict qd        = q[d];
    const long s                 = L.stride[d];
    forRange(L, r, [&](long i) {
      const double j = dud[i];
      double psi     = 0.0;
      if (k.limiter && j < 0.0) {
        const double rl = dud[i - s] / j, rr = dud[i + s] / j;
        psi = christensen(rl, rr);
      }
      const double a = std::fabs(j);
      qd[i] = j < 0.0 ? rho[i] * (k.quadratic * a * a + k.linear * c[i] * a) * (1.0 - psi) : 0.0;
    });
  }
}

namespace {

/// Jump of one nodal component across a cell along x, y or z (node offsets 1, sy, sz).
CELERIS_INLINE double jumpX(const double* a, long i, long sy, long sz) noexcept {
  return 0.25 * ((a[i + 1] + a[i + sy + 1] + a[i + sz + 1] + a[i + sz + sy + 1]) -
                 (a[i] + a[i + sy] + a[i + sz] + a[i + sz + sy]));
}
CELERIS_INLINE double jumpY(const double* a, long i, long sy, long sz) noexcept {
  return 0.25 * ((a[i + sy] + a[i + sy + 1] + a[i + sz + sy] + a[i + sz + sy + 1]) -
                 (a[i] + a[i + 1] + a[i + sz] + a[i + sz + 1]));
}
CELERIS_INLINE double jumpZ(const double* a, long i, long sy, long sz) noexcept {
  return 0.25 * ((a[i + sz] + a[i + sz + 1] + a[i + sz + sy] + a[i + sz + sy + 1]) -
                 (a[i] + a[i + 1] + a[i + sy] + a[i + sy + 1]));
}

}  // namespace

namespace {

/// The CFL time step of cell i with the tensor viscosity (before the Courant factor): over the
/// active directions the smallest of dx_d / (a_d + sqrt(a_d^2 + c^2)), a_d = kappa 2 mu / (rho
/// dx_d) the viscous signal speed, and dx_d / |mean v_d| (advection). mu = m[i], also when the
/// caller computed it in the same loop.
CELERIS_INLINE double tensorCellDt(const double* __restrict vx, const double* __restrict vy,
                                   const double* __restrict vz, long i, long sy, long sz,
                                   double mu, double rho, double c, const double h[3],
                                   const bool act[3], double tensor_kappa) noexcept {
  constexpr double inf = std::numeric_limits<double>::infinity(), big = 1e300;
  const double kq      = tensor_kappa * 2.0 * mu / rho;  // 2 mu / rho: a_d = kq / dx_d
  const double c2      = c * c;
  const double um[3]   = {
      0.125 * ((vx[i] + vx[i + 1]) + (vx[i + sy] + vx[i + sy + 1]) +
               (vx[i + sz] + vx[i + sz + 1]) + (vx[i + sz + sy] + vx[i + sz + sy + 1])),
      0.125 * ((vy[i] + vy[i + 1]) + (vy[i + sy] + vy[i + sy + 1]) +
               (vy[i + sz] + vy[i + sz + 1]) + (vy[i + sz + sy] + vy[i + sz + sy + 1])),
      0.125 * ((vz[i] + vz[i + 1]) + (vz[i + sy] + vz[i + sy + 1]) +
               (vz[i + sz] + vz[i + sz + 1]) + (vz[i + sz + sy] + vz[i + sz + sy + 1]))};
  double t = inf;
#pragma GCC unroll 3
  for (int d = 0; d < 3; ++d) {
    const double vs  = kq / h[d];
    const double sig = vs + std::sqrt(vs * vs + c2);
    const double ts  = h[d] / (sig > h[d] / big ? sig : h[d] / big);
    const double au  = std::fabs(um[d]);
    const double ta  = h[d] / (au > h[d] / big ? au : h[d] / big);
    const double td  = ts < ta ? ts : ta;
    t                = act[d] && td < t ? td : t;
  }
  return t;
}

/// The tensor viscosity on `r` and, with kDt, the time step (tensorCellDt, kappa 1) of the owned
/// cells in the same loop: their minimum and the first cell attaining it in `dt`.
template <bool kDt>
void tensorViscosityLoop(const Layout& L, const Range3& r, const Geometry& g,
                         const ViscosityCoeffs& k, const bool active[3], const double* const v[3],
                         const double* rho, const double* c, double* theta, double* mu,
                         DtResult* dt) noexcept {
  // Written out without lambdas (GCC vectorises these loops, not the captured form).
  const double ix = 1.0 / g.dx[0], iy = 1.0 / g.dx[1], iz = 1.0 / g.dx[2];
  const double hx = g.dx[0], hy = g.dx[1], hz = g.dx[2];
  const long sy = L.stride[1], sz = L.stride[2];
  const double* __restrict vx = v[0];
  const double* __restrict vy = v[1];
  const double* __restrict vz = v[2];
  const double* __restrict rh = rho;
  const double* __restrict cc = c;
  double* __restrict th       = theta;
  double* __restrict m        = mu;
  {
    const Range3 w = L.cells(kHalo);
    for (int kk = w.lo[2]; kk < w.hi[2]; ++kk) {
      for (int j = w.lo[1]; j < w.hi[1]; ++j) {
        const long base = L.idx(0, j, kk);
#pragma omp simd
        for (int ii = w.lo[0]; ii < w.hi[0]; ++ii) {
          const long i = base + ii;
          th[i] = jumpX(vx, i, sy, sz) * ix + jumpY(vy, i, sy, sz) * iy + jumpZ(vz, i, sy, sz) * iz;
        }
      }
    }
  }
  const double lim = k.limiter ? 1.0 : 0.0;
  const double c1 = k.linear, c2 = k.quadratic;
  // Compression counts only when the velocity jump across the cell is above kNoise of the sound
  // speed (theta h_min < -kNoise c; and below 1e-200 1/s never, which keeps 1/theta and 1/sum(w)
  // finite). Without that floor, round-off compression in a quiet region (|theta| h / c ~ 1e-6
  // behind the seed's shock) switched the linear term on with a random normal, whose breadth on
  // a flat cell is its long side (h_z = 14 h_y in the seed): mu / rho = c1 c h_z made the step
  // 8x smaller (viscous signal along y). A shock has |theta| h / c >~ 1e-3.
  constexpr double tiny = 1e-200, kNoise = 1e-4;
  constexpr double inf  = std::numeric_limits<double>::infinity();
  const double floor_per_c = kNoise / std::min(hx, std::min(hy, hz));
  const double hh[3]       = {hx, hy, hz};
  const bool act[3]        = {active[0], active[1], active[2]};
  const int n0             = L.n[0];
  double best              = inf;
  long best_row            = -1;
  for (int kk = r.lo[2]; kk < r.hi[2]; ++kk) {
    for (int j = r.lo[1]; j < r.hi[1]; ++j) {
      const long base    = L.idx(0, j, kk);
      const bool own_row = j >= 0 && j < L.n[1] && kk >= 0 && kk < L.n[2];
      double row_min     = inf;
#pragma omp simd reduction(min : row_min)
      for (int ii = r.lo[0]; ii < r.hi[0]; ++ii) {
        const long i    = base + ii;
        const double t  = th[i];
        const double fl = floor_per_c * cc[i];
        const bool comp = t < -(fl > tiny ? fl : tiny);
        // compression weights of the directions: the shock normal's components squared for a
        // planar shock (G = g n n^T), so that l and psi are those along the normal
        const double gx = -jumpX(vx, i, sy, sz) * ix, gy = -jumpY(vy, i, sy, sz) * iy,
                     gz = -jumpZ(vz, i, sy, sz) * iz;
        const double wx = gx > 0.0 ? gx : 0.0, wy = gy > 0.0 ? gy : 0.0, wz = gz > 0.0 ? gz : 0.0;
        const double ws = wx + wy + wz;
        const double iw = comp ? 1.0 / ws : 0.0;
        // the cell's breadth along the normal n (|n_d| = sqrt(w_d / sum w)): the distance
        // between the two planes normal to n that touch the cell
        const double l = std::sqrt(wx * iw) * hx + std::sqrt(wy * iw) * hy + std::sqrt(wz * iw) * hz;
        const double it  = comp ? 1.0 / t : 0.0;
        const double psi = lim * iw *
                           (wx * christensen(th[i - 1] * it, th[i + 1] * it) +
                            wy * christensen(th[i - sy] * it, th[i + sy] * it) +
                            wz * christensen(th[i - sz] * it, th[i + sz] * it));
        const double at  = std::fabs(t);
        const double keep = psi < 1.0 ? 1.0 - psi : 0.0;  // psi may round to just above 1
        const double val  = keep * rh[i] * l * (c2 * l * at + c1 * cc[i]);
        const double mi   = comp ? val : 0.0;
        m[i]              = mi;
        if constexpr (kDt) {
          const bool own  = own_row & (ii >= 0) & (ii < n0);
          const double ti = tensorCellDt(vx, vy, vz, i, sy, sz, mi, rh[i], cc[i], hh, act, 1.0);
          const double tm = own ? ti : inf;
          row_min         = tm < row_min ? tm : row_min;
        }
      }
      if (kDt && row_min < best) {
        best     = row_min;
        best_row = base;
      }
    }
  }
  if constexpr (kDt) {
    dt->dt   = best;
    dt->cell = -1;
    // the first cell of the first row attaining the minimum (the same arithmetic, scalar)
    for (int ii = 0; ii < n0 && best_row >= 0; ++ii) {
      const long i = best_row + ii;
      if (tensorCellDt(vx, vy, vz, i, sy, sz, m[i], rh[i], cc[i], hh, act, 1.0) == best) {
        dt->cell = i;
        break;
      }
    }
  }
}

/// Why cell res.cell limits the step res.dt: sound speed with viscosity (reason 0) or advection
/// (1), and along which direction.
void dtReason(const Layout& L, const Geometry& g, const bool active[3], const double* const v[3],
              const double* rho, const double* c, const double* const q[3], const double* mu,
              double tensor_kappa, DtResult& res) noexcept {
  const auto o     = L.cellNodes();
  const double big = 1e300;
  const long i     = res.cell;
  #pragma GCC unroll 8
  for (int d = 0; d < 3; ++d) {
    if (!active[d]) continue;
    const double* a = v[d];
    double vs       = 0.0;
    if (mu) {
      vs = tensor_kappa * 2.0 * mu[i] / rho[i] / g.dx[d];
    } else {
      const double j   = diagJump(a, i, o, d);
      const double den = rho[i] * std::max(-j, 0.0);
      vs               = den > 0.0 ? 2.0 * q[d][i] / den : 0.0;
    }
    const double sig = vs + std::sqrt(vs * vs + c[i] * c[i]);
    const double um = std::fabs(0.125 * ((a[i + o[0]] + a[i + o[1]]) + (a[i + o[2]] + a[i + o[3]]) +
                                         (a[i + o[4]] + a[i + o[5]]) + (a[i + o[6]] + a[i + o[7]])));
    const double ts = g.dx[d] / std::max(sig, g.dx[d] / big);
    const double ta = g.dx[d] / std::max(um, g.dx[d] / big);
    if (ts == res.dt) res.reason = 0, res.dir = d;
    if (ta == res.dt) res.reason = 1, res.dir = d;
  }
}

}  // namespace

void tensorViscosityKernel(const Layout& L, const Range3& r, const Geometry& g,
                           const ViscosityCoeffs& k, const double* const v[3], const double* rho,
                           const double* c, double* theta, double* mu) noexcept {
  const bool active[3] = {true, true, true};
  tensorViscosityLoop<false>(L, r, g, k, active, v, rho, c, theta, mu, nullptr);
}

DtResult tensorViscosityDtKernel(const Layout& L, const Range3& r, const Geometry& g,
                                 const ViscosityCoeffs& k, const bool active[3],
                                 const double* const v[3], const double* rho, const double* c,
                                 double* theta, double* mu) noexcept {
  DtResult res;
  tensorViscosityLoop<true>(L, r, g, k, active, v, rho, c, theta, mu, &res);
  if (res.cell >= 0) dtReason(L, g, active, v, rho, c, nullptr, mu, 1.0, res);
  return res;
}

void tensorViscousStress(const Layout& L, long cell, const Geometry& g, double mu,
                         const double* const v[3], double out[6]) noexcept {
  double gr[3][3];
  jumps(v, cell, L.cellNodes(), gr);
  #pragma GCC unroll 8
  for (int a = 0; a < 3; ++a) {
    #pragma GCC unroll 8
    for (int b = 0; b < 3; ++b) gr[a][b] /= g.dx[b];  // dv_a / dx_b
  }
  out[0] = mu * gr[0][0];
  out[1] = mu * gr[1][1];
  out[2] = mu * gr[2][2];
  out[3] = 0.5 * mu * (gr[0][1] + gr[1][0]);
  out[4] = 0.5 * mu * (gr[1][2] + gr[2][1]);
  out[5] = 0.5 * mu * (gr[2][0] + gr[0][2]);
}

void tensorStressRow(const Layout& L, long cell, long n, const Geometry& g, const double* mu,
                     const double* p, const double* const v[3], double* out) noexcept {
  const auto o = L.cellNodes();
  const double dx = g.dx[0], dy = g.dx[1], dz = g.dx[2];
  // chunks of cells computed component by component (contiguous in x: vectorised), then
  // interleaved into (cells, 6)
  constexpr long kChunk = 64;
  alignas(64) double t[6][kChunk];
  for (long i0 = 0; i0 < n; i0 += kChunk) {
    const long m = std::min(kChunk, n - i0);
    const long c0 = cell + i0;
    double gr[3][3][kChunk];
    #pragma GCC unroll 3
    for (int a = 0; a < 3; ++a) {
      const double* __restrict va = v[a] + c0;
      for (long i = 0; i < m; ++i) {
        const double n0 = va[i + o[0]], n1 = va[i + o[1]], n2 = va[i + o[2]], n3 = va[i + o[3]];
        const double n4 = va[i + o[4]], n5 = va[i + o[5]], n6 = va[i + o[6]], n7 = va[i + o[7]];
        // jumps(), then / dx_b (tensorViscousStress)
        gr[a][0][i] = (0.25 * ((n1 + n3 + n5 + n7) - (n0 + n2 + n4 + n6))) / dx;
        gr[a][1][i] = (0.25 * ((n2 + n3 + n6 + n7) - (n0 + n1 + n4 + n5))) / dy;
        gr[a][2][i] = (0.25 * ((n4 + n5 + n6 + n7) - (n0 + n1 + n2 + n3))) / dz;
      }
    }
    const double* __restrict mc = mu + c0;
    const double* __restrict pc = p + c0;
    for (long i = 0; i < m; ++i) {
      const double u = mc[i];
      t[0][i] = u * gr[0][0][i] - pc[i];
      t[1][i] = u * gr[1][1][i] - pc[i];
      t[2][i] = u * gr[2][2][i] - pc[i];
      t[3][i] = 0.5 * u * (gr[0][1][i] + gr[1][0][i]);
      t[4][i] = 0.5 * u * (gr[1][2][i] + gr[2][1][i]);
      t[5][i] = 0.5 * u * (gr[2][0][i] + gr[0][2][i]);
    }
    double* __restrict q = out + 6 * i0;
    for (long i = 0; i < m; ++i, q += 6) {
      for (int k = 0; k < 6; ++k) q[k] = t[k][i];
    }
  }
}

DtResult dtKernel(const Layout& L, const Range3& r, const Geometry& g, const bool active[3],
                  const double* const v[3], const double* rho, const double* c,
                  const double* const q[3], const double* mu, double tensor_kappa,
                  double* scratch) noexcept {
  const auto o      = L.cellNodes();
  const double inf  = std::numeric_limits<double>::infinity();
  const double big  = 1e300;
  double best       = inf;
  // the viscous signal speed of a cell along d (directional viscosity)
  auto visc = [&](const double* a, long i, int d) {
    const double j   = diagJump(a, i, o, d);
    const double den = rho[i] * std::max(-j, 0.0);
    return den > 0.0 ? 2.0 * q[d][i] / den : 0.0;
  };
  if (mu) {
    // tensor viscosity: one pass over the cells for the three directions
    const long sy = L.stride[1], sz = L.stride[2];
    const double* __restrict vx = v[0];
    const double* __restrict vy = v[1];
    const double* __restrict vz = v[2];
    const double* __restrict m  = mu;
    const double* __restrict rh = rho;
    const double* __restrict cc = c;
    double* __restrict out      = scratch;
    const double hh[3] = {g.dx[0], g.dx[1], g.dx[2]};
    const bool act[3]  = {active[0], active[1], active[2]};
    // written out (no lambdas): GCC vectorises this form, not the captured one
    double mn = inf;
    for (int k = r.lo[2]; k < r.hi[2]; ++k) {
      for (int j = r.lo[1]; j < r.hi[1]; ++j) {
        const long base = L.idx(0, j, k);
#pragma omp simd reduction(min : mn)
        for (int ii = r.lo[0]; ii < r.hi[0]; ++ii) {
          const long i   = base + ii;
          const double t = tensorCellDt(vx, vy, vz, i, sy, sz, m[i], rh[i], cc[i], hh, act,
                                        tensor_kappa);
          out[i] = t;
          mn     = t < mn ? t : mn;
        }
      }
    }
    best = mn;
  }
  for (int d = 0; d < 3 && !mu; ++d) {
    if (!active[d]) continue;
    const double* __restrict a  = v[d];
    double* __restrict out      = scratch;
    const double h              = g.dx[d];
    const bool first            = best == inf;
    const double dmin = forRangeMin(L, r, [&](long i) {
      const double vs   = visc(a, i, d);
      const double sig  = vs + std::sqrt(vs * vs + c[i] * c[i]);
      const double um   = std::fabs(0.125 * ((a[i + o[0]] + a[i + o[1]]) + (a[i + o[2]] + a[i + o[3]]) +
                                           (a[i + o[4]] + a[i + o[5]]) + (a[i + o[6]] + a[i + o[7]])));
      const double ts   = h / std::max(sig, h / big);
      const double ta   = h / std::max(um, h / big);
      const double t    = std::min(ts, ta);
      const double prev = first ? inf : out[i];
      out[i]            = std::min(prev, t);
      return t;
    });
    best = std::min(best, dmin);
  }
  DtResult res;
  res.dt = best;
  if (!(best < inf)) return res;
  // the first cell that attains the minimum, and why
  for (int k = r.lo[2]; k < r.hi[2] && res.cell < 0; ++k) {
    for (int j = r.lo[1]; j < r.hi[1] && res.cell < 0; ++j) {
      const long base = L.idx(0, j, k);
      for (int i = r.lo[0]; i < r.hi[0]; ++i) {
        if (scratch[base + i] == best) {
          res.cell = base + i;
          break;
        }
      }
    }
  }
  dtReason(L, g, active, v, rho, c, q, mu, tensor_kappa, res);
  return res;
}

void nodalMassKernel(const Layout& L, const Range3& nodes, const Geometry& g, const double* rho,
                     double* mass) noexcept {
  const long sy = L.stride[1], sz = L.stride[2];
  const double w = 0.125 * g.volume;
  forRange(L, nodes, [&](long n) {
    const double* r = rho + n;
    mass[n] = w * ((r[0] + r[-1] + r[-sy] + r[-sy - 1]) +
                   (r[-sz] + r[-sz - 1] + r[-sz - sy] + r[-sz - sy - 1]));
  });
}

namespace {

/// sigma : G (per unit dt) without the tensor viscosity: the rate of work of the cell's stress
/// on its nodes, W. q: the directional viscosity (zeros with the tensor one).
CELERIS_INLINE double stressWork(double p, const double q[3], const double* s, double phi,
                         const double gr[3][3], const Geometry& g) {
  double w = -(p + q[0]) * gr[0][0] * g.area[0] - (p + q[1]) * gr[1][1] * g.area[1] -
             (p + q[2]) * gr[2][2] * g.area[2];
  if (s) {
    // G_ij = A_j jump_j(v_i)
    w += phi * (s[0] * gr[0][0] * g.area[0] + s[1] * gr[1][1] * g.area[1] +
                s[2] * gr[2][2] * g.area[2] +
                s[3] * (gr[0][1] * g.area[1] + gr[1][0] * g.area[0]) +
                s[4] * (gr[1][2] * g.area[2] + gr[2][1] * g.area[1]) +
                s[5] * (gr[2][0] * g.area[0] + gr[0][2] * g.area[2]));
  }
  return w;
}

/// The 8 nodal values of one array around a cell (Layout::cellNodes order).
CELERIS_INLINE void load8(const double* __restrict a, long c, const std::array<long, 8>& o,
                  double x[8]) noexcept {
  #pragma GCC unroll 8
  for (int m = 0; m < 8; ++m) x[m] = a[c + o[m]];
}

/// Jumps across the cell of one nodal component along x, y, z (mean upper face - mean lower).
CELERIS_INLINE void jumps8(const double x[8], double j[3]) noexcept {
  j[0] = 0.25 * ((x[1] + x[3] + x[5] + x[7]) - (x[0] + x[2] + x[4] + x[6]));
  j[1] = 0.25 * ((x[2] + x[3] + x[6] + x[7]) - (x[0] + x[1] + x[4] + x[5]));
  j[2] = 0.25 * ((x[4] + x[5] + x[6] + x[7]) - (x[0] + x[1] + x[2] + x[3]));
}

/// Add the edge products (a_b - a_a)(b_b - b_a) of one component over the 4 edges of each
/// direction of a cell to s[d].
CELERIS_INLINE void edgeDot(const double a[8], const double b[8], double s[3]) noexcept {
  s[0] += (a[1] - a[0]) * (b[1] - b[0]) + (a[3] - a[2]) * (b[3] - b[2]) +
          (a[5] - a[4]) * (b[5] - b[4]) + (a[7] - a[6]) * (b[7] - b[6]);
  s[1] += (a[2] - a[0]) * (b[2] - b[0]) + (a[3] - a[1]) * (b[3] - b[1]) +
          (a[6] - a[4]) * (b[6] - b[4]) + (a[7] - a[5]) * (b[7] - b[5]);
  s[2] += (a[4] - a[0]) * (b[4] - b[0]) + (a[5] - a[1]) * (b[5] - b[1]) +
          (a[6] - a[2]) * (b[6] - b[2]) + (a[7] - a[3]) * (b[7] - b[3]);
}

/// Velocity gradient data of a cell from the start-of-step velocity u (and, when v is given,
/// the time-centred (u + v)/2): jumps gr[i][j] = jump_j(vel_i), and the tensor viscosity's
/// edge sum sum_e w_d du_e . dvbar_e.
template <bool kFull, bool kCentred>
CELERIS_INLINE void cellKinematics(const double* const u[3], const double* const v[3], long c,
                           const std::array<long, 8>& o, const double w[3], double gr[3][3],
                           double& edge) noexcept {
  double s[3] = {0.0, 0.0, 0.0};
  #pragma GCC unroll 8
  for (int a = 0; a < 3; ++a) {
    double x[8], b[8], j[3];
    load8(u[a], c, o, x);
    if constexpr (kCentred) {
      double y[8];
      load8(v[a], c, o, y);
      #pragma GCC unroll 8
      for (int m = 0; m < 8; ++m) b[m] = 0.5 * (x[m] + y[m]);
    } else {
      #pragma GCC unroll 8
      for (int m = 0; m < 8; ++m) b[m] = x[m];
    }
    jumps8(b, j);
    if constexpr (kFull) {
      gr[a][0] = j[0], gr[a][1] = j[1], gr[a][2] = j[2];
    } else {
      gr[a][a] = j[a];
    }
    edgeDot(x, b, s);
  }
  edge = w[0] * s[0] + w[1] * s[1] + w[2] * s[2];
}

template <class Eos, bool kStrength, bool kVoid, bool kTensor>
long predictorLoop(const Layout& L, const Range3& r, const StepConstants& k, const Eos& eos_in,
                   const CellState& cs, const double* const v_in[3], double* p_half) noexcept {
  const auto o   = L.cellNodes();
  const double V = k.g.volume, h = 0.5 * k.dt;
  double w[3];
  edgeWeights(k.g, w);
  // Everything the loop reads besides the cell's entries is a local copy: GCC vectorises the
  // loop only when it can keep the arrays' addresses and the constants in registers.
  const Geometry g = k.g;
  const Eos eos    = eos_in;
  const double* v[3]            = {v_in[0], v_in[1], v_in[2]};
  const double* __restrict rho  = cs.rho;
  const double* __restrict e    = cs.e;
  const double* __restrict p    = cs.p;
  const double* __restrict mu   = cs.mu;
  const double* __restrict phi_ = cs.phi;
  const double* q[3]            = {cs.q[0], cs.q[1], cs.q[2]};
  const double* s[6]            = {cs.s[0], cs.s[1], cs.s[2], cs.s[3], cs.s[4], cs.s[5]};
  double* __restrict out        = p_half;
  return forRangeCount(L, r, [&](long i) -> long {
    double gr[3][3], edge = 0.0;
    if constexpr (kTensor) {
      cellKinematics<kStrength, false>(v, nullptr, i, o, w, gr, edge);
    } else if constexpr (kStrength) {
      jumps(v, i, o, gr);
    } else {
      #pragma GCC unroll 8
      for (int d = 0; d < 3; ++d) gr[d][d] = diagJump(v[d], i, o, d);
    }
    const double m  = rho[i] * V;
    const double dv = gr[0][0] * g.area[0] + gr[1][1] * g.area[1] + gr[2][2] * g.area[2];
    const double vh = V + h * dv;
    double qq[3]    = {0.0, 0.0, 0.0};
    if constexpr (!kTensor) qq[0] = q[0][i], qq[1] = q[1][i], qq[2] = q[2][i];
    double sv[6];
    const double* sp = nullptr;
    const double phi = kVoid ? phi_[i] : 1.0;
    if constexpr (kStrength) {
      #pragma GCC unroll 8
      for (int n = 0; n < 6; ++n) sv[n] = s[n][i];
      sp = sv;
    }
    double work = stressWork(p[i], qq, sp, phi, gr, g);
    if constexpr (kTensor) work += mu[i] * edge;
    const double eh   = m > 0.0 ? e[i] + h * work / m : e[i];
    const double rh   = m / vh;
    double ph, ch;
    bool ok;
    if constexpr (kVoid) {
      if (phi < kPhiMin) {
        ph = 0.0;
        ok = true;
      } else {
        ok = eos.eval(rh / phi, eh, ph, ch);
        ph *= phi;
      }
    } else {
      ok = eos.eval(rh, eh, ph, ch);
    }
    out[i] = ph;
    return !(ok & (vh > 0.0));
  });
}

template <class Eos>
long predictorDispatch(const Layout& L, const Range3& r, const StepConstants& k, const Eos& eos,
                       const CellState& cs, const double* const v[3], double* p_half) noexcept {
  const bool st = cs.s[0] != nullptr, vo = cs.phi != nullptr, te = cs.mu != nullptr;
  if (te) {
    if (st && vo) return predictorLoop<Eos, true, true, true>(L, r, k, eos, cs, v, p_half);
    if (st) return predictorLoop<Eos, true, false, true>(L, r, k, eos, cs, v, p_half);
    if (vo) return predictorLoop<Eos, false, true, true>(L, r, k, eos, cs, v, p_half);
    return predictorLoop<Eos, false, false, true>(L, r, k, eos, cs, v, p_half);
  }
  if (st && vo) return predictorLoop<Eos, true, true, false>(L, r, k, eos, cs, v, p_half);
  if (st) return predictorLoop<Eos, true, false, false>(L, r, k, eos, cs, v, p_half);
  if (vo) return predictorLoop<Eos, false, true, false>(L, r, k, eos, cs, v, p_half);
  return predictorLoop<Eos, false, false, false>(L, r, k, eos, cs, v, p_half);
}

}  // namespace

long predictorKernel(const Layout& L, const Range3& r, const StepConstants& k, const Material& mat,
                     const CellState& cs, const double* const v[3], double* p_half) noexcept {
  switch (mat.kind) {
    case Material::Kind::IdealGas: return predictorDispatch(L, r, k, mat.ideal, cs, v, p_half);
    case Material::Kind::MieGruneisen: return predictorDispatch(L, r, k, mat.mg, cs, v, p_half);
    case Material::Kind::Tabulated: return predictorDispatch(L, r, k, mat.table, cs, v, p_half);
  }
  return 0;
}

namespace {

/// Force on a node from the 8 cells around it, mask selects cells (all for the kernel); u the
/// start-of-step velocity (tensor viscosity).
template <bool kStrength>
CELERIS_INLINE void gatherForce(const Layout& L, long n, const StepConstants& k, const CellState& cs,
                        const double* p_half, const double* const u[3], const bool* real,
                        double f[3]) noexcept {
  const long sy = L.stride[1], sz = L.stride[2];
  const double ax = 0.25 * k.g.area[0], ay = 0.25 * k.g.area[1], az = 0.25 * k.g.area[2];
  double w[3];
  edgeWeights(k.g, w);
  const long st[3] = {1, sy, sz};
  double fx = 0, fy = 0, fz = 0;
  #pragma GCC unroll 8
  for (int m = 0; m < 8; ++m) {
    if (real && !real[m]) continue;
    const int bx = m & 1, by = (m >> 1) & 1, bz = (m >> 2) & 1;
    const long c    = n - (1 - bx) - (1 - by) * sy - (1 - bz) * sz;
    const double sx = bx ? -ax : ax, sgy = by ? -ay : ay, sgz = bz ? -az : az;
    const double p  = p_half[c];
    if (cs.mu) {
      // f_i = -sigma_ij B_j with sigma = -p I + phi s; the edges of cell c at node n
      fx += p * sx;
      fy += p * sgy;
      fz += p * sgz;
      const double mu = cs.mu[c];
      const int b[3]  = {bx, by, bz};
      #pragma GCC unroll 8
      for (int d = 0; d < 3; ++d) {
        const long nb = n + (b[d] ? st[d] : -st[d]);
        fx += mu * w[d] * (u[0][nb] - u[0][n]);
        fy += mu * w[d] * (u[1][nb] - u[1][n]);
        fz += mu * w[d] * (u[2][nb] - u[2][n]);
      }
    } else {
      // sigma = -(p + q_i) delta_ij + phi s_ij
      fx += (p + cs.q[0][c]) * sx;
      fy += (p + cs.q[1][c]) * sgy;
      fz += (p + cs.q[2][c]) * sgz;
    }
    if constexpr (kStrength) {
      const double phi = cs.phi ? cs.phi[c] : 1.0;
      const double sxx = phi * cs.s[0][c], syy = phi * cs.s[1][c], szz = phi * cs.s[2][c];
      const double sxy = phi * cs.s[3][c], syz = phi * cs.s[4][c], szx = phi * cs.s[5][c];
      fx -= sxx * sx + sxy * sgy + szx * sgz;
      fy -= sxy * sx + syy * sgy + syz * sgz;
      fz -= szx * sx + syz * sgy + szz * sgz;
    }
  }
  f[0] = fx;
  f[1] = fy;
  f[2] = fz;
}

template <bool kStrength, bool kTensor, bool kHook>
void accelerateLoop(const Layout& L, const Range3& nodes, const StepConstants& k,
                    const CellState& cs, const double* p_half, const double* mass,
                    const double* const f_ext[3], const double* dm_ext,
                    const double* const v_old[3], double* const v_new[3]) noexcept {
  const long sy = L.stride[1], sz = L.stride[2];
  const double ax = 0.25 * k.g.area[0], ay = 0.25 * k.g.area[1], az = 0.25 * k.g.area[2];
  const double dt = k.dt;
  double w[3];
  edgeWeights(k.g, w);
  const double wx = w[0], wy = w[1], wz = w[2];
  const double* __restrict ux = v_old[0];
  const double* __restrict uy = v_old[1];
  const double* __restrict uz = v_old[2];
  double* __restrict vx       = v_new[0];
  double* __restrict vy       = v_new[1];
  double* __restrict vz       = v_new[2];
  const double* __restrict ph = p_half;
  const double* __restrict mu = cs.mu;
  const double* __restrict qx = cs.q[0];
  const double* __restrict qy = cs.q[1];
  const double* __restrict qz = cs.q[2];
  const double* __restrict ms = mass;
  // written out (no lambda): GCC vectorises this form, not the captured one
  for (int kk = nodes.lo[2]; kk < nodes.hi[2]; ++kk) {
    for (int j = nodes.lo[1]; j < nodes.hi[1]; ++j) {
      const long base = L.idx(0, j, kk);
#pragma omp simd
      for (int ii = nodes.lo[0]; ii < nodes.hi[0]; ++ii) {
        const long n = base + ii;
        double f[3];
        if constexpr (kStrength) {
          gatherForce<true>(L, n, k, cs, p_half, v_old, nullptr, f);
        } else {
          // cells (i-1|i, j-1|j, k-1|k) around node n
          const long c0 = n - 1 - sy - sz, c1 = n - sy - sz, c2 = n - 1 - sz, c3 = n - sz;
          const long c4 = n - 1 - sy, c5 = n - sy, c6 = n - 1, c7 = n;
          if constexpr (kTensor) {
            f[0] = ax * ((ph[c0] + ph[c2] + ph[c4] + ph[c6]) - (ph[c1] + ph[c3] + ph[c5] + ph[c7]));
            f[1] = ay * ((ph[c0] + ph[c1] + ph[c4] + ph[c5]) - (ph[c2] + ph[c3] + ph[c6] + ph[c7]));
            f[2] = az * ((ph[c0] + ph[c1] + ph[c2] + ph[c3]) - (ph[c4] + ph[c5] + ph[c6] + ph[c7]));
            // the tensor viscosity's edges at n: each edge of direction d is shared by 4 cells
            const double m0 = mu[c0], m1 = mu[c1], m2 = mu[c2], m3 = mu[c3];
            const double m4 = mu[c4], m5 = mu[c5], m6 = mu[c6], m7 = mu[c7];
            const double kxp = wx * ((m1 + m3) + (m5 + m7)), kxm = wx * ((m0 + m2) + (m4 + m6));
            const double kyp = wy * ((m2 + m3) + (m6 + m7)), kym = wy * ((m0 + m1) + (m4 + m5));
            const double kzp = wz * ((m4 + m5) + (m6 + m7)), kzm = wz * ((m0 + m1) + (m2 + m3));
            auto edges = [&](const double* __restrict x) {
              const double x0 = x[n];
              return (kxp * (x[n + 1] - x0) + kxm * (x[n - 1] - x0)) +
                     (kyp * (x[n + sy] - x0) + kym * (x[n - sy] - x0)) +
                     (kzp * (x[n + sz] - x0) + kzm * (x[n - sz] - x0));
            };
            f[0] += edges(ux);
            f[1] += edges(uy);
            f[2] += edges(uz);
          } else {
            // P_d = p + q_d
            f[0] = ax * (((ph[c0] + qx[c0]) + (ph[c2] + qx[c2]) + (ph[c4] + qx[c4]) + (ph[c6] + qx[c6])) -
                         ((ph[c1] + qx[c1]) + (ph[c3] + qx[c3]) + (ph[c5] + qx[c5]) + (ph[c7] + qx[c7])));
            f[1] = ay * (((ph[c0] + qy[c0]) + (ph[c1] + qy[c1]) + (ph[c4] + qy[c4]) + (ph[c5] + qy[c5])) -
                         ((ph[c2] + qy[c2]) + (ph[c3] + qy[c3]) + (ph[c6] + qy[c6]) + (ph[c7] + qy[c7])));
            f[2] = az * (((ph[c0] + qz[c0]) + (ph[c1] + qz[c1]) + (ph[c2] + qz[c2]) + (ph[c3] + qz[c3])) -
                         ((ph[c4] + qz[c4]) + (ph[c5] + qz[c5]) + (ph[c6] + qz[c6]) + (ph[c7] + qz[c7])));
          }
        }
        double m = ms[n];
        if constexpr (kHook) {
          if (f_ext[0]) {
            f[0] += f_ext[0][n];
            f[1] += f_ext[1][n];
            f[2] += f_ext[2][n];
          }
          if (dm_ext) m += dm_ext[n];
        }
        const double wt = m > 0.0 ? dt / m : 0.0;
        vx[n]           = ux[n] + wt * f[0];
        vy[n]           = uy[n] + wt * f[1];
        vz[n]           = uz[n] + wt * f[2];
      }
    }
  }
}

}  // namespace

void accelerateKernel(const Layout& L, const Range3& nodes, const StepConstants& k,
                      const CellState& cs, const double* p_half, const double* mass,
                      const double* const f_ext[3], const double* dm_ext,
                      const double* const v_old[3], double* const v_new[3]) noexcept {
  const bool te = cs.mu != nullptr, st = cs.s[0] != nullptr;
  const bool hook = f_ext[0] != nullptr || dm_ext != nullptr;
  auto run = [&](auto strength, auto tensor, auto with_hook) {
    accelerateLoop<decltype(strength)::value, decltype(tensor)::value,
                   decltype(with_hook)::value>(L, nodes, k, cs, p_half, mass, f_ext, dm_ext, v_old,
                                               v_new);
  };
  using T = std::true_type;
  using F = std::false_type;
  if (st) {
    if (te) {
      hook ? run(T{}, T{}, T{}) : run(T{}, T{}, F{});
    } else {
      hook ? run(T{}, F{}, T{}) : run(T{}, F{}, F{});
    }
  } else if (te) {
    hook ? run(F{}, T{}, T{}) : run(F{}, T{}, F{});
  } else {
    hook ? run(F{}, F{}, T{}) : run(F{}, F{}, F{});
  }
}

void nodeForce(const Layout& L, long node, const StepConstants& k, const CellState& cs,
               const double* p_half, const double* const u[3], const bool real[8],
               double f[3]) noexcept {
  if (cs.s[0]) {
    gatherForce<true>(L, node, k, cs, p_half, u, real, f);
  } else {
    gatherForce<false>(L, node, k, cs, p_half, u, real, f);
  }
}

namespace {

template <bool kStrength, bool kVoid, bool kTensor>
long correctorLoop(const Layout& L, const Range3& r, const StepConstants& k, const Material& mat,
                   const CellState& cs, const double* p_half, const double* const v_in[3],
                   const double* const u_in[3], const CorrectorOut& out) noexcept {
  const auto o   = L.cellNodes();
  const double V = k.g.volume, dt = k.dt;
  double w[3];
  edgeWeights(k.g, w);
  // Everything the loop reads besides the cell's entries is a local copy: GCC vectorises the
  // loop only when it can keep the arrays' addresses and the constants in registers. (rho and e
  // are usually updated in place: no __restrict on them.)
  const Geometry g              = k.g;
  const double* v[3]            = {v_in[0], v_in[1], v_in[2]};
  const double* u[3]            = {u_in[0], u_in[1], u_in[2]};
  const double* __restrict vx   = v[0];
  const double* __restrict vy   = v[1];
  const double* __restrict vz   = v[2];
  const double* __restrict ux   = u[0];
  const double* __restrict uy   = u[1];
  const double* __restrict uz   = u[2];
  const double* rho             = cs.rho;
  const double* e               = cs.e;
  const double* __restrict mu   = cs.mu;
  const double* __restrict phi_ = cs.phi;
  const double* __restrict ph   = p_half;
  const double* q[3]            = {cs.q[0], cs.q[1], cs.q[2]};
  const double* s[6]            = {cs.s[0], cs.s[1], cs.s[2], cs.s[3], cs.s[4], cs.s[5]};
  double* rho_out               = out.rho;
  double* e_out                 = out.e;
  return forRangeCount(L, r, [&](long i) -> long {
    double gr[3][3], edge = 0.0;
    if constexpr (kTensor) {
      cellKinematics<kStrength, true>(u, v, i, o, w, gr, edge);
    } else if constexpr (kStrength) {
      double gv[3][3], gu[3][3];
      jumps(v, i, o, gv);
      jumps(u, i, o, gu);
      #pragma GCC unroll 8
      for (int a = 0; a < 3; ++a) {
        #pragma GCC unroll 8
        for (int b = 0; b < 3; ++b) gr[a][b] = 0.5 * (gv[a][b] + gu[a][b]);
      }
    } else {
      gr[0][0] = 0.5 * (diagJump(vx, i, o, 0) + diagJump(ux, i, o, 0));
      gr[1][1] = 0.5 * (diagJump(vy, i, o, 1) + diagJump(uy, i, o, 1));
      gr[2][2] = 0.5 * (diagJump(vz, i, o, 2) + diagJump(uz, i, o, 2));
    }
    const double m  = rho[i] * V;
    const double dv = gr[0][0] * g.area[0] + gr[1][1] * g.area[1] + gr[2][2] * g.area[2];
    const double vl = V + dt * dv;
    double qq[3]    = {0.0, 0.0, 0.0};
    if constexpr (!kTensor) qq[0] = q[0][i], qq[1] = q[1][i], qq[2] = q[2][i];
    const double phi   = kVoid ? phi_[i] : 1.0;
    double sv[6];
    const double* sp = nullptr;
    if constexpr (kStrength) {
      #pragma GCC unroll 8
      for (int n = 0; n < 6; ++n) sv[n] = s[n][i];
      sp = sv;
    }
    double work = stressWork(ph[i], qq, sp, phi, gr, g);
    if constexpr (kTensor) work += mu[i] * edge;
    const double en   = m > 0.0 ? e[i] + dt * work / m : e[i];
    e_out[i]          = en;
    rho_out[i]        = m / vl;
    if constexpr (kStrength) {
      if (phi >= kPhiMin) {
        double Lg[3][3];  // velocity gradient over the mid-step volume
        const double vmid = 0.5 * (V + vl);
        #pragma GCC unroll 8
        for (int a = 0; a < 3; ++a) {
          #pragma GCC unroll 8
          for (int b = 0; b < 3; ++b) Lg[a][b] = gr[a][b] * g.area[b] / vmid;
        }
        jaumannRadialReturn(sv, out.eps_p[i], Lg, dt, mat.shear_modulus, mat.yield_stress);
      } else {
        for (double& x : sv) x = 0.0;
      }
      #pragma GCC unroll 8
      for (int n = 0; n < 6; ++n) out.s[n][i] = sv[n];
    }
    return !((vl > 0.0) & std::isfinite(en) & ((m <= 0.0) | (en >= 0.0)));
  });
}

}  // namespace

long correctorKernel(const Layout& L, const Range3& r, const StepConstants& k, const Material& mat,
                     const CellState& cs, const double* p_half, const double* const v[3],
                     const double* const u[3], const CorrectorOut& out) noexcept {
  const bool st = cs.s[0] != nullptr, vo = cs.phi != nullptr, te = cs.mu != nullptr;
  if (te) {
    if (st && vo) return correctorLoop<true, true, true>(L, r, k, mat, cs, p_half, v, u, out);
    if (st) return correctorLoop<true, false, true>(L, r, k, mat, cs, p_half, v, u, out);
    if (vo) return correctorLoop<false, true, true>(L, r, k, mat, cs, p_half, v, u, out);
    return correctorLoop<false, false, true>(L, r, k, mat, cs, p_half, v, u, out);
  }
  if (st && vo) return correctorLoop<true, true, false>(L, r, k, mat, cs, p_half, v, u, out);
  if (st) return correctorLoop<true, false, false>(L, r, k, mat, cs, p_half, v, u, out);
  if (vo) return correctorLoop<false, true, false>(L, r, k, mat, cs, p_half, v, u, out);
  return correctorLoop<false, false, false>(L, r, k, mat, cs, p_half, v, u, out);
}

void volumeFluxKernel(const Layout& L, const StepConstants& k, const double* const v[3],
                      const double* const u[3], double* const vol_flux[3]) noexcept {
  const long st[3] = {L.stride[0], L.stride[1], L.stride[2]};
  #pragma GCC unroll 8
  for (int d = 0; d < 3; ++d) {
    const int a = (d + 1) % 3, b = (d + 2) % 3;
    const long sa = st[a], sb = st[b];
    // faces: d-index -kHalo..n_d+kHalo (node planes), the others -kHalo..n+kHalo-1
    Range3 r = L.cells(kHalo);
    r.hi[d] += 1;
    const double w = 0.125 * k.dt * k.g.area[d];  // 1/4 of the face, 1/2 of (u + v)
    const double* __restrict vd = v[d];
    const double* __restrict ud = u[d];
    double* __restrict f        = vol_flux[d];
    forRange(L, r, [&](long i) {
      f[i] = w * ((vd[i] + vd[i + sa]) + (vd[i + sb] + vd[i + sa + sb]) + (ud[i] + ud[i + sa]) +
                  (ud[i + sb] + ud[i + sa + sb]));
    });
  }
}


void preVolumeKernel(const Layout& L, const Geometry& g, const SweepDirs& sd,
                     const double* const vol_flux[3], double* pre_vol) noexcept {
  const long sx = L.stride[0], sy = L.stride[1], sz = L.stride[2];
  const double wx = sd.remaining[0] ? 1.0 : 0.0, wy = sd.remaining[1] ? 1.0 : 0.0,
               wz = sd.remaining[2] ? 1.0 : 0.0;
  const double* __restrict fx = vol_flux[0];
  const double* __restrict fy = vol_flux[1];
  const double* __restrict fz = vol_flux[2];
  double* __restrict pv       = pre_vol;
  const double V              = g.volume;
  forRange(L, L.cells(kHalo), [&](long c) {
    pv[c] = V + (wx * (fx[c + sx] - fx[c]) + wy * (fy[c + sy] - fy[c]) + wz * (fz[c + sz] - fz[c]));
  });
}

namespace {

template <bool kVoid, bool kExtra>
void faceFluxLoop(const Layout& L, const SweepDirs& sd, const double* const vol_flux[3],
                  const double* pre_vol, const AdvectedCells& f, const SweepFluxes& out) noexcept {
  const int d      = sd.d;
  const long s     = L.stride[d];
  Range3 r         = L.cells(0);
  r.hi[d] += 1;  // faces 0..n_d
  const double* __restrict vfd = vol_flux[d];
  const double* __restrict pv  = pre_vol;
  const double* __restrict rho = f.rho;
  const double* __restrict e   = f.e;
  double* __restrict fmass     = out.mass;
  double* __restrict fener     = out.energy;
  const double* __restrict phi = f.phi;
  double* __restrict fphi      = out.phi_flux;
  const int n_extra            = kExtra ? f.n_extra : 0;
  constexpr double tiny        = 1e-300;
  // written out (no lambda): GCC vectorises this form, not the captured one
  for (int kk = r.lo[2]; kk < r.hi[2]; ++kk) {
    for (int j = r.lo[1]; j < r.hi[1]; ++j) {
      const long base = L.idx(0, j, kk);
#pragma omp simd
      for (int ii = r.lo[0]; ii < r.hi[0]; ++ii) {
        const long c = base + ii;
        // candidates with the donor below (c - s) and above (c) the face; the sign picks one
        const double vf   = vfd[c];
        const double av   = std::fabs(vf);
        const bool pos    = vf > 0.0;
        const double pvl  = pv[c - s], pvr = pv[c];
        const double nul  = std::min(1.0, av / pvl), nur = std::min(1.0, av / pvr);
        double fm;
        if constexpr (!kVoid) {
          const double rl = faceValue(rho[c - s], rho[c - 2 * s], rho[c], nul);
          const double rr = faceValue(rho[c], rho[c + s], rho[c - s], nur);
          fm              = vf * (pos ? rl : rr);
        } else {
          const long D    = pos ? c - s : c;
          const long U    = pos ? c - 2 * s : c + s;
          const long N    = pos ? c : c - s;
          const double nu = pos ? nul : nur;
          const double pd = phi[D];
          if (pd < kPhiMin) {
            fm      = 0.0;
            fphi[c] = 0.0;
          } else {
            const double pf  = std::clamp(faceValue(pd, phi[U], phi[N], nu), 0.0, 1.0);
            const double rd  = rho[D] / pd;
            const bool mixed = phi[U] < kPhiMin || phi[N] < kPhiMin;
            const double rf  = mixed ? rd : faceValue(rd, rho[U] / phi[U], rho[N] / phi[N], nu);
            fm               = vf * pf * rf;
            fphi[c]          = vf * pf;
          }
        }
        fmass[c]         = fm;
        const double am  = std::fabs(fm);
        const double nml = std::min(1.0, am / std::max(rho[c - s] * pvl, tiny));
        const double nmr = std::min(1.0, am / std::max(rho[c] * pvr, tiny));
        const double el  = faceValue(e[c - s], e[c - 2 * s], e[c], nml);
        const double er  = faceValue(e[c], e[c + s], e[c - s], nmr);
        fener[c]         = fm * (pos ? el : er);
        if constexpr (kExtra) {
          for (int x = 0; x < n_extra; ++x) {
            const double* a = f.extra[x];
            const double al = faceValue(a[c - s], a[c - 2 * s], a[c], nml);
            const double ar = faceValue(a[c], a[c + s], a[c - s], nmr);
            out.extra[x][c] = fm * (pos ? al : ar);
          }
        }
      }
    }
  }
}

}  // namespace

void faceFluxKernel(const Layout& L, const SweepDirs& sd, const double* const vol_flux[3],
                    const double* pre_vol, const AdvectedCells& f, const SweepFluxes& out) noexcept {
  const bool vo = f.phi != nullptr, ex = f.n_extra > 0;
  if (vo && ex) return faceFluxLoop<true, true>(L, sd, vol_flux, pre_vol, f, out);
  if (vo) return faceFluxLoop<true, false>(L, sd, vol_flux, pre_vol, f, out);
  if (ex) return faceFluxLoop<false, true>(L, sd, vol_flux, pre_vol, f, out);
  faceFluxLoop<false, false>(L, sd, vol_flux, pre_vol, f, out);
}

long cellAdvectKernel(const Layout& L, const SweepDirs& sd, const double* const vol_flux[3],
                      const double* pre_vol, const SweepFluxes& fl, const AdvectedCells& f,
                      double* post_mass) noexcept {
  const int d      = sd.d;
  const long s     = L.stride[d];
  const double* __restrict vfd = vol_flux[d];
  const double* __restrict pv  = pre_vol;
  const double* __restrict fm  = fl.mass;
  const double* __restrict fe  = fl.energy;
  double* __restrict rho       = f.rho;
  double* __restrict e         = f.e;
  double* __restrict pm        = post_mass;
  const long bad = forRangeCount(L, L.cells(0), [&](long c) -> long {
    const double pre_vol   = pv[c];
    const double post_vol  = pre_vol - (vfd[c + s] - vfd[c]);
    const double pre_mass  = rho[c] * pre_vol;
    const double post_mass = pre_mass + fm[c] - fm[c + s];
    const bool live        = post_mass > 0.0;
    const double r_inv     = 1.0 / post_mass;  // selected below: branch-free for the vectoriser
    const double inv       = live ? r_inv : 0.0;
    const double en        = (e[c] * pre_mass + fe[c] - fe[c + s]) * inv;
    const double rn        = post_mass / post_vol;
    const double rho_new   = live ? rn : 0.0;
    e[c]                   = en;
    rho[c]                 = rho_new;
    pm[c]                  = rho_new * post_vol;
    return !(std::isfinite(en) & (post_vol > 0.0) & (en >= 0.0) &
             (post_mass >= -1e-12 * std::fabs(pre_mass)));
  });
  if (f.n_extra || f.phi) {
    forRange(L, L.cells(0), [&](long c) {
      // rho is already the new one: recover the masses from the volumes and fluxes
      const double pre_vol   = pv[c];
      const double post_vol  = pre_vol - (vfd[c + s] - vfd[c]);
      const double post_mass = rho[c] * post_vol;
      const double pre_mass  = post_mass - (fm[c] - fm[c + s]);
      const double inv       = post_mass > 0.0 ? 1.0 / post_mass : 0.0;
      for (int x = 0; x < f.n_extra; ++x) {
        double* a = f.extra[x];
        a[c]      = (a[c] * pre_mass + fl.extra[x][c] - fl.extra[x][c + s]) * inv;
      }
      if (f.phi) {
        const double vm = f.phi[c] * pre_vol + fl.phi_flux[c] - fl.phi_flux[c + s];
        f.phi[c]        = std::clamp(vm / post_vol, 0.0, 1.0);
      }
    });
  }
  return bad;
}

void postMassKernel(const Layout& L, const SweepDirs& sd, const double* const vol_flux[3],
                    const double* pre_vol, const double* rho, double* post_mass) noexcept {
  const long s                 = L.stride[sd.d];
  const double* __restrict vfd = vol_flux[sd.d];
  const double* __restrict pv  = pre_vol;
  const double* __restrict r   = rho;
  double* __restrict pm        = post_mass;
  const Range3 rg              = L.cells(kHalo);
  auto row = [&](long base, int lo, int hi) {
    for (int i = lo; i < hi; ++i) {
      const long c = base + i;
      pm[c]        = r[c] * (pv[c] - (vfd[c + s] - vfd[c]));
    }
  };
  for (int k = rg.lo[2]; k < rg.hi[2]; ++k) {
    for (int j = rg.lo[1]; j < rg.hi[1]; ++j) {
      const long base = L.idx(0, j, k);
      if (j >= 0 && j < L.n[1] && k >= 0 && k < L.n[2]) {
        row(base, rg.lo[0], 0);  // a row through the owned cells: its halo ends
        row(base, L.n[0], rg.hi[0]);
      } else {
        row(base, rg.lo[0], rg.hi[0]);
      }
    }
  }
}

namespace {

/// Call f(node, slot) for the nodes of `r` in plane t normal to direction o (the range's o
/// bounds are ignored), i fastest; slot is the node's index in a plane buffer
/// (nodeSweepPlaneSize): rows along x of padded[0] entries, one per index of the plane's other
/// direction.
template <class F>
CELERIS_INLINE void forPlane(const Layout& L, int o, int t, const Range3& r, F&& f) {
  const int q  = o == 2 ? 1 : 2;  // the plane's row direction
  const int lo = r.lo[0], hi = r.hi[0];
  const long px = L.padded[0];
  for (int row = r.lo[q]; row < r.hi[q]; ++row) {
    const long base = kHalo + (t + kHalo) * L.stride[o] + (row + kHalo) * L.stride[q];
    const long slot = kHalo + (row + kHalo) * px;
#pragma omp simd
    for (int i = lo; i < hi; ++i) f(base + i, slot + i);
  }
}

}  // namespace

void nodeAdvectKernel(const Layout& L, int d, const double* mass_flux, const double* post_mass,
                      double* const v[3], const NodeSweepScratch& sc, double* dke) noexcept {
  const long sd = L.stride[d];
  const int a = (d + 1) % 3, b = (d + 2) % 3;
  const long sa = L.stride[a], sb = L.stride[b];
  const long sy = L.stride[1], sz = L.stride[2];
  // planes normal to o contain the sweep direction; bd is d's stride in a plane buffer
  const int o   = d == 2 ? 1 : 2;
  const long bd = d == 0 ? 1 : L.padded[0];
  Range3 r_mass = L.nodes(0);  // post-sweep nodal mass: owned nodes widened by one along d
  r_mass.lo[d] -= 1;
  r_mass.hi[d] += 1;
  Range3 r_face = L.nodes(0);  // dual faces below nodes 0..n_d+1
  r_face.hi[d] += 1;
  const Range3 r_node = L.nodes(0);
  double* __restrict M        = sc.mass;
  const double* __restrict Q  = post_mass;
  const double* __restrict F  = mass_flux;
  double* __restrict G        = sc.plane[0];
  double* __restrict px       = sc.plane[1];
  double* __restrict py       = sc.plane[2];
  double* __restrict pz       = sc.plane[3];
  double* __restrict K        = sc.plane[4];
  double* __restrict vx       = v[0];
  double* __restrict vy       = v[1];
  double* __restrict vz       = v[2];
  double* __restrict dk       = dke;
  constexpr double tiny       = 1e-300;
  for (int t = r_node.lo[o]; t < r_node.hi[o]; ++t) {
    // 1. post-sweep nodal mass
    forPlane(L, o, t, r_mass, [&](long n, long) {
      const double* x = Q + n;
      M[n] = 0.125 * ((x[0] + x[-1] + x[-sy] + x[-sy - 1]) +
                      (x[-sz] + x[-sz - 1] + x[-sz - sy] + x[-sz - sy - 1]));
    });
    // 2. the dual mass flux: the mean of the 4 cells' two faces
    forPlane(L, o, t, r_face, [&](long n, long p) {
      const long c = n - sd;  // the cell whose centre the dual face passes through, (-a, -b) corner
      G[p] = 0.125 * ((F[c] + F[c + sd]) + (F[c - sa] + F[c - sa + sd]) +
                      (F[c - sb] + F[c - sb + sd]) + (F[c - sa - sb] + F[c - sa - sb + sd]));
    });
    // 3. momentum and kinetic energy fluxes with limited upwind velocities (both donor
    //    candidates, the sign of the dual mass flux picks one)
    forPlane(L, o, t, r_face, [&](long n, long p) {
      const double g   = G[p];
      const double ag  = std::fabs(g);
      const bool pos   = g > 0.0;
      const double nul = std::min(1.0, ag / std::max(M[n - sd], tiny));
      const double nur = std::min(1.0, ag / std::max(M[n], tiny));
      const double fx  = pos ? faceValue(vx[n - sd], vx[n - 2 * sd], vx[n], nul)
                             : faceValue(vx[n], vx[n + sd], vx[n - sd], nur);
      const double fy  = pos ? faceValue(vy[n - sd], vy[n - 2 * sd], vy[n], nul)
                             : faceValue(vy[n], vy[n + sd], vy[n - sd], nur);
      const double fz  = pos ? faceValue(vz[n - sd], vz[n - 2 * sd], vz[n], nul)
                             : faceValue(vz[n], vz[n + sd], vz[n - sd], nur);
      px[p] = g * fx;
      py[p] = g * fy;
      pz[p] = g * fz;
      K[p]  = 0.5 * g * (fx * fx + fy * fy + fz * fz);
    });
    // the fluxes through the first and last dual faces stay for the ledger
    for (int side = 0; side < 2; ++side) {
      Range3 r = r_face;
      r.lo[d]  = side == 0 ? 0 : L.n[d] + 1;
      r.hi[d]  = r.lo[d] + 1;
      forPlane(L, o, t, r, [&](long n, long p) {
        sc.mom[0][n] = px[p];
        sc.mom[1][n] = py[p];
        sc.mom[2][n] = pz[p];
        sc.ke[n]     = K[p];
      });
    }
    // 4. update the plane's owned nodes (in place: no flux of the plane needs them any more)
    forPlane(L, o, t, r_node, [&](long n, long p) {
      const double mpost = M[n];
      const double mpre  = mpost - (G[p] - G[p + bd]);
      const double ox = vx[n], oy = vy[n], oz = vz[n];
      const double r_inv = 1.0 / mpost;
      const double inv   = mpost > 0.0 ? r_inv : 0.0;
      const double nx  = (mpre * ox + px[p] - px[p + bd]) * inv;
      const double ny  = (mpre * oy + py[p] - py[p + bd]) * inv;
      const double nz  = (mpre * oz + pz[p] - pz[p + bd]) * inv;
      dk[n] += 0.5 * mpre * (ox * ox + oy * oy + oz * oz) + (K[p] - K[p + bd]) -
               0.5 * mpost * (nx * nx + ny * ny + nz * nz);
      vx[n] = nx;
      vy[n] = ny;
      vz[n] = nz;
    });
  }
}

void debarKernel(const Layout& L, double* dke, const double* mass, const double* cell_mass,
                 double* e, double* a, double* b) noexcept {
  const long sy = L.stride[1], sz = L.stride[2];
  // per node: a = specific heating of every cell (positive defect), b = fraction of each cell's
  // specific energy taken (negative defect), and the debt left
  {
    double* __restrict dk       = dke;
    double* __restrict pa       = a;
    double* __restrict pb       = b;
    const double* __restrict M  = mass;
    const double* __restrict r  = cell_mass;
    const double* __restrict en = e;
    forRange(L, L.nodes(0), [&](long n) {
      const double d  = dk[n];
      const double* x = r + n;
      const double* y = en + n;
      // internal energy of the node's cells (J; cells outside the grid have no mass)
      const double s = (x[0] * y[0] + x[-1] * y[-1] + x[-sy] * y[-sy] + x[-sy - 1] * y[-sy - 1]) +
                       (x[-sz] * y[-sz] + x[-sz - 1] * y[-sz - 1] + x[-sz - sy] * y[-sz - sy] +
                        x[-sz - sy - 1] * y[-sz - sy - 1]);
      const double avail = kDebarMaxTake * 0.125 * s;  // J: the node's share, capped
      const double pay   = std::min(std::max(-d, 0.0), avail);
      const bool pos     = d >= 0.0;
      pa[n]              = pos && M[n] > 0.0 ? 0.125 * d / M[n] : 0.0;
      pb[n]              = !pos && s > 0.0 ? pay / s : 0.0;
      dk[n]              = pos ? 0.0 : d + pay;
    });
  }
  const auto o                = L.cellNodes();
  const double* __restrict pa = a;
  const double* __restrict pb = b;
  double* __restrict en       = e;
  forRange(L, L.cells(0), [&](long c) {
    double add = 0.0, take = 0.0;
    #pragma GCC unroll 8
    for (int m = 0; m < 8; ++m) {
      add += pa[c + o[m]];
      take += pb[c + o[m]];
    }
    en[c] = en[c] * (1.0 - take) + add;
  });
}

void clearKernel(const Layout& L, const Range3& r, double* a) noexcept {
  forRange(L, r, [&](long i) { a[i] = 0.0; });
}

}  // namespace celeris::euler
