// The mIFEM kernels against the integrals they discretise (DESIGN §3 checks), independently of
// the solvers: trilinear exactness, sample volumes = exact body volume (divergence theorem),
// indicator sum, traction balance (closed surface, virial), zero force for a matched body, linear
// and angular momentum of the coupling force.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

#include "coupler/mifem_kernels.hpp"
#include "coupler/workers.hpp"

using namespace celeris::coupler;

namespace {

/// A structured hex8 box mesh, optionally with its interior nodes perturbed.
struct BoxMesh {
  std::vector<double> x;     // (N, 3)
  std::vector<int64_t> hex;  // (E, 8)
  std::vector<int64_t> faces;  // boundary quads, outward
  long n[3];
  BoxMesh(const double lo[3], const double hi[3], long nx, long ny, long nz, double jitter = 0,
          unsigned seed = 1) {
    n[0] = nx, n[1] = ny, n[2] = nz;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1, 1);
    auto id = [&](long i, long j, long k) { return i + (nx + 1) * (j + (ny + 1) * k); };
    for (long k = 0; k <= nz; ++k)
      for (long j = 0; j <= ny; ++j)
        for (long i = 0; i <= nx; ++i) {
          const long ijk[3] = {i, j, k}, nn[3] = {nx, ny, nz};
          for (int d = 0; d < 3; ++d) {
            double v = lo[d] + (hi[d] - lo[d]) * ijk[d] / nn[d];
            const bool interior = i > 0 && i < nx && j > 0 && j < ny && k > 0 && k < nz;
            if (interior) v += jitter * (hi[d] - lo[d]) / nn[d] * u(rng);
            x.push_back(v);
          }
        }
    for (long k = 0; k < nz; ++k)
      for (long j = 0; j < ny; ++j)
        for (long i = 0; i < nx; ++i) {
          const int64_t e[8] = {id(i, j, k),         id(i + 1, j, k),     id(i + 1, j + 1, k),
                                id(i, j + 1, k),     id(i, j, k + 1),     id(i + 1, j, k + 1),
                                id(i + 1, j + 1, k + 1), id(i, j + 1, k + 1)};
          hex.insert(hex.end(), e, e + 8);
          // boundary faces in the element's outward counter-clockwise order
          static const int fl[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                       {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
          const bool on[6] = {k == 0, k == nz - 1, j == 0, i == nx - 1, j == ny - 1, i == 0};
          for (int f = 0; f < 6; ++f)
            if (on[f])
              for (int b = 0; b < 4; ++b) faces.push_back(e[fl[f][b]]);
        }
  }
  size_t nodes() const { return x.size() / 3; }
  size_t elems() const { return hex.size() / 8; }
};

/// Volume by the divergence theorem on the boundary quads: V = 1/3 oint x.n dS (2x2 Gauss is
/// exact for bilinear faces). Independent of the kernels' volume computation.
double surfaceVolume(const BoxMesh& m) {
  const double g = 1.0 / std::sqrt(3.0);
  const double sb[4] = {-1, 1, 1, -1}, tb[4] = {-1, -1, 1, 1};
  double v = 0;
  for (size_t f = 0; f < m.faces.size() / 4; ++f) {
    for (int gp = 0; gp < 4; ++gp) {
      const double s = (gp & 1) ? g : -g, t = (gp & 2) ? g : -g;
      double xs[3] = {}, xt[3] = {}, xg[3] = {};
      for (int b = 0; b < 4; ++b) {
        const double* X = &m.x[3 * m.faces[4 * f + b]];
        for (int d = 0; d < 3; ++d) {
          xs[d] += 0.25 * sb[b] * (1 + t * tb[b]) * X[d];
          xt[d] += 0.25 * tb[b] * (1 + s * sb[b]) * X[d];
          xg[d] += 0.25 * (1 + s * sb[b]) * (1 + t * tb[b]) * X[d];
        }
      }
      const double n[3] = {xs[1] * xt[2] - xs[2] * xt[1], xs[2] * xt[0] - xs[0] * xt[2],
                           xs[0] * xt[1] - xs[1] * xt[0]};
      v += (xg[0] * n[0] + xg[1] * n[1] + xg[2] * n[2]) / 3.0;
    }
  }
  return v;
}

struct Samples {
  std::vector<double> x, w, v, a, rho, sig, ext;
  std::vector<int64_t> elem;
  size_t n = 0;
  void resize(size_t m) {
    x.resize(3 * m), w.resize(m), v.resize(3 * m), a.resize(3 * m), rho.resize(m),
        sig.resize(6 * m), elem.resize(m), ext.resize(3 * m);
  }
};

Samples sample(const BoxMesh& m, const std::vector<double>& v, const std::vector<double>& a,
               const std::vector<double>& stress, const std::vector<double>& rho, int k,
               KernelCounts& c) {
  Samples s;
  s.resize(m.elems() * k * k * k);
  s.n = sampleBody(m.elems(), m.hex.data(), nullptr, m.x.data(), v.data(), a.data(),
                   stress.data(), rho.data(), k, 0.0, s.x.data(), s.w.data(), s.v.data(),
                   s.a.data(), s.rho.data(), s.sig.data(), s.elem.data(), c, s.ext.data());
  return s;
}

/// A window over the whole grid with owned storage.
struct Win {
  WindowView w;
  std::vector<double> stress, density, vel, av, frac, rs, force, dm, deposit;
  std::vector<uint8_t> rstate;
  explicit Win(const GridGeom& g) {
    for (int d = 0; d < 3; ++d) {
      w.lo[d] = 0, w.hi[d] = g.n[d], w.nc[d] = g.n[d], w.nn[d] = g.n[d] + 1;
    }
    stress.assign(6 * w.cells(), 0), density.assign(w.cells(), 0), vel.assign(3 * w.nodes(), 0);
    deposit.assign(kDepLanes * w.cells(), 0);
    w.deposit = deposit.data();
    av.assign(w.cells(), 0), frac.assign(w.cells(), 0), rs.assign(6 * w.cells(), 0);
    rstate.assign(w.cells(), 0), force.assign(3 * w.nodes(), 0), dm.assign(w.nodes(), 0);
    w.cell_stress = stress.data(), w.cell_density = density.data(), w.node_velocity = vel.data();
    w.art_volume = av.data(), w.fraction = frac.data(), w.real_stress = rs.data();
    w.real_state = rstate.data(), w.node_force = force.data(), w.node_dmass = dm.data();
  }
  void cellCentre(const GridGeom& g, long c, double* x) const {
    const long i = c % w.nc[0], j = (c / w.nc[0]) % w.nc[1], k = c / (w.nc[0] * w.nc[1]);
    x[0] = g.lower[0] + (i + 0.5) * g.h[0];
    x[1] = g.lower[1] + (j + 0.5) * g.h[1];
    x[2] = g.lower[2] + (k + 0.5) * g.h[2];
  }
  void nodePos(const GridGeom& g, long nd, double* x) const {
    const long i = nd % w.nn[0], j = (nd / w.nn[0]) % w.nn[1], k = nd / (w.nn[0] * w.nn[1]);
    x[0] = g.lower[0] + i * g.h[0];
    x[1] = g.lower[1] + j * g.h[1];
    x[2] = g.lower[2] + k * g.h[2];
  }
};

GridGeom grid() {
  GridGeom g;
  g.lower[0] = -1.0, g.lower[1] = -0.8, g.lower[2] = -0.6;
  g.n[0] = 20, g.n[1] = 16, g.n[2] = 12;
  g.h[0] = 0.1, g.h[1] = 0.1, g.h[2] = 0.1;
  return g;
}

}  // namespace

TEST(MifemKernels, TrilinearIsExactForLinearFieldsAndPartitionsUnity) {
  GridGeom g = grid();
  g.h[1]     = 0.07;  // non-cubic cells
  Win win(g);
  const double A[3] = {0.3, -1.2, 2.0}, B[3][3] = {{1, 2, -1}, {0.5, -3, 4}, {2, 0.1, 0.7}};
  for (long nd = 0; nd < win.w.nodes(); ++nd) {
    double x[3];
    win.nodePos(g, nd, x);
    for (int i = 0; i < 3; ++i) win.vel[3 * nd + i] = A[i] + B[i][0] * x[0] + B[i][1] * x[1] + B[i][2] * x[2];
  }
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  double worst = 0, worst_grad = 0;
  for (int p = 0; p < 200; ++p) {
    const double x[3] = {g.lower[0] + u(rng) * g.n[0] * g.h[0], g.lower[1] + u(rng) * g.n[1] * g.h[1],
                         g.lower[2] + u(rng) * g.n[2] * g.h[2]};
    long c[3];
    double N[8], dN[24];
    ASSERT_TRUE(locate(g, x, c, N, dN));
    double sumN = 0, v[3] = {}, xx[3][3] = {};
    for (int a = 0; a < 8; ++a) {
      sumN += N[a];
      const long nd = win.w.node(c[0] + (a & 1), c[1] + ((a >> 1) & 1), c[2] + ((a >> 2) & 1));
      double xn[3];
      win.nodePos(g, nd, xn);
      for (int i = 0; i < 3; ++i) {
        v[i] += N[a] * win.vel[3 * nd + i];
        for (int j = 0; j < 3; ++j) xx[i][j] += xn[i] * dN[3 * a + j];  // sum x_i dN/dx_j = I
      }
    }
    EXPECT_NEAR(sumN, 1.0, 1e-14);
    for (int i = 0; i < 3; ++i) {
      const double exact = A[i] + B[i][0] * x[0] + B[i][1] * x[1] + B[i][2] * x[2];
      worst = std::max(worst, std::abs(v[i] - exact));
      for (int j = 0; j < 3; ++j) worst_grad = std::max(worst_grad, std::abs(xx[i][j] - (i == j)));
    }
  }
  std::printf("trilinear nodal interpolation of a linear field: max error %.3e; "
              "|sum x_i grad N_i - I| %.3e\n", worst, worst_grad);
  EXPECT_LT(worst, 1e-12);
  EXPECT_LT(worst_grad, 1e-12);

  // cell-centred stress, linear in x, interpolated between centres (fraction 0 everywhere)
  auto sigmaAt = [](const double* x, int m) { return (m + 1) * 1e5 + 3e6 * x[0] - 2e6 * (m - 2) * x[1] + 7e5 * m * x[2]; };
  for (long c = 0; c < win.w.cells(); ++c) {
    double x[3];
    win.cellCentre(g, c, x);
    for (int m = 0; m < 6; ++m) win.stress[6 * c + m] = sigmaAt(x, m);
  }
  KernelCounts counts;
  double worst_s = 0;
  for (int p = 0; p < 200; ++p) {
    // interior points: at least half a cell from the grid's faces (constant extrapolation there)
    double x[3];
    for (int d = 0; d < 3; ++d) x[d] = g.lower[d] + (0.5 + u(rng) * (g.n[d] - 1)) * g.h[d];
    double s[6];
    ASSERT_TRUE(interpolateStress(g, win.w, x, s, counts));
    for (int m = 0; m < 6; ++m) worst_s = std::max(worst_s, std::abs(s[m] - sigmaAt(x, m)));
  }
  std::printf("trilinear cell-centre interpolation of a linear stress: max error %.3e Pa\n", worst_s);
  EXPECT_LT(worst_s, 1e-6);
}

TEST(MifemKernels, SampleVolumesSumToTheBodyVolume) {
  const double lo[3] = {-0.33, -0.41, -0.27}, hi[3] = {0.52, 0.38, 0.31};
  BoxMesh m(lo, hi, 5, 4, 3, 0.3);
  // perturb every node, the boundary too: warped (non-planar) faces, elements far from boxes
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(-0.02, 0.02);
  for (double& c : m.x) c += u(rng);
  const double exact = surfaceVolume(m);
  std::vector<double> v(3 * m.nodes(), 0), a(3 * m.nodes(), 0), s(6 * m.elems(), 0),
      rho(m.elems(), 1000);
  for (int k = 1; k <= 4; ++k) {
    KernelCounts c;
    Samples smp = sample(m, v, a, s, rho, k, c);
    double sum = 0;
    for (size_t q = 0; q < smp.n; ++q) sum += smp.w[q];
    std::printf("k = %d: %zu samples, sum of weights %.15e, surface volume %.15e, rel diff %.2e\n",
                k, smp.n, sum, exact, std::abs(sum - exact) / exact);
    EXPECT_EQ(c.bad_volume, 0);
    EXPECT_NEAR(sum, exact, 1e-13 * exact);

    // indicator: the artificial volume over the cells is the same sum
    GridGeom g = grid();
    Win win(g);
    indicator(g, win.w, smp.n, smp.x.data(), smp.w.data(), c, smp.ext.data());
    double art = 0;
    for (long cc = 0; cc < win.w.cells(); ++cc) art += win.av[cc];
    EXPECT_EQ(c.outside_grid + c.outside_window, 0);
    EXPECT_NEAR(art, exact, 1e-13 * exact);
  }
}

TEST(MifemKernels, IndicatorOfACellAlignedBoxIsOneInsideZeroOutside) {
  GridGeom g = grid();
  const double lo[3] = {-0.4, -0.3, -0.2}, hi[3] = {0.3, 0.2, 0.2};  // on cell faces
  BoxMesh m(lo, hi, 7, 5, 4);
  std::vector<double> v(3 * m.nodes(), 0), a(3 * m.nodes(), 0), s(6 * m.elems(), 0),
      rho(m.elems(), 1000);
  KernelCounts c;
  Samples smp = sample(m, v, a, s, rho, 2, c);
  Win win(g);
  indicator(g, win.w, smp.n, smp.x.data(), smp.w.data(), c);
  double worst = 0;
  long inside = 0;
  for (long cc = 0; cc < win.w.cells(); ++cc) {
    double x[3];
    win.cellCentre(g, cc, x);
    const bool in = x[0] > lo[0] && x[0] < hi[0] && x[1] > lo[1] && x[1] < hi[1] &&
                    x[2] > lo[2] && x[2] < hi[2];
    inside += in;
    worst = std::max(worst, std::abs(win.frac[cc] - (in ? 1.0 : 0.0)));
  }
  std::printf("aligned box: %ld covered cells, max |fraction - exact| %.2e\n", inside, worst);
  EXPECT_EQ(inside, 7 * 5 * 4);
  EXPECT_LT(worst, 1e-12);
}

TEST(MifemKernels, IndicatorOfAnOffsetBoxIsItsExactOverlapAndMovesSmoothly) {
  // a box not aligned with the cells, translated in small steps: the fractions are the exact
  // overlap of the box with each cell at every position (so they change smoothly as it moves)
  GridGeom g = grid();
  const double lo0[3] = {-0.437, -0.311, -0.173}, size[3] = {0.61, 0.47, 0.29};
  double worst = 0, worst_sum = 0;
  for (int step = 0; step < 12; ++step) {
    const double shift[3] = {0.0137 * step, 0.0061 * step, -0.0043 * step};
    double lo[3], hi[3];
    for (int d = 0; d < 3; ++d) lo[d] = lo0[d] + shift[d], hi[d] = lo[d] + size[d];
    BoxMesh m(lo, hi, 9, 7, 4);
    std::vector<double> v(3 * m.nodes(), 0), a(3 * m.nodes(), 0), es(6 * m.elems(), 0),
        rho(m.elems(), 1000);
    KernelCounts c;
    Samples smp = sample(m, v, a, es, rho, 2, c);
    Win win(g);
    indicator(g, win.w, smp.n, smp.x.data(), smp.w.data(), c, smp.ext.data());
    double sum = 0;
    for (long cc = 0; cc < win.w.cells(); ++cc) {
      const long i[3] = {cc % win.w.nc[0], (cc / win.w.nc[0]) % win.w.nc[1],
                         cc / (win.w.nc[0] * win.w.nc[1])};
      double f = 1;
      for (int d = 0; d < 3; ++d) {
        const double a0 = g.lower[d] + i[d] * g.h[d], a1 = a0 + g.h[d];
        f *= std::max(0.0, std::min(a1, hi[d]) - std::max(a0, lo[d])) / g.h[d];
      }
      worst = std::max(worst, std::abs(win.frac[cc] - f));
      sum += win.av[cc];
    }
    worst_sum = std::max(worst_sum, std::abs(sum - size[0] * size[1] * size[2]));
  }
  std::printf("offset box moving across cells: max |fraction - exact overlap| %.2e, "
              "|sum of volumes - V| %.2e m^3\n", worst, worst_sum);
  EXPECT_LT(worst, 1e-12);
  EXPECT_LT(worst_sum, 1e-15);
}

TEST(MifemKernels, SampleBoxesAreTheExactOverlapsWithTheEmptyCellsLeftOut) {
  // boxes on a grid of dyadic cells (h = 1/8, so faces and box ends are exact): per direction
  // the first cell, the cells of non-zero overlap and their fractions against the overlap of
  // [x - e/2, x + e/2] with each cell computed here; a box ending exactly on a cell face has no
  // cell past it; a centre outside the grid is flagged
  GridGeom g;
  for (int d = 0; d < 3; ++d) g.lower[d] = -1.0, g.h[d] = 0.125, g.n[d] = 16;
  const double cases[][2] = {{0.0625, 0.0625},   // inside one cell
                             {0.125, 0.125},     // over a face, half in each
                             {0.1875, 0.125},    // exactly one cell: no zero cell past it
                             {0.3125, 0.625},    // 5 cells, ending on a face
                             {0.33, 0.61},       // 6 cells, fractions at both ends
                             {-0.98, 0.1},       // folded onto the first cell at the face
                             {0.99, 0.05}};      // and onto the last
  long checked = 0;
  for (const auto& cz : cases) {
    for (const auto& cy : cases) {
      const double x[3] = {cz[0], cy[0], -cz[0]}, e[3] = {cz[1], cy[1], cz[1]};
      SampleBox b;
      sampleBoxes(g, 0, 1, x, e, &b);
      ASSERT_EQ(b.outside_grid, 0);
      ASSERT_EQ(b.lost, 0);
      for (int d = 0; d < 3; ++d) {
        const double a0 = (x[d] - 0.5 * e[d] - g.lower[d]) / g.h[d];
        const double a1 = (x[d] + 0.5 * e[d] - g.lower[d]) / g.h[d];
        std::vector<long> cells;
        std::vector<double> frac;
        for (long i = 0; i < g.n[d]; ++i) {
          // the part of [a0, a1] in cell i, the outside folded onto the boundary cells
          const double lo = i == 0 ? std::min(a0, 0.0) : double(i);
          const double hi = i == g.n[d] - 1 ? std::max(a1, double(g.n[d])) : double(i + 1);
          const double o = std::min(hi, a1) - std::max(lo, a0);
          if (o > 0) cells.push_back(i), frac.push_back(o / (a1 - a0));
        }
        ASSERT_EQ(b.count[d], static_cast<long>(cells.size())) << "d " << d << " x " << x[d];
        EXPECT_EQ(b.first[d], cells[0]);
        double sum = 0;
        for (size_t m = 0; m < cells.size(); ++m) {
          const double f = m == 0 ? b.f[0][d] : (m + 1 == cells.size() ? b.f[2][d] : b.f[1][d]);
          EXPECT_NEAR(f, frac[m], 1e-14);
          EXPECT_GT(f, 0.0);
          sum += f;
        }
        EXPECT_NEAR(sum, 1.0, 1e-14);
        ++checked;
      }
    }
  }
  const double out[3] = {1.5, 0, 0}, e[3] = {0.1, 0.1, 0.1};
  SampleBox b;
  sampleBoxes(g, 0, 1, out, e, &b);
  EXPECT_EQ(b.outside_grid, 1);
  std::printf("sample boxes: %ld direction spans against the exact overlaps\n", checked);
}

TEST(MifemKernels, TractionOfAUniformStressBalancesAndGivesTheVirial) {
  GridGeom g = grid();
  Win win(g);
  const double s0[6] = {-2.0e8, -1.5e8, -3.0e8, 4.0e7, -2.5e7, 1.0e7};
  for (long c = 0; c < win.w.cells(); ++c)
    for (int m = 0; m < 6; ++m) win.stress[6 * c + m] = s0[m];
  const double lo[3] = {-0.37, -0.29, -0.21}, hi[3] = {0.41, 0.33, 0.27};
  BoxMesh m(lo, hi, 6, 5, 4, 0.25, 7);
  // move the boundary too: a sheared, rotated body (linear map keeps faces bilinear)
  for (size_t i = 0; i < m.nodes(); ++i) {
    double* x = &m.x[3 * i];
    const double y = x[1], z = x[2];
    x[0] += 0.1 * y - 0.05 * z;
    x[1] = 0.96 * y + 0.2 * z;
    x[2] = -0.2 * y + 0.96 * z;
  }
  const double V = surfaceVolume(m);
  // the body volume fractions: cells inside are mostly artificial, their stress is substituted
  // by nearby real cells -- with a uniform field that changes nothing
  std::vector<double> zero(3 * m.nodes(), 0), es(6 * m.elems(), 0), rho(m.elems(), 1);
  KernelCounts c;
  Samples smp = sample(m, zero, zero, es, rho, 2, c);
  indicator(g, win.w, smp.n, smp.x.data(), smp.w.data(), c);
  std::vector<double> f(3 * m.nodes());
  double power = 0;
  traction(g, win.w, m.nodes(), m.x.data(), m.faces.size() / 4, m.faces.data(), nullptr,
           f.data(), &power, c);
  EXPECT_EQ(c.outside_grid + c.outside_window, 0);
  double sum[3] = {}, vir[3][3] = {};
  for (size_t i = 0; i < m.nodes(); ++i)
    for (int a = 0; a < 3; ++a) {
      sum[a] += f[3 * i + a];
      for (int b = 0; b < 3; ++b) vir[a][b] += f[3 * i + a] * m.x[3 * i + b];
    }
  const int S[3][3] = {{0, 3, 5}, {3, 1, 4}, {5, 4, 2}};
  double worst_sum = 0, worst_vir = 0;
  for (int a = 0; a < 3; ++a) {
    worst_sum = std::max(worst_sum, std::abs(sum[a]));
    for (int b = 0; b < 3; ++b) worst_vir = std::max(worst_vir, std::abs(vir[a][b] - V * s0[S[a][b]]));
  }
  const double scale = 3e8 * std::cbrt(V) * std::cbrt(V);
  std::printf("uniform stress on a closed surface: |sum f| = %.3e N (scale %.3e N); "
              "|sum f x - V sigma| = %.3e N m (scale %.3e)\n",
              worst_sum, scale, worst_vir, 3e8 * V);
  EXPECT_LT(worst_sum, 1e-12 * scale);
  EXPECT_LT(worst_vir, 1e-12 * 3e8 * V);
  EXPECT_NEAR(power, 0.0, 1e-20);  // background at rest
}

TEST(MifemKernels, TractionOfALinearStressIsItsDivergenceTimesVolume) {
  GridGeom g = grid();
  Win win(g);
  // sigma(x) = s0 + G x with div sigma = (dsxx/dx + dsxy/dy + dszx/dz, ...)
  auto sig = [](const double* x, double* s) {
    s[0] = -1e8 + 2e8 * x[0];
    s[1] = -1e8 + 1e8 * x[1];
    s[2] = -1e8 - 5e7 * x[2];
    s[3] = 3e7 * x[1] + 1e7 * x[0];
    s[4] = -2e7 * x[2];
    s[5] = 4e7 * x[2] + 1e7 * x[1];
  };
  const double div[3] = {2e8 + 3e7 + 4e7, 1e7 + 1e8 - 2e7, -5e7};
  for (long c = 0; c < win.w.cells(); ++c) {
    double x[3];
    win.cellCentre(g, c, x);
    sig(x, &win.stress[6 * c]);
  }
  const double lo[3] = {-0.37, -0.29, -0.21}, hi[3] = {0.41, 0.33, 0.27};
  BoxMesh m(lo, hi, 6, 5, 4, 0.25, 9);
  const double V = surfaceVolume(m);
  // a linear background velocity, which the trilinear nodal interpolation reproduces: the
  // background side of the power is then sum_a f_a . v(x_a), formed here from the forces
  auto vel = [](const double* x, double* v) {
    v[0] = 3 + 2 * x[0] - x[1];
    v[1] = -1 + 0.5 * x[2];
    v[2] = 2 - x[0] + 4 * x[1] + x[2];
  };
  for (long n = 0; n < win.w.nodes(); ++n) {
    double x[3];
    win.nodePos(g, n, x);
    vel(x, &win.vel[3 * n]);
  }
  // fraction 0 everywhere (no substitution): the interpolant is exact, so is the 2x2 rule
  KernelCounts c;
  std::vector<double> f(3 * m.nodes());
  double power = 0;
  traction(g, win.w, m.nodes(), m.x.data(), m.faces.size() / 4, m.faces.data(), nullptr,
           f.data(), &power, c);
  double worst = 0;
  for (int a = 0; a < 3; ++a) {
    double s = 0;
    for (size_t i = 0; i < m.nodes(); ++i) s += f[3 * i + a];
    worst = std::max(worst, std::abs(s - div[a] * V));
  }
  std::printf("linear stress: |sum f - V div sigma| = %.3e N (V div sigma ~ %.3e N)\n", worst,
              2.7e8 * V);
  EXPECT_LT(worst, 1e-9 * 2.7e8 * V);
  double expected = 0, scale = 0;
  for (size_t i = 0; i < m.nodes(); ++i) {
    double v[3];
    vel(&m.x[3 * i], v);
    for (int a = 0; a < 3; ++a) {
      expected += f[3 * i + a] * v[a];
      scale += std::abs(f[3 * i + a] * v[a]);
    }
  }
  std::printf("  power of a linear velocity: %.6e W, sum f . v(x) %.6e W\n", power, expected);
  EXPECT_GT(scale, 0.0);
  EXPECT_NEAR(power, expected, 1e-12 * scale);
}

namespace {
constexpr double kBodyLo[3] = {-0.37, -0.29, -0.21}, kBodyHi[3] = {0.41, 0.33, 0.27};
struct ForceCase {
  GridGeom g = grid();
  Win win{g};
  BoxMesh m;
  Samples smp;
  explicit ForceCase(double jitter) : m(kBodyLo, kBodyHi, 6, 5, 4, jitter, 11) {}
};
}  // namespace

TEST(MifemKernels, CouplingForceVanishesForAMatchedBody) {
  ForceCase fc(0.2);
  const double s0[6] = {-1e8, -1e8, -1e8, 0, 0, 0}, u[3] = {12.0, -3.0, 5.0};
  for (long c = 0; c < fc.win.w.cells(); ++c) {
    for (int m = 0; m < 6; ++m) fc.win.stress[6 * c + m] = s0[m];
    fc.win.density[c] = 1000;
  }
  for (long n = 0; n < fc.win.w.nodes(); ++n)
    for (int d = 0; d < 3; ++d) fc.win.vel[3 * n + d] = u[d];
  std::vector<double> v(3 * fc.m.nodes()), a(3 * fc.m.nodes(), 0), es(6 * fc.m.elems()),
      rho(fc.m.elems(), 2700);
  for (size_t i = 0; i < fc.m.nodes(); ++i)
    for (int d = 0; d < 3; ++d) v[3 * i + d] = u[d];
  for (size_t e = 0; e < fc.m.elems(); ++e)
    for (int m = 0; m < 6; ++m) es[6 * e + m] = s0[m];
  KernelCounts c;
  fc.smp = sample(fc.m, v, a, es, rho, 2, c);
  couplingForce(fc.g, fc.win.w, fc.smp.n, fc.smp.x.data(), fc.smp.w.data(), fc.smp.v.data(),
                fc.smp.a.data(), fc.smp.rho.data(), fc.smp.sig.data(), 1e-7, c);
  double worst = 0, dm = 0;
  for (long n = 0; n < fc.win.w.nodes(); ++n) {
    for (int d = 0; d < 3; ++d) worst = std::max(worst, std::abs(fc.win.force[3 * n + d]));
    dm += fc.win.dm[n];
  }
  const double V = surfaceVolume(fc.m);
  std::printf("matched body: max |F_i| = %.3e N; sum dM = %.9e kg, (rho_L - rho_E) V = %.9e kg\n",
              worst, dm, 1700.0 * V);
  EXPECT_LT(worst, 1e-6);  // vs a stress scale of 1e8 Pa * 0.01 m^2 = 1e6 N
  EXPECT_NEAR(dm, 1700.0 * V, 1e-12 * 1700.0 * V);
}

TEST(MifemKernels, CouplingForceMomentumAndMomentBalance) {
  ForceCase fc(0.2);
  const double dt = 1e-6;
  // background: some linear velocity field and non-uniform stress; body: rigid rotation,
  // uniform acceleration and a non-uniform symmetric stress.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  for (long c = 0; c < fc.win.w.cells(); ++c) {
    for (int m = 0; m < 6; ++m) fc.win.stress[6 * c + m] = 1e8 * u(rng);
    fc.win.density[c] = 1000 + 100 * u(rng);
  }
  for (long n = 0; n < fc.win.w.nodes(); ++n) {
    double x[3];
    fc.win.nodePos(fc.g, n, x);
    fc.win.vel[3 * n + 0] = 1.0 + 2.0 * x[1];
    fc.win.vel[3 * n + 1] = -0.5 * x[2];
    fc.win.vel[3 * n + 2] = 0.3;
  }
  const double omega[3] = {3.0, -2.0, 5.0}, acc[3] = {1e3, -2e3, 5e2};
  std::vector<double> v(3 * fc.m.nodes()), a(3 * fc.m.nodes()), es(6 * fc.m.elems()),
      rho(fc.m.elems());
  for (size_t i = 0; i < fc.m.nodes(); ++i) {
    const double* x = &fc.m.x[3 * i];
    v[3 * i + 0] = omega[1] * x[2] - omega[2] * x[1];
    v[3 * i + 1] = omega[2] * x[0] - omega[0] * x[2];
    v[3 * i + 2] = omega[0] * x[1] - omega[1] * x[0];
    for (int d = 0; d < 3; ++d) a[3 * i + d] = acc[d];
  }
  for (size_t e = 0; e < fc.m.elems(); ++e) {
    for (int m = 0; m < 6; ++m) es[6 * e + m] = 1e8 * u(rng);
    rho[e] = 2700 + 300 * u(rng);
  }
  KernelCounts c;
  fc.smp = sample(fc.m, v, a, es, rho, 2, c);
  couplingForce(fc.g, fc.win.w, fc.smp.n, fc.smp.x.data(), fc.smp.w.data(), fc.smp.v.data(),
                fc.smp.a.data(), fc.smp.rho.data(), fc.smp.sig.data(), dt, c);
  ASSERT_EQ(c.outside_grid + c.outside_window, 0);
  // the integrals the force discretises, by the same sample quadrature but without shape
  // functions: sum F = int rho (abar - a) dV; sum x_i x F_i = int x x rho (abar - a) dV
  double F[3] = {}, M[3] = {}, Fq[3] = {}, Mq[3] = {};
  for (long n = 0; n < fc.win.w.nodes(); ++n) {
    double x[3];
    fc.win.nodePos(fc.g, n, x);
    const double* f = &fc.win.force[3 * n];
    for (int d = 0; d < 3; ++d) F[d] += f[d];
    M[0] += x[1] * f[2] - x[2] * f[1];
    M[1] += x[2] * f[0] - x[0] * f[2];
    M[2] += x[0] * f[1] - x[1] * f[0];
  }
  for (size_t q = 0; q < fc.smp.n; ++q) {
    const double* x = &fc.smp.x[3 * q];
    double ve[3] = {1.0 + 2.0 * x[1], -0.5 * x[2], 0.3}, g[3];  // background is linear: exact
    for (int d = 0; d < 3; ++d)
      g[d] = fc.smp.w[q] * fc.smp.rho[q] * ((fc.smp.v[3 * q + d] - ve[d]) / dt - fc.smp.a[3 * q + d]);
    for (int d = 0; d < 3; ++d) Fq[d] += g[d];
    Mq[0] += x[1] * g[2] - x[2] * g[1];
    Mq[1] += x[2] * g[0] - x[0] * g[2];
    Mq[2] += x[0] * g[1] - x[1] * g[0];
  }
  double ef = 0, em = 0, sf = 0, sm = 0;
  for (int d = 0; d < 3; ++d) {
    ef = std::max(ef, std::abs(F[d] - Fq[d]));
    em = std::max(em, std::abs(M[d] - Mq[d]));
    sf = std::max(sf, std::abs(Fq[d]));
    sm = std::max(sm, std::abs(Mq[d]));
  }
  std::printf("linear momentum: |sum F - int rho(abar - a)| = %.3e N of %.3e N\n", ef, sf);
  std::printf("angular momentum: |sum x x F - int x x rho(abar - a)| = %.3e N m of %.3e N m "
              "(the stress terms carry no net force or moment)\n", em, sm);
  EXPECT_LT(ef, 1e-10 * sf);
  EXPECT_LT(em, 1e-10 * sm);
}

TEST(MifemKernels, RotatingBodyMomentMatchesTheClosedFormInertia) {
  // an undistorted box rotating rigidly in a background at rest, a = 0, equal stresses:
  // sum x_i x F_i = (rho / dt) J omega with J the box's inertia tensor about the origin.
  GridGeom g = grid();
  Win win(g);
  const double lo[3] = {-0.35, -0.25, -0.15}, hi[3] = {0.45, 0.35, 0.25};
  BoxMesh m(lo, hi, 8, 6, 4);
  const double rho0 = 2000, dt = 1e-6, omega[3] = {1.0, -2.0, 3.0};
  std::vector<double> v(3 * m.nodes()), a(3 * m.nodes(), 0), es(6 * m.elems(), 0),
      rho(m.elems(), rho0);
  for (size_t i = 0; i < m.nodes(); ++i) {
    const double* x = &m.x[3 * i];
    v[3 * i + 0] = omega[1] * x[2] - omega[2] * x[1];
    v[3 * i + 1] = omega[2] * x[0] - omega[0] * x[2];
    v[3 * i + 2] = omega[0] * x[1] - omega[1] * x[0];
  }
  // closed-form second moments of the box: I_ab = int x_a x_b dV
  double P[3][3];
  const double V = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
  for (int a2 = 0; a2 < 3; ++a2)
    for (int b = 0; b < 3; ++b) {
      auto m1 = [&](int d) { return (hi[d] * hi[d] - lo[d] * lo[d]) / 2 / (hi[d] - lo[d]); };
      auto m2 = [&](int d) { return (std::pow(hi[d], 3) - std::pow(lo[d], 3)) / 3 / (hi[d] - lo[d]); };
      P[a2][b] = V * (a2 == b ? m2(a2) : m1(a2) * m1(b));
    }
  double J[3][3];
  const double tr = P[0][0] + P[1][1] + P[2][2];
  for (int a2 = 0; a2 < 3; ++a2)
    for (int b = 0; b < 3; ++b) J[a2][b] = (a2 == b ? tr : 0) - P[a2][b];
  for (int k : {1, 2, 4}) {
    KernelCounts c;
    Samples s = sample(m, v, a, es, rho, k, c);
    couplingForce(g, win.w, s.n, s.x.data(), s.w.data(), s.v.data(), s.a.data(), s.rho.data(),
                  s.sig.data(), dt, c);
    double M[3] = {};
    for (long n = 0; n < win.w.nodes(); ++n) {
      double x[3];
      win.nodePos(g, n, x);
      const double* f = &win.force[3 * n];
      M[0] += x[1] * f[2] - x[2] * f[1];
      M[1] += x[2] * f[0] - x[0] * f[2];
      M[2] += x[0] * f[1] - x[1] * f[0];
    }
    // The sample rule is the midpoint rule on sub-cells of size d_a = h_a / k: it integrates
    // x_a^2 with the known deficit V d_a^2 / 12, and products x_a x_b exactly.
    const double d[3] = {(hi[0] - lo[0]) / m.n[0] / k, (hi[1] - lo[1]) / m.n[1] / k,
                         (hi[2] - lo[2]) / m.n[2] / k};
    double Pm[3][3], Jm[3][3];
    for (int a2 = 0; a2 < 3; ++a2)
      for (int b = 0; b < 3; ++b) Pm[a2][b] = P[a2][b] - (a2 == b ? V * d[a2] * d[a2] / 12 : 0);
    const double trm = Pm[0][0] + Pm[1][1] + Pm[2][2];
    for (int a2 = 0; a2 < 3; ++a2)
      for (int b = 0; b < 3; ++b) Jm[a2][b] = (a2 == b ? trm : 0) - Pm[a2][b];
    double err = 0, err_mid = 0, ref = 0;
    for (int a2 = 0; a2 < 3; ++a2) {
      const double exact = rho0 / dt * (J[a2][0] * omega[0] + J[a2][1] * omega[1] + J[a2][2] * omega[2]);
      const double mid = rho0 / dt * (Jm[a2][0] * omega[0] + Jm[a2][1] * omega[1] + Jm[a2][2] * omega[2]);
      err     = std::max(err, std::abs(M[a2] - exact));
      err_mid = std::max(err_mid, std::abs(M[a2] - mid));
      ref     = std::max(ref, std::abs(exact));
    }
    std::printf("k = %d: moment of the coupling force vs rho J omega / dt: rel error %.3e "
                "(O(1/k^2) quadrature); vs the midpoint-rule closed form: %.3e\n",
                k, err / ref, err_mid / ref);
    EXPECT_LT(err / ref, 0.03 / (k * k));
    EXPECT_LT(err_mid / ref, 1e-12);
  }
}

// --- the cell quadrature (coupling.quadrature: cell) ---------------------------------------------

TEST(MifemKernels, CellQuadratureVanishesForAMatchedBodyAndSumsTheMassChange) {
  ForceCase fc(0.2);
  const double s0[6] = {-1e8, -1e8, -1e8, 2e7, 0, -1e7}, u[3] = {12.0, -3.0, 5.0};
  for (long c = 0; c < fc.win.w.cells(); ++c) {
    for (int m = 0; m < 6; ++m) fc.win.stress[6 * c + m] = s0[m];
    fc.win.density[c] = 1000;
  }
  for (long n = 0; n < fc.win.w.nodes(); ++n)
    for (int d = 0; d < 3; ++d) fc.win.vel[3 * n + d] = u[d];
  std::vector<double> v(3 * fc.m.nodes()), a(3 * fc.m.nodes(), 0), es(6 * fc.m.elems()),
      rho(fc.m.elems(), 2700);
  for (size_t i = 0; i < fc.m.nodes(); ++i)
    for (int d = 0; d < 3; ++d) v[3 * i + d] = u[d];
  for (size_t e = 0; e < fc.m.elems(); ++e)
    for (int m = 0; m < 6; ++m) es[6 * e + m] = s0[m];
  KernelCounts c;
  fc.smp = sample(fc.m, v, a, es, rho, 2, c);
  depositBody(fc.g, fc.win.w, fc.smp.n, fc.smp.x.data(), fc.smp.w.data(), fc.smp.v.data(),
              fc.smp.a.data(), fc.smp.rho.data(), fc.smp.sig.data(), fc.smp.ext.data(), c);
  couplingForceCells(fc.g, fc.win.w, 1e-7);
  double worst = 0, dm = 0, art = 0;
  for (long n = 0; n < fc.win.w.nodes(); ++n) {
    for (int d = 0; d < 3; ++d) worst = std::max(worst, std::abs(fc.win.force[3 * n + d]));
    dm += fc.win.dm[n];
  }
  for (long cc = 0; cc < fc.win.w.cells(); ++cc) art += fc.win.av[cc];
  const double V = surfaceVolume(fc.m);
  std::printf("cell quadrature, matched body: max |F_i| = %.3e N; sum dM = %.9e kg vs %.9e kg; "
              "artificial volume %.9e vs %.9e m^3\n", worst, dm, 1700.0 * V, art, V);
  EXPECT_EQ(c.outside_grid + c.outside_window, 0);
  EXPECT_LT(worst, 1e-6);
  EXPECT_NEAR(dm, 1700.0 * V, 1e-12 * 1700.0 * V);
  EXPECT_NEAR(art, V, 1e-13 * V);
}

TEST(MifemKernels, CellQuadratureMomentumAndMomentBalance) {
  ForceCase fc(0.2);
  const double dt = 1e-6;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  for (long c = 0; c < fc.win.w.cells(); ++c) {
    for (int m = 0; m < 6; ++m) fc.win.stress[6 * c + m] = 1e8 * u(rng);
    fc.win.density[c] = 1000 + 100 * u(rng);
  }
  for (long n = 0; n < fc.win.w.nodes(); ++n) {
    double x[3];
    fc.win.nodePos(fc.g, n, x);
    fc.win.vel[3 * n + 0] = 1.0 + 2.0 * x[1];
    fc.win.vel[3 * n + 1] = -0.5 * x[2];
    fc.win.vel[3 * n + 2] = 0.3;
  }
  const double omega[3] = {3.0, -2.0, 5.0}, acc[3] = {1e3, -2e3, 5e2};
  std::vector<double> v(3 * fc.m.nodes()), a(3 * fc.m.nodes()), es(6 * fc.m.elems()),
      rho(fc.m.elems());
  for (size_t i = 0; i < fc.m.nodes(); ++i) {
    const double* x = &fc.m.x[3 * i];
    v[3 * i + 0] = omega[1] * x[2] - omega[2] * x[1];
    v[3 * i + 1] = omega[2] * x[0] - omega[0] * x[2];
    v[3 * i + 2] = omega[0] * x[1] - omega[1] * x[0];
    for (int d = 0; d < 3; ++d) a[3 * i + d] = acc[d];
  }
  for (size_t e = 0; e < fc.m.elems(); ++e) {
    for (int m = 0; m < 6; ++m) es[6 * e + m] = 1e8 * u(rng);
    rho[e] = 2700 + 300 * u(rng);
  }
  KernelCounts c;
  fc.smp = sample(fc.m, v, a, es, rho, 2, c);
  depositBody(fc.g, fc.win.w, fc.smp.n, fc.smp.x.data(), fc.smp.w.data(), fc.smp.v.data(),
              fc.smp.a.data(), fc.smp.rho.data(), fc.smp.sig.data(), fc.smp.ext.data(), c);
  couplingForceCells(fc.g, fc.win.w, dt);
  ASSERT_EQ(c.outside_grid + c.outside_window, 0);
  // the integral it discretises, cell by cell: int rho (abar - a) dV with abar from the cell
  // centre's background velocity, its moment about the cell centres
  double F[3] = {}, M[3] = {}, Fq[3] = {}, Mq[3] = {};
  for (long n = 0; n < fc.win.w.nodes(); ++n) {
    double x[3];
    fc.win.nodePos(fc.g, n, x);
    const double* f = &fc.win.force[3 * n];
    for (int d = 0; d < 3; ++d) F[d] += f[d];
    M[0] += x[1] * f[2] - x[2] * f[1];
    M[1] += x[2] * f[0] - x[0] * f[2];
    M[2] += x[0] * f[1] - x[1] * f[0];
  }
  for (long cc = 0; cc < fc.win.w.cells(); ++cc) {
    if (fc.win.av[cc] == 0) continue;
    double x[3];
    fc.win.cellCentre(fc.g, cc, x);
    const double ve[3] = {1.0 + 2.0 * x[1], -0.5 * x[2], 0.3};  // linear: exact at the centre
    double gq[3];
    for (int d = 0; d < 3; ++d)
      gq[d] = (fc.win.deposit[kDepLanes * cc + kDepMomentum + d] - ve[d] * fc.win.deposit[kDepLanes * cc + kDepMass]) / dt - fc.win.deposit[kDepLanes * cc + kDepForce + d];
    for (int d = 0; d < 3; ++d) Fq[d] += gq[d];
    Mq[0] += x[1] * gq[2] - x[2] * gq[1];
    Mq[1] += x[2] * gq[0] - x[0] * gq[2];
    Mq[2] += x[0] * gq[1] - x[1] * gq[0];
  }
  // and the body's own integral by its samples: the deposit conserves it exactly
  double Fs[3] = {};
  for (size_t q = 0; q < fc.smp.n; ++q) {
    for (int d = 0; d < 3; ++d) Fs[d] += fc.smp.w[q] * fc.smp.rho[q] * fc.smp.v[3 * q + d] / dt;
  }
  double Fd[3] = {};
  for (long cc = 0; cc < fc.win.w.cells(); ++cc)
    for (int d = 0; d < 3; ++d) Fd[d] += fc.win.deposit[kDepLanes * cc + kDepMomentum + d] / dt;
  double ef = 0, em = 0, es2 = 0, sf = 0, sm = 0;
  for (int d = 0; d < 3; ++d) {
    ef = std::max(ef, std::abs(F[d] - Fq[d]));
    em = std::max(em, std::abs(M[d] - Mq[d]));
    es2 = std::max(es2, std::abs(Fd[d] - Fs[d]));
    sf = std::max(sf, std::abs(Fq[d]));
    sm = std::max(sm, std::abs(Mq[d]));
  }
  std::printf("cell quadrature: |sum F - sum_c int rho(abar - a)| = %.3e of %.3e N; moment "
              "%.3e of %.3e N m; deposited momentum vs samples' %.3e\n", ef, sf, em, sm, es2);
  EXPECT_LT(ef, 1e-10 * sf);
  EXPECT_LT(em, 1e-10 * sm);
  EXPECT_LT(es2, 1e-10 * sf);
}

TEST(MifemKernels, CellQuadratureCancelsTheBackgroundStressInCoveredCells) {
  // a body filling whole cells: F_i - f_int_i(sigma^A) must be exactly -f_int_i(sigma^L) of the
  // background's one-point rule, whatever sigma^A (the artificial domain feels only the body)
  GridGeom g = grid();
  Win win(g);
  const double lo[3] = {-0.4, -0.3, -0.2}, hi[3] = {0.3, 0.2, 0.2};
  BoxMesh m(lo, hi, 7, 5, 4);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-1, 1);
  for (long c = 0; c < win.w.cells(); ++c) {
    for (int k = 0; k < 6; ++k) win.stress[6 * c + k] = 1e8 * u(rng);
    win.density[c] = 1000;
  }
  std::vector<double> v(3 * m.nodes(), 0), a(3 * m.nodes(), 0), es(6 * m.elems()),
      rho(m.elems(), 2700);
  for (size_t e = 0; e < m.elems(); ++e)
    for (int k = 0; k < 6; ++k) es[6 * e + k] = 5e7 * u(rng);
  KernelCounts c;
  Samples smp = sample(m, v, a, es, rho, 2, c);
  depositBody(g, win.w, smp.n, smp.x.data(), smp.w.data(), smp.v.data(), smp.a.data(),
              smp.rho.data(), smp.sig.data(), smp.ext.data(), c);
  couplingForceCells(g, win.w, 1e-6);
  // one-point internal force of a cell stress field: f_i = sum_c V grad N_i(c) . sigma_c
  auto fint = [&](const std::vector<double>& sig_cells, std::vector<double>& f) {
    f.assign(3 * win.w.nodes(), 0.0);
    const double V = g.h[0] * g.h[1] * g.h[2];
    const int S[3][3] = {{0, 3, 5}, {3, 1, 4}, {5, 4, 2}};
    for (long cc = 0; cc < win.w.cells(); ++cc) {
      const long i = cc % win.w.nc[0], j = (cc / win.w.nc[0]) % win.w.nc[1],
                 k = cc / (win.w.nc[0] * win.w.nc[1]);
      for (int b = 0; b < 8; ++b) {
        const long n = win.w.node(i + (b & 1), j + ((b >> 1) & 1), k + ((b >> 2) & 1));
        const double gr[3] = {((b & 1) ? 0.25 : -0.25) / g.h[0], (((b >> 1) & 1) ? 0.25 : -0.25) / g.h[1],
                              (((b >> 2) & 1) ? 0.25 : -0.25) / g.h[2]};
        for (int q = 0; q < 3; ++q)
          for (int r = 0; r < 3; ++r) f[3 * n + q] += V * gr[r] * sig_cells[6 * cc + S[r][q]];
      }
    }
  };
  // sigma^A restricted to the covered cells, and the body's stress per covered cell
  std::vector<double> sa(6 * win.w.cells(), 0.0), sl(6 * win.w.cells(), 0.0), fa, fl;
  for (long cc = 0; cc < win.w.cells(); ++cc) {
    if (win.frac[cc] < 0.5) continue;
    for (int k = 0; k < 6; ++k) {
      sa[6 * cc + k] = win.stress[6 * cc + k];
      sl[6 * cc + k] = win.deposit[kDepLanes * cc + kDepStress + k] / win.av[cc];
    }
  }
  fint(sa, fa);
  fint(sl, fl);
  double worst = 0, scale = 0;
  for (long i = 0; i < 3 * win.w.nodes(); ++i) {
    worst = std::max(worst, std::abs((win.force[i] - fa[i]) - (-fl[i])));
    scale = std::max(scale, std::abs(fa[i]));
  }
  std::printf("covered cells: |(F - f_int(sigma^A)) + f_int(sigma^L)| = %.3e N (|f_int| up to "
              "%.3e N)\n", worst, scale);
  EXPECT_LT(worst, 1e-9 * scale);
}

namespace {
/// v = b + A x at every node of `m` (an affine field, which the isoparametric hex8 reproduces
/// exactly) and the uniform acceleration `acc`.
void affineVelocity(const BoxMesh& m, const double (&A)[3][3], const double (&b)[3],
                    const double (&acc)[3], std::vector<double>& v, std::vector<double>& a) {
  v.assign(3 * m.nodes(), 0), a.assign(3 * m.nodes(), 0);
  for (size_t i = 0; i < m.nodes(); ++i) {
    for (int d = 0; d < 3; ++d) {
      v[3 * i + d] = b[d] + A[d][0] * m.x[3 * i] + A[d][1] * m.x[3 * i + 1] +
                     A[d][2] * m.x[3 * i + 2];
      a[3 * i + d] = acc[d];
    }
  }
}

/// The indicator of body `m` (velocity v, acceleration a; stress-free, 2700 kg/m^3) deposited
/// into the window `win` by its k = 2 samples.
void depositStressFree(const GridGeom& g, Win& win, const BoxMesh& m, const std::vector<double>& v,
                       const std::vector<double>& a) {
  const std::vector<double> es(6 * m.elems(), 0), rho(m.elems(), 2700);
  KernelCounts c;
  Samples s = sample(m, v, a, es, rho, 2, c);
  depositBody(g, win.w, s.n, s.x.data(), s.w.data(), s.v.data(), s.a.data(), s.rho.data(),
              s.sig.data(), s.ext.data(), c);
}
}  // namespace

TEST(MifemKernels, InterfaceVelocityIsTheBodysOnAndInsideItsSurfaceAndContinuousInItsPosition) {
  // an axis-aligned box body with an affine velocity field v(x) = b + A x and a uniform
  // acceleration, moved in time by v_shift: on and inside its surface (edges and corners too)
  // the weight is 1 and the target is the field at the node (the trilinear element reproduces
  // it exactly); within half a cell outside, the weight is the smoothstep ramp of the distance
  // and the target the field at the nearest point of the box; further out 0. Moving the body
  // by 1e-4 of a cell changes the weights by the ramp's 1e-7, not by a switch.
  const GridGeom g = grid();
  const double A[3][3] = {{2.0, -1.0, 0.5}, {0.3, 1.5, -2.0}, {1.0, 0.0, -0.7}};
  const double b[3] = {10.0, -4.0, 2.5}, acc[3] = {1e3, -5e2, 2e2}, vs = 1e-4;
  auto field = [&](const double* x, double* v) {
    for (int d = 0; d < 3; ++d)
      v[d] = b[d] + A[d][0] * x[0] + A[d][1] * x[1] + A[d][2] * x[2] + vs * acc[d];
  };
  auto run = [&](double shift, std::vector<double>& wgt, std::vector<double>& tgt,
                 double& worst_in, double& worst_band, long& n_in, long& n_band, long& n_out) {
    // faces 0.3 and 0.7 cells off the grid's nodes in x, on nodes in y and z
    const double lo[3] = {-0.47 + shift, -0.3, -0.2}, hi[3] = {0.33 + shift, 0.3, 0.2};
    BoxMesh m(lo, hi, 8, 6, 4);
    Win win(g);
    std::vector<double> v, a;
    affineVelocity(m, A, b, acc, v, a);
    depositStressFree(g, win, m, v, a);
    const long nn = win.w.nodes();
    wgt.assign(nn, -1), tgt.assign(3 * nn, 0);
    std::vector<double> scratch(4 * nn);
    interfaceVelocity(g, win.w, m.elems(), m.hex.data(), nullptr, m.x.data(), v.data(), a.data(),
                      vs, wgt.data(), tgt.data(), scratch.data());
    worst_in = worst_band = 0, n_in = n_band = n_out = 0;
    for (long n = 0; n < nn; ++n) {
      double x[3], e[3];
      win.nodePos(g, n, x);
      bool inside = true;
      double out = 0;  // distance outside the box
      for (int d = 0; d < 3; ++d) {
        inside = inside && x[d] >= lo[d] - 1e-12 && x[d] <= hi[d] + 1e-12;
        const double o = std::max({lo[d] - x[d], x[d] - hi[d], 0.0});
        out += o * o;
      }
      out = std::sqrt(out);
      EXPECT_GE(wgt[n], 0.0);
      EXPECT_LE(wgt[n], 1.0);
      if (inside) {
        ++n_in;
        EXPECT_EQ(wgt[n], 1.0) << "node " << n << " inside";
        field(x, e);
        for (int d = 0; d < 3; ++d) worst_in = std::max(worst_in, std::abs(tgt[3 * n + d] - e[d]));
      } else if (out >= 0.05 - 1e-12) {
        ++n_out;
        EXPECT_EQ(wgt[n], 0.0) << "node " << n << " half a cell or more outside";
      } else if (wgt[n] > 0) {
        ++n_band;
        // the nearest point of the box: the field there
        double xc[3];
        for (int d = 0; d < 3; ++d) xc[d] = std::clamp(x[d], lo[d], hi[d]);
        field(xc, e);
        for (int d = 0; d < 3; ++d)
          worst_band = std::max(worst_band, std::abs(tgt[3 * n + d] - e[d]));
        const double s = out / 0.05;
        EXPECT_NEAR(wgt[n], 1 - s * s * (3 - 2 * s), 1e-9);
      }
    }
  };
  std::vector<double> w0, t0, w1, t1;
  double in0, band0, in1, band1;
  long ni, nb, no;
  run(0.0, w0, t0, in0, band0, ni, nb, no);
  std::printf("interface velocity: %ld nodes inside (target error %.2e m/s), %ld outside, "
              "%ld in the ramp (%.2e m/s)\n", ni, in0, no, nb, band0);
  EXPECT_GT(ni, 100);
  EXPECT_LT(in0, 1e-9);
  EXPECT_LT(band0, 1e-9);
  // every face on grid nodes (x from -0.4 to 0.4), then moved by 1e-4 of a cell in x: the
  // nodes on the x- face are inside, those on the x+ face 1e-5 m outside
  run(0.07, w0, t0, in0, band0, ni, nb, no);
  EXPECT_LT(in0, 1e-9);
  run(0.07 - 1e-5, w1, t1, in1, band1, ni, nb, no);
  double dw = 0;
  for (size_t n = 0; n < w0.size(); ++n) {
    dw = std::max(dw, std::abs(w1[n] - w0[n]));
  }
  std::printf("faces on grid nodes, moved out by 1e-4 of a cell: largest weight change %.2e\n",
              dw);
  EXPECT_LT(dw, 1e-6);  // smoothstep: 3 (1e-4 / 0.5)^2 = 1.2e-7
  EXPECT_LT(in1, 1e-9);
  EXPECT_LT(band1, 1e-9);
}

TEST(MifemKernels, InterfaceVelocityOfAWarpedBodyIsItsAffineVelocityFieldAtTheNodes) {
  // warped elements (interior nodes moved by up to 0.3 of an element: no parallelepipeds, so
  // Newton's inverse map needs several iterations) carrying an affine velocity field, which the
  // isoparametric hex8 reproduces exactly: at every node with weight 1 (on or inside the body)
  // the target is the field at the node itself
  const GridGeom g = grid();
  const double A[3][3] = {{1.5, -2.0, 0.4}, {0.7, -1.1, 2.2}, {-0.3, 0.9, 1.3}};
  const double b[3] = {-3.0, 6.0, 1.5}, acc[3] = {-2e2, 4e2, 1e3}, vs = 2e-4;
  const double lo[3] = {-0.43, -0.31, -0.22}, hi[3] = {0.37, 0.29, 0.24};
  BoxMesh m(lo, hi, 6, 5, 4, 0.3, 7);
  Win win(g);
  std::vector<double> v, a;
  affineVelocity(m, A, b, acc, v, a);
  depositStressFree(g, win, m, v, a);
  const long nn = win.w.nodes();
  std::vector<double> wgt(nn, -1), tgt(3 * nn, 0), scratch(nn);
  interfaceVelocity(g, win.w, m.elems(), m.hex.data(), nullptr, m.x.data(), v.data(), a.data(),
                    vs, wgt.data(), tgt.data(), scratch.data());
  long n_in = 0, n_ramp = 0;
  double worst = 0;
  for (long n = 0; n < nn; ++n) {
    EXPECT_GE(wgt[n], 0.0);
    EXPECT_LE(wgt[n], 1.0);
    if (wgt[n] > 0 && wgt[n] < 1) ++n_ramp;
    if (wgt[n] != 1.0) continue;
    ++n_in;
    double x[3];
    win.nodePos(g, n, x);
    for (int d = 0; d < 3; ++d) {
      const double e = b[d] + A[d][0] * x[0] + A[d][1] * x[1] + A[d][2] * x[2] + vs * acc[d];
      worst = std::max(worst, std::abs(tgt[3 * n + d] - e));
    }
  }
  std::printf("warped body: %ld nodes with weight 1 (target error %.2e m/s), %ld in the ramp\n",
              n_in, worst, n_ramp);
  EXPECT_GT(n_in, 100);
  EXPECT_GT(n_ramp, 10);
  EXPECT_LT(worst, 1e-9);
  // the nodes in three ranges along each direction, run concurrently (coupling.threads): the
  // same bits as the whole window
  Workers pool(3);
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<double> w3(nn, 7.0), t3(3 * nn, 7.0), sc3(nn, 7.0);
    std::vector<double> planes(3 * (win.w.nn[0] + win.w.nn[1] + win.w.nn[2]));
    const long n = win.w.nn[axis];
    const long cut[4] = {0, n / 3, n / 3 + 1, n};
    pool.run([&](int t) {
      interfaceVelocityNodes(g, win.w, axis, cut[t], cut[t + 1], m.elems(), m.hex.data(),
                             nullptr, m.x.data(), v.data(), a.data(), vs, w3.data(), t3.data(),
                             sc3.data(),
                             planes.data() + t * (win.w.nn[0] + win.w.nn[1] + win.w.nn[2]));
    });
    EXPECT_EQ(std::memcmp(w3.data(), wgt.data(), nn * sizeof(double)), 0) << "axis " << axis;
    EXPECT_EQ(std::memcmp(t3.data(), tgt.data(), 3 * nn * sizeof(double)), 0) << "axis " << axis;
  }
}

TEST(MifemKernels, InterfaceVelocityOfDistortedBodiesIsTheirNearestClampedPoint) {
  // bodies of twisted and bent elements: slightly (the chord iteration from the centre's
  // Jacobian converges in a few steps, or hands a node to Newton) and strongly (0.5 rad per
  // element layer: Newton), with the velocity field v = x, so that every target is the element
  // point the kernel chose: for every node with some body in its cells it must be the point of
  // an independent reference (Newton with a finite-difference Jacobian of the 8 shape
  // functions, natural coordinates clamped, nearest over all elements), its weight the ramp of
  // that distance
  for (const double distortion : {0.04, 0.08, 1.0}) {
  const GridGeom g = grid();
  const double lo[3] = {-0.31, -0.29, -0.2}, hi[3] = {0.29, 0.31, 0.2};
  BoxMesh m(lo, hi, 3, 3, 2);
  for (size_t i = 0; i < m.nodes(); ++i) {
    double* p = &m.x[3 * i];
    const double th = 2.5 * distortion * p[2], c = std::cos(th), s = std::sin(th);
    const double x0 = p[0], y0 = p[1];
    p[0] = c * x0 - s * y0, p[1] = s * x0 + c * y0;
    p[2] += distortion * (0.9 * (x0 * x0 + y0 * y0) - 0.05);  // bent: curved faces
  }
  auto shape = [&](size_t e, const double* xi, double* X) {
    static const double sg[8][3] = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1},
                                    {-1, -1, 1},  {1, -1, 1},  {1, 1, 1},  {-1, 1, 1}};
    X[0] = X[1] = X[2] = 0;
    for (int a = 0; a < 8; ++a) {
      const double N = 0.125 * (1 + sg[a][0] * xi[0]) * (1 + sg[a][1] * xi[1]) *
                       (1 + sg[a][2] * xi[2]);
      for (int d = 0; d < 3; ++d) X[d] += N * m.x[3 * m.hex[8 * e + a] + d];
    }
  };
  // the reference inverse: Newton with a central-difference Jacobian, Cramer's rule
  auto invert = [&](size_t e, const double* x, double* xi, double* detc) {
    xi[0] = xi[1] = xi[2] = 0;
    for (int it = 0; it < 60; ++it) {
      double f[3], J[3][3];
      shape(e, xi, f);
      for (int d = 0; d < 3; ++d) f[d] -= x[d];
      for (int q = 0; q < 3; ++q) {
        double xp[3] = {xi[0], xi[1], xi[2]}, xm[3] = {xi[0], xi[1], xi[2]}, fp[3], fm[3];
        xp[q] += 1e-6, xm[q] -= 1e-6;
        shape(e, xp, fp), shape(e, xm, fm);
        for (int d = 0; d < 3; ++d) J[d][q] = (fp[d] - fm[d]) / 2e-6;
      }
      const double det = J[0][0] * (J[1][1] * J[2][2] - J[1][2] * J[2][1]) -
                         J[0][1] * (J[1][0] * J[2][2] - J[1][2] * J[2][0]) +
                         J[0][2] * (J[1][0] * J[2][1] - J[1][1] * J[2][0]);
      if (it == 0 && detc) *detc = det;
      double step = 0;
      for (int q = 0; q < 3; ++q) {
        double M[3][3];
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) M[r][c] = c == q ? -f[r] : J[r][c];
        const double dq = (M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) -
                           M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
                           M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0])) / det;
        xi[q] += dq, step += std::abs(dq);
      }
      if (std::abs(xi[0]) > 4 || std::abs(xi[1]) > 4 || std::abs(xi[2]) > 4) return false;
      if (step < 1e-14) return true;
    }
    return false;
  };
  // well posed: every element's Jacobian positive at its centre and corners
  for (size_t e = 0; e < m.elems(); ++e) {
    for (int c = 0; c < 9; ++c) {
      const double xi0[3] = {c == 8 ? 0.0 : (c & 1 ? 1.0 : -1.0),
                             c == 8 ? 0.0 : (c & 2 ? 1.0 : -1.0),
                             c == 8 ? 0.0 : (c & 4 ? 1.0 : -1.0)};
      double X[3], xi[3], det = 0;
      shape(e, xi0, X);
      ASSERT_TRUE(invert(e, X, xi, &det));
      ASSERT_GT(det, 0.0) << "element " << e;
    }
  }
  Win win(g);
  const std::vector<double> a(3 * m.nodes(), 0.0);
  std::vector<double> v = m.x;  // v = x
  depositStressFree(g, win, m, v, a);
  const long nn = win.w.nodes();
  std::vector<double> wgt(nn, -1), tgt(3 * nn, 0), scratch(nn);
  interfaceVelocity(g, win.w, m.elems(), m.hex.data(), nullptr, m.x.data(), v.data(), a.data(),
                    0.0, wgt.data(), tgt.data(), scratch.data());
  std::vector<uint8_t> pending(nn, 0);
  for (long c = 0; c < win.w.cells(); ++c) {
    if (!(win.frac[c] > 0)) continue;
    const long i = c % win.w.nc[0], j = (c / win.w.nc[0]) % win.w.nc[1];
    const long k = c / (win.w.nc[0] * win.w.nc[1]);
    for (int q = 0; q < 8; ++q) pending[win.w.node(i + (q & 1), j + (q >> 1 & 1), k + (q >> 2))] = 1;
  }
  const double delta = 0.05;
  long n_in = 0, n_ramp = 0, n_far = 0;
  double worst_point = 0, worst_weight = 0;
  for (long n = 0; n < nn; ++n) {
    if (!pending[n]) {
      EXPECT_EQ(wgt[n], 0.0);
      continue;
    }
    double xn[3], best = INFINITY, pbest[3] = {0, 0, 0};
    win.nodePos(g, n, xn);
    for (size_t e = 0; e < m.elems(); ++e) {
      double xi[3], p[3];
      if (!invert(e, xn, xi, nullptr)) continue;
      for (double& r : xi) r = std::clamp(r, -1.0, 1.0);
      shape(e, xi, p);
      const double d = std::sqrt((p[0] - xn[0]) * (p[0] - xn[0]) +
                                 (p[1] - xn[1]) * (p[1] - xn[1]) +
                                 (p[2] - xn[2]) * (p[2] - xn[2]));
      if (d < best) best = d, std::copy(p, p + 3, pbest);
    }
    if (best >= delta) {
      ++n_far;
      EXPECT_EQ(wgt[n], 0.0) << "node " << n;
      continue;
    }
    const double s = best / delta, w_ref = best < 1e-12 ? 1.0 : 1 - s * s * (3 - 2 * s);
    (w_ref == 1.0 ? n_in : n_ramp) += 1;
    worst_weight = std::max(worst_weight, std::abs(wgt[n] - w_ref));
    for (int d = 0; d < 3; ++d) worst_point = std::max(worst_point, std::abs(tgt[3 * n + d] - pbest[d]));
  }
  std::printf("distorted body (%.2f): %ld nodes inside, %ld in the ramp, %ld beyond it: chosen "
              "point within %.2e m of the reference, weight within %.2e\n", distortion, n_in,
              n_ramp, n_far, worst_point, worst_weight);
  EXPECT_GT(n_in, 50);
  EXPECT_GT(n_ramp, 50);
  EXPECT_LT(worst_point, 2e-15);  // the chord's iterate where it hands over to Newton: 5.7e-15
  EXPECT_LT(worst_weight, 1e-10);
  }
}

// --- the threads' parts (coupling.threads, coupler/mifem.cpp) --------------------------------------

TEST(Workers, RunCallsEveryPartOnceAndWaitsForAll) {
  for (int n : {1, 2, 3}) {
    Workers pool(n);
    ASSERT_EQ(pool.size(), n);
    std::vector<long> calls(n, 0);
    std::vector<double> slow(n, 0.0);
    for (int rep = 0; rep < 2000; ++rep) {
      pool.run([&](int t) {
        // some work, so that a run() that returned early would be seen in the counts
        double s = 0;
        for (int i = 0; i < 200 * (t + 1); ++i) s += std::sqrt(static_cast<double>(i + rep));
        slow[t] += s;
        ++calls[t];
      });
      for (int t = 0; t < n; ++t) ASSERT_EQ(calls[t], rep + 1) << "part " << t << " of " << n;
    }
  }
  EXPECT_EQ(Workers::resolve(0), std::max(1, std::min(2, static_cast<int>(std::thread::hardware_concurrency()))));
}

TEST(Workers, HeldAndWokenRunsCallEveryPartOnce) {
  // the threads spinning between the runs of a Hold (nested), woken ahead of a run by wake(),
  // sent back to sleep by rest(): every run still calls each part once and waits for all
  for (int n : {1, 2, 3}) {
    Workers pool(n);
    std::vector<long> calls(n, 0);
    long runs = 0;
    auto job = [&](int t) {
      double s = 0;
      for (int i = 0; i < 100 * (t + 1); ++i) s += std::sqrt(static_cast<double>(i));
      calls[t] += s > 0 ? 1 : 0;
    };
    for (int rep = 0; rep < 300; ++rep) {
      if (rep % 3 == 0) pool.wake();
      if (rep % 5 == 0) {
        pool.wake();
        pool.rest();  // no run follows this one
      }
      const Workers::Hold outer(pool);
      for (int r = 0; r < 3; ++r) {
        // a serial gap between the runs, as between the coupler's phases
        volatile double gap = 0;
        for (int i = 0; i < 50 * r; ++i) gap = gap + std::sqrt(static_cast<double>(i));
        const Workers::Hold inner(pool);
        pool.run(job);
        ++runs;
        for (int t = 0; t < n; ++t) ASSERT_EQ(calls[t], runs) << "part " << t << " of " << n;
      }
    }
    const Workers::Stats st = pool.stats();
    EXPECT_EQ(st.runs, runs);
    EXPECT_LE(st.extra_parts, runs * (n - 1));
    EXPECT_LE(st.wait_s, st.run_s);
    if (n == 1) {
      EXPECT_EQ(st.wakes, 0);
    }
  }
  {
    Workers pool(2);
    pool.wake();  // destroyed while its thread spins for a run that never comes
  }
}

namespace {
bool sameBits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

/// The deposits of the cells with artificial volume (av of `a`) bitwise equal, the only ones
/// the kernels read (depositBoxesSlab() zeroes and fills only the cells the samples reach);
/// and some such cells at all.
bool sameDeposits(const std::vector<double>& av, const std::vector<double>& a,
                  const std::vector<double>& b) {
  if (a.size() != b.size() || a.size() != kDepLanes * av.size()) return false;
  size_t covered = 0;
  for (size_t c = 0; c < av.size(); ++c) {
    if (av[c] == 0) continue;
    ++covered;
    if (std::memcmp(&a[kDepLanes * c], &b[kDepLanes * c], kDepLanes * sizeof(double)) != 0) {
      return false;
    }
  }
  return covered > 0;
}

/// A window [lo, hi) of cells of the grid with owned storage.
struct SubWin {
  WindowView w;
  std::vector<double> stress, density, vel, av, frac, rs, force, dm, deposit;
  std::vector<uint8_t> rstate;
  SubWin(const long lo[3], const long hi[3]) {
    for (int d = 0; d < 3; ++d) {
      w.lo[d] = lo[d], w.hi[d] = hi[d], w.nc[d] = hi[d] - lo[d], w.nn[d] = w.nc[d] + 1;
    }
    const size_t nc = w.cells(), nn = w.nodes();
    stress.assign(6 * nc, 0), density.assign(nc, 0), vel.assign(3 * nn, 0);
    // garbage where the kernels must write before they read
    deposit.assign(kDepLanes * nc, 7.0), av.assign(nc, 7.0), frac.assign(nc, 7.0);
    rs.assign(6 * nc, 7.0), rstate.assign(nc, 1), force.assign(3 * nn, 7.0), dm.assign(nn, 7.0);
    w.deposit = deposit.data();
    w.cell_stress = stress.data(), w.cell_density = density.data(), w.node_velocity = vel.data();
    w.art_volume = av.data(), w.fraction = frac.data(), w.real_stress = rs.data();
    w.real_state = rstate.data(), w.node_force = force.data(), w.node_dmass = dm.data();
  }
};
}  // namespace

namespace {
/// A body's random state: nodal velocity (10 m/s) and acceleration (1e4 m/s^2), element stress
/// (1e8 Pa) and density (2700 +- 300 kg/m^3), drawn in that order.
struct RandomState {
  std::vector<double> v, a, es, rho;
  RandomState(const BoxMesh& m, std::mt19937& rng)
      : v(3 * m.nodes()), a(3 * m.nodes()), es(6 * m.elems()), rho(m.elems()) {
    std::uniform_real_distribution<double> u(-1, 1);
    for (auto& x : v) x = 10 * u(rng);
    for (auto& x : a) x = 1e4 * u(rng);
    for (auto& x : es) x = 1e8 * u(rng);
    for (auto& x : rho) x = 2700 + 300 * u(rng);
  }
};
}  // namespace

TEST(MifemKernels, ThreadPartsGiveTheSerialResultBitwise) {
  // a warped body with dead elements, random state and background; the serial kernels against
  // their parts run concurrently: sampling by element ranges, the deposit by slabs along each
  // direction, the cell force by z layers, the traction by face ranges with separate memos. The
  // second window cuts the body (samples and Gauss points outside it are counted, not used).
  const GridGeom g = grid();
  const double lo[3] = {-0.63, -0.47, -0.38}, hi[3] = {0.41, 0.33, 0.29};
  const BoxMesh m(lo, hi, 9, 7, 6, 0.25, 3);
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(-1, 1);
  const RandomState state(m, rng);
  const auto& [v, a, es, rho] = state;
  std::vector<uint8_t> alive(m.elems(), 1);
  for (size_t e = 0; e < m.elems(); e += 7) alive[e] = 0;
  const long wins[2][2][3] = {{{1, 0, 1}, {19, 16, 11}}, {{6, 2, 3}, {14, 16, 12}}};
  Workers pool(3);
  for (const auto& wb : wins) {
    const size_t cap = 8 * m.elems();
    // sampling
    Samples s1, s3;
    s1.resize(cap), s3.resize(cap);
    KernelCounts c1, c3[3];
    s1.n = sampleBody(m.elems(), m.hex.data(), alive.data(), m.x.data(), v.data(), a.data(),
                      es.data(), rho.data(), 2, 0.0, s1.x.data(), s1.w.data(), s1.v.data(),
                      s1.a.data(), s1.rho.data(), s1.sig.data(), s1.elem.data(), c1, s1.ext.data());
    const size_t e_cut[4] = {0, 100, 101, m.elems()};
    size_t q_at[3] = {0, 0, 0}, got[3] = {};
    for (int t = 1; t < 3; ++t) {
      q_at[t] = q_at[t - 1];
      for (size_t e = e_cut[t - 1]; e < e_cut[t]; ++e) q_at[t] += 8 * alive[e];
    }
    pool.run([&](int t) {
      got[t] = sampleBodyRange(e_cut[t], e_cut[t + 1], q_at[t], m.hex.data(), alive.data(),
                               m.x.data(), v.data(), a.data(), es.data(), rho.data(), 2, 0.0,
                               s3.x.data(), s3.w.data(), s3.v.data(), s3.a.data(), s3.rho.data(),
                               s3.sig.data(), s3.elem.data(), c3[t], s3.ext.data());
    });
    s3.n = got[0] + got[1] + got[2];
    ASSERT_EQ(s1.n, s3.n);
    s1.resize(s1.n), s3.resize(s3.n);
    EXPECT_TRUE(sameBits(s1.x, s3.x) && sameBits(s1.w, s3.w) && sameBits(s1.v, s3.v) &&
                sameBits(s1.sig, s3.sig) && sameBits(s1.ext, s3.ext) && s1.elem == s3.elem);
    // the deposit: serial, then three slabs along each direction
    SubWin w1(wb[0], wb[1]);
    for (auto& x : w1.stress) x = 1e8 * u(rng);
    for (auto& x : w1.density) x = 1000 + 100 * u(rng);
    for (auto& x : w1.vel) x = 10 * u(rng);
    KernelCounts d1;
    depositBody(g, w1.w, s1.n, s1.x.data(), s1.w.data(), s1.v.data(), s1.a.data(),
                s1.rho.data(), s1.sig.data(), s1.ext.data(), d1);
    std::printf("window %ld..%ld x %ld..%ld x %ld..%ld: %zu samples, %ld outside the window\n",
                wb[0][0], wb[1][0], wb[0][1], wb[1][1], wb[0][2], wb[1][2], s1.n,
                d1.outside_window);
    for (int axis = 0; axis < 3; ++axis) {
      SubWin w3(wb[0], wb[1]);
      w3.stress = w1.stress, w3.density = w1.density, w3.vel = w1.vel;
      const long n = w3.w.nc[axis];
      DepositSlab slab[3];
      const long cuts[4] = {wb[0][axis], wb[0][axis] + n / 3, wb[0][axis] + n / 3 + 1, wb[1][axis]};
      KernelCounts d3[3];
      pool.run([&](int t) {
        slab[t].axis = axis, slab[t].lo = cuts[t], slab[t].hi = cuts[t + 1];
        depositBodySlab(g, w3.w, s3.n, s3.x.data(), s3.w.data(), s3.v.data(), s3.a.data(),
                        s3.rho.data(), s3.sig.data(), s3.ext.data(), &slab[t], d3[t]);
      });
      EXPECT_TRUE(sameBits(w1.deposit, w3.deposit)) << "axis " << axis;
      EXPECT_TRUE(sameBits(w1.av, w3.av) && sameBits(w1.frac, w3.frac)) << "axis " << axis;
      // the same slabs from the samples' boxes, placed in three parts (as Mifem does)
      {
        std::vector<SampleBox> boxes(s3.n);
        pool.run([&](int t) {
          size_t q0, q1;
          splitRange(s3.n, t, 3, q0, q1);
          sampleBoxes(g, q0, q1, s3.x.data(), s3.ext.data(), boxes.data());
        });
        SubWin w4(wb[0], wb[1]);
        KernelCounts d4[3];
        pool.run([&](int t) {
          depositBoxesSlab(g, w4.w, s3.n, boxes.data(), s3.w.data(), s3.v.data(), s3.a.data(),
                           s3.rho.data(), s3.sig.data(), &slab[t], d4[t]);
        });
        EXPECT_TRUE(sameDeposits(w1.av, w1.deposit, w4.deposit) && sameBits(w1.av, w4.av) &&
                    sameBits(w1.frac, w4.frac)) << "boxes, axis " << axis;
        // the cells no sample reaches keep their garbage deposits (7.0), which the cell force
        // must not read: the same force as from the fully zeroed serial deposit
        size_t garbage = 0;
        for (size_t c = 0; c < w4.av.size(); ++c) garbage += w4.deposit[kDepLanes * c] == 7.0;
        EXPECT_GT(garbage, 0u) << "the window should have cells no sample reaches";
        w4.stress = w1.stress, w4.density = w1.density, w4.vel = w1.vel;
        SubWin w5(wb[0], wb[1]);
        w5.stress = w1.stress, w5.density = w1.density, w5.vel = w1.vel;
        w5.deposit = w1.deposit, w5.av = w1.av, w5.frac = w1.frac;
        couplingForceCells(g, w4.w, 1e-6, 3e-7, nullptr);
        couplingForceCells(g, w5.w, 1e-6, 3e-7, nullptr);
        EXPECT_TRUE(sameBits(w5.force, w4.force) && sameBits(w5.dm, w4.dm)) << "axis " << axis;
        // the reach merged from the parts' sampleBoxes() (as Mifem::sample does): the same
        // cells zeroed and filled as with the reach found by depositBoxesSlab() itself
        SampleReach part[3], reach;
        pool.run([&](int t) {
          size_t q0, q1;
          splitRange(s3.n, t, 3, q0, q1);
          sampleBoxes(g, q0, q1, s3.x.data(), s3.ext.data(), boxes.data(), &part[t]);
        });
        for (const auto& r : part) reach.merge(r);
        SubWin w6(wb[0], wb[1]);
        KernelCounts d6[3];
        pool.run([&](int t) {
          depositBoxesSlab(g, w6.w, s3.n, boxes.data(), s3.w.data(), s3.v.data(), s3.a.data(),
                           s3.rho.data(), s3.sig.data(), &slab[t], d6[t], &reach);
        });
        EXPECT_TRUE(sameBits(w6.deposit, w4.deposit) && sameBits(w6.av, w4.av) &&
                    sameBits(w6.frac, w4.frac)) << "reach, axis " << axis;
        EXPECT_EQ(d1.outside_window, d4[0].outside_window + d4[1].outside_window + d4[2].outside_window);
        EXPECT_EQ(d1.outside_grid, d4[0].outside_grid + d4[1].outside_grid + d4[2].outside_grid);
      }
      EXPECT_EQ(d1.outside_window, d3[0].outside_window + d3[1].outside_window + d3[2].outside_window);
      EXPECT_EQ(d1.outside_grid, d3[0].outside_grid + d3[1].outside_grid + d3[2].outside_grid);
      long first = -1;
      for (const auto& d : d3)
        if (d.first_bad >= 0) first = first < 0 ? d.first_bad : std::min(first, d.first_bad);
      EXPECT_EQ(d1.first_bad, first);
      if (d1.outside_window) {
        EXPECT_GE(first, 0);
      }
      // the cell force on three z-layer ranges, the cuts' contributions added afterwards
      if (axis == 2) {
        // without and with per-node inertia weights in [0, 1] (interface_velocity: pin)
        std::vector<double> weight(w1.w.nodes());
        for (auto& x : weight) x = 0.5 + 0.5 * u(rng);
        // and with a block of pinned nodes (weight 1; with the needed cells below, the cells all
        // of whose nodes are pinned are skipped, by the parts and by couplingForceCellsBottom()
        // alike)
        std::vector<double> pinned = weight;
        for (long k = 1; k < w1.w.nn[2]; ++k)
          for (long j = 2; j < 9; ++j)
            for (long i = 2; i < 8; ++i) pinned[i + w1.w.nn[0] * (j + w1.w.nn[1] * k)] = 1.0;
        for (const double* iw : {static_cast<const double*>(nullptr), static_cast<const double*>(weight.data()),
                                 static_cast<const double*>(pinned.data())}) {
          couplingForceCells(g, w1.w, 1e-6, 3e-7, iw);
          const long nz = w3.w.nc[2];
          const long k_cut[4] = {0, 2, nz / 2, nz};
          // (garbage where no cell of a cut keeps anything: a skipped cell must not be read)
          std::vector<double> bottom(3 * 16 * w3.w.nc[0] * w3.w.nc[1], 7.0);
          pool.run([&](int t) {
            couplingForceCellsLayers(g, w3.w, 1e-6, 3e-7, k_cut[t], k_cut[t + 1],
                                     bottom.data() + 16 * w3.w.nc[0] * w3.w.nc[1] * t, iw);
          });
          for (int t = 1; t < 3; ++t)
            couplingForceCellsBottom(w3.w, k_cut[t], bottom.data() + 16 * w3.w.nc[0] * w3.w.nc[1] * t, iw);
          EXPECT_TRUE(sameBits(w1.force, w3.force) && sameBits(w1.dm, w3.dm))
              << (iw ? "weighted" : "unweighted");
          if (iw == pinned.data()) {  // with the needed cells, as Mifem passes them
            std::vector<uint8_t> need(w3.w.cells());
            const long needed = pinNeededCells(w3.w, iw, need.data(), 0, w3.w.nc[2]);
            long covered = 0;
            for (double x : w3.av) covered += x != 0;
            EXPECT_LT(needed, covered) << "the pinned block should cover whole cells";
            std::fill(bottom.begin(), bottom.end(), 7.0);
            pool.run([&](int t) {
              couplingForceCellsLayers(g, w3.w, 1e-6, 3e-7, k_cut[t], k_cut[t + 1],
                                       bottom.data() + 16 * w3.w.nc[0] * w3.w.nc[1] * t, iw,
                                       true, need.data());
            });
            for (int t = 1; t < 3; ++t)
              couplingForceCellsBottom(w3.w, k_cut[t], bottom.data() + 16 * w3.w.nc[0] * w3.w.nc[1] * t,
                                       iw, need.data());
            SubWin w7(wb[0], wb[1]);  // serially, with need
            w7.stress = w1.stress, w7.density = w1.density, w7.vel = w1.vel;
            w7.deposit = w1.deposit, w7.av = w1.av, w7.frac = w1.frac;
            couplingForceCells(g, w7.w, 1e-6, 3e-7, iw, true, need.data());
            EXPECT_TRUE(sameBits(w7.force, w3.force) && sameBits(w7.dm, w3.dm)) << "with need";
            EXPECT_FALSE(sameBits(w1.force, w3.force)) << "the pinned nodes should be left out";
          }
          double fmax = 0;
          for (double f : w1.force) fmax = std::max(fmax, std::abs(f));
          EXPECT_GT(fmax, 0.0);
        }
      }
    }
    // the traction: serial, then three face ranges with their own memos
    const size_t nf = m.faces.size() / 4;
    std::vector<uint8_t> wetted(nf, 1);
    for (size_t f = 0; f < nf; f += 5) wetted[f] = 0;
    std::vector<double> f1(3 * m.nodes()), f3(3 * m.nodes()), face_force(16 * nf);
    double p1 = 0, p3 = 0;
    KernelCounts t1, t3[3];
    traction(g, w1.w, m.nodes(), m.x.data(), nf, m.faces.data(), wetted.data(), f1.data(), &p1, t1);
    SubWin w3(wb[0], wb[1]);
    w3.stress = w1.stress, w3.vel = w1.vel, w3.frac = w1.frac, w3.av = w1.av;
    std::vector<std::vector<double>> memo(3, std::vector<double>(6 * w3.w.cells()));
    std::vector<std::vector<uint8_t>> state(3, std::vector<uint8_t>(w3.w.cells(), 0));
    pool.run([&](int t) {
      WindowView wt = w3.w;
      wt.real_stress = memo[t].data(), wt.real_state = state[t].data();
      size_t a0, a1;
      splitRange(nf, t, 3, a0, a1);
      tractionFaces(g, wt, m.x.data(), a0, a1, m.faces.data(), wetted.data(), face_force.data(),
                    t3[t]);
    });
    tractionScatter(m.nodes(), nf, m.faces.data(), wetted.data(), face_force.data(), f3.data());
    // the power over the wetted faces' nodes only, ascending (coupler/mifem.cpp): every other
    // node's force is 0
    std::vector<int64_t> loaded;
    for (size_t f = 0; f < nf; ++f)
      if (wetted[f])
        for (int b = 0; b < 4; ++b) loaded.push_back(m.faces[4 * f + b]);
    std::sort(loaded.begin(), loaded.end());
    loaded.erase(std::unique(loaded.begin(), loaded.end()), loaded.end());
    ASSERT_LT(loaded.size(), m.nodes());
    p3 = tractionPowerAt(g, w3.w, loaded.size(), loaded.data(), m.x.data(), f3.data());
    // and its terms in three parts, summed in list order
    std::vector<double> term(loaded.size(), 7.0);
    std::vector<uint8_t> used(loaded.size(), 2);
    pool.run([&](int t) {
      size_t i0, i1;
      splitRange(loaded.size(), t, 3, i0, i1);
      tractionPowerTermsAt(g, w3.w, i0, i1, loaded.data(), m.x.data(), f3.data(), term.data(),
                           used.data());
    });
    const double p3t = tractionPowerTermsSum(loaded.size(), term.data(), used.data());
    EXPECT_EQ(std::memcmp(&p1, &p3t, sizeof p1), 0) << p1 << " vs " << p3t;
    EXPECT_TRUE(sameBits(f1, f3));
    EXPECT_EQ(std::memcmp(&p1, &p3, sizeof p1), 0) << p1 << " vs " << p3;
    EXPECT_EQ(t1.outside_window, t3[0].outside_window + t3[1].outside_window + t3[2].outside_window);
    long substituted = 0;
    for (long c = 0; c < w1.w.cells(); ++c) substituted += w1.rstate[c];
    std::printf("  traction: %ld Gauss points outside the window, %ld cells substituted, power %.6e W\n",
                t1.outside_window, substituted, p1);
    EXPECT_GT(substituted, 0);
  }
}

// --- pin's hints between steps (PinCache: temporal coherence) ------------------------------------

namespace {
/// The indicator of body (m, alive) with the stress-free k = 2 samples, deposited into `w`.
void depositInto(const GridGeom& g, WindowView& w, const BoxMesh& m, const uint8_t* alive,
                 const std::vector<double>& v, const std::vector<double>& a) {
  const std::vector<double> es(6 * m.elems(), 0), rho(m.elems(), 2700);
  Samples s;
  s.resize(8 * m.elems());
  KernelCounts c;
  s.n = sampleBody(m.elems(), m.hex.data(), alive, m.x.data(), v.data(), a.data(), es.data(),
                   rho.data(), 2, 0.0, s.x.data(), s.w.data(), s.v.data(), s.a.data(),
                   s.rho.data(), s.sig.data(), s.elem.data(), c, s.ext.data());
  depositBody(g, w, s.n, s.x.data(), s.w.data(), s.v.data(), s.a.data(), s.rho.data(),
              s.sig.data(), s.ext.data(), c);
}

/// interfaceVelocityNodes() over the window in `parts` ranges along `axis` (run concurrently),
/// with the hints `hint` (null: without them); returns the nodes located by their hint.
long pinParts(Workers& pool, int parts, int axis, const GridGeom& g, const WindowView& w,
              const BoxMesh& m, const uint8_t* alive, const std::vector<double>& v,
              const std::vector<double>& a, double vs, std::vector<double>& wgt,
              std::vector<double>& tgt, int32_t* hint, bool lanes = true,
              long* laned = nullptr, long* handed = nullptr, const double* reach = nullptr) {
  const long nn = w.nodes(), np = w.nn[0] + w.nn[1] + w.nn[2];
  wgt.assign(nn, 7.0), tgt.assign(3 * nn, 7.0);
  std::vector<double> scratch(nn, 7.0), planes(parts * np, 7.0);
  std::vector<PinCache> cache(parts);
  std::vector<uint8_t> formed(parts * m.elems(), 7);
  const size_t mapw = pinMapsBytes(m.elems()) / sizeof(double) + 1;
  std::vector<double> maps(parts * mapw, 7.0);
  const long ns = (w.nn[0] + 1) * (w.nn[1] + 1) * (w.nn[2] + 1);
  std::vector<int32_t> pending(parts * ns, 7);
  const long n = w.nn[axis];
  pool.run([&](int t) {
    if (t >= parts) return;
    cache[t] = PinCache{hint, formed.data() + t * m.elems(), maps.data() + t * mapw,
                        pending.data() + t * ns};
    cache[t].lanes = lanes;
    interfaceVelocityNodes(g, w, axis, n * t / parts, n * (t + 1) / parts, m.elems(),
                           m.hex.data(), alive, m.x.data(), v.data(), a.data(), vs, wgt.data(),
                           tgt.data(), scratch.data(), planes.data() + t * np,
                           hint ? &cache[t] : nullptr, reach);
  });
  long hits = 0;
  for (const auto& c : cache) {
    hits += c.hits;
    if (laned) *laned += c.laned;
    if (handed) *handed += c.handed;
  }
  return hits;
}

double maxAbsDiff(const std::vector<double>& a, const std::vector<double>& b, long* differ) {
  double d = 0;
  *differ = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    d = std::max(d, std::abs(a[i] - b[i]));
    *differ += a[i] != b[i];
  }
  return d;
}
}  // namespace

TEST(MifemKernels, PinLeavesOutOnlyWhatItsPinnedNodesDoNotUse) {
  // a warped body: the deposit in two parts under pin (the volumes, then the lanes of the cells
  // with a node of weight < 1) against the whole deposit; the force with the needed cells (the
  // background imposes the interface velocity) against the weighted force from the whole
  // deposit: the same bits at every node the background does not pin, +0 at the pinned ones
  const GridGeom g = grid();
  const double lo[3] = {-0.57, -0.43, -0.36}, hi[3] = {0.38, 0.31, 0.27};
  const BoxMesh m(lo, hi, 8, 7, 6, 0.2, 5);
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> u(-1, 1);
  const RandomState state(m, rng);
  const auto& [v, a, es, rho] = state;
  KernelCounts c;
  Samples s = sample(m, v, a, es, rho, 2, c);
  std::vector<SampleBox> boxes(s.n);
  sampleBoxes(g, 0, s.n, s.x.data(), s.ext.data(), boxes.data());
  const long wlo[3] = {1, 0, 1}, whi[3] = {19, 16, 11};
  SubWin full(wlo, whi), part(wlo, whi);
  for (auto& x : full.stress) x = 1e8 * u(rng);
  for (auto& x : full.density) x = 1000 + 100 * u(rng);
  for (auto& x : full.vel) x = 10 * u(rng);
  part.stress = full.stress, part.density = full.density, part.vel = full.vel;
  KernelCounts cf, cp;
  depositBoxesSlab(g, full.w, s.n, boxes.data(), s.w.data(), s.v.data(), s.a.data(),
                   s.rho.data(), s.sig.data(), nullptr, cf);
  depositVolumeSlab(g, part.w, s.n, boxes.data(), s.w.data(), nullptr, cp);
  EXPECT_TRUE(sameBits(full.av, part.av) && sameBits(full.frac, part.frac));
  EXPECT_EQ(cf.outside_window, cp.outside_window);
  EXPECT_EQ(cf.outside_grid, cp.outside_grid);
  // the body's pin weights on the window
  const size_t nn = static_cast<size_t>(part.w.nodes()), nc = static_cast<size_t>(part.w.cells());
  std::vector<double> weight(nn), target(3 * nn), scratch(nn);
  interfaceVelocity(g, part.w, m.elems(), m.hex.data(), nullptr, m.x.data(), v.data(), a.data(),
                    0.0, weight.data(), target.data(), scratch.data());
  size_t pinned = 0, ramp = 0;
  for (double x : weight) pinned += x == 1.0, ramp += x > 0 && x < 1;
  ASSERT_GT(pinned, 20u);
  ASSERT_GT(ramp, 20u);
  std::vector<uint8_t> need(nc, 7);
  const long kcut = part.w.nc[2] / 2;  // in two layer ranges
  long cov0 = -1, cov1 = -1;
  const long needed = pinNeededCells(part.w, weight.data(), need.data(), 0, kcut, &cov0) +
                      pinNeededCells(part.w, weight.data(), need.data(), kcut, part.w.nc[2], &cov1);
  long covered = 0, counted = 0;
  for (size_t cc = 0; cc < nc; ++cc) covered += part.av[cc] != 0, counted += need[cc] == 1;
  EXPECT_EQ(needed, counted);
  EXPECT_EQ(cov0 + cov1, covered);
  EXPECT_GT(needed, 0);
  EXPECT_LT(needed, covered) << "some covered cells should have all their nodes pinned";
  // the needed cells' lanes, in three slabs along x concurrently: those of the whole deposit
  Workers pool(3);
  DepositSlab slab[3];
  const long cuts[4] = {wlo[0], wlo[0] + 5, wlo[0] + 6, whi[0]};
  std::vector<uint8_t> planes(3 * (part.w.nc[0] + part.w.nc[1] + part.w.nc[2]), 9);
  pool.run([&](int t) {
    slab[t].axis = 0, slab[t].lo = cuts[t], slab[t].hi = cuts[t + 1];
    depositNeededSlab(part.w, s.n, boxes.data(), s.w.data(), s.v.data(), s.a.data(),
                      s.rho.data(), s.sig.data(), &slab[t], need.data(),
                      planes.data() + t * (part.w.nc[0] + part.w.nc[1] + part.w.nc[2]));
  });
  long same = 0;
  for (size_t cc = 0; cc < nc; ++cc) {
    if (!need[cc]) continue;
    same += std::memcmp(&full.deposit[kDepLanes * cc], &part.deposit[kDepLanes * cc],
                        kDepLanes * sizeof(double)) == 0;
  }
  EXPECT_EQ(same, needed);
  // the force: every cell from the whole deposit, and the needed ones from the parts
  couplingForceCells(g, full.w, 1e-6, 3e-7, weight.data());
  couplingForceCells(g, part.w, 1e-6, 3e-7, weight.data(), true, need.data());
  size_t equal = 0, zero = 0, loaded = 0;
  for (size_t n = 0; n < nn; ++n) {
    const double* fp = &part.force[3 * n];
    if (weight[n] == 1.0) {
      const double z[4] = {0, 0, 0, 0};
      zero += std::memcmp(fp, z, 3 * sizeof(double)) == 0 && std::memcmp(&part.dm[n], z, sizeof(double)) == 0;
      continue;
    }
    equal += std::memcmp(fp, &full.force[3 * n], 3 * sizeof(double)) == 0 &&
             std::memcmp(&part.dm[n], &full.dm[n], sizeof(double)) == 0;
    loaded += fp[0] != 0 || fp[1] != 0 || fp[2] != 0;
  }
  EXPECT_EQ(zero, pinned);
  EXPECT_EQ(equal, nn - pinned);
  EXPECT_GT(loaded, 20u);
  // without `need` (a background that does not impose the velocity) the pinned nodes keep theirs
  size_t kept = 0;
  for (size_t n = 0; n < nn; ++n) kept += weight[n] == 1.0 && full.force[3 * n] != 0;
  EXPECT_GT(kept, pinned / 2);
}

TEST(MifemKernels, PinHintsFollowAMovingDeformingBodyAsTheSearchDoes) {
  // A body translated, rotated and stretched (an affine motion, so each node's element and
  // natural coordinates are known exactly), jumping 1.5 elements at step 25 (every hint stale),
  // with every 7th element deleted from step 20, warped (no parallelepipeds) from step 30 and
  // the window shifted at step 40; the velocity an affine field of the current position. Every
  // step: the kernel with the hints carried over (serial, and in three parts along a direction:
  // the same bits and hints), against the kernel without them, and while the motion is affine,
  // against the exact location: a node strictly inside an alive element has weight 1 and the
  // field's value at the node, a node outside every alive element a weight below 1.
  const GridGeom g = grid();
  const double lo[3] = {-0.43, -0.31, -0.22}, hi[3] = {0.37, 0.29, 0.24};
  const BoxMesh ref(lo, hi, 6, 5, 4);
  const long ne[3] = {6, 5, 4};
  const double X0[3] = {0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])};
  const double A[3][3] = {{1.5, -2.0, 0.4}, {0.7, -1.1, 2.2}, {-0.3, 0.9, 1.3}};
  const double b[3] = {-3.0, 6.0, 1.5}, acc[3] = {-2e2, 4e2, 1e3}, vs = 2e-4;
  BoxMesh m = ref;
  std::vector<uint8_t> alive(m.elems(), 1);
  Workers pool(3);
  const long wlo0[3] = {1, 1, 0}, whi0[3] = {19, 15, 12}, wlo1[3] = {2, 0, 0}, whi1[3] = {20, 14, 12};
  std::vector<int32_t> hint1, hint3, hint4;  // serial, three parts, three parts with the reach
  long hits_total = 0, inside_total = 0, n_exact = 0, n_outside = 0, n_differ = 0;
  double worst_exact = 0, worst_w = 0, worst_t = 0;
  long hits_at[50] = {}, inside_at[50] = {};
  for (int s = 0; s < 50; ++s) {
    const double t = s;
    // the motion x = X0 + c + M (X - X0) (+ the warp from step 30)
    const double th = 0.006 * t, ph = 0.002 * t;
    const double Rz[3][3] = {{std::cos(th), -std::sin(th), 0}, {std::sin(th), std::cos(th), 0}, {0, 0, 1}};
    const double Rx[3][3] = {{1, 0, 0}, {0, std::cos(ph), -std::sin(ph)}, {0, std::sin(ph), std::cos(ph)}};
    const double F[3][3] = {{1 + 0.05 * std::sin(0.1 * t), 0.02 * std::sin(0.05 * t), 0},
                            {0, 1 - 0.03 * std::sin(0.07 * t), 0}, {0, 0, 1}};
    double RF[3][3] = {}, M[3][3] = {};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) RF[i][j] += Rx[i][k] * F[k][j];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) M[i][j] += Rz[i][k] * RF[k][j];
    const double c[3] = {0.02 + 0.004 * t + (s >= 25 ? 0.2 : 0.0), -0.01 + 0.002 * t, 0.001 * t};
    const double warp = s >= 30 ? 0.03 * (s - 29) / 20.0 : 0.0;
    for (size_t i = 0; i < m.nodes(); ++i) {
      const double* X = &ref.x[3 * i];
      const double d[3] = {X[0] - X0[0], X[1] - X0[1], X[2] - X0[2]};
      for (int k = 0; k < 3; ++k) {
        m.x[3 * i + k] = X0[k] + c[k] + M[k][0] * d[0] + M[k][1] * d[1] + M[k][2] * d[2];
      }
      m.x[3 * i] += warp * 3 * d[1] * d[1], m.x[3 * i + 1] += warp * 2 * d[0] * d[2];
      m.x[3 * i + 2] += warp * 2.5 * d[0] * d[0];
    }
    if (s == 20) {
      for (size_t e = 3; e < m.elems(); e += 7) alive[e] = 0;
    }
    std::vector<double> v, a;
    affineVelocity(m, A, b, acc, v, a);
    const bool moved = s >= 40;
    SubWin sw(moved ? wlo1 : wlo0, moved ? whi1 : whi0);
    WindowView& w = sw.w;
    depositInto(g, w, m, alive.data(), v, a);
    const long nn = w.nodes();
    if (s == 0) {
      hint1.assign(nn, -1), hint3.assign(nn, -1), hint4.assign(nn, -1);
    } else if (s == 40) {  // the window moved by (+1, -1, 0) cells: the hints with it
      const long onn[3] = {whi0[0] - wlo0[0] + 1, whi0[1] - wlo0[1] + 1, whi0[2] - wlo0[2] + 1};
      for (std::vector<int32_t>* h : {&hint1, &hint3, &hint4}) {
        std::vector<int32_t> next(nn, 7);
        shiftPinHints(wlo0, onn, h->data(), w.lo, w.nn, next.data());
        h->swap(next);
      }
    }
    std::vector<double> w0, t0, w1, t1, w3, t3;
    pinParts(pool, 1, 0, g, w, m, alive.data(), v, a, vs, w0, t0, nullptr);
    const long hits = pinParts(pool, 1, 0, g, w, m, alive.data(), v, a, vs, w1, t1, hint1.data());
    const long hits3 = pinParts(pool, 3, s % 3, g, w, m, alive.data(), v, a, vs, w3, t3,
                                hint3.data());
    ASSERT_TRUE(sameBits(w1, w3) && sameBits(t1, t3)) << "step " << s;
    ASSERT_EQ(hint1, hint3) << "step " << s;
    EXPECT_EQ(hits, hits3);
    // with the body's bounds (`reach`: the nodes beyond them left out, a search pass none of
    // whose elements can meet the nodes left skipped): the same bits and hints
    double bounds[6] = {INFINITY, INFINITY, INFINITY, -INFINITY, -INFINITY, -INFINITY};
    for (size_t i = 0; i < m.nodes(); ++i) {
      for (int d = 0; d < 3; ++d) {
        bounds[d] = std::min(bounds[d], m.x[3 * i + d]);
        bounds[3 + d] = std::max(bounds[3 + d], m.x[3 * i + d]);
      }
    }
    std::vector<double> w4, t4;
    pinParts(pool, 3, (s + 1) % 3, g, w, m, alive.data(), v, a, vs, w4, t4, hint4.data(), true,
             nullptr, nullptr, bounds);
    ASSERT_TRUE(sameBits(w1, w4) && sameBits(t1, t4)) << "step " << s << " with the reach";
    ASSERT_EQ(hint1, hint4) << "step " << s << " with the reach";
    long dw_n, dt_n;
    worst_w = std::max(worst_w, maxAbsDiff(w1, w0, &dw_n));
    worst_t = std::max(worst_t, maxAbsDiff(t1, t0, &dt_n));
    n_differ += dw_n + dt_n;
    long inside = 0;
    for (long n = 0; n < nn; ++n) {
      inside += w1[n] == 1.0;
      // a hint only for a node inside its alive element
      if (hint1[n] >= 0) {
        EXPECT_TRUE(w1[n] == 1.0 && alive[hint1[n]]) << "step " << s << " node " << n;
      }
    }
    hits_at[s] = hits, inside_at[s] = inside;
    hits_total += hits, inside_total += inside;
    if (warp != 0) continue;
    // the exact location: X = X0 + M^-1 (x - X0 - c)
    const double det = M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) -
                       M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
                       M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0]);
    double Mi[3][3];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        const int i1 = (j + 1) % 3, i2 = (j + 2) % 3, j1 = (i + 1) % 3, j2 = (i + 2) % 3;
        Mi[i][j] = (M[i1][j1] * M[i2][j2] - M[i1][j2] * M[i2][j1]) / det;
      }
    for (long n = 0; n < nn; ++n) {
      const long li = n % w.nn[0], lj = (n / w.nn[0]) % w.nn[1], lk = n / (w.nn[0] * w.nn[1]);
      const double xn[3] = {g.lower[0] + (w.lo[0] + li) * g.h[0],
                            g.lower[1] + (w.lo[1] + lj) * g.h[1],
                            g.lower[2] + (w.lo[2] + lk) * g.h[2]};
      const double r[3] = {xn[0] - X0[0] - c[0], xn[1] - X0[1] - c[1], xn[2] - X0[2] - c[2]};
      double X[3];
      for (int k = 0; k < 3; ++k) X[k] = X0[k] + Mi[k][0] * r[0] + Mi[k][1] * r[1] + Mi[k][2] * r[2];
      // the alive elements whose closure (grown by 1e-9) holds X, and whether X is 1e-9 inside one
      bool near_alive = false, strictly = false;
      long cell[3][2];
      for (int d = 0; d < 3; ++d) {
        const double u = (X[d] - lo[d]) / (hi[d] - lo[d]) * ne[d];
        cell[d][0] = static_cast<long>(std::floor(u - 1e-8)), cell[d][1] = static_cast<long>(std::floor(u + 1e-8));
      }
      for (long ek = cell[2][0]; ek <= cell[2][1]; ++ek)
        for (long ej = cell[1][0]; ej <= cell[1][1]; ++ej)
          for (long ei = cell[0][0]; ei <= cell[0][1]; ++ei) {
            if (ei < 0 || ej < 0 || ek < 0 || ei >= ne[0] || ej >= ne[1] || ek >= ne[2]) continue;
            if (!alive[ei + ne[0] * (ej + ne[1] * ek)]) continue;
            near_alive = true;
            strictly = strictly || (cell[0][0] == cell[0][1] && cell[1][0] == cell[1][1] &&
                                    cell[2][0] == cell[2][1]);
          }
      if (strictly) {
        ++n_exact;
        EXPECT_EQ(w1[n], 1.0) << "step " << s << " node " << n << " inside an alive element";
        for (int d = 0; d < 3; ++d) {
          const double e = b[d] + A[d][0] * xn[0] + A[d][1] * xn[1] + A[d][2] * xn[2] + vs * acc[d];
          worst_exact = std::max(worst_exact, std::abs(t1[3 * n + d] - e));
        }
      } else if (!near_alive && w1[n] != 0.0) {
        ++n_outside;
        EXPECT_LT(w1[n], 1.0) << "step " << s << " node " << n << " outside every alive element";
      }
    }
  }
  std::printf("pin hints over 50 steps: %ld of %ld nodes of weight 1 located by their hint (step "
              "20, deletion: %ld of %ld; 25, jump: %ld of %ld; 40, window shift: %ld of %ld); "
              "against the search: weights within %.2e, targets within %.2e m/s (%ld values "
              "differ); exact location: %ld nodes inside, target error %.2e m/s, %ld outside\n",
              hits_total, inside_total, hits_at[20], inside_at[20], hits_at[25], inside_at[25],
              hits_at[40], inside_at[40], worst_w, worst_t, n_differ, n_exact, worst_exact,
              n_outside);
  EXPECT_GT(n_exact, 2000);
  EXPECT_GT(n_outside, 100);
  EXPECT_LT(worst_exact, 1e-12);
  EXPECT_LT(worst_w, 1e-12);
  EXPECT_LT(worst_t, 1e-12);
  // the hints are used: most nodes every ordinary step, few after the jump
  EXPECT_GT(hits_total, 8 * inside_total / 10);
  EXPECT_LT(hits_at[25], inside_at[25] / 2);
  EXPECT_GT(hits_at[40], 8 * inside_at[40] / 10);
  EXPECT_GT(hits_at[21], 8 * inside_at[21] / 10);
}

TEST(MifemKernels, PinGivesNodesBeyondTheBodysReachTheSearchsValues) {
  // a warped body whose faces lie inside cells: nodes of its partly covered cells that lie more
  // than half a cell beyond its bounds are left out of the search by `reach`, and every node
  // gets the bits it gets without it (weight 0 and target 0 for those), with and without hints
  const GridGeom g = grid();
  const double lo[3] = {-0.43, -0.31, -0.22}, hi[3] = {0.37, 0.29, 0.24};
  const BoxMesh m(lo, hi, 6, 5, 4, 0.2, 5);
  std::vector<uint8_t> alive(m.elems(), 1);
  const double A[3][3] = {{1.5, -2.0, 0.4}, {0.7, -1.1, 2.2}, {-0.3, 0.9, 1.3}};
  const double b[3] = {-3.0, 6.0, 1.5}, acc[3] = {-2e2, 4e2, 1e3};
  std::vector<double> v, a;
  affineVelocity(m, A, b, acc, v, a);
  Workers pool(2);
  const long wlo[3] = {0, 0, 0}, whi[3] = {20, 16, 12};
  SubWin sw(wlo, whi);
  depositInto(g, sw.w, m, alive.data(), v, a);
  double bounds[6] = {INFINITY, INFINITY, INFINITY, -INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < m.nodes(); ++i)
    for (int d = 0; d < 3; ++d) {
      bounds[d] = std::min(bounds[d], m.x[3 * i + d]);
      bounds[3 + d] = std::max(bounds[3 + d], m.x[3 * i + d]);
    }
  // the nodes with some body in their cells but beyond the bounds by more than h/2 somewhere
  long beyond = 0;
  for (long k = 0; k < sw.w.nn[2]; ++k)
    for (long j = 0; j < sw.w.nn[1]; ++j)
      for (long i = 0; i < sw.w.nn[0]; ++i) {
        bool body = false;
        for (long c = 0; c < 8; ++c) {
          const long ci = i - 1 + (c & 1), cj = j - 1 + ((c >> 1) & 1), ck = k - 1 + (c >> 2);
          if (ci < 0 || cj < 0 || ck < 0 || ci >= sw.w.nc[0] || cj >= sw.w.nc[1] || ck >= sw.w.nc[2]) continue;
          body = body || sw.frac[ci + sw.w.nc[0] * (cj + sw.w.nc[1] * ck)] > 0;
        }
        const long gi[3] = {wlo[0] + i, wlo[1] + j, wlo[2] + k};
        bool out = false;
        for (int d = 0; d < 3; ++d) {
          const double xn = g.lower[d] + gi[d] * g.h[d];
          out = out || xn < bounds[d] - 0.5 * g.h[d] - 1e-9 || xn > bounds[3 + d] + 0.5 * g.h[d] + 1e-9;
        }
        beyond += body && out;
      }
  EXPECT_GT(beyond, 50) << "the body should leave nodes beyond its reach in partly covered cells";
  const long nn = sw.w.nodes();
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<double> w0, t0, w1, t1;
    std::vector<int32_t> h0(nn, -1), h1(nn, -1);
    pinParts(pool, 2, axis, g, sw.w, m, alive.data(), v, a, 1e-4, w0, t0, h0.data());
    pinParts(pool, 2, axis, g, sw.w, m, alive.data(), v, a, 1e-4, w1, t1, h1.data(), true,
             nullptr, nullptr, bounds);
    EXPECT_TRUE(sameBits(w0, w1) && sameBits(t0, t1) && h0 == h1) << "no hints, axis " << axis;
    // again with the hints just found (the cached path first)
    pinParts(pool, 2, axis, g, sw.w, m, alive.data(), v, a, 1e-4, w0, t0, h0.data());
    pinParts(pool, 2, axis, g, sw.w, m, alive.data(), v, a, 1e-4, w1, t1, h1.data(), true,
             nullptr, nullptr, bounds);
    EXPECT_TRUE(sameBits(w0, w1) && sameBits(t0, t1) && h0 == h1) << "hints, axis " << axis;
  }
}

TEST(MifemKernels, PinHintsAreCheckedBeforeUse) {
  // hints that are wrong in every way (another element, a dead one, an index past the mesh,
  // negative): each node must still get the search's values, bitwise (no node lies on a face
  // shared by two elements here), and only the nodes inside an alive element keep a hint, the
  // one the search found; a node on such a shared face hinted to the later of its two elements
  // keeps that one (the values agree to round-off)
  const GridGeom g = grid();
  const double lo[3] = {-0.43, -0.31, -0.22}, hi[3] = {0.37, 0.29, 0.24};
  const BoxMesh m(lo, hi, 6, 5, 4, 0.2, 5);
  std::vector<uint8_t> alive(m.elems(), 1);
  for (size_t e = 2; e < m.elems(); e += 5) alive[e] = 0;
  const double A[3][3] = {{1.5, -2.0, 0.4}, {0.7, -1.1, 2.2}, {-0.3, 0.9, 1.3}};
  const double b[3] = {-3.0, 6.0, 1.5}, acc[3] = {-2e2, 4e2, 1e3};
  std::vector<double> v, a;
  affineVelocity(m, A, b, acc, v, a);
  Workers pool(2);
  const long wlo[3] = {0, 0, 0}, whi[3] = {20, 16, 12};
  SubWin sw(wlo, whi);
  depositInto(g, sw.w, m, alive.data(), v, a);
  const long nn = sw.w.nodes();
  std::vector<double> w0, t0, w1, t1;
  std::vector<int32_t> found(nn, -1);
  const long first = pinParts(pool, 2, 1, g, sw.w, m, alive.data(), v, a, 1e-4, w0, t0, found.data());
  EXPECT_EQ(first, 0);
  std::mt19937 rng(3);
  const int32_t E = static_cast<int32_t>(m.elems());
  long dead_hints = 0, n_hinted = 0;
  for (int kind = 0; kind < 4; ++kind) {
    std::vector<int32_t> hint(nn);
    for (long n = 0; n < nn; ++n) {
      const int32_t r = static_cast<int32_t>(rng() % m.elems());
      hint[n] = kind == 0 ? (found[n] >= 0 ? (found[n] + 1) % E : r)
              : kind == 1 ? r
              : kind == 2 ? E + r
              : -2 - r;
      if (kind == 1 && !alive[r]) ++dead_hints;
    }
    if (kind == 1) {  // a dead element for every hinted node of its
      for (long n = 0; n < nn; ++n) {
        if (found[n] >= 0 && !alive[(found[n] + 5) % E]) hint[n] = (found[n] + 5) % E;
      }
    }
    const long hits = pinParts(pool, 2, kind % 3, g, sw.w, m, alive.data(), v, a, 1e-4, w1, t1,
                               hint.data());
    EXPECT_TRUE(sameBits(w0, w1) && sameBits(t0, t1)) << "kind " << kind;
    EXPECT_EQ(hint, found) << "kind " << kind;
    if (kind > 1) {
      EXPECT_EQ(hits, 0) << "kind " << kind;
    }
  }
  for (long n = 0; n < nn; ++n) n_hinted += found[n] >= 0;
  EXPECT_GT(n_hinted, 150);
  EXPECT_GT(dead_hints, 100);
  // the right hints: every node inside located by its hint, the same bits
  std::vector<int32_t> hint = found;
  const long hits = pinParts(pool, 2, 2, g, sw.w, m, alive.data(), v, a, 1e-4, w1, t1, hint.data());
  EXPECT_EQ(hits, n_hinted);
  EXPECT_TRUE(sameBits(w0, w1) && sameBits(t0, t1));
  EXPECT_EQ(hint, found);

  // nodes on shared faces: a box body whose faces lie on grid planes (0.1 cells), hinted by the
  // search over the elements in reverse order (the later element of two)
  const double lo2[3] = {-0.4, -0.3, -0.2}, hi2[3] = {0.4, 0.3, 0.2};
  const BoxMesh box(lo2, hi2, 4, 3, 2);
  BoxMesh rev = box;
  const size_t E2 = box.elems();
  for (size_t e = 0; e < E2; ++e) std::copy_n(&box.hex[8 * (E2 - 1 - e)], 8, &rev.hex[8 * e]);
  std::vector<double> v2, a2;
  affineVelocity(box, A, b, acc, v2, a2);
  SubWin s2(wlo, whi);
  depositInto(g, s2.w, box, nullptr, v2, a2);
  const long n2 = s2.w.nodes();
  std::vector<double> wr, tr, wf, tf, wh, th;
  std::vector<int32_t> hr(n2, -1), hf(n2, -1);
  pinParts(pool, 1, 0, g, s2.w, rev, nullptr, v2, a2, 1e-4, wr, tr, hr.data());
  pinParts(pool, 1, 0, g, s2.w, box, nullptr, v2, a2, 1e-4, wf, tf, hf.data());
  long later = 0;
  for (long n = 0; n < n2; ++n) {
    if (hr[n] >= 0) hr[n] = static_cast<int32_t>(E2 - 1 - hr[n]);
    later += hr[n] != hf[n];
  }
  const std::vector<int32_t> hr0 = hr;
  const long hits2 = pinParts(pool, 1, 0, g, s2.w, box, nullptr, v2, a2, 1e-4, wh, th, hr.data());
  EXPECT_EQ(hr, hr0) << "every hint kept";
  long dw_n, dt_n;
  const double dw = maxAbsDiff(wh, wf, &dw_n), dt = maxAbsDiff(th, tf, &dt_n);
  std::printf("hints checked: %ld nodes inside; on shared faces, %ld nodes hinted to the later "
              "element: weights within %.2e, targets within %.2e m/s of the search's (%ld "
              "values differ)\n", n_hinted, later, dw, dt, dt_n);
  EXPECT_GT(later, 50);
  EXPECT_EQ(hits2, std::count_if(hf.begin(), hf.end(), [](int32_t e) { return e >= 0; }));
  EXPECT_EQ(dw, 0.0);
  EXPECT_LT(dt, 1e-13);
}

TEST(MifemKernels, PinHintsInVectorLanesGiveTheNodeByNodeBits) {
  // The hinted nodes of one element are solved up to 4 at a time in vector lanes (a node column
  // along y): a body whose elements span 6 node rows in y, moving 0.17 cell per step (nodes
  // leave their hinted element) and jumping 1.5 elements in x every third step from step 6 (and
  // back the step after: the hints stale), parallelepipeds first, then twisted, bent and in
  // the hourglass mode (the chord's iteration counts differ between the nodes of an element:
  // in about half of the 4-node groups; the hinted nodes far outside their element, after a
  // jump, handed from the chord to Newton), the last steps beyond the chord's rate bound
  // (Newton only); the velocity an affine field. Every step, each variant from its own hints
  // of the step before: the lanes (serial, and in three parts along y, which regroups the
  // columns) against the node-by-node path: the same weights, targets and hints, bitwise; and
  // every node inside (weight 1) has the field's value at the node.
  const GridGeom g = grid();
  const double lo[3] = {-0.43, -0.61, -0.22}, hi[3] = {0.37, 0.59, 0.24};
  const BoxMesh ref(lo, hi, 4, 2, 2);
  const double A[3][3] = {{1.5, -2.0, 0.4}, {0.7, -1.1, 2.2}, {-0.3, 0.9, 1.3}};
  const double b[3] = {-3.0, 6.0, 1.5}, acc[3] = {-2e2, 4e2, 1e3}, vs = 2e-4;
  Workers pool(3);
  const long wlo[3] = {0, 0, 0}, whi[3] = {20, 16, 12};
  std::vector<int32_t> h0, h1, h3;  // node by node, lanes serial, lanes in three parts
  long laned = 0, handed = 0, hits_total = 0, inside_total = 0, n_diff = 0;
  double worst = 0;
  for (int s = 0; s < 23; ++s) {
    const double distortion = s < 3 ? 0.0 : s < 20 ? 0.002 * std::min(s - 2, 5) : 0.03;
    BoxMesh m = ref;
    for (size_t i = 0; i < m.nodes(); ++i) {
      double* p = &m.x[3 * i];
      const double th = 2.5 * distortion * p[2] + 0.01 * s, c = std::cos(th), sn = std::sin(th);
      const double x0 = p[0], y0 = p[1];
      p[0] = c * x0 - sn * y0 + 0.014 * s + (s >= 6 && s % 3 == 0) * 0.3;
      p[1] = sn * x0 + c * y0 - 0.009 * s;
      p[2] += distortion * (0.9 * (x0 * x0 + 0.3 * y0 * y0) - 0.05) + 0.003 * s;
      // the hourglass mode (nodes alternately in and out: rst in every element), whose chord
      // rate grows as |xi|^2 outside the element
      const long ni = i % 5, nj = (i / 5) % 3, nk = i / 15;
      const double hg = ((ni + nj + nk) % 2 ? 1.0 : -1.0) * 0.8 * distortion;
      p[0] += hg * 0.1, p[1] += hg * 0.05, p[2] += hg * 0.07;
    }
    std::vector<double> v, a;
    affineVelocity(m, A, b, acc, v, a);
    SubWin sw(wlo, whi);
    depositInto(g, sw.w, m, nullptr, v, a);
    const long nn = sw.w.nodes();
    if (s == 0) h0.assign(nn, -1), h1.assign(nn, -1), h3.assign(nn, -1);
    std::vector<double> w0, t0, w1, t1, w3, t3;
    const long hits0 = pinParts(pool, 1, 0, g, sw.w, m, nullptr, v, a, vs, w0, t0, h0.data(), false);
    const long hits1 = pinParts(pool, 1, 0, g, sw.w, m, nullptr, v, a, vs, w1, t1, h1.data(), true,
                                &laned, &handed);
    const long hits3 = pinParts(pool, 3, 1, g, sw.w, m, nullptr, v, a, vs, w3, t3, h3.data());
    long dw, dt;
    maxAbsDiff(w1, w0, &dw), maxAbsDiff(t1, t0, &dt);
    n_diff += dw + dt;
    EXPECT_TRUE(sameBits(w1, w0) && sameBits(t1, t0)) << "step " << s;
    EXPECT_TRUE(sameBits(w3, w0) && sameBits(t3, t0)) << "step " << s;
    EXPECT_EQ(h1, h0) << "step " << s;
    EXPECT_EQ(h3, h0) << "step " << s;
    EXPECT_EQ(hits1, hits0);
    EXPECT_EQ(hits3, hits0);
    long inside = 0;
    for (long n = 0; n < nn; ++n) {
      if (w0[n] != 1.0) continue;
      ++inside;
      const long li = n % sw.w.nn[0], lj = (n / sw.w.nn[0]) % sw.w.nn[1];
      const long lk = n / (sw.w.nn[0] * sw.w.nn[1]);
      const double xn[3] = {g.lower[0] + li * g.h[0], g.lower[1] + lj * g.h[1],
                            g.lower[2] + lk * g.h[2]};
      for (int d = 0; d < 3; ++d) {
        const double e = b[d] + A[d][0] * xn[0] + A[d][1] * xn[1] + A[d][2] * xn[2] + vs * acc[d];
        worst = std::max(worst, std::abs(t0[3 * n + d] - e));
      }
    }
    if (s > 0) hits_total += hits1, inside_total += inside;
  }
  std::printf("pin hints in lanes: %ld values differ; %ld of %ld inside nodes located by their "
              "hint, %ld of them in lanes, %ld lanes handed to Newton; target error %.2e m/s\n",
              n_diff, hits_total, inside_total, laned, handed, worst);
  EXPECT_GT(laned, hits_total / 2);
  EXPECT_GT(handed, 100);
  EXPECT_GT(inside_total - hits_total, 50);  // nodes that left their element
  EXPECT_LT(worst, 1e-9);
}
