#include "solvers/euler/halo.hpp"

#include <algorithm>
#include <chrono>

namespace celeris::euler {

using Type = scene::EulerBoundary::Type;

Halo::Halo(MPI_Comm cart, const Layout& L, const std::array<scene::EulerBoundary, 6>& bc,
           int max_fields)
    : cart_(cart), L_(L), bc_(bc) {
  for (int d = 0; d < 3; ++d) {
    MPI_Cart_shift(cart_, d, 1, &neighbour_[2 * d], &neighbour_[2 * d + 1]);
  }
  long slab = 0;
  for (int d = 0; d < 3; ++d) {
    const int a = (d + 1) % 3, b = (d + 2) % 3;
    slab = std::max(slab, static_cast<long>(kHalo) * L.padded[a] * L.padded[b]);
  }
  for (int s = 0; s < 2; ++s) {
    send_[s].resize(slab * 3 * max_fields);
    recv_[s].resize(slab * 3 * max_fields);
  }
}

namespace {

/// The two directions other than d, the faster (smaller stride) one first.
inline void others(int d, int& inner, int& outer) {
  inner = d == 0 ? 1 : 0;
  outer = d == 2 ? 1 : 2;
}

/// Visit the slab of `kHalo` layers starting at d-index `first` over the whole padded extent of
/// the other two directions, the innermost loop over the fastest of them.
template <class F>
void slab(const Layout& L, int d, int first, F&& f) {
  int a, b;
  others(d, a, b);
  const long sa = L.stride[a];
  for (int layer = 0; layer < kHalo; ++layer) {
    for (int jb = -kHalo; jb < L.padded[b] - kHalo; ++jb) {
      std::array<int, 3> ix{};
      ix[d]           = first + layer;
      ix[a]           = -kHalo;
      ix[b]           = jb;
      const long base = L.idx(ix[0], ix[1], ix[2]);
      for (int ja = 0; ja < L.padded[a]; ++ja) f(base + ja * sa);
    }
  }
}

int components(const HaloField& f) { return f.kind == HaloField::Kind::Node ? 3 : 1; }

}  // namespace

void Halo::pack(int d, int side, const HaloField& f, double*& out) const {
  // cells and faces: owned layers [0, h) / [n - h, n); nodes: [1, 1 + h) / [n - h, n)
  const int n     = L_.n[d];
  const bool node = f.kind == HaloField::Kind::Node;
  const int first = side == 0 ? (node ? 1 : 0) : n - kHalo;
  for (int c = 0; c < components(f); ++c) {
    const double* a = f.a[c];
    slab(L_, d, first, [&](long i) { *out++ = a[i]; });
  }
}

void Halo::unpack(int d, int side, const HaloField& f, const double*& in) {
  const int n     = L_.n[d];
  const bool node = f.kind == HaloField::Kind::Node;
  const int first = side == 0 ? -kHalo : (node ? n + 1 : n);
  for (int c = 0; c < components(f); ++c) {
    double* a = f.a[c];
    slab(L_, d, first, [&](long i) { a[i] = *in++; });
  }
}

void Halo::fillPhysical(int d, int side, const HaloField& f) {
  int a, b;
  others(d, a, b);
  const int n  = L_.n[d];
  const long sd = L_.stride[d], sa = L_.stride[a];
  const scene::EulerBoundary& bc = bc_[2 * d + side];
  // The ghost entries of one row along d (per layer g and component): a copy of entry `src`
  // times `sign`, or `value` (src < 0); indices along d.
  struct Ghost {
    double* x;
    int dst, src;
    double sign, value;
  };
  Ghost ghost[3 * kHalo];
  int count = 0;
  for (int g = 1; g <= kHalo; ++g) {
    switch (f.kind) {
      case HaloField::Kind::Cell: {
        const bool mirror = bc.type == Type::Symmetry;
        const int src     = mirror ? (side == 0 ? g - 1 : n - g) : (side == 0 ? 0 : n - 1);
        ghost[count++]    = {f.a[0], side == 0 ? -g : n - 1 + g, src,
                             mirror ? double(f.parity[d]) : 1.0, 0.0};
        break;
      }
      case HaloField::Kind::Face:
        // face index = lower face of a cell; faces 0..n are computed, the rest are ghosts
        if (f.face_dir == d) {
          ghost[count++] = {f.a[0], side == 0 ? -g : n + g, side == 0 ? 0 : n, 1.0, 0.0};
        } else {
          ghost[count++] = {f.a[0], side == 0 ? -g : n - 1 + g, -1, 1.0, 0.0};
        }
        break;
      case HaloField::Kind::Node:
        for (int c = 0; c < 3; ++c) {
          const int dst = side == 0 ? -g : n + g;
          if (bc.type == Type::Symmetry) {
            ghost[count++] = {f.a[c], dst, side == 0 ? g : n - g, c == d ? -1.0 : 1.0, 0.0};
          } else if (bc.type == Type::Outflow) {
            ghost[count++] = {f.a[c], dst, side == 0 ? 0 : n, 1.0, 0.0};
          } else {
            ghost[count++] = {f.a[c], dst, -1, 1.0, bc.velocity[c]};
          }
        }
        break;
    }
  }
  // One face row (along a, the faster of the other two directions) per ghost: contiguous on the
  // y and z faces, stride padded[0] on the x faces. Filling the x faces row by row along x
  // instead (the ghosts of one row are adjacent) was slower: 1 rank, 96^3, halo 12-23 against
  // 8-16 ns per cell and step (the hardware prefetcher follows the constant stride).
  const int na = L_.padded[a];
  for (int jb = -kHalo; jb < L_.padded[b] - kHalo; ++jb) {
    std::array<int, 3> ix{};
    ix[a]           = -kHalo;
    ix[b]           = jb;
    ix[d]           = 0;
    const long row0 = L_.idx(ix[0], ix[1], ix[2]);  // d-index 0 of this face row
    for (int m = 0; m < count; ++m) {
      const Ghost& gh = ghost[m];
      double* x       = gh.x;
      const long go = row0 + gh.dst * sd, so = row0 + gh.src * sd;
      if (gh.src >= 0) {
        for (int ja = 0; ja < na; ++ja) x[go + ja * sa] = gh.sign * x[so + ja * sa];
      } else {
        for (int ja = 0; ja < na; ++ja) x[go + ja * sa] = gh.value;
      }
    }
  }
}

void Halo::exchange(std::initializer_list<HaloField> fields) {
  for (int d = 0; d < 3; ++d) {
    const int lo = neighbour_[2 * d], hi = neighbour_[2 * d + 1];
    if (lo != MPI_PROC_NULL || hi != MPI_PROC_NULL) {
      const auto t0 = std::chrono::steady_clock::now();
      double* out[2] = {send_[0].data(), send_[1].data()};
      for (const auto& f : fields) {
        pack(d, 0, f, out[0]);
        pack(d, 1, f, out[1]);
      }
      const int count = static_cast<int>(out[0] - send_[0].data());
      MPI_Request req[4];
      MPI_Irecv(recv_[0].data(), count, MPI_DOUBLE, lo, 100 + d, cart_, &req[0]);
      MPI_Irecv(recv_[1].data(), count, MPI_DOUBLE, hi, 200 + d, cart_, &req[1]);
      MPI_Isend(send_[0].data(), count, MPI_DOUBLE, lo, 200 + d, cart_, &req[2]);
      MPI_Isend(send_[1].data(), count, MPI_DOUBLE, hi, 100 + d, cart_, &req[3]);
      MPI_Waitall(4, req, MPI_STATUSES_IGNORE);
      const double* in[2] = {recv_[0].data(), recv_[1].data()};
      for (const auto& f : fields) {
        if (lo != MPI_PROC_NULL) {
          unpack(d, 0, f, in[0]);
        } else {
          in[0] += static_cast<long>(components(f)) * kHalo * L_.padded[(d + 1) % 3] *
                   L_.padded[(d + 2) % 3];
        }
        if (hi != MPI_PROC_NULL) {
          unpack(d, 1, f, in[1]);
        } else {
          in[1] += static_cast<long>(components(f)) * kHalo * L_.padded[(d + 1) % 3] *
                   L_.padded[(d + 2) % 3];
        }
      }
      comm_seconds_ +=
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    for (const auto& f : fields) {
      if (lo == MPI_PROC_NULL) fillPhysical(d, 0, f);
      if (hi == MPI_PROC_NULL) fillPhysical(d, 1, f);
    }
  }
}

}  // namespace celeris::euler
