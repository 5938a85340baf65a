// Pin's location (interfaceVelocityNodes) on the seed scene's geometry, in its steady state: the
// background grid of configs/shock_tube_impedance.yaml (400 x 10 x 10 cells), the slab body as
// celeris-lagrange's box mesh (100 x 1 x 10 hex8), moved and strained a little from call to
// call (a translation at 35 m/s, a smooth compression wave along x and a small smooth warp of
// the z faces, so that the elements are not exact parallelepipeds), the window as the daemon's
// windowAround() (the body's bounds + 7 cells, clipped to the grid), the fractions from the
// real kernels (sampleBody(), one sample per element as the seed, then indicator()), the hints
// kept across calls and carried by shiftPinHints() when the window moves, the nodes in 8 parts
// along x on one thread as mIFEM's early() runs them.
//
//   bench_pin [--calls N] [--warm W] [--parts P] [--warp A] [--lanes 0|1] [--dump FILE]
//
// Prints per steady-state call: thread CPU time (best and median, us), ns per located node,
// the nodes located by their hint, and a hash of every call's outputs (weight, target, hint
// bytes) to compare two builds bitwise. Under callgrind the timed calls alone are collected
// (valgrind --tool=callgrind --collect-atstart=no bench_pin: the total over --calls calls).
#include <valgrind/callgrind.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <vector>

#include "coupler/mifem_kernels.hpp"

using namespace celeris::coupler;

namespace {

double cpuNow() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

struct Seed {
  GridGeom g;
  long ne[3] = {100, 1, 10};
  double blo[3] = {0.005, -0.0005, -0.0072}, bhi[3] = {0.015, 0.0005, 0.0072};
  std::vector<double> X0;  // reference positions (N, 3), as solvers/lagrange boxMesh()
  std::vector<int64_t> hex;
  std::vector<uint8_t> alive;
  std::vector<double> x, v, a;
  double warp = 1e-6;  // the z faces' warp, in z cells
  Seed() {
    const double lo[3] = {-0.02, -0.0005, -0.0072}, hi[3] = {0.02, 0.0005, 0.0072};
    const long n[3]    = {400, 10, 10};
    for (int d = 0; d < 3; ++d) {
      g.lower[d] = lo[d], g.n[d] = n[d], g.h[d] = (hi[d] - lo[d]) / n[d];
    }
    const long nx = ne[0], ny = ne[1], nz = ne[2];
    for (long k = 0; k <= nz; ++k)
      for (long j = 0; j <= ny; ++j)
        for (long i = 0; i <= nx; ++i) {
          X0.push_back(blo[0] + (bhi[0] - blo[0]) * i / nx);
          X0.push_back(blo[1] + (bhi[1] - blo[1]) * j / ny);
          X0.push_back(blo[2] + (bhi[2] - blo[2]) * k / nz);
        }
    auto node = [&](long i, long j, long k) { return i + (nx + 1) * (j + (ny + 1) * k); };
    for (long k = 0; k < nz; ++k)
      for (long j = 0; j < ny; ++j)
        for (long i = 0; i < nx; ++i) {
          const int64_t c[8] = {node(i, j, k),         node(i + 1, j, k),
                                node(i + 1, j + 1, k), node(i, j + 1, k),
                                node(i, j, k + 1),     node(i + 1, j, k + 1),
                                node(i + 1, j + 1, k + 1), node(i, j + 1, k + 1)};
          hex.insert(hex.end(), c, c + 8);
        }
    alive.assign(hex.size() / 8, 1);
    x = X0, v.assign(X0.size(), 0.0), a.assign(X0.size(), 0.0);
  }
  size_t nodes() const { return X0.size() / 3; }
  size_t elems() const { return hex.size() / 8; }
  /// The body at time t: moving at 35.36 m/s, a compression wave of strain ~1e-3 travelling at
  /// c = 1414 m/s along x, a warp of the z faces by `warp` z cells.
  void at(double t) {
    const double c = 1414.2, u0 = 35.36, L = bhi[0] - blo[0], hx = g.h[0];
    const double pi = 3.14159265358979323846;
    for (size_t q = 0; q < nodes(); ++q) {
      const double X = X0[3 * q], Y = X0[3 * q + 1], Z = X0[3 * q + 2];
      const double s  = (X - blo[0]) / L;  // 0..1 along the slab
      const double ph = 2 * pi * (s - c * t / L);
      const double ux = u0 * t - 1e-3 * hx * 10 * std::sin(ph);
      const double vx = u0 + 1e-3 * hx * 10 * std::cos(ph) * 2 * pi * c / L;
      const double ax = 1e-3 * hx * 10 * std::sin(ph) * std::pow(2 * pi * c / L, 2);
      // the z faces move by ~1e-6 of a z cell (the seed's |v_z| <= 1.6e-3 m/s), not the
      // symmetry planes z = lower, upper; y not at all (v_y = 0 in the seed)
      const double hz = g.h[2], Lz = bhi[2] - blo[2];
      const double w  = warp * hz * std::sin(3 * ph + 1.0);
      const double uz = w * std::sin(2 * pi * (Z - blo[2]) / Lz);
      x[3 * q] = X + ux, x[3 * q + 1] = Y, x[3 * q + 2] = Z + uz;
      v[3 * q] = vx, v[3 * q + 1] = 0,
      v[3 * q + 2] = -3 * 2 * pi * c / L * warp * hz * std::cos(3 * ph + 1.0) *
                     std::sin(2 * pi * (Z - blo[2]) / Lz);
      a[3 * q] = ax, a[3 * q + 1] = 0, a[3 * q + 2] = 0;
    }
  }
  void bounds(double* lo, double* hi) const {
    for (int d = 0; d < 3; ++d) lo[d] = INFINITY, hi[d] = -INFINITY;
    for (size_t q = 0; q < nodes(); ++q)
      for (int d = 0; d < 3; ++d) {
        lo[d] = std::min(lo[d], x[3 * q + d]), hi[d] = std::max(hi[d], x[3 * q + d]);
      }
  }
};

uint64_t fnv(uint64_t h, const void* p, size_t n) {
  const unsigned char* b = static_cast<const unsigned char*>(p);
  for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  return h;
}

}  // namespace

int main(int argc, char** argv) {
  int calls = 200, warm = 5, parts = 8, lanes = 1;
  double warp = 1e-6;
  const char* dump = nullptr;
  for (int i = 1; i + 1 < argc; i += 2) {
    const char* k = argv[i];
    if (!std::strcmp(k, "--calls")) calls = std::atoi(argv[i + 1]);
    else if (!std::strcmp(k, "--warm")) warm = std::atoi(argv[i + 1]);
    else if (!std::strcmp(k, "--parts")) parts = std::atoi(argv[i + 1]);
    else if (!std::strcmp(k, "--warp")) warp = std::atof(argv[i + 1]);
    else if (!std::strcmp(k, "--lanes")) lanes = std::atoi(argv[i + 1]);
    else if (!std::strcmp(k, "--dump")) dump = argv[i + 1];
    else {
      std::fprintf(stderr, "unknown option %s\n", k);
      return 2;
    }
  }
  Seed b;
  b.warp = warp;
  const GridGeom& g = b.g;
  const size_t ne = b.elems();
  const double dt = 1.076e-8, v_shift = 0.5 * dt;
  // scratch of the call (one thread's), as mIFEM's runPin()
  std::vector<int32_t> hint, hint_next, pending;
  std::vector<uint8_t> formed(ne);
  std::vector<double> maps((pinMapsBytes(ne) + 7) / 8), planes;
  std::vector<double> weight, target, scratch, art, frac;
  std::vector<uint8_t> real_state;
  std::vector<double> sx(3 * ne), sw(ne), sv(3 * ne), sa(3 * ne), srho(ne), ssig(6 * ne),
      sext(3 * ne), es(6 * ne, 0.0), ed(ne, 1000.0);
  std::vector<int64_t> selem(ne);
  long hlo[3] = {0, 0, 0}, hnn[3] = {0, 0, 0};
  std::FILE* out = dump ? std::fopen(dump, "wb") : nullptr;
  std::vector<double> cpu;
  uint64_t hash = 1469598103934665603ull;
  long hits = 0, located = 0, laned = 0, handed = 0, moves = 0;
  double t = 2e-6;  // the body moving already
  for (int call = 0; call < warm + calls; ++call, t += dt) {
    b.at(t);
    // the window (Daemon::windowAround(): margin 6 + 1)
    double lo[3], hi[3];
    b.bounds(lo, hi);
    WindowView w;
    for (int d = 0; d < 3; ++d) {
      const long extra = 7;
      w.lo[d] = std::max(0L, static_cast<long>(std::floor((lo[d] - g.lower[d]) / g.h[d])) - extra);
      const long top = static_cast<long>(std::floor((hi[d] - g.lower[d]) / g.h[d])) + 1 + extra;
      w.hi[d] = std::min<long>(g.n[d], top);
      w.nc[d] = w.hi[d] - w.lo[d], w.nn[d] = w.nc[d] + 1;
    }
    const size_t nn = static_cast<size_t>(w.nodes()), nc = static_cast<size_t>(w.cells());
    if (hint.empty()) {
      hint.assign(nn, -1);
    } else if (std::memcmp(hlo, w.lo, sizeof hlo) || std::memcmp(hnn, w.nn, sizeof hnn)) {
      hint_next.resize(nn);
      shiftPinHints(hlo, hnn, hint.data(), w.lo, w.nn, hint_next.data());
      hint.swap(hint_next);
      moves += call >= warm;
    }
    std::memcpy(hlo, w.lo, sizeof hlo), std::memcpy(hnn, w.nn, sizeof hnn);
    weight.assign(nn, 0.0), target.assign(3 * nn, 0.0), scratch.assign(nn, 0.0);
    art.assign(nc, 0.0), frac.assign(nc, 0.0), real_state.assign(nc, 0);
    planes.assign(w.nn[0] + w.nn[1] + w.nn[2], 0.0);
    pending.assign((w.nn[0] + 1) * (w.nn[1] + 1) * (w.nn[2] + 1), 0);
    w.art_volume = art.data(), w.fraction = frac.data(), w.real_state = real_state.data();
    // the fractions from the real kernels: one sample per element, its box deposited
    KernelCounts counts;
    const size_t ns = sampleBody(ne, b.hex.data(), b.alive.data(), b.x.data(), b.v.data(),
                                 b.a.data(), es.data(), ed.data(), 1, v_shift, sx.data(),
                                 sw.data(), sv.data(), sa.data(), srho.data(), ssig.data(),
                                 selem.data(), counts, sext.data());
    indicator(g, w, ns, sx.data(), sw.data(), counts, sext.data());
    double reach[6];
    b.bounds(reach, reach + 3);
    const bool timed = call >= warm;
    if (timed) CALLGRIND_TOGGLE_COLLECT;
    long h0 = 0, l0 = 0, hd0 = 0;
    const double c0 = cpuNow();
    for (int p = 0; p < parts; ++p) {
      const long i0 = w.nn[0] * p / parts, i1 = w.nn[0] * (p + 1) / parts;
      PinCache cache{hint.data(), formed.data(), maps.data(), pending.data()};
      cache.lanes = lanes != 0;
      interfaceVelocityNodes(g, w, 0, i0, i1, ne, b.hex.data(), b.alive.data(), b.x.data(),
                             b.v.data(), b.a.data(), v_shift, weight.data(), target.data(),
                             scratch.data(), planes.data(), &cache, reach);
      h0 += cache.hits, l0 += cache.laned, hd0 += cache.handed;
    }
    const double c1 = cpuNow();
    if (timed) CALLGRIND_TOGGLE_COLLECT;
    if (!timed) continue;
    cpu.push_back(c1 - c0);
    long loc = 0;
    for (size_t n = 0; n < nn; ++n) loc += weight[n] > 0;
    hits += h0, located += loc, laned += l0, handed += hd0;
    hash = fnv(hash, weight.data(), nn * sizeof(double));
    hash = fnv(hash, target.data(), 3 * nn * sizeof(double));
    hash = fnv(hash, hint.data(), nn * sizeof(int32_t));
    if (out) {
      std::fwrite(weight.data(), sizeof(double), nn, out);
      std::fwrite(target.data(), sizeof(double), 3 * nn, out);
      std::fwrite(hint.data(), sizeof(int32_t), nn, out);
    }
  }
  if (out) std::fclose(out);
  std::vector<double> s = cpu;
  std::sort(s.begin(), s.end());
  const double best = s.front(), med = s[s.size() / 2];
  const double per = double(located) / calls;
  std::printf("bench_pin: seed geometry, %zu elements, %d parts, warp %g cells, lanes %d, "
              "%d calls after %d warm-up\n",
              ne, parts, warp, lanes, calls, warm);
  std::printf("  nodes with weight > 0 per call %.0f, by their hint %.1f %%, in lanes %.1f %%, "
              "handed to Newton %ld, window moves %ld\n",
              per, 100.0 * hits / located, 100.0 * laned / located, handed, moves);
  std::printf("  thread CPU per call: best %.1f us, median %.1f us; per node best %.1f ns, "
              "median %.1f ns\n",
              1e6 * best, 1e6 * med, 1e9 * best / per, 1e9 * med / per);
  std::printf("  outputs hash %016llx\n", static_cast<unsigned long long>(hash));
  return 0;
}
