#include "coupler/mifem_kernels.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <type_traits>

#ifdef __AVX__
#include <immintrin.h>
#endif

#include "core/artificial_stress.hpp"

namespace celeris::coupler {

namespace {
constexpr int kSym[3][3] = {{0, 3, 5}, {3, 1, 4}, {5, 4, 2}};  // xx yy zz xy yz zx
constexpr double kXi[8]   = {-1, 1, 1, -1, -1, 1, 1, -1};
constexpr double kEta[8]  = {-1, -1, 1, 1, -1, -1, 1, 1};
constexpr double kZeta[8] = {-1, -1, -1, -1, 1, 1, 1, 1};

/// Short vectors of doubles (GCC vector extensions): the compiler keeps them in SIMD registers
/// (AVX with -march=native) where it does not vectorise the 6- and 3-component loops itself.
typedef double V4 __attribute__((vector_size(32)));
typedef double V2 __attribute__((vector_size(16)));
inline V4 load4(const double* p) {
  V4 v;
  std::memcpy(&v, p, sizeof v);  // an unaligned load
  return v;
}
inline void store4(double* p, V4 v) { std::memcpy(p, &v, sizeof v); }
inline void store2(double* p, V2 v) { std::memcpy(p, &v, sizeof v); }
inline V2 load2(const double* p) {
  V2 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

inline long clampl(long v, long lo, long hi) { return v < lo ? lo : (v > hi ? hi : v); }
}  // namespace

bool locate(const GridGeom& g, const double* x, long* cell, double* N, double* dN) noexcept {
  double t[3];
  for (int d = 0; d < 3; ++d) {
    const double s = (x[d] - g.lower[d]) / g.h[d];
    if (!(s >= -1e-9 && s <= static_cast<double>(g.n[d]) + 1e-9)) return false;
    const long i = clampl(static_cast<long>(std::floor(s)), 0, g.n[d] - 1);
    cell[d]      = i;
    double f     = s - static_cast<double>(i);
    t[d]         = f < 0 ? 0 : (f > 1 ? 1 : f);
  }
  for (int a = 0; a < 8; ++a) {
    const int b[3] = {a & 1, (a >> 1) & 1, (a >> 2) & 1};
    double f[3], df[3];
    for (int d = 0; d < 3; ++d) {
      f[d]  = b[d] ? t[d] : 1.0 - t[d];
      df[d] = (b[d] ? 1.0 : -1.0) / g.h[d];
    }
    N[a]          = f[0] * f[1] * f[2];
    dN[3 * a + 0] = df[0] * f[1] * f[2];
    dN[3 * a + 1] = f[0] * df[1] * f[2];
    dN[3 * a + 2] = f[0] * f[1] * df[2];
  }
  return true;
}

/// Exact volume of a trilinear hexahedron from its corners (standard order): three triple
/// products (the formula LULESH's CalcElemVolume uses).
inline double hexVolume(const double (*P)[3]) {
  auto d = [&](int i, int j, int c) { return P[i][c] - P[j][c]; };
  auto triple = [](const double* a, const double* b, const double* c) {
    return a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) +
           a[2] * (b[0] * c[1] - b[1] * c[0]);
  };
  double a1[3], b1[3], c1[3], a2[3], b2[3], c2[3], a3[3], b3[3], c3[3];
  for (int c = 0; c < 3; ++c) {
    a1[c] = d(3, 1, c) + d(7, 2, c), b1[c] = d(6, 3, c), c1[c] = d(2, 0, c);
    a2[c] = d(4, 3, c) + d(5, 7, c), b2[c] = d(6, 4, c), c2[c] = d(7, 0, c);
    a3[c] = d(1, 4, c) + d(2, 5, c), b3[c] = d(6, 1, c), c3[c] = d(5, 0, c);
  }
  return (triple(a1, b1, c1) + triple(a2, b2, c2) + triple(a3, b3, c3)) / 12.0;
}

namespace {
typedef long V4i __attribute__((vector_size(32)));
inline V4 abs4(V4 v) {
  return __builtin_bit_cast(V4, __builtin_bit_cast(V4i, v) & 0x7fffffffffffffffL);
}
/// floor per lane (one vroundpd with AVX; the traction's and pin's cell and node ranges)
inline V4 floor4(V4 v) {
#if defined(__AVX__)
  return __builtin_ia32_roundpd256(v, 0x09);  // towards -inf, no precision exception
#else
  return V4{std::floor(v[0]), std::floor(v[1]), std::floor(v[2]), std::floor(v[3])};
#endif
}
inline V4 load3(const double* p) { return V4{p[0], p[1], p[2], 0.0}; }
inline void store3(double* p, V4 v) { p[0] = v[0], p[1] = v[1], p[2] = v[2]; }
#ifdef __AVX__
/// x y z of a node (3 doubles at p) in lanes 0-2, lane 3 zero; the fourth double is not read.
inline V4 loadXyz(const double* p) {
  return __builtin_bit_cast(V4, _mm256_maskload_pd(p, _mm256_set_epi64x(0, -1, -1, -1)));
}
#else
inline V4 loadXyz(const double* p) { return V4{p[0], p[1], p[2], 0.0}; }
#endif

/// Exact volume of a trilinear hexahedron from its corners (x y z in the first three lanes):
/// hexVolume() with the corner differences formed as vectors (the same sums per component).
inline double hexVolume4(const V4* P) {
  const V4 a1 = (P[3] - P[1]) + (P[7] - P[2]), b1 = P[6] - P[3], c1 = P[2] - P[0];
  const V4 a2 = (P[4] - P[3]) + (P[5] - P[7]), b2 = P[6] - P[4], c2 = P[7] - P[0];
  const V4 a3 = (P[1] - P[4]) + (P[2] - P[5]), b3 = P[6] - P[1], c3 = P[5] - P[0];
  auto triple = [](const V4& a, const V4& b, const V4& c) {
    return a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) +
           a[2] * (b[0] * c[1] - b[1] * c[0]);
  };
  return (triple(a1, b1, c1) + triple(a2, b2, c2) + triple(a3, b3, c3)) / 12.0;
}

/// Trilinear interpolation of the 8 corner values F (hex8 order; x y z in the lanes) onto the
/// tensor lattice of natural coordinates p[0..N-1] (in [0, 1]) per direction: out[i + N (j +
/// N k)]. One pass of linear interpolation per direction (x, then y, then z).
template <int N>
inline void trilinearLattice(const V4* F, const double* p, V4* out) {
  static constexpr int kNode[2][2][2] = {{{0, 1}, {3, 2}}, {{4, 5}, {7, 6}}};  // [z][y][x]
  V4 ex[2][2][N];
  for (int bz = 0; bz < 2; ++bz)
    for (int by = 0; by < 2; ++by) {
      const V4 c0 = F[kNode[bz][by][0]], c1 = F[kNode[bz][by][1]];
      for (int i = 0; i < N; ++i) ex[bz][by][i] = c0 + p[i] * (c1 - c0);
    }
  V4 ey[2][N][N];
  for (int bz = 0; bz < 2; ++bz)
    for (int j = 0; j < N; ++j)
      for (int i = 0; i < N; ++i) ey[bz][j][i] = ex[bz][0][i] + p[j] * (ex[bz][1][i] - ex[bz][0][i]);
  for (int k = 0; k < N; ++k)
    for (int j = 0; j < N; ++j)
      for (int i = 0; i < N; ++i)
        out[i + N * (j + N * k)] = ey[0][j][i] + p[k] * (ey[1][j][i] - ey[0][j][i]);
}

/// sampleBody() for a compile-time k (the loops unroll; no per-element setup). Positions,
/// velocities and accelerations are vectors (x y z, 0): every component gets the operations of
/// a scalar loop over the components, in the same order.
/// The sample arrays do not overlap each other or the inputs (__restrict: without it the
/// compiler re-checked their overlap for every sample, about 350 instructions each).
template <int K>
size_t sampleBodyK(size_t e_begin, size_t e_end, size_t q_begin, const int64_t* __restrict hex8,
                   const uint8_t* __restrict alive, const double* __restrict x,
                   const double* __restrict v, const double* __restrict a,
                   const double* __restrict elem_stress, const double* __restrict elem_density,
                   double v_shift, double* __restrict sx, double* __restrict sw,
                   double* __restrict sv, double* __restrict sa, double* __restrict srho,
                   double* __restrict ssig, int64_t* __restrict selem, KernelCounts& counts,
                   double* __restrict sext) noexcept {
  constexpr int M = K + 1;
  // The trilinear map restricted to a sub-cube is again trilinear: each sub-cell is the hex8
  // of its 8 mapped corners, so its exact volume is hexVolume() of them and its centre the
  // mean of the corners. Corners come from a (k+1)^3 lattice per element. Velocity and
  // acceleration are needed at the sub-cell centres only: the mean of a trilinear field over
  // the corners of a sub-cube is its value at the sub-cube's centre, so they are interpolated
  // there directly (k^3 points instead of (k+1)^3 corners and the averaging).
  double node_t[M], centre_t[K];
  for (int p = 0; p < M; ++p) node_t[p] = static_cast<double>(p) / K;
  for (int p = 0; p < K; ++p) centre_t[p] = (p + 0.5) / K;
  V4 LX[M * M * M], CV[K * K * K], CA[K * K * K];
  size_t q = q_begin;
  for (size_t e = e_begin; e < e_end; ++e) {
    if (alive && !alive[e]) continue;
    V4 X[8], V[8], A[8];
    for (int n = 0; n < 8; ++n) {
      const int64_t id = hex8[8 * e + n];
      X[n] = load3(x + 3 * id);
      V[n] = load3(v + 3 * id);
      A[n] = load3(a + 3 * id);
    }
    if constexpr (K == 1) {
      // the lattice is the element's own corners (lattice order: x fastest)
      static constexpr int kCorner[8] = {0, 1, 3, 2, 4, 5, 7, 6};
      for (int n = 0; n < 8; ++n) LX[n] = X[kCorner[n]];
    } else {
      trilinearLattice<M>(X, node_t, LX);
    }
    trilinearLattice<K>(V, centre_t, CV);
    trilinearLattice<K>(A, centre_t, CA);
    const double rho = elem_density[e];
    const double* sig = elem_stress + 6 * e;
    for (int s = 0; s < K; ++s) {
      for (int r = 0; r < K; ++r) {
        for (int p = 0; p < K; ++p, ++q) {
          const int c0 = p + M * (r + M * s);  // the sub-cell's corner (0, 0, 0)
          constexpr int kOff[8] = {0, 1, M + 1, M, M * M, M * M + 1, M * M + M + 1, M * M + M};
          V4 P[8];
          for (int n = 0; n < 8; ++n) P[n] = LX[c0 + kOff[n]];
          const double vol = hexVolume4(P);
          if (!(vol > 0)) {
            ++counts.bad_volume;
            if (counts.first_bad < 0) counts.first_bad = static_cast<long>(e);
          }
          const int cc = p + K * (r + K * s);
          V4 xs = {0, 0, 0, 0};
          for (int n = 0; n < 8; ++n) xs += P[n];
          store3(sx + 3 * q, 0.125 * xs);
          store3(sv + 3 * q, CV[cc] + v_shift * CA[cc]);
          store3(sa + 3 * q, CA[cc]);
          if (sext) {
            // |mean(+face) - mean(-face)| along each local direction, summed
            const V4 ex = 0.25 * ((P[1] + P[2] + P[5] + P[6]) - (P[0] + P[3] + P[4] + P[7]));
            const V4 ey = 0.25 * ((P[2] + P[3] + P[6] + P[7]) - (P[0] + P[1] + P[4] + P[5]));
            const V4 ez = 0.25 * ((P[4] + P[5] + P[6] + P[7]) - (P[0] + P[1] + P[2] + P[3]));
            store3(sext + 3 * q, abs4(ex) + abs4(ey) + abs4(ez));
          }
          sw[q]   = vol;
          srho[q] = rho;
          for (int mm = 0; mm < 6; ++mm) ssig[6 * q + mm] = sig[mm];
          selem[q] = static_cast<int64_t>(e);
        }
      }
    }
  }
  return q - q_begin;
}
}  // namespace

size_t sampleBody(size_t n_elem, const int64_t* hex8, const uint8_t* alive, const double* x,
                  const double* v, const double* a, const double* elem_stress,
                  const double* elem_density, int k, double v_shift, double* sx, double* sw,
                  double* sv, double* sa, double* srho, double* ssig, int64_t* selem,
                  KernelCounts& counts, double* sext) noexcept {
  return sampleBodyRange(0, n_elem, 0, hex8, alive, x, v, a, elem_stress, elem_density, k,
                         v_shift, sx, sw, sv, sa, srho, ssig, selem, counts, sext);
}

size_t sampleBodyRange(size_t e_begin, size_t e_end, size_t q_begin, const int64_t* hex8,
                       const uint8_t* alive, const double* x, const double* v, const double* a,
                       const double* elem_stress, const double* elem_density, int k,
                       double v_shift, double* sx, double* sw, double* sv, double* sa,
                       double* srho, double* ssig, int64_t* selem, KernelCounts& counts,
                       double* sext) noexcept {
#define CELERIS_SAMPLE_K(K)                                                                    \
  case K:                                                                                      \
    return sampleBodyK<K>(e_begin, e_end, q_begin, hex8, alive, x, v, a, elem_stress,         \
                          elem_density, v_shift, sx, sw, sv, sa, srho, ssig, selem, counts,    \
                          sext)
  switch (k < 1 ? 1 : (k > 8 ? 8 : k)) {
    CELERIS_SAMPLE_K(1);
    CELERIS_SAMPLE_K(2);
    CELERIS_SAMPLE_K(3);
    CELERIS_SAMPLE_K(4);
    CELERIS_SAMPLE_K(5);
    CELERIS_SAMPLE_K(6);
    CELERIS_SAMPLE_K(7);
    default: CELERIS_SAMPLE_K(8);
  }
#undef CELERIS_SAMPLE_K
}

namespace {
constexpr long kMaxSpan = 64;  // cells per direction one sample box may span

/// Per direction the fractions of a sample's box (SampleBox, count > 0) into f[0..count-1].
inline void spanFractions(const SampleBox& b, int d, double* f) {
  const long n = b.count[d];
  const double fm = b.f[1][d];
  if (n <= 9) {
    // the middle cells' by two vector stores (what lies past f[n - 1] is never read)
    const V4 m = {fm, fm, fm, fm};
    store4(f + 1, m), store4(f + 5, m);
  } else {
    for (long i = 1; i + 1 < n; ++i) f[i] = fm;
  }
  f[0] = b.f[0][d];
  if (n > 1) f[n - 1] = b.f[2][d];
}

/// The window's cell box and strides, copied out of the WindowView once per deposit.
struct WindowCells {
  long lo[3], hi[3], sy, sz;
  explicit WindowCells(const WindowView& w)
      : lo{w.lo[0], w.lo[1], w.lo[2]}, hi{w.hi[0], w.hi[1], w.hi[2]}, sy(w.nc[0]),
        sz(w.nc[0] * w.nc[1]) {}
  long cell(long i, long j, long k) const {
    if (i < lo[0] || i >= hi[0] || j < lo[1] || j >= hi[1] || k < lo[2] || k >= hi[2]) return -1;
    return (i - lo[0]) + sy * (j - lo[1]) + sz * (k - lo[2]);
  }
};

/// The box of sample x (extent ext) on the grid, the three directions in the lanes of vectors
/// (each lane the operations of the scalar formulas, in the same order). Per direction the
/// cells [a, b] overlaps, in cell units (what lies beyond the grid's faces folded onto the
/// boundary cell): the part of [a, b] in [i0, i0 + 1] in the first cell (i0 = floor(a), or the
/// clamped 0 > a), [i1, b] in the last (i1 = floor(b), or the clamped n - 1 < b), the whole
/// cell (length exactly 1) in between, each over b - a. Only the last cell can have a zero
/// overlap (b on its lower face): it is left out. A box of more than kMaxSpan cells keeps the
/// first kMaxSpan and is marked lost. The cell indices are exact integers in doubles.
inline void makeBox(const GridGeom& g, const double* x, const double* ext, SampleBox& box) {
  const V4 X = load3(x), H = {g.h[0], g.h[1], g.h[2], 1.0};
  const V4 L = {g.lower[0], g.lower[1], g.lower[2], 0.0};
  const V4 N = {static_cast<double>(g.n[0]), static_cast<double>(g.n[1]),
                static_cast<double>(g.n[2]), 1.0};
  // inside the grid (within 1e-9 of a cell), as locate() tests it; the centre's cell from the same s
  const V4 S = (X - L) / H;
  const V4i in = (S >= -1e-9) & (S <= N + 1e-9);
  box.outside_grid = (in[0] & in[1] & in[2]) ? 0 : 1;
  if (box.outside_grid) {
    // not deposited: only defined values
    box = SampleBox{};
    box.outside_grid = 1;
    return;
  }
  V4 E = load3(ext);
  E = E > 0.0 ? E : 1e-12 * H;
  const V4 A = (X - 0.5 * E - L) / H, B = (X + 0.5 * E - L) / H;
  const V4 zero = {0, 0, 0, 0}, one = {1, 1, 1, 1}, span = V4{} + static_cast<double>(kMaxSpan);
  V4 i0 = floor4(A), i1 = floor4(B);
  i0 = i0 < zero ? zero : (i0 > N ? N : i0);  // past n - 1: no cell (i1 < i0)
  i1 = i1 > N - one ? N - one : i1;
  V4 count = i1 >= i0 ? i1 - i0 + one : zero;
  const V4i cut = count > span;
  count = cut ? span : count;
  const V4 inv_len = one / (B - A);
  const V4 f_single = B > A ? (B - A) * inv_len : zero;
  const V4 f_first  = ((i0 + one) - A) * inv_len;
  const V4 cl = (i0 + count) - one;
  V4 fl = B > cl ? (B - cl) * inv_len : zero;
  const V4i single = count == one, several = count > one;
  V4 f0 = single ? f_single : (several ? f_first : zero);
  count = (single & (f0 == zero)) ? zero : count;
  const V4i drop = several & (fl == zero);
  count = drop ? count - one : count;
  fl = drop ? (count > one ? inv_len : zero) : fl;
  fl = count > one ? fl : zero;
  const V4 fm = count > 2.0 ? inv_len : zero;
  store4(box.f[0], f0), store4(box.f[1], fm), store4(box.f[2], fl);
  // the cell indices (inside the grid: in [-1, n]) to int32; the centre's cell is only which
  // slab counts the sample
  const V4 C = floor4(S);
  for (int d = 0; d < 3; ++d) {
    box.first[d]  = static_cast<int32_t>(i0[d]);
    box.count[d]  = static_cast<int32_t>(count[d]);
    box.centre[d] = static_cast<int32_t>(C[d]);
  }
  box.lost = (cut[0] | cut[1] | cut[2]) ? 1 : 0;
}

/// The cells of a box of NX x ny x NZ cells (NX, NZ at most 2) from local cell c0, all inside
/// the window and the slab: add(c, (fz * fy) * fx), as the general loops of depositSample().
template <int NX, int NZ, typename Add>
[[gnu::always_inline]] inline void depositRows(const WindowCells& w, const SampleBox& box,
                                               long c0, long ny, const double* fy, Add&& add) {
  const double fx[2] = {box.f[0][0], box.f[2][0]}, fz[2] = {box.f[0][2], box.f[2][2]};
  for (int k = 0; k < NZ; ++k) {
    long row = c0 + w.sz * k;
    for (long j = 0; j < ny; ++j, row += w.sy) {
      const double fj = fz[k] * fy[j];
      for (int i = 0; i < NX; ++i) add(row + i, fj * fx[i]);
    }
  }
}

template <typename Add>
[[gnu::always_inline]] inline bool depositSample(const WindowCells& w, const SampleBox& box,
                                                 const DepositSlab* slab, Add&& add) {
  const long first[3] = {box.first[0], box.first[1], box.first[2]};
  const long count[3] = {box.count[0], box.count[1], box.count[2]};
  bool lost = box.lost != 0;
  if (count[0] == 0 || count[1] == 0 || count[2] == 0) return !lost;
  // the common case: a box of at most 2 cells along x and z, inside the window and not cut by
  // the slab (the same cells and products as the general loops below, the x and z loops unrolled)
  if (count[0] <= 2 && count[2] <= 2 && first[0] >= w.lo[0] && first[1] >= w.lo[1] &&
      first[2] >= w.lo[2] && first[0] + count[0] <= w.hi[0] && first[1] + count[1] <= w.hi[1] &&
      first[2] + count[2] <= w.hi[2] &&
      (!slab || (first[slab->axis] >= slab->lo && first[slab->axis] + count[slab->axis] <= slab->hi))) {
    const long c0 = (first[0] - w.lo[0]) + w.sy * (first[1] - w.lo[1]) + w.sz * (first[2] - w.lo[2]);
    double fy[kMaxSpan];
    spanFractions(box, 1, fy);
    switch ((count[0] - 1) + 2 * (count[2] - 1)) {
      case 0: depositRows<1, 1>(w, box, c0, count[1], fy, add); break;
      case 1: depositRows<2, 1>(w, box, c0, count[1], fy, add); break;
      case 2: depositRows<1, 2>(w, box, c0, count[1], fy, add); break;
      default: depositRows<2, 2>(w, box, c0, count[1], fy, add); break;
    }
    return !lost;
  }
  double f[3][kMaxSpan];
  for (int d = 0; d < 3; ++d) spanFractions(box, d, f[d]);
  // the part of the box's cells this call adds to: [b, e) per direction (local to the box)
  long b[3] = {0, 0, 0}, e[3] = {count[0], count[1], count[2]};
  if (slab) {
    const int a = slab->axis;
    b[a] = std::max(0L, slab->lo - first[a]);
    e[a] = std::min(count[a], slab->hi - first[a]);
  }
  // the window must hold the whole stencil (else the cells outside it are skipped and counted)
  bool inside = true;
  for (int d = 0; d < 3; ++d) {
    inside = inside && first[d] >= w.lo[d] && first[d] + count[d] <= w.hi[d];
  }
  if (!inside) {
    for (long k = 0; k < count[2]; ++k)
      for (long j = 0; j < count[1]; ++j)
        for (long i = 0; i < count[0]; ++i) {
          const double fr = f[0][i] * f[1][j] * f[2][k];
          if (fr == 0) continue;
          const long c = w.cell(first[0] + i, first[1] + j, first[2] + k);
          if (c < 0) {
            lost = true;
            continue;
          }
          if (i >= b[0] && i < e[0] && j >= b[1] && j < e[1] && k >= b[2] && k < e[2]) add(c, fr);
        }
    return !lost;
  }
  // every fraction is positive here (the zero ones are left out of the box), so every cell gets
  // its add() (a product that underflowed to 0 adds +-0: no change); the rows along x of one
  // or two cells (a box narrower than a cell) with their loop unrolled
  const long sy = w.sy, sz = w.sz;
  const long c0 = (first[0] - w.lo[0] + b[0]) + sy * (first[1] - w.lo[1]) + sz * (first[2] - w.lo[2]);
  const double* fx = f[0] + b[0];
  auto rows = [&](auto nx) __attribute__((always_inline)) {
    for (long k = b[2]; k < e[2]; ++k) {
      const double fk = f[2][k];
      for (long j = b[1]; j < e[1]; ++j) {
        const double fj = fk * f[1][j];
        const long row = c0 + sy * j + sz * k;
        for (long i = 0; i < nx; ++i) add(row + i, fj * fx[i]);
      }
    }
  };
  const long nx = e[0] - b[0];
  if (nx == 1) {
    rows(std::integral_constant<long, 1>{});
  } else if (nx == 2) {
    rows(std::integral_constant<long, 2>{});
  } else {
    rows(nx);
  }
  return !lost;
}

/// f(first cell of the row, i0, i1, j, k) for every row (j, k) of the window's cells in the slab
/// (all of them without one), the row's cells [i0, i1) in the slab.
template <typename F>
inline void forSlabRows(const WindowView& w, const DepositSlab* slab, F&& f) {
  long lo[3] = {0, 0, 0}, hi[3] = {w.nc[0], w.nc[1], w.nc[2]};
  if (slab) {
    const int a = slab->axis;
    lo[a] = std::clamp(slab->lo - w.lo[a], 0L, w.nc[a]);
    hi[a] = std::clamp(slab->hi - w.lo[a], lo[a], w.nc[a]);
  }
  for (long k = lo[2]; k < hi[2]; ++k)
    for (long j = lo[1]; j < hi[1]; ++j) f(w.nc[0] * (j + w.nc[1] * k), lo[0], hi[0], j, k);
}

/// f(local cell) for every cell of the window in the slab (all of them without one), and of
/// the window-local box [blo, bhi) when given.
template <typename F>
inline void forSlabCells(const WindowView& w, const DepositSlab* slab, F&& f,
                         const long* blo = nullptr, const long* bhi = nullptr) {
  long lo[3] = {0, 0, 0}, hi[3] = {w.nc[0], w.nc[1], w.nc[2]};
  if (slab) {
    const int a = slab->axis;
    lo[a] = std::clamp(slab->lo - w.lo[a], 0L, w.nc[a]);
    hi[a] = std::clamp(slab->hi - w.lo[a], lo[a], w.nc[a]);
  }
  if (blo) {
    for (int d = 0; d < 3; ++d) lo[d] = std::max(lo[d], blo[d]), hi[d] = std::min(hi[d], bhi[d]);
  }
  for (long k = lo[2]; k < hi[2]; ++k)
    for (long j = lo[1]; j < hi[1]; ++j) {
      const long row = w.nc[0] * (j + w.nc[1] * k);
      for (long i = lo[0]; i < hi[0]; ++i) f(row + i);
    }
}
}  // namespace

void indicator(const GridGeom& g, WindowView& w, size_t ns, const double* sx, const double* sw,
               KernelCounts& counts, const double* sext) noexcept {
  const long nc = w.cells();
  for (long c = 0; c < nc; ++c) {
    w.art_volume[c] = 0;
    w.real_state[c] = 0;
  }
  for (size_t q = 0; q < ns; ++q) {
    long cell[3];
    double N[8], dN[24];
    if (!locate(g, sx + 3 * q, cell, N, dN)) {
      ++counts.outside_grid;
      if (counts.first_bad < 0) counts.first_bad = static_cast<long>(q);
      continue;
    }
    bool ok = true;
    if (!sext) {
      const long c = w.cell(cell[0], cell[1], cell[2]);
      if (c < 0) {
        ok = false;
      } else {
        w.art_volume[c] += sw[q];
      }
    } else {
      const double wq = sw[q];
      SampleBox box;
      makeBox(g, sx + 3 * q, sext + 3 * q, box);
      ok = depositSample(WindowCells(w), box, nullptr,
                         [&](long c, double f) { w.art_volume[c] += f * wq; });
    }
    if (!ok) {
      ++counts.outside_window;
      if (counts.first_bad < 0) counts.first_bad = static_cast<long>(q);
    }
  }
  const double cell_volume = g.h[0] * g.h[1] * g.h[2];
  for (long c = 0; c < nc; ++c) {
    const double f = w.art_volume[c] / cell_volume;
    w.fraction[c]  = f > 1 ? 1 : f;
  }
}

void depositBody(const GridGeom& g, WindowView& w, size_t ns, const double* sx, const double* sw,
                 const double* sv, const double* sa, const double* srho, const double* ssig,
                 const double* sext, KernelCounts& counts) noexcept {
  depositBodySlab(g, w, ns, sx, sw, sv, sa, srho, ssig, sext, nullptr, counts);
}

namespace {
/// depositBodySlab() with the sample boxes from box_of(q, scratch) (a SampleBox&).
/// With `touched` (window-local [lo, hi) of every cell the samples can reach: tlo, thi), only
/// those cells' deposits are zeroed and read: every other cell's artificial volume is 0, and no
/// kernel reads the deposit of a cell without artificial volume (couplingForceCells()).
/// Sample q's contributions in the lanes of DepositLane: mass, momentum, inertial force (rho a),
/// stress integral and volume (a cell of overlap f gets f times them: four vector
/// multiply-adds).
[[gnu::always_inline]] inline void sampleLanes(size_t q, const double* __restrict sw,
                                               const double* __restrict sv,
                                               const double* __restrict sa,
                                               const double* __restrict srho,
                                               const double* __restrict ssig, V4* lanes) {
  const double wq = sw[q], mq = sw[q] * srho[q];
  const double* v = sv + 3 * q;
  const double* a = sa + 3 * q;
  const double* sg = ssig + 6 * q;
  lanes[0] = V4{mq, mq * v[0], mq * v[1], mq * v[2]};
  lanes[1] = V4{mq * a[0], mq * a[1], mq * a[2], wq * sg[0]};
  lanes[2] = V4{wq * sg[1], wq * sg[2], wq * sg[3], wq * sg[4]};
  lanes[3] = V4{wq * sg[5], wq, 0.0, 0.0};
}

/// With kVolume, the artificial volumes alone (added straight into w.art_volume, the same adds
/// in the same order as the deposit's volume lane: the same bits), the deposit left as it was.
template <bool kVolume = false, typename BoxOf>
inline void depositSlab(const GridGeom& g, WindowView& w, size_t ns, const double* __restrict sw,
                        const double* __restrict sv, const double* __restrict sa,
                        const double* __restrict srho, const double* __restrict ssig,
                        const DepositSlab* slab, KernelCounts& counts, BoxOf&& box_of,
                        const long* tlo = nullptr, const long* thi = nullptr) {
  forSlabCells(w, slab, [&](long c) { w.real_state[c] = 0; });
  if constexpr (kVolume) {
    forSlabCells(w, slab, [&](long c) { w.art_volume[c] = 0; }, tlo, thi);
  } else {
    forSlabCells(
        w, slab,
        [&](long c) {
          for (int i = 0; i < kDepLanes; ++i) w.deposit[kDepLanes * c + i] = 0;
        },
        tlo, thi);
  }
  // the slab counts the samples whose centre cell, clamped to the window, it holds (the first
  // slab those outside the grid)
  const bool first_slab = !slab || slab->lo <= w.lo[slab->axis];
  const int ax = slab ? slab->axis : 0;
  const long own_lo = slab ? slab->lo : 0, own_hi = slab ? slab->hi : 0;
  double* __restrict dep = w.deposit;
  const WindowCells wc(w);
  SampleBox scratch;
  for (size_t q = 0; q < ns; ++q) {
    const SampleBox& box = box_of(q, scratch);
    if (box.outside_grid) {
      if (!first_slab) continue;
      ++counts.outside_grid;
      if (counts.first_bad < 0) counts.first_bad = static_cast<long>(q);
      continue;
    }
    bool counted = true;
    if (slab) {
      const long ci = clampl(box.centre[ax], wc.lo[ax], wc.hi[ax] - 1);
      counted = ci >= own_lo && ci < own_hi;
      // a sample not counted here and with no cell in the slab has nothing to do here
      if (!counted && (box.first[ax] >= own_hi || box.first[ax] + box.count[ax] <= own_lo)) continue;
    }
    if constexpr (kVolume) {
      const double wq = sw[q];
      double* __restrict av = w.art_volume;
      auto add = [&](long c, double f) __attribute__((always_inline)) { av[c] = av[c] + f * wq; };
      if (!depositSample(wc, box, slab, add) && counted) {
        ++counts.outside_window;
        if (counts.first_bad < 0) counts.first_bad = static_cast<long>(q);
      }
      continue;
    }
    // the sample's contributions, formed once; each overlapped cell gets f times them
    V4 lanes[4];
    sampleLanes(q, sw, sv, sa, srho, ssig, lanes);
    auto add = [&](long c, double f) __attribute__((always_inline)) {
      double* d = dep + kDepLanes * c;
      for (int i = 0; i < 4; ++i) store4(d + 4 * i, load4(d + 4 * i) + f * lanes[i]);
    };
    const bool ok = depositSample(wc, box, slab, add);
    if (!ok && counted) {
      ++counts.outside_window;
      if (counts.first_bad < 0) counts.first_bad = static_cast<long>(q);
    }
  }
  const double cell_volume = g.h[0] * g.h[1] * g.h[2];
  // +0 where no sample reaches (the bits of 0 / cell_volume, clamped), each cell written once
  const long all_lo[3] = {0, 0, 0}, all_hi[3] = {w.nc[0], w.nc[1], w.nc[2]};
  const long* blo = tlo ? tlo : all_lo;
  const long* bhi = tlo ? thi : all_hi;
  forSlabRows(w, slab, [&](long row, long i0, long i1, long j, long k) {
    const bool in = j >= blo[1] && j < bhi[1] && k >= blo[2] && k < bhi[2];
    const long a = in ? std::clamp(blo[0], i0, i1) : i1, b = in ? std::clamp(bhi[0], a, i1) : i1;
    for (long i = i0; i < a; ++i) w.art_volume[row + i] = 0, w.fraction[row + i] = 0;
    for (long i = a; i < b; ++i) {
      const long c    = row + i;
      if constexpr (!kVolume) w.art_volume[c] = w.deposit[kDepLanes * c + kDepVolume];
      const double f  = w.art_volume[c] / cell_volume;
      w.fraction[c]   = f > 1 ? 1 : f;
    }
    for (long i = b; i < i1; ++i) w.art_volume[row + i] = 0, w.fraction[row + i] = 0;
  });
}
}  // namespace

void SampleReach::add(const SampleBox& b) noexcept {
  if (b.outside_grid) return;
  for (int d = 0; d < 3; ++d) {
    first[d] = std::min(first[d], b.first[d]);
    end[d]   = std::max(end[d], b.first[d] + b.count[d]);
  }
}

void SampleReach::merge(const SampleReach& o) noexcept {
  for (int d = 0; d < 3; ++d) first[d] = std::min(first[d], o.first[d]), end[d] = std::max(end[d], o.end[d]);
}

void sampleBoxes(const GridGeom& g, size_t q_begin, size_t q_end, const double* sx,
                 const double* sext, SampleBox* box, SampleReach* reach) noexcept {
  if (!reach) {
    for (size_t q = q_begin; q < q_end; ++q) makeBox(g, sx + 3 * q, sext + 3 * q, box[q]);
    return;
  }
  SampleReach r = *reach;  // (in registers while the boxes are made)
  for (size_t q = q_begin; q < q_end; ++q) {
    makeBox(g, sx + 3 * q, sext + 3 * q, box[q]);
    r.add(box[q]);
  }
  *reach = r;
}

void depositBodySlab(const GridGeom& g, WindowView& w, size_t ns, const double* sx,
                     const double* sw, const double* sv, const double* sa, const double* srho,
                     const double* ssig, const double* sext, const DepositSlab* slab,
                     KernelCounts& counts) noexcept {
  depositSlab(g, w, ns, sw, sv, sa, srho, ssig, slab, counts,
              [&](size_t q, SampleBox& b) -> const SampleBox& {
                makeBox(g, sx + 3 * q, sext + 3 * q, b);
                return b;
              });
}

namespace {
/// The window-local box [lo, hi) of the cells the samples' boxes reach (`reach` of all ns
/// boxes; null: found here), a superset of those they add to.
void reachBox(const WindowView& w, size_t ns, const SampleBox* box, const SampleReach* reach,
              long* lo, long* hi) {
  SampleReach found;
  if (!reach) {
    for (size_t q = 0; q < ns; ++q) found.add(box[q]);
    reach = &found;
  }
  for (int d = 0; d < 3; ++d) {
    lo[d] = std::clamp(static_cast<long>(reach->first[d]) - w.lo[d], 0L, w.nc[d]);
    hi[d] = std::clamp(static_cast<long>(reach->end[d]) - w.lo[d], lo[d], w.nc[d]);
  }
}
}  // namespace

void depositBoxesSlab(const GridGeom& g, WindowView& w, size_t ns, const SampleBox* box,
                      const double* sw, const double* sv, const double* sa, const double* srho,
                      const double* ssig, const DepositSlab* slab, KernelCounts& counts,
                      const SampleReach* reach) noexcept {
  long lo[3], hi[3];
  reachBox(w, ns, box, reach, lo, hi);
  depositSlab(
      g, w, ns, sw, sv, sa, srho, ssig, slab, counts,
      [&](size_t q, SampleBox&) -> const SampleBox& { return box[q]; }, lo, hi);
}

void depositVolumeSlab(const GridGeom& g, WindowView& w, size_t ns, const SampleBox* box,
                       const double* sw, const DepositSlab* slab, KernelCounts& counts,
                       const SampleReach* reach) noexcept {
  long lo[3], hi[3];
  reachBox(w, ns, box, reach, lo, hi);
  depositSlab<true>(
      g, w, ns, sw, nullptr, nullptr, nullptr, nullptr, slab, counts,
      [&](size_t q, SampleBox&) -> const SampleBox& { return box[q]; }, lo, hi);
}

long pinNeededCells(const WindowView& w, const double* weight, uint8_t* need, long k_begin,
                    long k_end, long* covered) noexcept {
  const long nx = w.nc[0], ny = w.nc[1];
  const long sy = w.nn[0], sz = w.nn[0] * w.nn[1];
  long count = 0, cov = 0;
  for (long k = std::max(0L, k_begin); k < std::min(k_end, w.nc[2]); ++k) {
    for (long j = 0; j < ny; ++j) {
      const long crow = nx * (j + ny * k), nrow = sy * j + sz * k;
      // whether all 8 nodes of each cell of the row have weight 1, from its 4 node rows,
      // branch-free (vector lanes)
      const double* __restrict r0 = weight + nrow;
      const double* __restrict r1 = r0 + sy;
      const double* __restrict r2 = r0 + sz;
      const double* __restrict r3 = r2 + sy;
      const double* __restrict av = w.art_volume + crow;
      uint8_t* __restrict nc = need + crow;
      long row = 0, row_covered = 0;
      for (long i = 0; i < nx; ++i) {
        const bool pinned = (r0[i] == 1.0) & (r0[i + 1] == 1.0) & (r1[i] == 1.0) &
                            (r1[i + 1] == 1.0) & (r2[i] == 1.0) & (r2[i + 1] == 1.0) &
                            (r3[i] == 1.0) & (r3[i + 1] == 1.0);
        const bool body = av[i] != 0;
        const bool on = body & !pinned;
        nc[i] = on;
        row += on;
        row_covered += body;
      }
      count += row;
      cov += row_covered;
    }
  }
  if (covered) *covered = cov;
  return count;
}

void depositNeededSlab(WindowView& w, size_t ns, const SampleBox* box,
                       const double* sw, const double* sv, const double* sa, const double* srho,
                       const double* ssig, const DepositSlab* slab, const uint8_t* need,
                       uint8_t* planes) noexcept {
  double* __restrict dep = w.deposit;
  const WindowCells wc(w);
  long slo[3] = {0, 0, 0}, shi[3] = {w.nc[0], w.nc[1], w.nc[2]};  // the slab, window-local
  if (slab) {
    slo[slab->axis] = std::clamp(slab->lo - w.lo[slab->axis], 0L, w.nc[slab->axis]);
    shi[slab->axis] = std::clamp(slab->hi - w.lo[slab->axis], slo[slab->axis], w.nc[slab->axis]);
  }
  // the needed cells' lanes zeroed, and per direction the cell planes of the slab holding one
  // (a sample whose box misses them in some direction has nothing to add: most, on the seed)
  uint8_t* px = planes;
  uint8_t* py = px + w.nc[0];
  uint8_t* pz = py + w.nc[1];
  std::fill(planes, planes + w.nc[0] + w.nc[1] + w.nc[2], uint8_t{0});
  for (long k = slo[2]; k < shi[2]; ++k)
    for (long j = slo[1]; j < shi[1]; ++j) {
      const long row = w.nc[0] * (j + w.nc[1] * k);
      const uint8_t* r = need + row;
      uint8_t any = 0;
      for (long i = slo[0]; i < shi[0]; ++i) px[i] |= r[i], any |= r[i];
      if (!any) continue;
      py[j] = pz[k] = 1;
      for (long i = slo[0]; i < shi[0]; ++i) {
        if (!r[i]) continue;
        for (int l = 0; l < kDepLanes; ++l) dep[kDepLanes * (row + i) + l] = 0;
      }
    }
  auto anyIn = [](const uint8_t* p, long a, long e) {
    uint8_t any = 0;
    for (long i = a; i < e; ++i) any |= p[i];
    return any != 0;
  };
  for (size_t q = 0; q < ns; ++q) {
    const SampleBox& b = box[q];
    if (b.outside_grid) continue;
    // the needed cells in the box (clipped to the window and the slab): none, nothing to add
    long a[3], e[3];
    bool empty = false;
    for (int d = 0; d < 3; ++d) {
      a[d] = std::max(static_cast<long>(b.first[d]) - w.lo[d], slo[d]);
      e[d] = std::min(static_cast<long>(b.first[d]) + b.count[d] - w.lo[d], shi[d]);
      empty = empty || e[d] <= a[d];
    }
    if (empty || !anyIn(px, a[0], e[0]) || !anyIn(py, a[1], e[1]) || !anyIn(pz, a[2], e[2])) {
      continue;
    }
    uint8_t any = 0;  // a needed cell in the box (its rows along x, OR-ed)
    for (long k = a[2]; k < e[2]; ++k)
      for (long j = a[1]; j < e[1]; ++j) {
        const uint8_t* r = need + w.nc[0] * (j + w.nc[1] * k);
        for (long i = a[0]; i < e[0]; ++i) any |= r[i];
      }
    if (!any) continue;
    // depositSlab()'s lanes and adds, into the needed cells only
    V4 lanes[4];
    sampleLanes(q, sw, sv, sa, srho, ssig, lanes);
    auto add = [&](long c, double f) __attribute__((always_inline)) {
      if (!need[c]) return;
      double* d = dep + kDepLanes * c;
      for (int i = 0; i < 4; ++i) store4(d + 4 * i, load4(d + 4 * i) + f * lanes[i]);
    };
    depositSample(wc, b, slab, add);
  }
}

namespace {
/// artificial_stress: exclude — the excluded fraction of window cell (i, j, k)
/// (core/artificial_stress.hpp), with the face neighbours inside the window (outside the grid
/// the background mirrors or copies the cell; the window's other edges are never covered).
inline double excludedFraction(const WindowView& w, long i, long j, long k) {
  const long c = i + w.nc[0] * (j + w.nc[1] * k);
  const long ii[3] = {i, j, k};
  const long st[3] = {1, w.nc[0], w.nc[0] * w.nc[1]};
  double nb[6];
  int n = 0;
  for (int d = 0; d < 3; ++d) {
    if (ii[d] > 0) nb[n++] = w.fraction[c - st[d]];
    if (ii[d] + 1 < w.nc[d]) nb[n++] = w.fraction[c + st[d]];
  }
  return excludedArtificialFraction(w.fraction[c], nb, n);
}
}  // namespace

void couplingForceCells(const GridGeom& g, WindowView& w, double dt, double v_shift,
                        const double* inertia_weight, bool background_stress,
                        const uint8_t* need) noexcept {
  couplingForceCellsLayers(g, w, dt, v_shift, 0, w.nc[2], nullptr, inertia_weight,
                           background_stress, need);
}

namespace {
/// couplingForceCells() on the cells of layer k; with Buffered, their contributions to the
/// layer's bottom nodes go to `bottom` instead (couplingForceCellsLayers()); with Weighted, each
/// node's share of the inertial term times inertia_weight[node].
template <bool Buffered, bool Weighted>
inline void forceCellsLayer(const GridGeom& g, WindowView& w, double inv_dt, double v_shift,
                            long k, double* __restrict bottom,
                            const double* __restrict inertia_weight, bool background_stress,
                            const uint8_t* __restrict need) {
  const long sy = w.nn[0], sz = w.nn[0] * w.nn[1];
  const double cell_volume = g.h[0] * g.h[1] * g.h[2];
  // one-point rule at the centre of a box cell: N_i = 1/8, grad N_i = (+-1/(4 hx), ...)
  const double gx = 0.25 / g.h[0], gy = 0.25 / g.h[1], gz = 0.25 / g.h[2];
  const double* __restrict art_volume = w.art_volume;
  const double* __restrict deposit    = w.deposit;
  const double* __restrict stress     = w.cell_stress;
  const double* __restrict density    = w.cell_density;
  const double* __restrict velocity   = w.node_velocity;
  double* __restrict node_force       = w.node_force;
  double* __restrict node_dmass       = w.node_dmass;
  for (long j = 0; j < w.nc[1]; ++j) {
    const long crow = w.nc[0] * (j + w.nc[1] * k), nrow = sy * j + sz * k;
    for (long i = 0; i < w.nc[0]; ++i) {
      const long c = crow + i;
      if constexpr (Weighted) {
        if (need && !need[c]) {  // pinNeededCells()'s rule, below; runs of 8 left out at once
          long next = i + 1;
          uint64_t word;
          while (next + 8 <= w.nc[0] && (std::memcpy(&word, need + crow + next, 8), word == 0)) {
            next += 8;
          }
          i = next - 1;
          continue;
        }
      }
      const double va = art_volume[c];
      if (va == 0) continue;
      const long n0 = nrow + i;
      const long nd[8] = {n0, n0 + 1, n0 + sy, n0 + sy + 1, n0 + sz, n0 + sz + 1,
                          n0 + sz + sy, n0 + sz + sy + 1};
      // the background velocity at the centre: the 8 nodes' sum (from +0, in node order) times
      // 1/8, which is the sum of the 8 terms v/8 to the bit (a power-of-two scaling is exact)
      V4 sum = {0, 0, 0, 0};
      for (int a = 0; a < 8; ++a) sum += loadXyz(velocity + 3 * nd[a]);
      const V4 ve = 0.125 * sum;
      const double* dep = deposit + kDepLanes * c;
      const double M    = dep[kDepMass];
      // momentum and inertial force (x y z; lane 3 holds a neighbouring lane, never stored)
      const V4 P = load4(dep + kDepMomentum), Q = load4(dep + kDepForce);
      V4 in4 = 0.125 * (((P + v_shift * Q) - ve * M) * inv_dt - Q);
      in4[3] = 0.0;
      double ds[6];
      const double vs =
          background_stress ? va : va - cell_volume * excludedFraction(w, i, j, k);
      for (int m = 0; m < 6; ++m) ds[m] = vs * stress[6 * c + m] - dep[kDepStress + m];
      const double dm = 0.125 * (M - va * density[c]);
      // node a gets inertia + grad N_a . ds, grad N_a = (+-gx, +-gy, +-gz): the three columns
      // of ds (symmetric) times the gradient's components, as vectors (x y z, 0), added in the
      // order x, y, z (unweighted: the 2 + 4 + 8 partial sums shared by the nodes)
      const V4 colx = {gx * ds[0], gx * ds[3], gx * ds[5], 0.0};  // xx xy zx
      const V4 coly = {gy * ds[3], gy * ds[1], gy * ds[4], 0.0};  // xy yy yz
      const V4 colz = {gz * ds[5], gz * ds[4], gz * ds[2], 0.0};  // zx yz zz
      V4 f4[8];
      double dma[8];  // per node (Weighted: 0 at a pinned node)
      if constexpr (Weighted) {
        // with `need`, a pinned node (weight 1) gets +0: the background imposes its velocity
        const bool leave_pinned = need != nullptr;
        for (int a = 0; a < 8; ++a) {
          const double wa = inertia_weight[nd[a]];
          const V4 ia = in4 * wa;
          const V4 fa = ia + ((a & 1) ? colx : -colx) + (((a >> 1) & 1) ? coly : -coly) +
                        (((a >> 2) & 1) ? colz : -colz);
          const bool pinned = leave_pinned && wa == 1.0;
          f4[a]  = pinned ? V4{0, 0, 0, 0} : fa;
          dma[a] = pinned ? 0.0 : dm;
        }
      } else {
        for (int a = 0; a < 8; ++a) dma[a] = dm;
        const V4 x0 = in4 + -colx, x1 = in4 + colx;
        const V4 y0 = x0 + -coly, y1 = x1 + -coly, y2 = x0 + coly, y3 = x1 + coly;
        f4[0] = y0 + -colz, f4[1] = y1 + -colz, f4[2] = y2 + -colz, f4[3] = y3 + -colz;
        f4[4] = y0 + colz, f4[5] = y1 + colz, f4[6] = y2 + colz, f4[7] = y3 + colz;
      }
      // the nodes in pairs along x (a, a + 1: 6 doubles of force, 2 of mass change in a row)
      for (int a = 0; a < 8; a += 2) {
        const V2 dm2 = {dma[a], dma[a + 1]};
        if (Buffered && a < 4) {
          for (int b = a; b < a + 2; ++b) {
            V4 out = f4[b];
            out[3] = dma[b];
            store4(bottom + 4 * (4 * (i + w.nc[0] * j) + b), out);
          }
          continue;
        }
        double* nf = node_force + 3 * nd[a];
        const V4 lo4 = __builtin_shuffle(f4[a], f4[a + 1], V4i{0, 1, 2, 4});
        const V2 hi2 = {f4[a + 1][1], f4[a + 1][2]};
        store4(nf, load4(nf) + lo4);
        store2(nf + 4, load2(nf + 4) + hi2);
        store2(node_dmass + nd[a], load2(node_dmass + nd[a]) + dm2);
      }
    }
  }
}
}  // namespace

void couplingForceCellsLayers(const GridGeom& g, WindowView& w, double dt, double v_shift,
                              long k_begin, long k_end, double* bottom,
                              const double* inertia_weight, bool background_stress,
                              const uint8_t* need) noexcept {
  const long sz = w.nn[0] * w.nn[1];
  // this call's node layers: [k_begin, k_end] for the first layers, else (k_begin, k_end]
  // (node layer k_begin belongs to the call below, which ran the cells under it)
  const long n0 = (k_begin == 0 ? 0 : k_begin + 1) * sz, n1 = (k_end + 1) * sz;
  if (!w.force_zeroed) {
    std::fill(w.node_force + 3 * n0, w.node_force + 3 * n1, 0.0);
    std::fill(w.node_dmass + n0, w.node_dmass + n1, 0.0);
  }
  const double inv_dt = 1.0 / dt;
  for (long k = k_begin; k < k_end; ++k) {
    // node layer k_begin is the call below's: kept for couplingForceCellsBottom()
    const bool buffered = bottom && k == k_begin && k_begin > 0;
    if (buffered) {
      if (inertia_weight) {
        forceCellsLayer<true, true>(g, w, inv_dt, v_shift, k, bottom, inertia_weight,
                                    background_stress, need);
      } else {
        forceCellsLayer<true, false>(g, w, inv_dt, v_shift, k, bottom, nullptr,
                                     background_stress, nullptr);
      }
    } else if (inertia_weight) {
      forceCellsLayer<false, true>(g, w, inv_dt, v_shift, k, nullptr, inertia_weight,
                                   background_stress, need);
    } else {
      forceCellsLayer<false, false>(g, w, inv_dt, v_shift, k, nullptr, nullptr,
                                    background_stress, nullptr);
    }
  }
}

void couplingForceCellsBottom(WindowView& w, long k, const double* bottom,
                              const double* inertia_weight, const uint8_t* need) noexcept {
  const long sy = w.nn[0], sz = w.nn[0] * w.nn[1];
  for (long j = 0; j < w.nc[1]; ++j) {
    for (long i = 0; i < w.nc[0]; ++i) {
      const long c = i + w.nc[0] * (j + w.nc[1] * k);
      if (inertia_weight && need && !need[c]) continue;  // left out: nothing kept for it
      if (w.art_volume[c] == 0) continue;
      const long n0 = i + sy * j + sz * k;
      const long nd[4] = {n0, n0 + 1, n0 + sy, n0 + sy + 1};
      for (int a = 0; a < 4; ++a) {
        const double* b = bottom + 4 * (4 * (i + w.nc[0] * j) + a);
        double* nf = w.node_force + 3 * nd[a];
        for (int kq = 0; kq < 3; ++kq) nf[kq] += b[kq];
        w.node_dmass[nd[a]] += b[3];
      }
    }
  }
}

const double* realStress(const GridGeom& g, WindowView& w, long c, int radius,
                         KernelCounts& counts) noexcept {
  if (w.fraction[c] <= 0.5) return w.cell_stress + 6 * c;
  if (w.real_state[c]) return w.real_stress + 6 * c;
  const long ci = c % w.nc[0], cj = (c / w.nc[0]) % w.nc[1], ck = c / (w.nc[0] * w.nc[1]);
  const double hmin = std::fmin(g.h[0], std::fmin(g.h[1], g.h[2]));
  double best = INFINITY, sum[6] = {0, 0, 0, 0, 0, 0};
  long found = 0;
  int limit = radius;
  for (int r = 1; r <= limit; ++r) {
    for (long dk = -r; dk <= r; ++dk) {
      for (long dj = -r; dj <= r; ++dj) {
        for (long di = -r; di <= r; ++di) {
          if (std::labs(di) != r && std::labs(dj) != r && std::labs(dk) != r) continue;
          const long i = ci + di, j = cj + dj, kk = ck + dk;
          if (i < 0 || j < 0 || kk < 0 || i >= w.nc[0] || j >= w.nc[1] || kk >= w.nc[2]) continue;
          const long o = i + w.nc[0] * (j + w.nc[1] * kk);
          if (w.fraction[o] > 0.5) continue;
          const double d2 = (di * g.h[0]) * (di * g.h[0]) + (dj * g.h[1]) * (dj * g.h[1]) +
                            (dk * g.h[2]) * (dk * g.h[2]);
          if (d2 < best * (1 - 1e-9)) {
            best  = d2;
            found = 0;
            for (int m = 0; m < 6; ++m) sum[m] = 0;
          }
          if (d2 <= best * (1 + 1e-9)) {
            ++found;
            // linear extrapolation from the real side: o and the next cell beyond it, o2
            const long i2 = i + di, j2 = j + dj, k2 = kk + dk;
            long o2 = -1;
            if (i2 >= 0 && j2 >= 0 && k2 >= 0 && i2 < w.nc[0] && j2 < w.nc[1] && k2 < w.nc[2]) {
              o2 = i2 + w.nc[0] * (j2 + w.nc[1] * k2);
              if (w.fraction[o2] > 0.5) o2 = -1;
            }
            for (int m = 0; m < 6; ++m) {
              const double so = w.cell_stress[6 * o + m];
              sum[m] += o2 >= 0 ? 2.0 * so - w.cell_stress[6 * o2 + m] : so;
            }
          }
        }
      }
    }
    if (found && limit == radius) {
      // a nearer cell can still sit in a further shell when cells are not cubes
      const int reach = static_cast<int>(std::ceil(std::sqrt(best) / hmin));
      limit           = reach < radius ? reach : radius;
      if (limit < r) limit = r;
    }
  }
  double* out = w.real_stress + 6 * c;
  if (found) {
    for (int m = 0; m < 6; ++m) out[m] = sum[m] / static_cast<double>(found);
  } else {
    ++counts.no_real_cell;
    for (int m = 0; m < 6; ++m) out[m] = w.cell_stress[6 * c + m];
  }
  w.real_state[c] = 1;
  return out;
}

namespace {
/// Grid coordinates without divisions: the kernels below locate ~10^5 points per step.
struct CellUnits {
  double lower[3], inv_h[3], n[3];
  long cells[3];
  explicit CellUnits(const GridGeom& g) {
    for (int d = 0; d < 3; ++d) {
      lower[d] = g.lower[d];
      inv_h[d] = 1.0 / g.h[d];
      n[d]     = static_cast<double>(g.n[d]);
      cells[d] = g.n[d];
    }
  }
  /// x in cell units along d, and whether it lies on the grid (within 1e-9 of a cell).
  double units(const double* x, int d, bool& inside) const {
    const double s = (x[d] - lower[d]) * inv_h[d];
    inside = inside & (s >= -1e-9) & (s <= n[d] + 1e-9);  // no branches
    return s;
  }
};

/// The stress a cell contributes to the interpolation: its own when mostly real, else the
/// substitute of realStress() (memoised per deposit).
inline const double* interpolationStress(const GridGeom& g, WindowView& w, long c,
                                         KernelCounts& counts) {
  return w.fraction[c] <= 0.5 ? w.cell_stress + 6 * c : realStress(g, w, c, 4, counts);
}

/// sigma = sum_c wgt[c] sigma_c over the 8 corner cells of an interpolation stencil. When every
/// corner is mostly real (`all_real`, the common case away from the body's interior) the cells'
/// own stresses in 8 x 6 multiply-adds in two vector registers (xx yy zz xy | yz zx); else each
/// corner's interpolationStress(), skipping corners of zero weight.
inline void cornerStress(const GridGeom& g, WindowView& w, const long* cell, const double* wgt,
                         bool all_real, double* sigma, KernelCounts& counts) {
  if (all_real) {
    V4 lo = {0, 0, 0, 0};
    V2 hi = {0, 0};
    for (int c = 0; c < 8; ++c) {
      const double* sc = w.cell_stress + 6 * cell[c];
      lo += wgt[c] * load4(sc);
      hi += wgt[c] * load2(sc + 4);
    }
    std::memcpy(sigma, &lo, sizeof lo);
    std::memcpy(sigma + 4, &hi, sizeof hi);
    return;
  }
  for (int m = 0; m < 6; ++m) sigma[m] = 0;
  for (int c = 0; c < 8; ++c) {
    if (wgt[c] == 0) continue;
    const double* sc = interpolationStress(g, w, cell[c], counts);
    for (int m = 0; m < 6; ++m) sigma[m] += wgt[c] * sc[m];
  }
}

/// interpolateStress() on precomputed cell units: the 8 cell centres around x (clamped at the
/// grid's faces, where the boundary cell's value holds out to the face) and their trilinear
/// weights; a centre of zero weight is neither read nor required to lie in the window.
inline bool stressAt(const GridGeom& g, const CellUnits& u, WindowView& w, const double* x,
                     double* sigma, KernelCounts& counts) {
  double s[3];
  bool inside = true;
  for (int d = 0; d < 3; ++d) s[d] = u.units(x, d, inside);
  if (!inside) {
    ++counts.outside_grid;
    return false;
  }
  long base = 0, off[3];
  double wt[3][2];
  const long stride[3] = {1, w.nc[0], w.nc[0] * w.nc[1]};
  for (int d = 0; d < 3; ++d) {
    const double sc = s[d] - 0.5;  // in units of cell centres
    const double fl = std::floor(sc);
    long i        = static_cast<long>(fl);
    double f      = sc - fl;  // weight of centre i + 1
    if (i < 0) {
      i = 0, f = 0;  // within half a cell of the lower face: the boundary cell's value
    } else if (i >= u.cells[d] - 1) {
      i = u.cells[d] - 1, f = 0;  // within half a cell of the upper face
    } else if (f == 1) {
      i += 1, f = 0;  // sc a hair below an integer: all weight on centre i + 1
    }
    // the centres used must lie in the data window (centre i + 1 only with a non-zero weight)
    const long li = i - w.lo[d];
    if (li < 0 || li >= w.nc[d] - (f != 0 ? 1 : 0)) {
      ++counts.outside_window;
      return false;
    }
    wt[d][0] = 1 - f;
    wt[d][1] = f;
    base += li * stride[d];
    // a centre of zero weight is aliased to the used one (read, multiplied by 0), so that all
    // 8 reads stay in the window and the common case below has no branches
    off[d] = f != 0 ? stride[d] : 0;
  }
  long cell[8];
  double wgt[8];
  for (int c = 0; c < 8; ++c) {
    const int b0 = c & 1, b1 = (c >> 1) & 1, b2 = c >> 2;
    wgt[c]  = wt[0][b0] * wt[1][b1] * wt[2][b2];
    cell[c] = base + b0 * off[0] + b1 * off[1] + b2 * off[2];
  }
  bool all_real = true;
  for (int c = 0; c < 8; ++c) all_real = all_real && w.fraction[cell[c]] <= 0.5;
  cornerStress(g, w, cell, wgt, all_real, sigma, counts);
  return true;
}

/// The 8 cell centres of the last interior stencil stressAtCached() used (neighbouring Gauss
/// points, of one face and of the next, mostly share it): located and checked once.
struct StencilCache {
  long i[3]     = {-2, -2, -2};  ///< global index of the lower centres (-2: none yet)
  long cell[8]  = {};            ///< their local window indices, x fastest
  bool all_real = false;         ///< every one of them mostly real (fraction <= 0.5)
};

/// stressAt() through the cache: when x falls between the same centres as the previous point
/// (and they are interior to the grid and the window) only the weights are new; other points
/// (near the grid's faces or the window's edges) take the general stressAt(). Same value.
inline bool stressAtCached(const GridGeom& g, const CellUnits& u, WindowView& w, const double* x,
                           double* sigma, KernelCounts& counts, StencilCache& cache) {
  double s[3];
  bool inside = true;
  for (int d = 0; d < 3; ++d) s[d] = u.units(x, d, inside);
  long i[3];
  double f[3];
  for (int d = 0; d < 3; ++d) {
    const double sc = s[d] - 0.5, fl = std::floor(sc);
    i[d] = static_cast<long>(fl);
    f[d] = sc - fl;
  }
  if (!inside || i[0] != cache.i[0] || i[1] != cache.i[1] || i[2] != cache.i[2]) {
    bool interior = inside;
    for (int d = 0; d < 3; ++d) {
      interior = interior && i[d] >= 0 && i[d] + 1 < u.cells[d] && i[d] >= w.lo[d] &&
                 i[d] + 1 < w.hi[d];
    }
    if (!interior) return stressAt(g, u, w, x, sigma, counts);
    const long sy = w.nc[0], sz = w.nc[0] * w.nc[1];
    const long base = (i[0] - w.lo[0]) + sy * (i[1] - w.lo[1]) + sz * (i[2] - w.lo[2]);
    cache.all_real = true;
    for (int c = 0; c < 8; ++c) {
      cache.cell[c] = base + (c & 1) + ((c >> 1) & 1) * sy + (c >> 2) * sz;
      cache.all_real = cache.all_real && w.fraction[cache.cell[c]] <= 0.5;
    }
    for (int d = 0; d < 3; ++d) cache.i[d] = i[d];
  }
  double wgt[8];
  for (int c = 0; c < 8; ++c) {
    wgt[c] = ((c & 1) ? f[0] : 1 - f[0]) * (((c >> 1) & 1) ? f[1] : 1 - f[1]) *
             ((c >> 2) ? f[2] : 1 - f[2]);
  }
  cornerStress(g, w, cache.cell, wgt, cache.all_real, sigma, counts);
  return true;
}

}  // namespace

bool interpolateStress(const GridGeom& g, WindowView& w, const double* x, double* sigma,
                       KernelCounts& counts) noexcept {
  return stressAt(g, CellUnits(g), w, x, sigma, counts);
}

namespace {
/// Lane helpers for faceTraction(): whether every lane of a comparison holds (AVX
/// builtins with -march=native, lane by lane otherwise).
inline bool all4(V4i m) {
#if defined(__AVX__)
  return __builtin_ia32_movmskpd256(reinterpret_cast<V4>(m)) == 15;
#else
  return (m[0] & m[1] & m[2] & m[3]) != 0;
#endif
}
inline V4 lane(V4 v, int k) { return V4{v[k], v[k], v[k], v[k]}; }
inline V4 bcast(double v) { return V4{v, v, v, v}; }

/// The 2x2 Gauss rule on the bilinear quad (weights 1), the 4 points as the 4 lanes of a V4
/// (point gp at s = -+g by bit 0, t = -+g by bit 1): the shape functions N_b and their s and t
/// derivatives at the points, N by point over the corners, and the grid's constants.
struct FaceGauss {
  V4 N[4], Ns[4], Nt[4];  ///< corner b: N_b, dN_b/ds, dN_b/dt at the 4 points
  V4 Nrow[4];             ///< point gp: N_0..N_3 there
  V4 lower[3], inv_h[3];  ///< grid origin and 1 / h, in every lane
  V4 c_lo[3], c_hi[3];    ///< interior lower centres i: c_lo <= i < c_hi (window and grid)
  double nc0 = 0, nc01 = 0, wlo[3] = {0, 0, 0};
  FaceGauss(const GridGeom& g, const WindowView& w) {
    const double gq = 1.0 / std::sqrt(3.0);
    constexpr double sb[4] = {-1, 1, 1, -1}, tb[4] = {-1, -1, 1, 1};
    for (int gp = 0; gp < 4; ++gp) {
      const double s = (gp & 1) ? gq : -gq, t = (gp & 2) ? gq : -gq;
      for (int b = 0; b < 4; ++b) {
        N[b][gp]    = 0.25 * (1 + s * sb[b]) * (1 + t * tb[b]);
        Ns[b][gp]   = 0.25 * sb[b] * (1 + t * tb[b]);
        Nt[b][gp]   = 0.25 * tb[b] * (1 + s * sb[b]);
        Nrow[gp][b] = N[b][gp];
      }
    }
    for (int d = 0; d < 3; ++d) {
      lower[d] = bcast(g.lower[d]);
      inv_h[d] = bcast(1.0 / g.h[d]);  // as CellUnits
      c_lo[d]  = bcast(static_cast<double>(std::max(0L, w.lo[d])));
      c_hi[d]  = bcast(static_cast<double>(std::min(g.n[d], w.hi[d]) - 1));
      wlo[d]   = static_cast<double>(w.lo[d]);
    }
    nc0  = static_cast<double>(w.nc[0]);
    nc01 = static_cast<double>(w.nc[0] * w.nc[1]);
  }
};

/// The interior stencils the faces' Gauss points fell in, 64 slots by the local window index of
/// the lower corner cell (a row of faces revisits a row of stencils: ~40 on the exchange
/// benchmark): whether the 8 corner cells are all mostly real, and their stresses, each in all
/// 4 lanes (sig[c][m]: one multiply-add per corner and component for the 4 points). ~100 kB of
/// the caller's stack, valid for one call (the window's data do not change during it).
struct FaceStencils {
  static constexpr int kSlots = 64;
  double base[kSlots];  ///< -1: none yet
  bool all_real[kSlots];
  V4 sig[kSlots][8][6];
  FaceStencils() {
    for (int k = 0; k < kSlots; ++k) base[k] = -1, all_real[k] = false;
  }
  int find(const WindowView& w, double b) {
    const int k = static_cast<int>(static_cast<long>(b) & (kSlots - 1));
    if (base[k] == b) return k;
    const long b0 = static_cast<long>(b), sy = w.nc[0], sz = w.nc[0] * w.nc[1];
    const long cell[8] = {b0,      b0 + 1,      b0 + sy,      b0 + sy + 1,
                          b0 + sz, b0 + sz + 1, b0 + sy + sz, b0 + sy + sz + 1};
    bool real = true;
    for (int c = 0; c < 8; ++c) {
      real = real & (w.fraction[cell[c]] <= 0.5);
      const double* sc = w.cell_stress + 6 * cell[c];
      for (int m = 0; m < 6; ++m) sig[k][c][m] = bcast(sc[m]);
    }
    base[k]     = b;
    all_real[k] = real;
    return k;
  }
  /// sigma at the 4 points by the trilinear weights in stencil e, whose lower centre is that of
  /// point k (sc: the points in units of cell centres, fl: their floors).
  void sum(int e, const V4* sc, const V4* fl, int k, V4* sigma) const {
    V4 wx[2], wy[2], wz[2];
    wx[1] = sc[0] - lane(fl[0], k), wy[1] = sc[1] - lane(fl[1], k), wz[1] = sc[2] - lane(fl[2], k);
    wx[0] = 1.0 - wx[1], wy[0] = 1.0 - wy[1], wz[0] = 1.0 - wz[1];
    V4 wgt[8];
    for (int c = 0; c < 8; ++c) wgt[c] = wx[c & 1] * wy[(c >> 1) & 1] * wz[c >> 2];
    for (int m = 0; m < 6; ++m) sigma[m] = wgt[0] * sig[e][0][m];
    for (int c = 1; c < 8; ++c) {
      for (int m = 0; m < 6; ++m) sigma[m] += wgt[c] * sig[e][c][m];
    }
  }
};

/// The nodal forces of face f, by component over its 4 corners (F[d][b]), summed over its
/// Gauss points. The 4 points in the lanes of V4s: geometry, normal, cell units; when every
/// point lies in an interior stencil of mostly real cells (the common case) the stress is the
/// trilinear sum over the 8 corners in the lanes too, once per distinct stencil of the face,
/// else each point takes stressAtCached(). Either way sigma = sum_c w_c sigma_c in the order of
/// the corners, with the weights ((1 - f | f)_x (1 - f | f)_y)(1 - f | f)_z.
[[gnu::always_inline]] inline void faceTraction(const GridGeom& g, const CellUnits& u,
                                                WindowView& w, const double* x,
                                                const int64_t* faces, size_t f,
                                                const FaceGauss& q, StencilCache& cache,
                                                FaceStencils& fs, V4* F, KernelCounts& counts) {
  V4 xg[3], xs[3], xt[3];  // X, dX/ds and dX/dt at the 4 points, by component
  {
    const double* X = x + 3 * faces[4 * f];
    for (int d = 0; d < 3; ++d) {
      const V4 Xd = bcast(X[d]);
      xg[d] = Xd * q.N[0], xs[d] = Xd * q.Ns[0], xt[d] = Xd * q.Nt[0];
    }
  }
  for (int b = 1; b < 4; ++b) {
    const double* X = x + 3 * faces[4 * f + b];
    for (int d = 0; d < 3; ++d) {
      const V4 Xd = bcast(X[d]);
      xg[d] += Xd * q.N[b];
      xs[d] += Xd * q.Ns[b];
      xt[d] += Xd * q.Nt[b];
    }
  }
  const V4 nA[3] = {xs[1] * xt[2] - xs[2] * xt[1], xs[2] * xt[0] - xs[0] * xt[2],
                    xs[0] * xt[1] - xs[1] * xt[0]};  // n dS (Gauss weight 1)
  V4 sc[3], fl[3];
  V4i interior = V4i{-1, -1, -1, -1};
  for (int d = 0; d < 3; ++d) {
    sc[d] = (xg[d] - q.lower[d]) * q.inv_h[d] - 0.5;  // in units of cell centres
    fl[d] = floor4(sc[d]);
    interior &= (fl[d] >= q.c_lo[d]) & (fl[d] < q.c_hi[d]);
  }
  V4 sig[6] = {};  // (every path writes all 6; the zeros keep the compiler sure of it)
  bool lanes = false, ok[4] = {true, true, true, true};
  if (all4(interior)) {
    const V4 base = (fl[0] - q.wlo[0]) + q.nc0 * (fl[1] - q.wlo[1]) + q.nc01 * (fl[2] - q.wlo[2]);
    if (all4(base == lane(base, 0))) {  // the common case: the 4 points in one stencil
      const int e = fs.find(w, base[0]);
      lanes       = fs.all_real[e];
      if (lanes) fs.sum(e, sc, fl, 0, sig);
    } else {
      // each distinct stencil of the face for the points in it (point k the first in its),
      // summed as soon as found (the next find() may replace its entry)
      lanes = true;
      for (int k = 0; k < 4 && lanes; ++k) {
        bool seen = false;
        for (int j = 0; j < k; ++j) seen = seen || base[j] == base[k];
        if (seen) continue;
        const int e = fs.find(w, base[k]);
        lanes       = fs.all_real[e];
        if (!lanes) break;
        V4 sk[6];
        fs.sum(e, sc, fl, k, sk);
        const V4i in = base == lane(base, k);  // (point 0's stencil: every lane, others after)
        for (int m = 0; m < 6; ++m) sig[m] = k == 0 ? sk[m] : (in ? sk[m] : sig[m]);
      }
    }
  }
  if (!lanes) {
    double S[6][4];
    for (int gp = 0; gp < 4; ++gp) {
      const double xp[3] = {xg[0][gp], xg[1][gp], xg[2][gp]};
      double sp[6];
      if (stressAtCached(g, u, w, xp, sp, counts, cache)) {
        for (int m = 0; m < 6; ++m) S[m][gp] = sp[m];
      } else {
        if (counts.first_bad < 0) counts.first_bad = static_cast<long>(f);
        ok[gp] = false;
        for (int m = 0; m < 6; ++m) S[m][gp] = 0;
      }
    }
    for (int m = 0; m < 6; ++m) sig[m] = load4(S[m]);
  }
  V4 tr[3];
  for (int i = 0; i < 3; ++i) {
    tr[i] = sig[kSym[i][0]] * nA[0] + sig[kSym[i][1]] * nA[1] + sig[kSym[i][2]] * nA[2];
  }
  for (int gp = 0; gp < 4; ++gp) {
    // a point off the grid or the window adds nothing (its normal may be from a non-finite x)
    if (!ok[gp]) tr[0][gp] = tr[1][gp] = tr[2][gp] = 0;
  }
  for (int d = 0; d < 3; ++d) {
    V4 s = lane(tr[d], 0) * q.Nrow[0];
    for (int gp = 1; gp < 4; ++gp) s += lane(tr[d], gp) * q.Nrow[gp];
    F[d] = s;
  }
}

/// The grid and window constants of nodePower(), in every lane.
struct NodeLanes {
  V4 lower[3], inv_h[3], top[3], cmax[3], wlo[3], whi1[3];
  double nn0, nn01;
  long off[8];  ///< the 8 nodes of a cell from its first, in doubles of node_velocity
  NodeLanes(const GridGeom& g, const WindowView& w) {
    for (int d = 0; d < 3; ++d) {
      lower[d] = bcast(g.lower[d]);
      inv_h[d] = bcast(1.0 / g.h[d]);  // as CellUnits
      top[d]   = bcast(static_cast<double>(g.n[d]) + 1e-9);
      cmax[d]  = bcast(static_cast<double>(g.n[d] - 1));
      wlo[d]   = bcast(static_cast<double>(w.lo[d]));
      whi1[d]  = bcast(static_cast<double>(w.hi[d] - 1));
    }
    nn0  = static_cast<double>(w.nn[0]);
    nn01 = static_cast<double>(w.nn[0] * w.nn[1]);
    for (int c = 0; c < 8; ++c) {
      off[c] = 3 * ((c & 1) + ((c >> 1) & 1) * w.nn[0] + (c >> 2) * w.nn[0] * w.nn[1]);
    }
  }
};

/// f_a . v^E(x_a) for the nodes a = i .. i + n - 1 (n <= 4), the nodes in the lanes of V4s:
/// v^E by the trilinear nodal shape functions of the cell containing x_a (the cell clamped into
/// the grid, the coordinates into the cell); used[k] when the node is
/// loaded (f_a != 0), on the grid and its cell's nodes in the window. Each lane is computed on
/// its own, so a node's term does not depend on which nodes share its call.
inline void nodePower(const NodeLanes& L, const WindowView& w, const double* x,
                      const double* node_force, size_t i, int n, double* term, bool* used,
                      const int64_t* ids = nullptr) {
  // the lanes' nodes: i + k, or ids[k] with `ids` (n of them); lanes past n repeat the first
  size_t id[4];
  for (int k = 0; k < 4; ++k) {
    const int kk = k < n ? k : 0;
    id[k] = ids ? static_cast<size_t>(ids[kk]) : i + kk;
  }
  const double* xk[4];
  for (int k = 0; k < 4; ++k) xk[k] = x + 3 * id[k];
  V4 xs[3];
  for (int d = 0; d < 3; ++d) xs[d] = V4{xk[0][d], xk[1][d], xk[2][d], xk[3][d]};
  V4i ok = V4i{-1, -1, -1, -1};
  V4 fl[3], wt[3][2];
  const V4 zero = bcast(0.0), one = bcast(1.0);
  for (int d = 0; d < 3; ++d) {
    const V4 s = (xs[d] - L.lower[d]) * L.inv_h[d];
    ok &= (s >= -1e-9) & (s <= L.top[d]);
    V4 c = floor4(s);
    c    = c < zero ? zero : c;
    c    = c > L.cmax[d] ? L.cmax[d] : c;
    ok &= (c >= L.wlo[d]) & (c <= L.whi1[d]);
    V4 f = s - c;
    f    = f < zero ? zero : f;
    f    = f > one ? one : f;
    fl[d]    = c;
    wt[d][0] = one - f;
    wt[d][1] = f;
  }
  const V4 base = (fl[0] - L.wlo[0]) + L.nn0 * (fl[1] - L.wlo[1]) + L.nn01 * (fl[2] - L.wlo[2]);
  V4 wgt[8];
  for (int c = 0; c < 8; ++c) wgt[c] = wt[0][c & 1] * wt[1][(c >> 1) & 1] * wt[2][c >> 2];
  for (int k = 0; k < n; ++k) {
    const double* f = node_force + 3 * id[k];
    used[k]         = false;
    if ((f[0] == 0 && f[1] == 0 && f[2] == 0) || !ok[k]) continue;
    const double* v0 = w.node_velocity + 3 * static_cast<long>(base[k]);
    V4 acc           = wgt[0][k] * loadXyz(v0);
    for (int c = 1; c < 8; ++c) acc += wgt[c][k] * loadXyz(v0 + L.off[c]);
    term[k] = f[0] * acc[0] + f[1] * acc[1] + f[2] * acc[2];
    used[k] = true;
  }
}

/// Background side of the interface power: sum_a f_a . v^E(x_a) = int t . (sum_a N_a v^E(x_a))
/// (the background velocity interpolated at the loaded nodes, once per node), in node order:
/// the nodes 0 .. n-1, or the n listed in `nodes`.
inline double backgroundPower(const GridGeom& g, const WindowView& w, size_t n,
                              const int64_t* nodes, const double* x, const double* node_force) {
  const NodeLanes L(g, w);
  double power = 0;
  for (size_t i = 0; i < n; i += 4) {
    const int m = n - i < 4 ? static_cast<int>(n - i) : 4;
    double term[4];
    bool used[4];
    nodePower(L, w, x, node_force, nodes ? 0 : i, m, term, used, nodes ? nodes + i : nullptr);
    for (int k = 0; k < m; ++k) {
      if (used[k]) power += term[k];
    }
  }
  return power;
}
}  // namespace

void traction(const GridGeom& g, WindowView& w, size_t n_nodes, const double* x, size_t n_faces,
              const int64_t* faces, const uint8_t* wetted, double* node_force,
              double* power_background, KernelCounts& counts) noexcept {
  for (size_t i = 0; i < 3 * n_nodes; ++i) node_force[i] = 0;
  const CellUnits u(g);
  const FaceGauss q(g, w);
  StencilCache cache;
  FaceStencils fs;
  for (size_t f = 0; f < n_faces; ++f) {
    if (wetted && !wetted[f]) continue;
    V4 F[3];  // the face's nodal forces, by component over its corners
    faceTraction(g, u, w, x, faces, f, q, cache, fs, F, counts);
    // the face's 4 nodal forces, summed over its Gauss points first (one scatter per face)
    for (int b = 0; b < 4; ++b) {
      for (int d = 0; d < 3; ++d) node_force[3 * faces[4 * f + b] + d] += F[d][b];
    }
  }
  *power_background = backgroundPower(g, w, n_nodes, nullptr, x, node_force);
}

void tractionFaces(const GridGeom& g, WindowView& w, const double* x, size_t f_begin,
                   size_t f_end, const int64_t* faces, const uint8_t* wetted,
                   double* face_force, KernelCounts& counts) noexcept {
  const CellUnits u(g);
  const FaceGauss q(g, w);
  StencilCache cache;
  FaceStencils fs;
  for (size_t f = f_begin; f < f_end; ++f) {
    if (wetted && !wetted[f]) continue;
    V4 F[3];
    faceTraction(g, u, w, x, faces, f, q, cache, fs, F, counts);
    for (int d = 0; d < 3; ++d) store4(face_force + 16 * f + 4 * d, F[d]);
  }
}

void tractionScatter(size_t n_nodes, size_t n_faces, const int64_t* faces,
                     const uint8_t* wetted, const double* face_force,
                     double* node_force) noexcept {
  for (size_t i = 0; i < 3 * n_nodes; ++i) node_force[i] = 0;
  for (size_t f = 0; f < n_faces; ++f) {
    if (wetted && !wetted[f]) continue;
    for (int b = 0; b < 4; ++b) {
      for (int d = 0; d < 3; ++d) node_force[3 * faces[4 * f + b] + d] += face_force[16 * f + 4 * d + b];
    }
  }
}

void tractionPowerTermsAt(const GridGeom& g, const WindowView& w, size_t i_begin, size_t i_end,
                          const int64_t* nodes, const double* x, const double* node_force,
                          double* term, uint8_t* used) noexcept {
  const NodeLanes L(g, w);
  for (size_t i = i_begin; i < i_end; i += 4) {
    const int m = i_end - i < 4 ? static_cast<int>(i_end - i) : 4;
    double t[4];
    bool u[4];
    nodePower(L, w, x, node_force, 0, m, t, u, nodes + i);
    for (int k = 0; k < m; ++k) term[i + k] = t[k], used[i + k] = u[k] ? 1 : 0;
  }
}

double tractionPowerTermsSum(size_t n, const double* term, const uint8_t* used) noexcept {
  double power = 0;
  for (size_t i = 0; i < n; ++i)
    if (used[i]) power += term[i];
  return power;
}

double tractionPowerAt(const GridGeom& g, const WindowView& w, size_t n, const int64_t* nodes,
                       const double* x, const double* node_force) noexcept {
  return backgroundPower(g, w, n, nodes, x, node_force);
}

void couplingForce(const GridGeom& g, WindowView& w, size_t ns, const double* sx,
                   const double* sw, const double* sv, const double* sa, const double* srho,
                   const double* ssig, double dt, KernelCounts& counts,
                   bool background_stress) noexcept {
  const long nn = w.nodes();
  for (long i = 0; i < 3 * nn; ++i) w.node_force[i] = 0;
  for (long i = 0; i < nn; ++i) w.node_dmass[i] = 0;
  const double inv_dt = 1.0 / dt;
  for (size_t q = 0; q < ns; ++q) {
    long cell[3];
    double N[8], dN[24];
    if (!locate(g, sx + 3 * q, cell, N, dN)) {
      ++counts.outside_grid;
      continue;
    }
    const long c = w.cell(cell[0], cell[1], cell[2]);
    if (c < 0) {
      ++counts.outside_window;
      continue;
    }
    long nd[8];
    double ve[3] = {0, 0, 0};
    for (int a = 0; a < 8; ++a) {
      nd[a] = w.node(cell[0] + (a & 1), cell[1] + ((a >> 1) & 1), cell[2] + ((a >> 2) & 1));
      for (int d = 0; d < 3; ++d) ve[d] += N[a] * w.node_velocity[3 * nd[a] + d];
    }
    const double rho = srho[q], wq = sw[q];
    // artificial_stress: exclude: the background leaves out the stress of the covered cells
    // inside the artificial domain itself
    const double sa_weight =
        background_stress || excludedFraction(w, cell[0] - w.lo[0], cell[1] - w.lo[1],
                                              cell[2] - w.lo[2]) == 0.0
            ? 1.0
            : 0.0;
    double inertia[3], ds[6];
    for (int d = 0; d < 3; ++d) {
      inertia[d] = rho * ((sv[3 * q + d] - ve[d]) * inv_dt - sa[3 * q + d]);
    }
    for (int m = 0; m < 6; ++m) ds[m] = sa_weight * w.cell_stress[6 * c + m] - ssig[6 * q + m];
    const double drho = rho - w.cell_density[c];
    for (int a = 0; a < 8; ++a) {
      const double* g3 = dN + 3 * a;
      for (int kq = 0; kq < 3; ++kq) {
        const double div = g3[0] * ds[kSym[0][kq]] + g3[1] * ds[kSym[1][kq]] +
                           g3[2] * ds[kSym[2][kq]];
        w.node_force[3 * nd[a] + kq] += wq * (N[a] * inertia[kq] + div);
      }
      w.node_dmass[nd[a]] += wq * N[a] * drho;
    }
  }
}

// --- strong velocity continuity at the body's surface (coupling.interface_velocity: pin) --------
namespace {
inline double smoothstep01(double s) {
  if (s <= 0) return 0;
  if (s >= 1) return 1;
  return s * s * (3 - 2 * s);
}

/// The trilinear map of a hex8 as a polynomial in its natural coordinates (r, s, t):
/// X(r, s, t) = c[0] + r c[1] + s c[2] + t c[3] + rs c[4] + st c[5] + rt c[6] + rst c[7]
/// (x y z in the first three lanes): from the corners F (hex8 order), c = (1/8) sum_a F_a times
/// 1, xi_a, eta_a, zeta_a, xi_a eta_a, eta_a zeta_a, xi_a zeta_a, xi_a eta_a zeta_a. Evaluating it
/// and its derivatives costs a few vector multiply-adds instead of the 8 shape functions.
struct TrilinearPoly {
  V4 c[8];
  TrilinearPoly() = default;
  explicit TrilinearPoly(const V4* F) { set(F); }
  /// `detect`: whether to set `affine` (only the position's map needs it)
  void set(const V4* F, bool detect = true) {
    // sums and differences along r, then s, then t (corners 0 1 2 3 counter-clockwise)
    const V4 p0 = F[0] + F[1], m0 = F[1] - F[0], p1 = F[3] + F[2], m1 = F[2] - F[3];
    const V4 p2 = F[4] + F[5], m2 = F[5] - F[4], p3 = F[7] + F[6], m3 = F[6] - F[7];
    // (bottom, top) x (1, eta) for the r-sums and r-differences
    const V4 a0 = p0 + p1, a1 = p1 - p0, a2 = p2 + p3, a3 = p3 - p2;
    const V4 b0 = m0 + m1, b1 = m1 - m0, b2 = m2 + m3, b3 = m3 - m2;
    c[0] = 0.125 * (a0 + a2);  // 1
    c[1] = 0.125 * (b0 + b2);  // r
    c[2] = 0.125 * (a1 + a3);  // s
    c[3] = 0.125 * (a2 - a0);  // t
    c[4] = 0.125 * (b1 + b3);  // rs
    c[5] = 0.125 * (a3 - a1);  // st
    c[6] = 0.125 * (b2 - b0);  // rt
    c[7] = 0.125 * (b3 - b1);  // rst
    if (!detect) return;
    const V4 z = {0, 0, 0, 0};
    const auto nonlinear = (c[4] != z) | (c[5] != z) | (c[6] != z) | (c[7] != z);
    affine = !(nonlinear[0] | nonlinear[1] | nonlinear[2]);
  }
  bool affine = false;  ///< c[4..7] exactly 0 (a parallelepiped: the map is affine)
  V4 at(double r, double s, double t) const {
    return c[0] + r * (c[1] + s * c[4]) + s * c[2] + t * (c[3] + s * c[5] + r * (c[6] + s * c[7]));
  }
};

inline V4 cross(V4 a, V4 b) {
  const V4i yzx = {1, 2, 0, 3}, zxy = {2, 0, 1, 3};
  return __builtin_shuffle(a, yzx) * __builtin_shuffle(b, zxy) -
         __builtin_shuffle(a, zxy) * __builtin_shuffle(b, yzx);
}
inline double dot3(V4 a, V4 b) {
  const V4 p = a * b;
  return p[0] + p[1] + p[2];
}

/// Natural coordinates of x in the trilinear hex `X` by Newton's method from the centre; false
/// when it does not converge (an inverted or badly distorted element, or x far outside it).
/// Exact after one iteration for a parallelepiped.
inline bool inverseMap(const TrilinearPoly& X, const double* x, double* xi) noexcept {
  double r = 0, s = 0, t = 0;
  const V4* c = X.c;
  const V4 c0x = c[0] - V4{x[0], x[1], x[2], 0.0};
  // the residual and the Jacobian's columns at the centre (r = s = t = 0)
  V4 f = c0x, J0 = c[1], J1 = c[2], J2 = c[3];
  for (int it = 0; it < 12; ++it) {
    if (it > 0) {
      const double rs = r * s, st = s * t, rt = r * t;
      f  = c0x + r * c[1] + s * c[2] + t * c[3] + rs * c[4] + st * c[5] + rt * c[6] +
           (rs * t) * c[7];
      J0 = c[1] + s * c[4] + t * c[6] + st * c[7];  // dX/dr
      J1 = c[2] + r * c[4] + t * c[5] + rt * c[7];  // dX/ds
      J2 = c[3] + s * c[5] + r * c[6] + rs * c[7];  // dX/dt
    }
    // solve J dxi = -f: the rows of J^-1 are the columns' cross products over det J
    const V4 bc = cross(J1, J2), ca = cross(J2, J0), ab = cross(J0, J1);
    const double det = dot3(J0, bc);
    if (!(std::fabs(det) > 0)) return false;
    const double inv = -1.0 / det;
    const double d0 = dot3(bc, f) * inv, d1 = dot3(ca, f) * inv, d2 = dot3(ab, f) * inv;
    r += d0, s += d1, t += d2;
    if (!(std::fabs(r) < 4 && std::fabs(s) < 4 && std::fabs(t) < 4)) return false;
    // an affine map is solved by the first step (a second would move it by round-off)
    if (X.affine || std::fabs(d0) + std::fabs(d1) + std::fabs(d2) < 1e-12) {
      xi[0] = r, xi[1] = s, xi[2] = t;
      return true;
    }
  }
  return false;
}

inline V4 min4(V4 a, V4 b) { return a < b ? a : b; }
inline V4 max4(V4 a, V4 b) { return a > b ? a : b; }
/// std::ceil / std::floor per lane (one vroundpd with AVX)
inline V4 ceil4(V4 v) {
#if defined(__AVX__)
  return __builtin_ia32_roundpd256(v, 0x0A);  // towards +inf, no precision exception
#else
  return V4{std::ceil(v[0]), std::ceil(v[1]), std::ceil(v[2]), std::ceil(v[3])};
#endif
}
/// whether any of lanes 0-2 of a comparison's mask is set (one vmovmskpd with AVX)
inline bool anyLane3(V4i m) {
#if defined(__AVX__)
  return (__builtin_ia32_movmskpd256(__builtin_bit_cast(V4, m)) & 7) != 0;
#else
  return (m[0] | m[1] | m[2]) != 0;
#endif
}
inline double sumAbs3(V4 d) { return std::fabs(d[0]) + std::fabs(d[1]) + std::fabs(d[2]); }
/// whether any lane of a comparison's mask is set
inline bool anyLane4(V4i m) {
#if defined(__AVX__)
  return __builtin_ia32_movmskpd256(__builtin_bit_cast(V4, m)) != 0;
#else
  return (m[0] | m[1] | m[2] | m[3]) != 0;
#endif
}
/// the lanes of a comparison's mask as the low 4 bits
inline int movmsk4(V4i m) {
#if defined(__AVX__)
  return __builtin_ia32_movmskpd256(__builtin_bit_cast(V4, m));
#else
  return (m[0] != 0) | (m[1] != 0) << 1 | (m[2] != 0) << 2 | (m[3] != 0) << 3;
#endif
}
/// a b + c rounded once where the target has FMA (what GCC contracts a b + c into there)
[[gnu::always_inline]] inline V4 fma4(V4 a, V4 b, V4 c) {
#if defined(__FMA__)
  return _mm256_fmadd_pd(a, b, c);
#else
  return a * b + c;
#endif
}
/// v, opaque to the optimiser: a product passed through it is not contracted into an FMA
[[gnu::always_inline]] inline V4 opaque(V4 v) {
#if defined(__FMA__)
  asm("" : "+x"(v));
#endif
  return v;
}

/// The inverse of a trilinear hex's map by the chord method: its Jacobian at the centre J0
/// (the columns c[1..3]) inverted once per element, then per point
///   xi_1 = -J0^-1 (c[0] - x)   (inverseMap()'s first Newton step, the same operations), and
///   xi_{k+1} = xi_1 - J0^-1 N(xi_k),  N = rs c[4] + st c[5] + rt c[6] + rst c[7],
/// which is x_{k+1} = x_k - J0^-1 f(x_k) with f the residual: no division and no cross product
/// per point and iteration, just the 4 vectors J0^-1 c[4..7] (0 for a parallelepiped, which the
/// first step solves). It converges linearly, at a rate of the size of those vectors (~1e-7 for
/// the seed's slab elements: as many steps as Newton). An element whose rate bound exceeds 0.05
/// (Newton is then cheaper) and a point where the iteration does not contract by 4 per step,
/// needs more than 7 steps or leaves |xi| < 4 go to inverseMap() (full Newton from the centre,
/// the old result).
struct HexInverse {
  V4 k0, k1, k2;   ///< J0's adjugate by columns: J0^-1 f = (f0 k0 + f1 k1 + f2 k2) / det J0
  double inv = 0;  ///< -1 / det J0
  V4 g[4];         ///< J0^-1 c[4..7]
  bool ok = false; ///< det J0 != 0 (inverseMap() fails at its first step otherwise)
  bool chord = false;  ///< nearly affine: the chord iteration, else inverseMap() directly
  void set(const TrilinearPoly& X) {
    const V4* c = X.c;
    const V4 bc = cross(c[2], c[3]), ca = cross(c[3], c[1]), ab = cross(c[1], c[2]);
    const double det = dot3(c[1], bc);
    ok = std::fabs(det) > 0;
    if (!ok) return;
    inv = -1.0 / det;
    k0 = V4{bc[0], ca[0], ab[0], 0.0};
    k1 = V4{bc[1], ca[1], ab[1], 0.0};
    k2 = V4{bc[2], ca[2], ab[2], 0.0};
    chord = X.affine;
    if (chord) return;  // the first step solves it: g is not used
    for (int m = 0; m < 4; ++m) g[m] = adj(c[4 + m]) * (-inv);
    // the chord's rate on |xi| <= 1 is at most the largest lane of 2 (|g4| + |g5| + |g6|) +
    // 3 |g7|; above 0.05 Newton takes fewer operations
    const V4 rate = 2.0 * (abs4(g[0]) + abs4(g[1]) + abs4(g[2])) + 3.0 * abs4(g[3]);
    chord = rate[0] < 0.05 && rate[1] < 0.05 && rate[2] < 0.05;
  }
  V4 adj(V4 f) const { return f[0] * k0 + f[1] * k1 + f[2] * k2; }
  /// The chord iteration for xn (lane 3 0): 1 converged, -1 where inverseMap() fails as well
  /// (its first step, the same, leaves |xi| < 4), 0 not converged.
  [[gnu::always_inline]] int chordIterate(const TrilinearPoly& X, V4 xn, V4& xi) const noexcept {
    const V4 zero = {0, 0, 0, 0}, four = {4, 4, 4, 4};
    const V4 d = adj(X.c[0] - xn) * inv;
    xi = zero + d;
    if (anyLane3(!(abs4(xi) < four))) return -1;
    double step = sumAbs3(d);
    if (X.affine || step < 1e-12) return 1;
    const V4 xl = xi;
    for (int it = 1; it < 8; ++it) {
      const double r = xi[0], s = xi[1], t = xi[2], rs = r * s;
      const V4 nx = xl - ((rs * g[0] + (s * t) * g[1]) + ((r * t) * g[2] + (rs * t) * g[3]));
      const double next = sumAbs3(nx - xi);
      if (anyLane3(!(abs4(nx) < four)) || !(next < 0.25 * step)) return 0;
      xi = nx;
      // converged as inverseMap() (a step below 1e-12) with the error left, about
      // next^2 / (step - next) for a linear rate next / step, below 1e-15 (or the step at
      // round-off): as close to the root as Newton's quadratic last step
      if (next < 1e-12 && (next < 1e-15 || next * next < 1e-15 * (step - next))) return 1;
      step = next;
    }
    return 0;
  }
  /// Natural coordinates of xn (lane 3 0): false where inverseMap() is false.
  [[gnu::always_inline]] bool solve(const TrilinearPoly& X, V4 xn, V4& xi) const noexcept {
    if (chord) {
      const int converged = chordIterate(X, xn, xi);
      if (converged != 0) return converged > 0;
    }
    const double x3[3] = {xn[0], xn[1], xn[2]};
    double r3[3];
    if (!inverseMap(X, x3, r3)) return false;
    xi = V4{r3[0], r3[1], r3[2], 0.0};
    return true;
  }
};

/// An element's position and velocity polynomials and its inverse map (formed only for an
/// element with a node to locate)
struct ElementMaps {
  TrilinearPoly XP, VP;
  HexInverse inv;
  // out of line: once per element and call, and one copy of the code for the search and the
  // cached path (inlined into the latter, GCC 12 emitted a register vmovq that valgrind cannot
  // decode)
  [[gnu::noinline]] void form(const int64_t* he, const double* x, const double* v,
                              const double* a, double v_shift) noexcept {
    V4 X[8], VV[8];
#if defined(__FMA__)
    // each corner's x, v, a by one masked load (lane 3: 0, nothing read past the node), and
    // v + v_shift a as the scalar code's contracted fma(v_shift, a, v) per lane
    const __m256i m3 = _mm256_set_epi64x(0, -1, -1, -1);
    const V4 vs      = {v_shift, v_shift, v_shift, v_shift};
    for (int c = 0; c < 8; ++c) {
      const int64_t b = he[c];
      X[c]  = _mm256_maskload_pd(x + 3 * b, m3);
      VV[c] = fma4(vs, _mm256_maskload_pd(a + 3 * b, m3), _mm256_maskload_pd(v + 3 * b, m3));
    }
#else
    for (int c = 0; c < 8; ++c) {
      const int64_t b = he[c];
      const double *xb = x + 3 * b, *vb = v + 3 * b, *ab = a + 3 * b;
      X[c]  = V4{xb[0], xb[1], xb[2], 0.0};
      VV[c] = V4{vb[0] + v_shift * ab[0], vb[1] + v_shift * ab[1], vb[2] + v_shift * ab[2], 0.0};
    }
#endif
    XP.set(X);
    inv.set(XP);
    VP.set(VV, false);
  }
  /// Node xn in this element: its natural coordinates clamped into the element, [-1, 1] per
  /// lane (xi), and the squared distance to that point, 0 on the surface within the snap (dd);
  /// false where the inverse fails (another element is nearer). The search and the cached
  /// path of interfaceVelocityNodes() both locate by it (the same bits).
  [[gnu::always_inline]] bool clampedPoint(V4 xn, double snap2, V4& xi, double& dd) const noexcept {
    if (!inv.ok || !inv.solve(XP, xn, xi)) return false;
    const V4 one = {1, 1, 1, 1};
    xi = xi > one ? one : xi, xi = xi < -one ? -one : xi;
    const V4 dx = XP.at(xi[0], xi[1], xi[2]) - xn;
    dd = dot3(dx, dx);
    if (dd <= snap2) dd = 0;
    return true;
  }
  /// clampedPoint() for up to 4 nodes at once in vector lanes (SoA: X, Y, Z the nodes' x, y,
  /// z; the element's coefficients broadcast), for an element with the chord inverse: each
  /// lane the same operations as chordIterate() and clampedPoint() on its node, with the FMAs
  /// GCC forms there written out (fma4(); the squared distance's products, which it does not
  /// contract, kept apart by opaque()), and the same exits per lane (a lane that converged,
  /// failed or needs Newton is frozen). Out (lane masks): `hit` the lanes of `live` inside
  /// within the snap, the velocity there in vc; `newton` those the chord hands over to
  /// inverseMap() (for clampedPoint() one by one); the others are outside or fail.
  [[gnu::always_inline]] void clampedLanes(V4 X, V4 Y, V4 Z, V4i live, double snap2, V4i& hit,
                                           V4i& newton, V4* vc) const noexcept {
    const V4* c = XP.c;
    const HexInverse& h = inv;
    const V4 four = {4, 4, 4, 4};
    const V4i none = {0, 0, 0, 0};
    auto b4 = [](double s) { return V4{s, s, s, s}; };
    // xi_1 = d + 0, d = adj(c0 - x) inv = fma(f2, k2, fma(f0, k0, f1 k1)) inv
    const V4 f0 = b4(c[0][0]) - X, f1 = b4(c[0][1]) - Y, f2 = b4(c[0][2]) - Z;
    V4 d[3], xi[3];
    for (int q = 0; q < 3; ++q) {
      d[q]  = fma4(f2, b4(h.k2[q]), fma4(f0, b4(h.k0[q]), f1 * b4(h.k1[q]))) * b4(h.inv);
      xi[q] = d[q] + 0.0;
    }
    const V4i ok = live & (abs4(xi[0]) < four) & (abs4(xi[1]) < four) & (abs4(xi[2]) < four);
    V4 step = abs4(d[0]) + abs4(d[1]) + abs4(d[2]);
    V4i conv = XP.affine ? ok : ok & (step < 1e-12);
    V4i act  = ok & ~conv;
    newton   = none;
    if (anyLane4(act)) {
      const V4 xl[3] = {xi[0], xi[1], xi[2]};
      const V4* g = h.g;
      for (int it = 1; it < 8; ++it) {
        // nx = xl - (fma(rt, g2, rst g3) + fma(rs, g0, st g1))
        const V4 r = xi[0], s = xi[1], t = xi[2], rs = r * s;
        const V4 st = s * t, rt = r * t, rst = t * rs;
        V4 nx[3];
        for (int q = 0; q < 3; ++q) {
          nx[q] = xl[q] - (fma4(rt, b4(g[2][q]), rst * b4(g[3][q])) +
                           fma4(rs, b4(g[0][q]), st * b4(g[1][q])));
        }
        const V4 next = abs4(nx[0] - xi[0]) + abs4(nx[1] - xi[1]) + abs4(nx[2] - xi[2]);
        const V4i good = (abs4(nx[0]) < four) & (abs4(nx[1]) < four) & (abs4(nx[2]) < four) &
                         (next < 0.25 * step);
        newton |= act & ~good;
        act &= good;
        for (int q = 0; q < 3; ++q) xi[q] = act ? nx[q] : xi[q];
        const V4i done =
            act & (next < 1e-12) & ((next < 1e-15) | (next * next < 1e-15 * (step - next)));
        conv |= done;
        act &= ~done;
        if (!anyLane4(act)) break;
        step = act ? next : step;
      }
      newton |= act;  // more than 7 steps
    }
    // clampedPoint(): the clamp, the point there (TrilinearPoly::at()), the squared distance
    // and the snap
    const V4 one = {1, 1, 1, 1};
    for (int q = 0; q < 3; ++q) {
      xi[q] = xi[q] > one ? one : xi[q], xi[q] = xi[q] < -one ? -one : xi[q];
    }
    const V4 r = xi[0], s = xi[1], t = xi[2];
    // at(): fma(t, fma(r, fma(s, c7, c6), fma(s, c5, c3)), fma(s, c2, fma(r, fma(s, c4, c1), c0)))
    auto at = [&](const V4* p, int q) {
      const V4 lo = fma4(s, b4(p[2][q]), fma4(r, fma4(s, b4(p[4][q]), b4(p[1][q])), b4(p[0][q])));
      const V4 hi = fma4(r, fma4(s, b4(p[7][q]), b4(p[6][q])), fma4(s, b4(p[5][q]), b4(p[3][q])));
      return fma4(t, hi, lo);
    };
    const V4 dx = at(c, 0) - X, dy = at(c, 1) - Y, dz = at(c, 2) - Z;
    const V4 dd = opaque(dx * dx) + opaque(dy * dy) + opaque(dz * dz);  // dot3(): not contracted
    hit = conv & (dd <= snap2);
    for (int q = 0; q < 3; ++q) vc[q] = at(VP.c, q);
  }
};
}  // namespace

void interfaceVelocity(const GridGeom& g, const WindowView& w, size_t n_elem, const int64_t* hex8,
                       const uint8_t* alive, const double* x, const double* v, const double* a,
                       double v_shift, double* weight, double* target, double* scratch) noexcept {
  // the whole window; `weight` holds the node planes of the second pass when it has room (it
  // is written last)
  const bool room = w.nodes() >= w.nn[0] + w.nn[1] + w.nn[2];
  interfaceVelocityNodes(g, w, 0, 0, w.nn[0], n_elem, hex8, alive, x, v, a, v_shift, weight,
                         target, scratch, room ? weight : nullptr);
}

size_t pinMapsBytes(size_t n_elem) noexcept {
  return n_elem * sizeof(ElementMaps) + alignof(ElementMaps);
}

void shiftPinHints(const long old_lo[3], const long old_nn[3], const int32_t* old_hint,
                   const long lo[3], const long nn[3], int32_t* hint) noexcept {
  std::fill(hint, hint + nn[0] * nn[1] * nn[2], -1);
  long b0[3], b1[3];  // the global nodes of both boxes
  for (int d = 0; d < 3; ++d) {
    b0[d] = std::max(lo[d], old_lo[d]), b1[d] = std::min(lo[d] + nn[d], old_lo[d] + old_nn[d]);
    if (b1[d] <= b0[d]) return;
  }
  for (long k = b0[2]; k < b1[2]; ++k) {
    for (long j = b0[1]; j < b1[1]; ++j) {
      const long o =
          (b0[0] - old_lo[0]) + old_nn[0] * ((j - old_lo[1]) + old_nn[1] * (k - old_lo[2]));
      const long n = (b0[0] - lo[0]) + nn[0] * ((j - lo[1]) + nn[1] * (k - lo[2]));
      std::copy(old_hint + o, old_hint + o + (b1[0] - b0[0]), hint + n);
    }
  }
}

void interfaceVelocityNodes(const GridGeom& g, const WindowView& w, int axis, long n_lo,
                            long n_hi, size_t n_elem, const int64_t* hex8, const uint8_t* alive,
                            const double* x, const double* v, const double* a, double v_shift,
                            double* weight, double* target, double* scratch,
                            double* planes, PinCache* cache, const double* reach) noexcept {
  const long sy = w.nc[0], sz = w.nc[0] * w.nc[1];
  const long ny = w.nn[0], nz = w.nn[0] * w.nn[1];
  const double hmin  = std::fmin(g.h[0], std::fmin(g.h[1], g.h[2]));
  const double delta = 0.5 * hmin;  // the weight's ramp outside the surface
  const double snap  = 1e-12 * hmin, snap2 = snap * snap;  // on the surface below this
  // this call's nodes: local [nlo, nhi) per direction
  long nlo[3] = {0, 0, 0}, nhi[3] = {w.nn[0], w.nn[1], w.nn[2]};
  nlo[axis] = std::max(0L, n_lo), nhi[axis] = std::min(w.nn[axis], n_hi);
  if (nhi[axis] <= nlo[axis]) return;
  auto forNodes = [&](auto&& f) {
    for (long k = nlo[2]; k < nhi[2]; ++k)
      for (long j = nlo[1]; j < nhi[1]; ++j) {
        const long row = ny * j + nz * k;
        for (long i = nlo[0]; i < nhi[0]; ++i) f(row + i);
      }
  };
  ElementMaps el{};  // the current element's (formed when a node needs it)
  // 1. the nodes to locate: those with some body in one of their cells (scratch = squared
  //    distance to the body: inf until located; -1 for the others, which get weight 0, target
  //    0 and no hint here, their only writes). Per node row the up to four cell rows around it
  //    (a missing one repeated): a node i is to locate when cell i - 1 or cell i of one of them
  //    has a fraction.
  // 1b. temporal coherence (PinCache), in the same pass: a node to locate with a hint (the
  //     alive element it lay inside at the last call) is tried there first, in node order,
  //     each hinted element's polynomials and inverse formed once per call (cache->maps); a
  //     node still inside it (the search's rule: clamped point within the snap) is done, the
  //     others (moved out, outside the body now, a hint to a dead element or past the mesh) are
  //     left to the search
  // 1a. with `reach` (the body's bounds), a node outside them grown by delta in some direction
  //     lies in no element's grown box, so the search would leave it weight 0, target 0 and no
  //     hint: it is not to locate (the global node ranges of the search's box test, with a wider
  //     margin: a superset of every element's)
  double rlo[3] = {-INFINITY, -INFINITY, -INFINITY}, rhi[3] = {INFINITY, INFINITY, INFINITY};
  if (reach) {
    for (int d = 0; d < 3; ++d) {
      rlo[d] = std::ceil((reach[d] - delta - g.lower[d]) / g.h[d] - 1e-6);
      rhi[d] = std::floor((reach[3 + d] + delta - g.lower[d]) / g.h[d] + 1e-6);
    }
  }
  // this call's nodes along x within reach: local [ia, ib]
  const long ia = static_cast<long>(std::fmax(rlo[0] - double(w.lo[0]), -1.0));
  const long ib = static_cast<long>(std::fmin(rhi[0] - double(w.lo[0]), double(w.nn[0])));
  long pending = 0;  // nodes to locate
  long hits    = 0;  // located by their hint (cache->hits)
  int32_t* hint    = cache ? cache->elem : nullptr;
  uint8_t* made    = nullptr;  // cache->formed, zeroed at the first hint tried
  ElementMaps* maps = nullptr;
  // the maps of hinted element e, formed at its first use in this call (and the formed flags
  // and the maps' aligned base at the first of all)
  auto mapsOf = [&](int32_t e) __attribute__((always_inline)) -> const ElementMaps& {
    if (!made) {
      made = cache->formed;
      std::fill(made, made + n_elem, 0);
      maps = reinterpret_cast<ElementMaps*>(
          (reinterpret_cast<uintptr_t>(cache->maps) + alignof(ElementMaps) - 1) &
          ~static_cast<uintptr_t>(alignof(ElementMaps) - 1));
    }
    if (!made[e]) {
      maps[e].form(hex8 + 8 * static_cast<size_t>(e), x, v, a, v_shift);
      made[e] = 1;
    }
    return maps[e];
  };
  // the hinted nodes of a node column (i, j0..j0 + 3, k) by element, those of one element in
  // vector lanes (ElementMaps::clampedLanes(); a lone node and the chord's hand-overs to Newton
  // by clampedPoint()): per node the same bits either way
  const bool lanes = cache && cache->lanes;
  long laned = 0, handed = 0;  // cache->laned, handed
  auto located = [&](long n, double v0, double v1, double v2) {  // inside its hinted element
    scratch[n] = 0;
    weight[n]  = 1.0;  // step 3's
    --pending;
    ++hits;
    target[3 * n] = v0, target[3 * n + 1] = v1, target[3 * n + 2] = v2;
  };
  auto tryHint = [&](const ElementMaps& m, long n, V4 xn) {
    V4 xi;
    double dd;
    if (m.clampedPoint(xn, snap2, xi, dd) && dd == 0) {
      const V4 vc = m.VP.at(xi[0], xi[1], xi[2]);
      located(n, vc[0], vc[1], vc[2]);
    }
  };
  // Node columns (i, j0..j0 + nb - 1, k), nb <= kCol, i fastest within a block of rows: per
  // column the flags of its nodes from the cells around it (those of cell column i - 1 carried
  // from the last column), then its hinted nodes by element, those of one element up to 4 at a
  // time in vector lanes
  constexpr int kCol = 16;
  for (long k = nlo[2]; k < nhi[2]; ++k) {
    const long gk  = w.lo[2] + k;
    const long ka  = k > 0 ? k - 1 : k, kb = k < w.nc[2] ? k : k - 1;  // the cell planes
    const double zn = g.lower[2] + gk * g.h[2];
    const bool plane_in = gk >= rlo[2] && gk <= rhi[2];
    for (long j0 = nlo[1]; j0 < nhi[1]; j0 += kCol) {
      const int nb = static_cast<int>(std::min<long>(kCol, nhi[1] - j0));
      long rows[kCol];
      double yr[kCol];
      uint32_t row_mask = 0;  // the block's rows within reach
      for (int b = 0; b < nb; ++b) {
        const long j = j0 + b, gj = w.lo[1] + j;
        rows[b] = ny * j + nz * k, yr[b] = g.lower[1] + gj * g.h[1];
        row_mask |= uint32_t(plane_in && gj >= rlo[1] && gj <= rhi[1]) << b;
      }
      // the block's y by 4 for the lanes (a missing lane repeats the first) and the live lanes
      V4 yv[kCol / 4];
      V4i yl_live[kCol / 4];
      for (int q = 0; q < nb; q += 4) {
        const int r = std::min(4, nb - q);
        yv[q / 4] = V4{yr[q], r > 1 ? yr[q + 1] : yr[q], r > 2 ? yr[q + 2] : yr[q],
                       r > 3 ? yr[q + 3] : yr[q]};
        yl_live[q / 4] = V4i{-1, r > 1 ? -1L : 0L, r > 2 ? -1L : 0L, r > 3 ? -1L : 0L};
      }
      // the cell rows of the block's nodes, [ca, cb] (node j: cell rows ja and jb, a missing
      // one repeated); per cell column c their bits, whether cell c of plane ka or kb has a
      // fraction (bit r: cell row ca + r)
      const long ca = j0 > 0 ? j0 - 1 : j0;
      const long jl = j0 + nb - 1, cb = jl < w.nc[1] ? jl : jl - 1;
      const int ncr = static_cast<int>(cb - ca + 1);
      const double* fa = w.fraction + sy * ca + sz * ka;
      const double* fb = w.fraction + sy * ca + sz * kb;
      auto cellBits = [&](long c) {
        uint32_t m = 0;
        if (c < 0 || c >= w.nc[0]) return m;
        const double *pa = fa + c, *pb = fb + c;
        const V4 zero = {0, 0, 0, 0};
        int r = 0;
        for (; r + 4 <= ncr; r += 4, pa += 4 * sy, pb += 4 * sy) {  // 4 cell rows at a time
          const V4 A = {pa[0], pa[sy], pa[2 * sy], pa[3 * sy]};
          const V4 B = {pb[0], pb[sy], pb[2 * sy], pb[3 * sy]};
          m |= static_cast<uint32_t>(movmsk4((A > zero) | (B > zero))) << r;
        }
        if (r < ncr) {  // the last 1 to 3 rows (a missing lane repeats the first)
          const int rem = ncr - r;
          const long s1 = rem > 1 ? sy : 0, s2 = rem > 2 ? 2 * sy : 0;
          const V4 A = {pa[0], pa[s1], pa[s2], pa[0]}, B = {pb[0], pb[s1], pb[s2], pb[0]};
          m |= (static_cast<uint32_t>(movmsk4((A > zero) | (B > zero))) & ((1u << rem) - 1)) << r;
        }
        return m;
      };
      uint32_t mp = cellBits(nlo[0] - 1);  // cell column i - 1
      for (long i = nlo[0]; i < nhi[0]; ++i) {
        const uint32_t mc = cellBits(i), m = mp | mc;
        mp = mc;
        // node b: cell rows b - 1 and b of the block (j0 > 0), or 0 and 0, then b - 1 and b
        uint32_t on = (j0 > 0 ? (m | m >> 1) : (m | m << 1)) & row_mask;
        if (!(i >= ia && i <= ib)) on = 0;
        pending += __builtin_popcount(on);
        for (uint32_t off = ~on & ((1u << nb) - 1); off; off &= off - 1) {
          // not to locate: its final values (step 3's)
          const long n = rows[__builtin_ctz(off)] + i;
          scratch[n] = -1.0;
          weight[n]  = 0.0;
          target[3 * n] = target[3 * n + 1] = target[3 * n + 2] = 0.0;
          if (hint) hint[n] = -1;
        }
        const long gi = w.lo[0] + i;
        const double xg = g.lower[0] + gi * g.h[0];
        // lanes: nodes rw[q] + i of element m at y = Y (live lanes: the first nv); a node not
        // inside gets scratch = inf (the search's)
        auto inLanes = [&](const ElementMaps& m, V4 Y, V4i live, int nv, const long* rw,
                           long i0) __attribute__((always_inline)) {
          V4i hit, newton;
          V4 vc[3];
          m.clampedLanes(V4{xg, xg, xg, xg}, Y, V4{zn, zn, zn, zn}, live, snap2, hit, newton, vc);
          const int hm = movmsk4(hit), nm = movmsk4(newton);
          laned += nv, handed += __builtin_popcount(nm);
          if (hm == (1 << nv) - 1) {  // all live lanes inside: the targets by pairs (x, y) and z
            pending -= nv, hits += nv;
            const V4 lo = __builtin_shuffle(vc[0], vc[1], V4i{0, 4, 2, 6});  // x0 y0 x2 y2
            const V4 hi = __builtin_shuffle(vc[0], vc[1], V4i{1, 5, 3, 7});  // x1 y1 x3 y3
            const V4 p[4] = {lo, hi, __builtin_shuffle(lo, V4i{2, 3, 0, 1}),
                             __builtin_shuffle(hi, V4i{2, 3, 0, 1})};
            // the arrays by value (through the closure they would be reloaded at every store)
            double *const sc = scratch, *const wt = weight, *const tg = target;
            for (int q = 0; q < nv; ++q) {
              const long n = rw[q] + i0;
              sc[n] = 0, wt[n] = 1.0;
              std::memcpy(tg + 3 * n, &p[q], 2 * sizeof(double));
              tg[3 * n + 2] = vc[2][q];
            }
            return;
          }
          for (int q = 0; q < nv; ++q) {
            const long n = rw[q] + i0;
            if (hm >> q & 1) {
              located(n, vc[0][q], vc[1][q], vc[2][q]);
              continue;
            }
            scratch[n] = INFINITY;
            if (nm >> q & 1) tryHint(m, n, V4{xg, Y[q], zn, 0.0});
          }
        };
        // the common case: every node of the column to locate, all hinted to one alive element
        // with the chord inverse: by 4 in lanes (Y, live of the block), a lone one by
        // clampedPoint(), no lists
        if (hint && lanes && nb > 1 && on == (1u << nb) - 1) {
          const int32_t e = hint[rows[0] + i];  // negative: past the mesh as unsigned
          bool same = static_cast<uint32_t>(e) < n_elem && !(alive && !alive[e]);
          for (int b = 1; b < nb && same; ++b) same = hint[rows[b] + i] == e;
          if (same) {
            const ElementMaps& m = mapsOf(e);
            if (m.inv.ok && m.inv.chord) {
              for (int q = 0; q < nb; q += 4) {
                if (nb - q == 1) {
                  const long n = rows[q] + i;
                  scratch[n]   = INFINITY;
                  tryHint(m, n, V4{xg, yr[q], zn, 0.0});
                  continue;
                }
                inLanes(m, yv[q / 4], yl_live[q / 4], std::min(4, nb - q), rows + q, i);
              }
              continue;
            }
          }
        }
        long nd[kCol];
        int32_t el[kCol];
        double yl[kCol];
        int nl = 0;         // the column's hinted nodes
        int32_t e_ok = -1;  // the last hint found usable (none while negative)
        bool one = true;    // the column's hinted nodes all in one element (the common case)
        for (uint32_t bits = on; bits; bits &= bits - 1) {
          const int b = __builtin_ctz(bits);
          const long n = rows[b] + i;
          scratch[n] = INFINITY;
          if (!hint) continue;
          const int32_t e = hint[n];  // negative: past the mesh as unsigned
          if (e != e_ok || e_ok < 0) {
            if (static_cast<uint32_t>(e) >= n_elem || (alive && !alive[e])) continue;
            mapsOf(e);
            one &= nl == 0;  // another element than the column's first
            e_ok = e;
          }
          nd[nl] = n, el[nl] = e, yl[nl] = yr[b], ++nl;
        }
        if (nl == 0) continue;
        // the nodes of one element (ln, at ly), by 4 in lanes, a lone node by clampedPoint()
        auto ofElement = [&](const ElementMaps& m, const long* ln, const double* ly, int nv) {
          if (nv == 1 || !lanes || !m.inv.ok || !m.inv.chord) {
            for (int q = 0; q < nv; ++q) tryHint(m, ln[q], V4{xg, ly[q], zn, 0.0});
            return;
          }
          for (int q = 0; q < nv; q += 4) {
            const int r = std::min(4, nv - q);
            if (r == 1) {
              tryHint(m, ln[q], V4{xg, ly[q], zn, 0.0});
              continue;
            }
            inLanes(m, V4{ly[q], ly[q + 1], r > 2 ? ly[q + 2] : ly[q], r > 3 ? ly[q + 3] : ly[q]},
                    V4i{-1, -1, r > 2 ? -1L : 0L, r > 3 ? -1L : 0L}, r, ln + q, 0);
          }
        };
        if (one) {
          ofElement(maps[el[0]], nd, yl, nl);
          continue;
        }
        while (nl > 0) {
          // the nodes hinted to el[0], the others kept for the next round
          const int32_t e = el[0];
          long ln[kCol];
          double ly[kCol];
          int nv = 0, nr = 0;
          for (int q = 0; q < nl; ++q) {
            if (el[q] == e) {
              ln[nv] = nd[q], ly[nv] = yl[q], ++nv;
            } else {
              nd[nr] = nd[q], el[nr] = el[q], yl[nr] = yl[q], ++nr;
            }
          }
          nl = nr;
          ofElement(maps[e], ln, ly, nv);
        }
      }
    }
  }
  // every node of the call has its final values when none is left to locate (the seed's steady
  // state: all inside their hinted element): no search, no step 3
  if (cache) cache->hits += hits, cache->laned += laned, cache->handed += handed;
  if (pending == 0) return;
  // 2. natural coordinates in the nearest element (clamped into it), the distance to that point
  //    and the body's velocity there (into target). Two passes: the nodes within each
  //    element's box first (most are inside it: located once), then the boxes grown by delta
  //    for the nodes still outside, skipping an element whose box is farther than the best
  //    distance so far (the clamped point lies in the element, hence in its box). Each node
  //    sees the elements in the same order whatever the loops around it (and whatever the
  //    node ranges of the calls). Distances are compared squared (one square root per node,
  //    at the end).
  // in the second pass, which node planes (x, y, z) hold a node still to locate: an element
  // whose grown box misses them in one direction has nothing to do (`planes`, when given:
  // per plane the first plane at or after it with such a node, nn[d] for none)
  double* plane[3] = {nullptr, nullptr, nullptr};
  const V4 glower = {g.lower[0], g.lower[1], g.lower[2], 0.0};
  const V4 gh     = {g.h[0], g.h[1], g.h[2], 1.0};
  // the node range of this call (global indices; lane 3 a range [0, 0] that is never empty)
  const V4 nmin = {double(w.lo[0] + nlo[0]), double(w.lo[1] + nlo[1]), double(w.lo[2] + nlo[2]),
                   0.0};
  const V4 nmax = {double(w.lo[0] + nhi[0] - 1), double(w.lo[1] + nhi[1] - 1),
                   double(w.lo[2] + nhi[2] - 1), 0.0};
  // whether the node planes [r0, r1] (global) miss every plane with a node to locate in some
  // direction (second pass, with `planes`)
  const V4 wlo = {double(w.lo[0]), double(w.lo[1]), double(w.lo[2]), 0.0};
  // with the cache's `pending` table: whether the node box [r0, r1] (global, within this call's
  // range) holds no node to locate, exactly (a summed-volume table of the pending nodes over
  // their own box [p_lo, p_hi] (global; built per pass), (m0 + 1) (m1 + 1) (m2 + 1) entries with
  // a zero first row, column and plane; [r0, r1] clipped to that box first)
  int32_t* sum = nullptr;
  long m0 = 0, m01 = 0;
  V4 first_node = {0, 0, 0, 0}, p_hi = {0, 0, 0, 0};
  auto planesMissed = [&](V4 r0, V4 r1) {
    if (sum) {
      r0 = max4(r0, first_node), r1 = min4(r1, p_hi);
      if (anyLane3(r1 < r0)) return true;  // the box misses the pending nodes' box
      const V4 a = r0 - first_node, b = r1 - first_node + 1.0;  // table corners (integers)
      const long a0 = static_cast<long>(a[0]), b0 = static_cast<long>(b[0]);
      const long a1 = m0 * static_cast<long>(a[1]), b1 = m0 * static_cast<long>(b[1]);
      const long a2 = m01 * static_cast<long>(a[2]), b2 = m01 * static_cast<long>(b[2]);
      return sum[b0 + b1 + b2] - sum[a0 + b1 + b2] - sum[b0 + a1 + b2] - sum[b0 + b1 + a2] +
                 sum[a0 + a1 + b2] + sum[a0 + b1 + a2] + sum[b0 + a1 + a2] - sum[a0 + a1 + a2] ==
             0;
    }
    if (!plane[0]) return false;
    const V4 l = r0 - wlo;  // local plane indices (exact integers)
    const V4 first = {plane[0][static_cast<long>(l[0])], plane[1][static_cast<long>(l[1])],
                      plane[2][static_cast<long>(l[2])], 0.0};
    return anyLane3(first > r1 - wlo);
  };
  V4 elo = {0, 0, 0, 0}, ehi = {0, 0, 0, 0};  // the largest box extents around corner 0
  bool extents = false;                         // elo, ehi made by the first pass
  const TrilinearPoly& VP = el.VP;
  for (int pass = 0; pass < 2 && pending > 0; ++pass) {
    const double grow = pass == 0 ? 0.0 : delta;
    // the planes of the nodes still to locate: for the second pass, and for the first after the
    // cache (most nodes located already)
    if (cache && cache->pending) {
      sum = cache->pending;
      // the pending nodes' box (local), then the table over it
      long q0[3] = {nhi[0], nhi[1], nhi[2]}, q1[3] = {nlo[0] - 1, nlo[1] - 1, nlo[2] - 1};
      for (long k = nlo[2]; k < nhi[2]; ++k)
        for (long j = nlo[1]; j < nhi[1]; ++j) {
          const double* sc = scratch + ny * j + nz * k;
          long i0 = nhi[0], i1 = nlo[0] - 1;
          for (long i = nlo[0]; i < nhi[0]; ++i) {
            if (sc[i] > 0) i0 = std::min(i0, i), i1 = i;
          }
          if (i1 < i0) continue;
          q0[0] = std::min(q0[0], i0), q1[0] = std::max(q1[0], i1);
          q0[1] = std::min(q0[1], j), q1[1] = j;
          q0[2] = std::min(q0[2], k), q1[2] = k;
        }
      if (q1[0] < q0[0]) break;  // none left (pending counts them: not reached)
      m0 = q1[0] - q0[0] + 2, m01 = m0 * (q1[1] - q0[1] + 2);
      first_node = V4{double(w.lo[0] + q0[0]), double(w.lo[1] + q0[1]), double(w.lo[2] + q0[2]), 0.0};
      p_hi = V4{double(w.lo[0] + q1[0]), double(w.lo[1] + q1[1]), double(w.lo[2] + q1[2]), 0.0};
      if (reach) {
        // every element's node range lies in that of the body's bounds (the same operations on
        // a box within them): none of this pass can hold a pending node if that range misses
        // their box (the seed's nodes beyond its end faces in the first pass)
        const V4 blo = {reach[0], reach[1], reach[2], 0.0};
        const V4 bhi = {reach[3], reach[4], reach[5], 0.0};
        const V4 b0 = max4(first_node, ceil4((blo - grow - glower) / gh - 1e-9));
        const V4 b1 = min4(p_hi, floor4((bhi + grow - glower) / gh + 1e-9));
        if (anyLane3(b1 < b0)) continue;
      }
      const long n1 = q1[1] - q0[1] + 2, n2 = q1[2] - q0[2] + 2;
      std::fill(sum, sum + m0 * n1, 0);  // the zero first plane
      for (long k = 1; k < n2; ++k) {
        int32_t* Sk = sum + m01 * k;
        std::fill(Sk, Sk + m0, 0);  // the zero first row
        for (long j = 1; j < n1; ++j) {
          int32_t* S = Sk + m0 * j;
          const double* sc = scratch + ny * (q0[1] + j - 1) + nz * (q0[2] + k - 1) + q0[0];
          S[0] = 0;
          int32_t row = 0;  // this row's pending nodes so far, plus the table below and behind
          for (long i = 1; i < m0; ++i) {
            row += sc[i - 1] > 0;
            S[i] = row + S[i - m0] + S[i - m01] - S[i - m0 - m01];
          }
        }
      }
    } else if (planes && (pass == 1 || cache)) {
      plane[0] = planes, plane[1] = planes + w.nn[0], plane[2] = planes + w.nn[0] + w.nn[1];
      std::fill(planes, planes + w.nn[0] + w.nn[1] + w.nn[2], 0.0);
      for (long k = nlo[2]; k < nhi[2]; ++k)
        for (long j = nlo[1]; j < nhi[1]; ++j)
          for (long i = nlo[0]; i < nhi[0]; ++i)
            if (scratch[i + ny * j + nz * k] > 0) plane[0][i] = plane[1][j] = plane[2][k] = 1;
      for (int d = 0; d < 3; ++d) {
        double next = static_cast<double>(w.nn[d]);
        for (long i = w.nn[d] - 1; i >= 0; --i) {
          if (plane[d][i] != 0) next = static_cast<double>(i);
          plane[d][i] = next;
        }
      }
    }
    // the second pass visits each element's own box when the first did not run (no extents
    // around corner 0): the same nodes in the same order
    extents |= pass == 0;
    for (size_t e = 0; e < n_elem; ++e) {
      if (alive && !alive[e]) continue;
      const int64_t* he = hex8 + 8 * e;
      // the element's box and its nodes, [r0, r1] (global indices; false when none or, in the
      // second pass, none in a plane with a node to locate)
      V4 lo = {0, 0, 0, 0}, hi = lo, r0 = lo, r1 = lo;
      auto box = [&]() {
#if defined(__AVX__)
        // each corner's x y z by one masked load (lane 3: 0), min / max per lane
        const __m256i m3 = _mm256_set_epi64x(0, -1, -1, -1);
        const V4 x0      = _mm256_maskload_pd(x + 3 * he[0], m3);
        lo = x0, hi = x0;
        for (int c = 1; c < 8; ++c) {
          const V4 q = _mm256_maskload_pd(x + 3 * he[c], m3);
          lo = q < lo ? q : lo, hi = q > hi ? q : hi;
        }
#else
        // x y in a pair of lanes, z alone (loads folded into min / max)
        const V2 xy0 = load2(x + 3 * he[0]);
        const double z0 = x[3 * he[0] + 2];
        V2 lo2 = xy0, hi2 = xy0;
        double loz = z0, hiz = z0;
        for (int c = 1; c < 8; ++c) {
          const double* p = x + 3 * he[c];
          const V2 q = load2(p);
          lo2 = q < lo2 ? q : lo2, hi2 = q > hi2 ? q : hi2;
          loz = p[2] < loz ? p[2] : loz, hiz = p[2] > hiz ? p[2] : hiz;
        }
        lo = V4{lo2[0], lo2[1], loz, 0.0}, hi = V4{hi2[0], hi2[1], hiz, 0.0};
        const V4 x0 = {xy0[0], xy0[1], z0, 0.0};
#endif
        if (pass == 0) {  // the extents around corner 0, for the second pass
          elo = max4(elo, x0 - lo), ehi = max4(ehi, hi - x0);
        }
        // the nodes in the (grown) box, clipped to this call's: the same integer ranges as
        // ceil((lo - grow - lower) / h - 1e-9) .. floor((hi + grow - lower) / h + 1e-9) per
        // direction (the same operations, in vector lanes)
        r0 = max4(nmin, ceil4((lo - grow - glower) / gh - 1e-9));
        r1 = min4(nmax, floor4((hi + grow - glower) / gh + 1e-9));
        return !anyLane3(r1 < r0) && !planesMissed(r0, r1);
      };
      // the nodes to visit, [i0, i1] x [j0, j1] x [k0, k1]: in the first pass the box's; in the
      // second pass first those of a box around corner 0 that holds every element's (the
      // largest extents of the first pass, with a margin far above round-off), the element's
      // own box only once such a node is still to be located (most elements have none)
      bool boxed = pass == 0 || !extents;
      if (boxed) {
        if (!box()) continue;
      } else {
        const V4 x0 = load3(x + 3 * he[0]);
        r0 = max4(nmin, ceil4((x0 - elo - grow - glower) / gh - 1e-6));
        r1 = min4(nmax, floor4((x0 + ehi + grow - glower) / gh + 1e-6));
        if (anyLane3(r1 < r0) || planesMissed(r0, r1)) continue;
      }
      const long i0 = static_cast<long>(r0[0]), i1 = static_cast<long>(r1[0]);
      const long j0 = static_cast<long>(r0[1]), j1 = static_cast<long>(r1[1]);
      const long k0 = static_cast<long>(r0[2]), k1 = static_cast<long>(r1[2]);
      // the element's polynomials and inverse, formed for the first node to locate in it
      bool formed = false;
      for (long gk = k0; gk <= k1; ++gk) {
        for (long gj = j0; gj <= j1; ++gj) {
          const long row = ny * (gj - w.lo[1]) + nz * (gk - w.lo[2]) - w.lo[0];
          for (long gi = i0; gi <= i1; ++gi) {
            const long n = row + gi;
            const double best = scratch[n];  // squared
            if (!(best > 0)) continue;  // not to locate, or found inside already
            if (!boxed) {
              if (!box()) goto next_element;
              boxed = true;
            }
            if (pass == 1 && anyLane3((V4{double(gi), double(gj), double(gk), 0.0} < r0) |
                                      (V4{double(gi), double(gj), double(gk), 0.0} > r1))) {
              continue;  // in the box around corner 0, not in the element's
            }
            const V4 xn = {g.lower[0] + gi * g.h[0], g.lower[1] + gj * g.h[1],
                           g.lower[2] + gk * g.h[2], 0.0};
            // the squared distance to the element's box
            const V4 o = max4(max4(lo - xn, xn - hi), V4{0, 0, 0, 0});
            const double db = dot3(o, o);
            if (db > 0 && db >= best) continue;
            if (!formed) {
              // the corners again by a pointer the compiler cannot see to be `he` (an empty
              // asm): it keeps none of the box loop's corner addresses live (spilled) for this
              const int64_t* hc = he;
              __asm__("" : "+r"(hc));
              el.form(hc, x, v, a, v_shift);
              formed = true;
            }
            // clamped into the element, the distance to its point there, the body's velocity
            V4 xi;
            double dd;
            if (!el.clampedPoint(xn, snap2, xi, dd)) continue;  // another element is nearer
            if (dd < best) {
              scratch[n] = dd;
              if (dd == 0) --pending;
              if (cache) cache->elem[n] = static_cast<int32_t>(e);
              const V4 vc = VP.at(xi[0], xi[1], xi[2]);
              for (int d = 0; d < 3; ++d) target[3 * n + d] = vc[d];
            }
          }
        }
      }
    next_element:;
    }
  }
  if (plane[0] && planes == weight) {
    std::fill(weight, weight + w.nn[0] + w.nn[1] + w.nn[2], 0.0);  // the planes' scratch
  }
  // 3. weights (every node of the call: its only write of the weight), 1 on or inside the
  //    surface, a smooth ramp to 0 at delta outside; target 0 for a node in no element's reach
  //    or not to locate (the others got theirs from the hint or the search)
  forNodes([&](long n) {
    const double dist2 = scratch[n];
    if (dist2 == 0) {  // on or inside the surface: 1 - smoothstep01(0), exactly
      weight[n] = 1.0;
      return;
    }
    if (cache) cache->elem[n] = -1;  // the hint: only a node inside an element
    if (!(dist2 > 0) || !std::isfinite(dist2)) {  // not to locate, or in no element's reach
      weight[n] = 0.0;
      for (int d = 0; d < 3; ++d) target[3 * n + d] = 0;
      return;
    }
    weight[n] = 1.0 - smoothstep01(std::sqrt(dist2) / delta);
  });
}


}  // namespace celeris::coupler
