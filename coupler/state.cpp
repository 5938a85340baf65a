#include "coupler/state.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/log.hpp"

namespace celeris::coupler {

using wire::ProtocolError;

void Background::setWindow(const Box3& box) {
  if (box == window && !cell_stress.empty()) return;
  window = box;
  releaseWindowData();
  dropOutputs();  // a STEP composed for the old window is not this one's
  const long nc = box.count(), nn = box.nodes().count();
  cell_stress.assign(6 * nc, 0.0);
  cell_density.assign(nc, 0.0);
  node_velocity.assign(3 * nn, 0.0);
  art_volume.assign(nc, 0.0);
  fraction.assign(nc, 0.0);
  real_stress.assign(6 * nc, 0.0);
  real_state.assign(nc, 0);
  node_force.assign(3 * nn, 0.0);
  node_dmass.assign(nn, 0.0);
  deposit.assign(kDepLanes * nc, 0.0);
  if (pin || !node_pin_weight.empty()) {
    node_pin_weight.assign(nn, 0.0);
    node_pin_velocity.assign(3 * nn, 0.0);
    pin_scratch.assign(nn, 0.0);
  }
  ++window_version;
}

WindowView Background::view() {
  WindowView w;
  for (int d = 0; d < 3; ++d) {
    w.lo[d] = window.lo[d];
    w.hi[d] = window.hi[d];
    w.nc[d] = window.hi[d] - window.lo[d];
    w.nn[d] = w.nc[d] + 1;
  }
  w.cell_stress   = in_stress ? in_stress : cell_stress.data();
  w.cell_density  = in_density ? in_density : cell_density.data();
  w.node_velocity = in_velocity ? in_velocity : node_velocity.data();
  w.art_volume    = art_volume.data();
  w.fraction      = fraction.data();
  w.real_stress   = real_stress.data();
  w.real_state    = real_state.data();
  w.node_force    = forceOut();
  w.node_dmass    = dmassOut();
  w.force_zeroed  = out_zeroed && outputsInStep();
  w.deposit       = deposit.data();
  return w;
}

void Background::checkTiling() const {
  long total = 0;
  for (size_t r = 0; r < blocks.size(); ++r) {
    total += blocks[r].count();
    for (size_t s = r + 1; s < blocks.size(); ++s) {
      if (!blocks[r].intersect(blocks[s]).empty()) {
        throw CommError(strf("euler ranks %zu and %zu declared overlapping blocks of cells", r, s));
      }
    }
  }
  if (total != gridBox().count()) {
    throw CommError(strf("the euler ranks' blocks cover %ld of the grid's %ld cells", total,
                         gridBox().count()));
  }
}

namespace {
/// A face key independent of orientation and starting node.
std::array<int64_t, 4> faceKey(const int64_t* f) {
  std::array<int64_t, 4> k{f[0], f[1], f[2], f[3]};
  std::sort(k.begin(), k.end());
  return k;
}
}  // namespace

void Body::build(const std::vector<const wire::Message*>& meshes) {
  const int nranks = static_cast<int>(meshes.size());
  ranks.assign(nranks, {});
  node_gid.clear();
  elem_gid.clear();
  node_index.clear();
  elem_index.clear();
  // nodes
  for (int r = 0; r < nranks; ++r) {
    const wire::Message& m = *meshes[r];
    const auto ids   = m.i64("node_id", {0});
    const auto owned = m.u8("node_owned", {ids.size()});
    RankPart& part   = ranks[r];
    part.node.resize(ids.size());
    part.owned.assign(owned.begin(), owned.end());
    std::unordered_map<int64_t, int> seen;
    for (size_t i = 0; i < ids.size(); ++i) {
      if (ids[i] < 0) {
        throw ProtocolError(strf("lagrange rank %d MESH: node_id[%zu] = %lld is negative", r, i,
                                 static_cast<long long>(ids[i])));
      }
      if (!seen.emplace(ids[i], 1).second) {
        throw ProtocolError(strf("lagrange rank %d MESH: node id %lld appears twice", r,
                                 static_cast<long long>(ids[i])));
      }
      auto it = node_index.find(ids[i]);
      if (it == node_index.end()) {
        it = node_index.emplace(ids[i], static_cast<int64_t>(node_gid.size())).first;
        node_gid.push_back(ids[i]);
      }
      part.node[i] = it->second;
    }
    part.has_mesh = true;
  }
  // elements
  hex8.clear();
  alive.clear();
  for (int r = 0; r < nranks; ++r) {
    const wire::Message& m = *meshes[r];
    const auto eid  = m.i64("element_id", {0});
    const auto conn = m.i64("hex8", {eid.size(), 8});
    const auto al   = m.u8("element_alive", {eid.size()});
    RankPart& part  = ranks[r];
    part.elem.resize(eid.size());
    for (size_t e = 0; e < eid.size(); ++e) {
      if (!elem_index.emplace(eid[e], static_cast<int64_t>(elem_gid.size())).second) {
        throw ProtocolError(strf("lagrange rank %d MESH: element id %lld is also on another rank "
                                 "or twice on this one (elements are owned by one rank)",
                                 r, static_cast<long long>(eid[e])));
      }
      part.elem[e] = static_cast<int64_t>(elem_gid.size());
      elem_gid.push_back(eid[e]);
      for (int n = 0; n < 8; ++n) {
        auto it = node_index.find(conn[8 * e + n]);
        if (it == node_index.end()) {
          throw ProtocolError(strf("lagrange rank %d MESH: hex8[%zu][%d] = %lld is not a node id "
                                   "of any rank",
                                   r, e, n, static_cast<long long>(conn[8 * e + n])));
        }
        for (int p = 0; p < n; ++p) {
          if (conn[8 * e + p] == conn[8 * e + n]) {
            throw ProtocolError(strf("lagrange rank %d MESH: element %lld repeats node %lld", r,
                                     static_cast<long long>(eid[e]),
                                     static_cast<long long>(conn[8 * e + n])));
          }
        }
        hex8.push_back(it->second);
      }
      alive.push_back(al[e] ? 1 : 0);
    }
  }
  auto identity = [](const std::vector<int64_t>& map, size_t count) {
    if (map.size() != count) return false;
    int64_t off = 0;
    for (size_t i = 0; i < count; ++i) off |= map[i] ^ static_cast<int64_t>(i);
    return off == 0;
  };
  for (RankPart& part : ranks) {
    part.whole_nodes = nranks == 1 && identity(part.node, nodes());
    part.whole_elems = identity(part.elem, elems());
  }
  // surface: union of the ranks' faces, minus those reported twice (inter-rank faces)
  std::map<std::array<int64_t, 4>, std::pair<int, std::array<int64_t, 4>>> count;
  faces_version = 0;
  for (int r = 0; r < nranks; ++r) {
    const wire::Message& m = *meshes[r];
    const auto f = m.i64("face", {0, 4});
    faces_version += m.i64("faces_version", {1})[0];
    for (size_t i = 0; i < f.size() / 4; ++i) {
      std::array<int64_t, 4> q{};
      for (int b = 0; b < 4; ++b) {
        auto it = node_index.find(f[4 * i + b]);
        if (it == node_index.end()) {
          throw ProtocolError(strf("lagrange rank %d MESH: face[%zu][%d] = %lld is not a node id",
                                   r, i, b, static_cast<long long>(f[4 * i + b])));
        }
        q[b] = it->second;
      }
      const auto key = faceKey(q.data());
      for (int b = 1; b < 4; ++b) {
        if (key[b] == key[b - 1]) {
          throw ProtocolError(strf("lagrange rank %d MESH: face %zu repeats a node", r, i));
        }
      }
      auto& slot = count[key];
      slot.first += 1;
      slot.second = q;
    }
  }
  faces.clear();
  for (const auto& [key, val] : count) {
    if (val.first == 1) faces.insert(faces.end(), val.second.begin(), val.second.end());
  }
  wetted.assign(faces.size() / 4, 1);
  ++version;
  ++surface_version;
  const size_t n = nodes(), e = elems();
  x.resize(3 * n, 0.0), v.resize(3 * n, 0.0), a.resize(3 * n, 0.0), mass.resize(n, 0.0);
  stress.resize(6 * e, 0.0), density.resize(e, 0.0);
}

void Body::markWetted(const Background& bg) {
  ++surface_version;
  wetted.assign(faces.size() / 4, 1);
  for (size_t f = 0; f < faces.size() / 4; ++f) {
    for (int d = 0; d < 3; ++d) {
      for (int side = 0; side < 2; ++side) {
        if (bg.boundary[2 * d + side].type != scene::EulerBoundary::Type::Symmetry) continue;
        const double plane = side ? bg.grid.upper[d] : bg.grid.lower[d];
        const double tol   = 1e-9 * bg.geom.h[d] + 1e-12 * std::abs(plane);
        bool on = true;
        for (int b = 0; b < 4 && on; ++b) on = std::abs(x[3 * faces[4 * f + b] + d] - plane) <= tol;
        if (on) wetted[f] = 0;
      }
    }
  }
}

void Body::bounds(double lo[3], double hi[3]) const {
  if (bounds_version != version) {
    double* b = bounds_memo;
    for (int d = 0; d < 3; ++d) b[d] = INFINITY, b[3 + d] = -INFINITY;
    for (size_t i = 0; i < nodes(); ++i) {
      for (int d = 0; d < 3; ++d) {
        b[d]     = std::min(b[d], x[3 * i + d]);
        b[3 + d] = std::max(b[3 + d], x[3 * i + d]);
      }
    }
    bounds_version = version;
  }
  for (int d = 0; d < 3; ++d) lo[d] = bounds_memo[d], hi[d] = bounds_memo[3 + d];
}

double Body::volume() const {
  // each hex8 by its exact volume: one 2x2x2 Gauss rule of det J (k = 1 sampling)
  std::vector<double> sx(3 * elems()), sw(elems()), sv(3 * elems()), sa(3 * elems()),
      sr(elems()), ss(6 * elems());
  std::vector<int64_t> se(elems());
  KernelCounts c;
  const size_t n = sampleBody(elems(), hex8.data(), alive.data(), x.data(), v.data(), a.data(),
                              stress.data(), density.data(), 1, 0.0, sx.data(), sw.data(),
                              sv.data(), sa.data(), sr.data(), ss.data(), se.data(), c);
  double vol = 0;
  for (size_t q = 0; q < n; ++q) vol += sw[q];
  return vol;
}

}  // namespace celeris::coupler
