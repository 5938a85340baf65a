// The explicit step of celeris-lagrange: node pass (accelerate, constrain, move) and element
// pass (strain rate, objective stress update, bulk viscosity, hourglass, internal forces, stable
// step), one kernel per block so that the material dispatches once per block.
#include "solvers/lagrange/solver.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>

#include "core/error.hpp"
#include "core/log.hpp"
#include "solvers/lagrange/element.hpp"
#include "solvers/lagrange/weibull.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace celeris::lagrange {

double Energies::balanceError() const {
  const double scale = std::max({std::abs(initial), std::abs(external_work), std::abs(total()),
                                 std::numeric_limits<double>::min()});
  return (total() - initial - external_work) / scale;
}

namespace {

enum BadCode { kBadVolume = 1, kBadStress = 2, kBadVelocity = 3, kBadJacobian = 4 };

/// Hughes-Winget rotation R = (I - A)^-1 (I + A), A = skew(dt W / 2), applied as R s R^T.
inline void rotateStress(const double w[3], double dt, double* s) noexcept {
  const double a1 = 0.5 * dt * w[0], a2 = 0.5 * dt * w[1], a3 = 0.5 * dt * w[2];
  const double aa = a1 * a1 + a2 * a2 + a3 * a3;
  if (aa == 0.0) return;
  const double f = 2.0 / (1.0 + aa);
  // A = [[0,-a3,a2],[a3,0,-a1],[-a2,a1,0]]; A^2 = a a^T - |a|^2 I.
  double R[3][3] = {{1 + f * (a1 * a1 - aa), f * (-a3 + a1 * a2), f * (a2 + a1 * a3)},
                    {f * (a3 + a2 * a1), 1 + f * (a2 * a2 - aa), f * (-a1 + a2 * a3)},
                    {f * (-a2 + a3 * a1), f * (a1 + a3 * a2), 1 + f * (a3 * a3 - aa)}};
  const double S[3][3] = {{s[0], s[3], s[5]}, {s[3], s[1], s[4]}, {s[5], s[4], s[2]}};
  double RS[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) RS[i][j] = R[i][0] * S[0][j] + R[i][1] * S[1][j] + R[i][2] * S[2][j];
  }
  auto out = [&](int i, int j) { return RS[i][0] * R[j][0] + RS[i][1] * R[j][1] + RS[i][2] * R[j][2]; };
  s[0] = out(0, 0), s[1] = out(1, 1), s[2] = out(2, 2);
  s[3] = out(0, 1), s[4] = out(1, 2), s[5] = out(2, 0);
}

/// Constitutive update of one point: `s` is the rotated stress sigma^n (in) and sigma^{n+1} (out),
/// `de` the strain increment D dt. Returns the sound speed. `energy` (J) and `v0` feed the
/// Mie-Grueneisen pressure; `dv` is the volume change of the step.
template <Model M>
inline double materialUpdate(const MaterialParams& m, double* s, const double* de, double rate,
                             double rho, double& ep, double yield0, double energy_star,
                             double v0, double dv, double& energy_new, bool damaged,
                             double& secant) noexcept {
  (void)rate, (void)ep, (void)yield0, (void)energy_star, (void)v0, (void)dv, (void)energy_new;
  const double tr = de[0] + de[1] + de[2];
  if constexpr (M == Model::Elastic) {
    const double l = m.lambda * tr, t = 2.0 * m.mu;
    s[0] += l + t * de[0], s[1] += l + t * de[1], s[2] += l + t * de[2];
    s[3] += t * de[3], s[4] += t * de[4], s[5] += t * de[5];
    if (damaged) {
      const double mean = std::min(0.0, (s[0] + s[1] + s[2]) / 3.0);
      s[0] = s[1] = s[2] = mean;
      s[3] = s[4] = s[5] = 0;
    }
    return std::sqrt(m.wave_modulus() / rho);
  } else {
    double mean     = (s[0] + s[1] + s[2]) / 3.0;
    const double t3 = tr / 3.0, two_mu = 2.0 * m.mu;
    double dev[6] = {s[0] - mean + two_mu * (de[0] - t3), s[1] - mean + two_mu * (de[1] - t3),
                     s[2] - mean + two_mu * (de[2] - t3), s[3] + two_mu * de[3],
                     s[4] + two_mu * de[4],               s[5] + two_mu * de[5]};
    double scale = 1.0;
    if constexpr (M == Model::JohnsonCook) {
      if (rate > m.jc_rate0) scale = 1.0 + m.jc_C * std::log(rate / m.jc_rate0);
    }
    if (damaged) {
      for (double& d : dev) d = 0.0;
      secant = 0.0;
    } else {
      const double ss = dev[0] * dev[0] + dev[1] * dev[1] + dev[2] * dev[2] +
                        2.0 * (dev[3] * dev[3] + dev[4] * dev[4] + dev[5] * dev[5]);
      const double dl = radialReturn(m, yield0, scale, dev, ep);
      // Secant shear stiffness of the step (q_new / q_trial): scales the hourglass stiffness
      // so that hourglass control does not stiffen plastic flow.
      if (dl > 0) secant = 1.0 - 3.0 * m.mu * dl / std::sqrt(1.5 * ss);
    }
    double bulk = m.bulk;
    if constexpr (M == Model::MieGruneisenJ2) {
      // Deviatoric work is in energy_star already; solve E^{n+1} = E* - p^{n+1} dv / 2 with
      // p^{n+1} = A + B E^{n+1} / V0 exactly (p linear in E).
      const MgPressure pr = mieGruneisen(m, rho);
      energy_new = (energy_star - 0.5 * pr.A * dv) / (1.0 + 0.5 * pr.B * dv / v0);
      const double p = pr.A + pr.B * energy_new / v0;
      mean = -p;
      bulk = mieGruneisenBulk(m, rho, p, energy_new / v0);
    } else {
      mean += m.bulk * tr;
    }
    if (damaged) mean = std::min(mean, 0.0);
    s[0] = dev[0] + mean, s[1] = dev[1] + mean, s[2] = dev[2] + mean;
    s[3] = dev[3], s[4] = dev[4], s[5] = dev[5];
    return std::sqrt((bulk + 4.0 / 3.0 * m.mu) / rho);
  }
}

/// Hughes-Winget rotation of four 3-vectors stored as g[4 i + a] (component i of vector a).
inline void rotateVectors4(const double w[3], double dt, double* g) noexcept {
  const double a1 = 0.5 * dt * w[0], a2 = 0.5 * dt * w[1], a3 = 0.5 * dt * w[2];
  const double aa = a1 * a1 + a2 * a2 + a3 * a3;
  if (aa == 0.0) return;
  const double f = 2.0 / (1.0 + aa);
  const double R[3][3] = {{1 + f * (a1 * a1 - aa), f * (-a3 + a1 * a2), f * (a2 + a1 * a3)},
                          {f * (a3 + a2 * a1), 1 + f * (a2 * a2 - aa), f * (-a1 + a2 * a3)},
                          {f * (-a2 + a3 * a1), f * (a1 + a3 * a2), 1 + f * (a3 * a3 - aa)}};
  for (int a = 0; a < 4; ++a) {
    const double u0 = g[a], u1 = g[4 + a], u2 = g[8 + a];
    g[a]     = R[0][0] * u0 + R[0][1] * u1 + R[0][2] * u2;
    g[4 + a] = R[1][0] * u0 + R[1][1] * u1 + R[1][2] * u2;
    g[8 + a] = R[2][0] * u0 + R[2][1] * u1 + R[2][2] * u2;
  }
}

inline double ddot6(const double* a, const double* b) noexcept {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + 2.0 * (a[3] * b[3] + a[4] * b[4] + a[5] * b[5]);
}

/// The deviatoric work per unit volume of a step of the Mie-Grueneisen + J2 model, for its
/// energy predictor E*: the mean over the step of the old deviator of `s_rot` and its elastic
/// trial by the strain increment `de` (trace `tr_de`) returned to the yield surface (zero when
/// damaged), contracted with de. The plastic strain is not advanced (the material update does).
inline double deviatoricStepWork(const MaterialParams& mat, double yield0, const double* s_rot,
                                 const double* de, double tr_de, bool damaged, double ep) noexcept {
  const double mean = (s_rot[0] + s_rot[1] + s_rot[2]) / 3.0;
  const double dev_old[6] = {s_rot[0] - mean, s_rot[1] - mean, s_rot[2] - mean,
                             s_rot[3], s_rot[4], s_rot[5]};
  double tmp[6] = {dev_old[0], dev_old[1], dev_old[2], dev_old[3], dev_old[4], dev_old[5]};
  const double t3 = tr_de / 3.0, two_mu = 2.0 * mat.mu;
  tmp[0] += two_mu * (de[0] - t3), tmp[1] += two_mu * (de[1] - t3);
  tmp[2] += two_mu * (de[2] - t3), tmp[3] += two_mu * de[3];
  tmp[4] += two_mu * de[4], tmp[5] += two_mu * de[5];
  if (damaged) {
    for (double& d : tmp) d = 0;
  } else {
    radialReturn(mat, yield0, 1.0, tmp, ep);
  }
  double sum[6];
  for (int i = 0; i < 6; ++i) sum[i] = 0.5 * (dev_old[i] + tmp[i]);
  return ddot6(sum, de);
}

}  // namespace

// --- construction ------------------------------------------------------------------------------

Solver::Solver(const scene::LagrangeSpec& spec, Mesh mesh, Partition partition)
    : mesh_(std::move(mesh)), par_(std::move(partition)) {
  bbar_         = spec.formulation == "b-bar";
  hg_stiffness_ = spec.hourglass == "stiffness";
  hg_coef_      = spec.hourglass_coefficient;
  q_lin_        = spec.q_linear;
  q_quad_       = spec.q_quadratic;
  dt_scale_     = spec.time_step_scale;
  erosion_      = spec.erosion;
  threads_      = std::max(1, spec.threads);
  const size_t N = mesh_.numNodes(), E = mesh_.numElements();
  const size_t npts = bbar_ ? 8 : 1;
  if (par_.size < 1 || par_.rank < 0 || par_.rank >= par_.size) par_ = Partition{};
  e0_ = E * static_cast<size_t>(par_.rank) / static_cast<size_t>(par_.size);
  e1_ = E * static_cast<size_t>(par_.rank + 1) / static_cast<size_t>(par_.size);
  if (par_.size > 1) {
    f_node_.assign(3 * N, 0.0);
    g_stress_.assign(6 * E, 0.0);
    g_volume_.assign(E, 0.0);
    g_energy_.assign(E, 0.0);
  }
  x_ = mesh_.nodes;
  v_.assign(3 * N, 0.0);
  a_.assign(3 * N, 0.0);
  f_ext_.assign(3 * N, 0.0);
  node_mass_.assign(N, 0.0);
  stress_.assign(6 * E, 0.0);
  if (npts > 1) qp_stress_.assign(6 * E * npts, 0.0);
  q_.assign(E, 0.0);
  volume_.assign(E, 0.0);
  volume0_.assign(E, 0.0);
  elem_mass_.assign(E, 0.0);
  elem_energy_.assign(E, 0.0);
  elem_hg_energy_.assign(E, 0.0);
  if (hg_stiffness_ && !bbar_) hg_force_.assign(12 * E, 0.0);
  corner_force_.assign(24 * E, 0.0);

  // Reference volumes (geometry only), then the blocks (Weibull draws scale with the volume),
  // then element and lumped nodal masses.
  for (size_t e = 0; e < E; ++e) {
    double x[8], y[8], z[8], bx[8], by[8], bz[8], c[3] = {0, 0, 0}, vol, amax;
    for (int k = 0; k < 8; ++k) {
      for (int i = 0; i < 3; ++i) c[i] += mesh_.nodes[3 * mesh_.hex[8 * e + k] + i] / 8;
    }
    for (int k = 0; k < 8; ++k) {
      const double* p = &mesh_.nodes[3 * mesh_.hex[8 * e + k]];
      x[k] = p[0] - c[0], y[k] = p[1] - c[1], z[k] = p[2] - c[2];
    }
    volumeDerivative(x, y, z, bx, by, bz, vol, amax);
    volume_[e] = volume0_[e] = vol;
  }
  setupBlocks(spec);
  for (const auto& b : blocks_) {
    for (size_t e = b.begin; e < b.end; ++e) {
      elem_mass_[e] = b.mat.rho0 * volume0_[e];
      for (int k = 0; k < 8; ++k) node_mass_[mesh_.hex[8 * e + k]] += elem_mass_[e] / 8;
    }
  }
  // CSR node -> corners.
  node_corner_offset_.assign(N + 1, 0);
  for (size_t c = 0; c < 8 * E; ++c) ++node_corner_offset_[mesh_.hex[c] + 1];
  for (size_t n = 0; n < N; ++n) node_corner_offset_[n + 1] += node_corner_offset_[n];
  node_corner_.resize(8 * E);
  {
    std::vector<int32_t> fill(node_corner_offset_.begin(), node_corner_offset_.end() - 1);
    for (size_t c = 0; c < 8 * E; ++c) node_corner_[fill[mesh_.hex[c]]++] = static_cast<int32_t>(c);
  }
  for (size_t n = 0; n < N; ++n) {
    if (node_mass_[n] <= 0) {
      throw InputError(strf("lagrange.mesh: node %zu at (%g, %g, %g) belongs to no element; remove "
                            "unused nodes from the mesh",
                            n, mesh_.nodes[3 * n], mesh_.nodes[3 * n + 1], mesh_.nodes[3 * n + 2]));
    }
  }

  setupConstraints(spec);
  walls_ = spec.rigid_walls;
  for (size_t n = 0; n < N; ++n) {
    for (int i = 0; i < 3; ++i) v_[3 * n + i] = spec.initial_velocity[i];
  }
  applyConstraints(v_.data());
  buildSurface(mesh_.hex.data(), E, N, nullptr, surface_);

  // Initial internal forces, energies and stable step (a pass with dt = 0).
  elementPass(0.0);
  syncElementState();
  energies_         = Energies{};
  energies_.kinetic = 0;
  for (size_t n = 0; n < N; ++n) {
    const double* v = &v_[3 * n];
    energies_.kinetic += 0.5 * node_mass_[n] * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  }
  energies_.initial = energies_.kinetic;
}

// --- blocks and boundary conditions ------------------------------------------------------------

void Solver::setupBlocks(const scene::LagrangeSpec& spec) {
  blocks_.clear();
  for (size_t b = 0; b < mesh_.numBlocks(); ++b) {
    const int mi = spec.materialIndex(mesh_.block_material[b]);
    if (mi < 0) {
      throw SceneError("lagrange.mesh.blocks: material '" + mesh_.block_material[b] +
                       "' is not defined in lagrange.materials");
    }
    const scene::LagrangeMaterial& m = spec.materials[mi];
    BlockState bs;
    bs.name = m.name;
    const auto range = mesh_.blockRange(b);
    bs.begin = range[0], bs.end = range[1];
    MaterialParams& p = bs.mat;
    p.rho0      = m.density;
    const double E = m.youngs_modulus, nu = m.poisson_ratio;
    p.lambda    = E * nu / ((1 + nu) * (1 - 2 * nu));
    p.mu        = E / (2 * (1 + nu));
    p.bulk      = E / (3 * (1 - 2 * nu));
    p.yield     = m.yield_stress;
    p.hardening = m.hardening == "power" ? Hardening::Power : Hardening::Linear;
    p.H         = m.hardening_modulus;
    p.Kp        = m.hardening_coefficient;
    p.np        = m.hardening_exponent;
    if (m.model == "linear-elastic") {
      p.model = Model::Elastic;
    } else if (m.model == "j2-plastic") {
      p.model = Model::J2;
    } else if (m.model == "mie-gruneisen-j2") {
      p.model  = Model::MieGruneisenJ2;
      p.c0     = m.c0;
      p.s      = m.s;
      p.gamma0 = m.gamma0;
      p.b      = m.gruneisen_b;
      p.bulk   = m.density * m.c0 * m.c0;
      p.hardening = Hardening::Linear;
    } else {
      p.model     = Model::JohnsonCook;
      p.yield     = m.jc_A;
      p.hardening = Hardening::Power;
      p.Kp        = m.jc_B;
      p.np        = m.jc_n;
      p.jc_C      = m.jc_C;
      p.jc_rate0  = m.jc_rate0;
    }
    bs.plastic = p.model != Model::Elastic;
    const size_t n     = bs.end - bs.begin;
    const size_t npts  = bbar_ ? 8 : 1;
    if (bs.plastic) bs.plastic_strain.assign(n * npts, 0.0);
    bs.failure        = m.has_failure;
    bs.failure_strain = m.failure_strain;
    if (m.weibull.enabled) {
      const auto& w = m.weibull;
      std::vector<double>& out =
          w.of == "failure_strain" ? bs.element_failure_strain : bs.element_yield;
      const double scale = w.of == "failure_strain" ? m.failure_strain : p.yield;
      out.resize(n);
      for (size_t e = bs.begin; e < bs.end; ++e) {
        const double u = uniformDraw(static_cast<uint64_t>(w.seed), b, e);
        out[e - bs.begin] = weibullDraw(scale, w.modulus, w.reference_volume, volume0_[e], u);
      }
    }
    blocks_.push_back(std::move(bs));
  }
  bool any_failure = false;
  for (const auto& b : blocks_) any_failure = any_failure || b.failure;
  if (any_failure) failed_.assign(mesh_.numElements(), 0);
}

void Solver::setupConstraints(const scene::LagrangeSpec& spec) {
  const size_t N = mesh_.numNodes();
  std::vector<std::vector<std::array<double, 3>>> normals(N);
  std::vector<int> prescribed(N, -1);
  std::vector<std::array<double, 3>> velocity;
  for (const auto& bc : spec.boundary) {
    const FaceSet* fs = mesh_.faceSet(bc.face_set);
    if (!fs) {
      std::string names;
      for (const auto& n : mesh_.faceSetNames()) names += (names.empty() ? "" : ", ") + n;
      throw SceneError("lagrange.boundary." + bc.face_set + ": the mesh has no face set '" +
                       bc.face_set + "' (it has: " + names + ")");
    }
    if (bc.type == scene::LagrangeBoundary::Type::Free || fs->size() == 0) continue;
    if (bc.type == scene::LagrangeBoundary::Type::Pressure) {
      for (size_t i = 0; i < fs->size(); ++i) {
        PressureFace pf{fs->element[i], {}, bc.pressure};
        for (int k = 0; k < 4; ++k) pf.node[k] = mesh_.hex[8 * fs->element[i] + kHexFaces[fs->face[i]][k]];
        pressure_faces_.push_back(pf);
      }
      f_pressure_.assign(3 * N, 0.0);
      continue;
    }
    std::vector<int32_t> nodes;
    double n_sum[3] = {0, 0, 0};
    for (size_t i = 0; i < fs->size(); ++i) {
      const int32_t* h = &mesh_.hex[8 * fs->element[i]];
      const int* lf    = kHexFaces[fs->face[i]];
      double d1[3], d2[3];
      for (int c = 0; c < 3; ++c) {
        d1[c] = mesh_.nodes[3 * h[lf[2]] + c] - mesh_.nodes[3 * h[lf[0]] + c];
        d2[c] = mesh_.nodes[3 * h[lf[3]] + c] - mesh_.nodes[3 * h[lf[1]] + c];
      }
      n_sum[0] += 0.5 * (d1[1] * d2[2] - d1[2] * d2[1]);
      n_sum[1] += 0.5 * (d1[2] * d2[0] - d1[0] * d2[2]);
      n_sum[2] += 0.5 * (d1[0] * d2[1] - d1[1] * d2[0]);
      for (int k = 0; k < 4; ++k) nodes.push_back(h[lf[k]]);
    }
    std::sort(nodes.begin(), nodes.end());
    nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
    if (bc.type == scene::LagrangeBoundary::Type::Symmetry) {
      const double len = std::sqrt(n_sum[0] * n_sum[0] + n_sum[1] * n_sum[1] + n_sum[2] * n_sum[2]);
      const std::array<double, 3> n{n_sum[0] / len, n_sum[1] / len, n_sum[2] / len};
      // A symmetry plane: every node on the plane through the first one.
      const double* p0 = &mesh_.nodes[3 * nodes[0]];
      double worst = 0, size = 0;
      for (int32_t node : nodes) {
        const double* p = &mesh_.nodes[3 * node];
        double d = 0;
        for (int c = 0; c < 3; ++c) {
          d += (p[c] - p0[c]) * n[c];
          size = std::max(size, std::abs(p[c] - p0[c]));
        }
        worst = std::max(worst, std::abs(d));
      }
      if (worst > 1e-8 * std::max(size, 1e-300)) {
        throw SceneError(strf("lagrange.boundary.%s: symmetry needs a plane face set, but the nodes "
                              "of '%s' are up to %.3g m off its mean plane; use symmetry on flat "
                              "faces only (or fixed / velocity)",
                              bc.face_set.c_str(), bc.face_set.c_str(), worst));
      }
      for (int32_t node : nodes) normals[node].push_back(n);
    } else {
      const std::array<double, 3> v = bc.type == scene::LagrangeBoundary::Type::Fixed
                                          ? std::array<double, 3>{0, 0, 0}
                                          : std::array<double, 3>{bc.velocity[0], bc.velocity[1],
                                                                  bc.velocity[2]};
      velocity.push_back(v);
      for (int32_t node : nodes) prescribed[node] = static_cast<int>(velocity.size() - 1);
    }
  }
  node_constraint_.assign(N, -1);
  constraints_.clear();
  for (size_t n = 0; n < N; ++n) {
    if (prescribed[n] < 0 && normals[n].empty()) continue;
    Constraint c{};
    c.node = static_cast<int32_t>(n);
    if (prescribed[n] >= 0) {
      c.kind = 1;
      for (int i = 0; i < 3; ++i) c.v[i] = velocity[prescribed[n]][i];
    } else {
      // Orthonormal basis of the constrained directions (Gram-Schmidt), P = I - sum e e^T.
      std::vector<std::array<double, 3>> basis;
      for (auto nv : normals[n]) {
        for (const auto& e : basis) {
          const double d = nv[0] * e[0] + nv[1] * e[1] + nv[2] * e[2];
          for (int i = 0; i < 3; ++i) nv[i] -= d * e[i];
        }
        const double len = std::sqrt(nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2]);
        if (len < 1e-6) continue;
        for (double& x : nv) x /= len;
        basis.push_back(nv);
      }
      c.kind = 0;
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
          double p = i == j ? 1.0 : 0.0;
          for (const auto& e : basis) p -= e[i] * e[j];
          c.P[3 * i + j] = p;
        }
      }
    }
    node_constraint_[n] = static_cast<int32_t>(constraints_.size());
    constraints_.push_back(c);
  }
}

void Solver::applyConstraints(double* v) const {
  for (const auto& c : constraints_) {
    double* vn = &v[3 * c.node];
    if (c.kind == 1) {
      vn[0] = c.v[0], vn[1] = c.v[1], vn[2] = c.v[2];
    } else {
      const double a = vn[0], b = vn[1], d = vn[2];
      vn[0] = c.P[0] * a + c.P[1] * b + c.P[2] * d;
      vn[1] = c.P[3] * a + c.P[4] * b + c.P[5] * d;
      vn[2] = c.P[6] * a + c.P[7] * b + c.P[8] * d;
    }
  }
}

// --- the step ----------------------------------------------------------------------------------

void Solver::setExternalForces(const int32_t* nodes, const double* forces, size_t count) {
  for (int32_t n : ext_nodes_) f_ext_[3 * n] = f_ext_[3 * n + 1] = f_ext_[3 * n + 2] = 0.0;
  ext_nodes_.clear();
  const size_t N = mesh_.numNodes();
  for (size_t i = 0; i < count; ++i) {
    if (nodes[i] < 0 || static_cast<size_t>(nodes[i]) >= N) {
      throw InputError(strf("external forces: node %d is out of range (the mesh has %zu nodes)",
                            nodes[i], N));
    }
    for (int c = 0; c < 3; ++c) {
      if (!std::isfinite(forces[3 * i + c])) {
        throw InputError(strf("external forces: non-finite force on node %d", nodes[i]));
      }
      f_ext_[3 * nodes[i] + c] += forces[3 * i + c];
    }
    ext_nodes_.push_back(nodes[i]);
  }
  has_external_ = count > 0;
}

void Solver::setNormalAddedMass(const double* added_mass, const double* normal, size_t count) {
  has_added_mass_ = false;
  if (!added_mass || count == 0) return;
  const size_t N = mesh_.numNodes();
  if (count != N) {
    throw InputError(strf("added mass: %zu values for a mesh of %zu nodes", count, N));
  }
  added_mass_.assign(added_mass, added_mass + N);
  added_normal_.assign(normal, normal + 3 * N);
  for (size_t i = 0; i < N; ++i) {
    const double* n = &added_normal_[3 * i];
    const double len2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    if (!std::isfinite(added_mass_[i]) || added_mass_[i] < 0 ||
        (added_mass_[i] > 0 && !(std::abs(len2 - 1.0) < 1e-6))) {
      throw InputError(strf("added mass: node %zu has m_a = %g and |n|^2 = %g; expected m_a >= 0 "
                            "and a unit normal",
                            i, added_mass_[i], len2));
    }
  }
  has_added_mass_ = true;
}

void Solver::energyJumpGuard() {
  // E = 1/2 sum m |v^{n+1/2}|^2 + internal + hourglass + eroded (the physical kinetic energy, not
  // the conserved 1/2 m v^{n-1/2} . v^{n+1/2}, which stays bounded when the step is unstable)
  const double e = kinetic_half_ + internal_total_ + hourglass_total_ + energies_.eroded;
  // the energy that appeared in this step without work to explain it, against the energy after
  // it: a growth factor lambda^2 per step trips at 1 - 1/lambda^2 > kEnergyJumpFactor
  const double unexplained = e - energy_prev_ - step_work_;
  // below the energy of the body moving at 1e-8 of its wave speed it is round-off noise
  if (energy_noise_ == 0) {
    double c2 = 0;
    for (const auto& blk : blocks_) c2 = std::max(c2, blk.mat.wave_modulus() / blk.mat.rho0);
    energy_noise_ = 0.5 * totalMass() * 1e-16 * c2;
  }
  const bool jump = steps_ > 1 && !override_ && e > std::max(energy_noise_, 1e-12 * energy_max_) &&
                    unexplained > kEnergyJumpFactor * e;
  const double before = energy_prev_;
  energy_prev_ = e;
  energy_max_  = std::max(energy_max_, e);
  if (!jump) return;
  // the node with the largest kinetic energy
  long worst = 0;
  double kmax = -1;
  for (size_t n = 0; n < mesh_.numNodes(); ++n) {
    const double* v = &v_[3 * n];
    const double k = 0.5 * node_mass_[n] * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (k > kmax) kmax = k, worst = static_cast<long>(n);
  }
  const double* p = &x_[3 * worst];
  throw PhysicsError(strf("energy jump: the body's energy went from %.4g J to %.4g J in step %ld "
                          "(t = %.6g s), more than %g of it beyond the %.4g J of work done on it "
                          "in the step: the step is unstable; the fastest node is %ld "
                          "at (%.6g, %.6g, %.6g) m with kinetic energy %.4g J (|v| = %.4g m/s)",
                          before, e, steps_, time_, kEnergyJumpFactor, step_work_, worst, p[0],
                          p[1], p[2], kmax, std::sqrt(2 * kmax / node_mass_[worst])));
}

void Solver::step(double dt, const std::function<void()>& after_nodes) {
  if (!(dt > 0) || !std::isfinite(dt)) {
    throw PhysicsError(strf("lagrange step %ld: the time step %g is not a positive number", steps_,
                            dt));
  }
  using clock = std::chrono::steady_clock;
  const double dt_avg = 0.5 * (dt_prev_ + dt);
  const auto t0 = clock::now();
  if (!pressure_faces_.empty()) pressureForces();
  nodePass(dt_avg, dt);
  const auto t1 = clock::now();
  time_ += dt;
  dt_prev_ = dt;
  ++steps_;
  if (after_nodes) after_nodes();
  elementPass(dt);
  energyJumpGuard();
  const auto t2 = clock::now();
  wall_node_ += std::chrono::duration<double>(t1 - t0).count();
  wall_element_ += std::chrono::duration<double>(t2 - t1).count();
  if (has_external_) setExternalForces(nullptr, nullptr, 0);
  has_added_mass_ = false;
}

void Solver::pressureForces() {
  // Follower pressure: -p A / 4 on each node of a face, A the outward area vector on x^n.
  std::fill(f_pressure_.begin(), f_pressure_.end(), 0.0);
  for (const auto& pf : pressure_faces_) {
    if (!failed_.empty() && failed_[pf.element] && erosion_) continue;
    const double* x0 = &x_[3 * pf.node[0]];
    const double* x1 = &x_[3 * pf.node[1]];
    const double* x2 = &x_[3 * pf.node[2]];
    const double* x3 = &x_[3 * pf.node[3]];
    const double d1[3] = {x2[0] - x0[0], x2[1] - x0[1], x2[2] - x0[2]};
    const double d2[3] = {x3[0] - x1[0], x3[1] - x1[1], x3[2] - x1[2]};
    const double A[3] = {0.5 * (d1[1] * d2[2] - d1[2] * d2[1]), 0.5 * (d1[2] * d2[0] - d1[0] * d2[2]),
                         0.5 * (d1[0] * d2[1] - d1[1] * d2[0])};
    for (int k = 0; k < 4; ++k) {
      for (int i = 0; i < 3; ++i) f_pressure_[3 * pf.node[k] + i] -= 0.25 * pf.pressure * A[i];
    }
  }
}

void Solver::nodePass(double dt_avg, double dt) {
  const size_t N      = mesh_.numNodes();
  const bool ext      = has_external_;
  const bool pres     = !f_pressure_.empty();
  const double* __restrict fp = pres ? f_pressure_.data() : nullptr;
  const bool move     = !override_;
  double ke = 0, work = 0, ke_phys = 0;
  const long no_bad = std::numeric_limits<long>::max();
  long bad_node     = no_bad;
  const double* __restrict cf = corner_force_.data();
  const int32_t* __restrict off = node_corner_offset_.data();
  const int32_t* __restrict corner = node_corner_.data();
  double* __restrict x = x_.data();
  double* __restrict v = v_.data();
  double* __restrict a = a_.data();
  const double* __restrict m = node_mass_.data();
  const double* __restrict fe = f_ext_.data();
  const int32_t* __restrict con = node_constraint_.data();
  const double* __restrict am = has_added_mass_ ? added_mass_.data() : nullptr;
  const double* __restrict an = has_added_mass_ ? added_normal_.data() : nullptr;
  const bool reduced = par_.size > 1;
  if (reduced) {
    // Corner forces of this rank's elements, summed over the ranks.
    double* __restrict fn = f_node_.data();
#pragma omp parallel for schedule(static) num_threads(threads_) if (threads_ > 1)
    for (size_t n = 0; n < N; ++n) {
      double f0 = 0, f1 = 0, f2 = 0;
      for (int32_t k = off[n]; k < off[n + 1]; ++k) {
        const double* c = &cf[3 * corner[k]];
        f0 += c[0], f1 += c[1], f2 += c[2];
      }
      fn[3 * n] = f0, fn[3 * n + 1] = f1, fn[3 * n + 2] = f2;
    }
    par_.sum(fn, 3 * N);
  }
  const double* __restrict fnode = reduced ? f_node_.data() : nullptr;
#pragma omp parallel for schedule(static) num_threads(threads_) if (threads_ > 1) \
    reduction(+ : ke, work, ke_phys) reduction(min : bad_node)
  for (size_t n = 0; n < N; ++n) {
    double f0 = 0, f1 = 0, f2 = 0;
    if (fnode) {
      f0 = fnode[3 * n], f1 = fnode[3 * n + 1], f2 = fnode[3 * n + 2];
    } else {
      for (int32_t k = off[n]; k < off[n + 1]; ++k) {
        const double* c = &cf[3 * corner[k]];
        f0 += c[0], f1 += c[1], f2 += c[2];
      }
    }
    if (ext) f0 += fe[3 * n], f1 += fe[3 * n + 1], f2 += fe[3 * n + 2];
    if (pres) f0 += fp[3 * n], f1 += fp[3 * n + 1], f2 += fp[3 * n + 2];
    const double inv = 1.0 / m[n];
    double a0 = f0 * inv, a1 = f1 * inv, a2 = f2 * inv;
    const double o0 = v[3 * n], o1 = v[3 * n + 1], o2 = v[3 * n + 2];
    if (am && am[n] > 0) {
      // added mass m_a in the normal direction (setNormalAddedMass): a -= m_a/(m+m_a) (a.n) n;
      // its force m (a' - a) is external work
      const double* nn = an + 3 * n;
      const double r   = am[n] / (m[n] + am[n]) * (a0 * nn[0] + a1 * nn[1] + a2 * nn[2]);
      a0 -= r * nn[0], a1 -= r * nn[1], a2 -= r * nn[2];
      const double fa = -m[n] * r;
      const double w0 = o0 + o0 + dt_avg * a0, w1 = o1 + o1 + dt_avg * a1, w2 = o2 + o2 + dt_avg * a2;
      work += dt_avg * 0.5 * fa * (nn[0] * w0 + nn[1] * w1 + nn[2] * w2);
    }
    double n0 = o0 + dt_avg * a0, n1 = o1 + dt_avg * a1, n2 = o2 + dt_avg * a2;
    if (con[n] >= 0) {
      const Constraint& c = constraints_[con[n]];
      const double u0 = n0, u1 = n1, u2 = n2;
      if (c.kind == 1) {
        n0 = c.v[0], n1 = c.v[1], n2 = c.v[2];
      } else {
        n0 = c.P[0] * u0 + c.P[1] * u1 + c.P[2] * u2;
        n1 = c.P[3] * u0 + c.P[4] * u1 + c.P[5] * u2;
        n2 = c.P[6] * u0 + c.P[7] * u1 + c.P[8] * u2;
      }
      // Reaction impulse m (v_constrained - v_free) times the whole-step velocity.
      work += m[n] * ((n0 - u0) * (o0 + n0) + (n1 - u1) * (o1 + n1) + (n2 - u2) * (o2 + n2)) * 0.5;
    }
    for (const auto& w : walls_) {
      // Frictionless rigid wall: remove the normal velocity that would carry the node behind
      // the plane in this step (separation stays free).
      const double gap = (x[3 * n] + dt * n0 - w.point[0]) * w.normal[0] +
                         (x[3 * n + 1] + dt * n1 - w.point[1]) * w.normal[1] +
                         (x[3 * n + 2] + dt * n2 - w.point[2]) * w.normal[2];
      if (gap < 0 && dt > 0) {
        const double dvn = -gap / dt;
        const double u0 = n0, u1 = n1, u2 = n2;
        n0 += dvn * w.normal[0], n1 += dvn * w.normal[1], n2 += dvn * w.normal[2];
        work += m[n] * ((n0 - u0) * (o0 + n0) + (n1 - u1) * (o1 + n1) + (n2 - u2) * (o2 + n2)) * 0.5;
      }
    }
    if (ext) {
      work += dt_avg * 0.5 *
              (fe[3 * n] * (o0 + n0) + fe[3 * n + 1] * (o1 + n1) + fe[3 * n + 2] * (o2 + n2));
    }
    if (pres) {
      work += dt_avg * 0.5 *
              (fp[3 * n] * (o0 + n0) + fp[3 * n + 1] * (o1 + n1) + fp[3 * n + 2] * (o2 + n2));
    }
    ke += 0.5 * m[n] * (o0 * n0 + o1 * n1 + o2 * n2);
    ke_phys += 0.5 * m[n] * (n0 * n0 + n1 * n1 + n2 * n2);
    a[3 * n] = a0, a[3 * n + 1] = a1, a[3 * n + 2] = a2;
    v[3 * n] = n0, v[3 * n + 1] = n1, v[3 * n + 2] = n2;
    // a non-finite node keeps its position at the start of the step (for the message)
    if (!std::isfinite(n0 + n1 + n2)) {
      bad_node = std::min(bad_node, static_cast<long>(n));
    } else if (move) {
      x[3 * n] += dt * n0, x[3 * n + 1] += dt * n1, x[3 * n + 2] += dt * n2;
    }
  }
  energies_.time = time_;
  energies_.kinetic = ke;
  step_work_  = work;
  kinetic_half_ = ke_phys;
  energies_.internal = internal_total_;
  energies_.hourglass = hourglass_total_;
  energies_.external_work += work;
  if (!move) {
    override_(time_ + 0.5 * dt, dt, v);
    for (size_t i = 0; i < 3 * N; ++i) x[i] += dt * v[i];
  }
  if (bad_node < no_bad) {  // the first offending node, at its position at the start of the step
    const double* p = &x_[3 * bad_node];
    throw PhysicsError(strf("non-finite velocity at node %ld, position (%.6g, %.6g, %.6g), at step "
                            "%ld, t = %.6g s",
                            bad_node, p[0], p[1], p[2], steps_ + 1, time_ + dt));
  }
}

void Solver::elementPass(double dt) {
  PassTotals tot;
  for (auto& b : blocks_) {
    switch (b.mat.model) {
      case Model::Elastic:
        bbar_ ? bbarBlock<Model::Elastic>(b, dt, tot) : onePointBlock<Model::Elastic>(b, dt, tot);
        break;
      case Model::J2:
        bbar_ ? bbarBlock<Model::J2>(b, dt, tot) : onePointBlock<Model::J2>(b, dt, tot);
        break;
      case Model::MieGruneisenJ2:
        bbar_ ? bbarBlock<Model::MieGruneisenJ2>(b, dt, tot)
              : onePointBlock<Model::MieGruneisenJ2>(b, dt, tot);
        break;
      case Model::JohnsonCook:
        bbar_ ? bbarBlock<Model::JohnsonCook>(b, dt, tot)
              : onePointBlock<Model::JohnsonCook>(b, dt, tot);
        break;
    }
  }
  if (par_.size > 1) reduceTotals(tot);
  internal_total_ += tot.d_internal;
  hourglass_total_ += tot.d_hourglass;
  stable_dt_        = dt_scale_ * tot.min_dt;
  limiting_element_ = tot.min_dt_element;
  if (tot.bad_element >= 0) reportBad(tot);
  if (tot.newly_failed > 0) erodeNewlyFailed();
}

void Solver::reduceTotals(PassTotals& t) {
  double sums[3] = {t.d_internal, t.d_hourglass, static_cast<double>(t.newly_failed)};
  par_.sum(sums, 3);
  t.d_internal = sums[0], t.d_hourglass = sums[1];
  t.newly_failed = static_cast<long>(sums[2]);
  double mins[2] = {t.min_dt, t.bad_element >= 0 ? static_cast<double>(t.bad_element) : 1e300};
  const double local_dt = t.min_dt, local_bad = mins[1];
  par_.min(mins, 2);
  // The owner of the limiting (bad) element reports its index (code, value); others send zero.
  double owner[4] = {local_dt == mins[0] ? static_cast<double>(t.min_dt_element) : 1e300, 0, 0, 0};
  if (local_bad == mins[1] && mins[1] < 1e300) {
    owner[1] = t.bad_code, owner[2] = t.bad_value, owner[3] = 1;
  }
  par_.min(owner, 1);
  par_.sum(owner + 1, 3);
  t.min_dt         = mins[0];
  t.min_dt_element = static_cast<long>(owner[0]);
  t.bad_element    = mins[1] < 1e300 ? static_cast<long>(mins[1]) : -1;
  if (t.bad_element >= 0 && owner[3] > 0) {
    t.bad_code  = static_cast<int>(owner[1] / owner[3]);
    t.bad_value = owner[2] / owner[3];
  }
  if (t.newly_failed > 0) {
    // Failure flags are replicated: every rank learns which elements failed.
    std::vector<double> flags(failed_.size(), 0.0);
    for (size_t e = e0_; e < e1_; ++e) flags[e] = failed_[e] == 2 ? 1.0 : 0.0;
    par_.sum(flags.data(), flags.size());
    for (size_t e = 0; e < failed_.size(); ++e) {
      if (flags[e] > 0) failed_[e] = 2;
    }
  }
}

void Solver::syncElementState() {
  if (par_.size <= 1) return;
  const size_t E = mesh_.numElements();
  std::fill(g_stress_.begin(), g_stress_.end(), 0.0);
  std::fill(g_volume_.begin(), g_volume_.end(), 0.0);
  std::fill(g_energy_.begin(), g_energy_.end(), 0.0);
  std::copy(stress_.begin() + 6 * e0_, stress_.begin() + 6 * e1_, g_stress_.begin() + 6 * e0_);
  std::copy(volume_.begin() + e0_, volume_.begin() + e1_, g_volume_.begin() + e0_);
  std::copy(elem_energy_.begin() + e0_, elem_energy_.begin() + e1_, g_energy_.begin() + e0_);
  par_.sum(g_stress_.data(), 6 * E);
  par_.sum(g_volume_.data(), E);
  par_.sum(g_energy_.data(), E);
  if (anyPlastic()) {
    g_plastic_.assign(E, 0.0);
    const size_t npts = bbar_ ? 8 : 1;
    for (const auto& b : blocks_) {
      if (!b.plastic) continue;
      for (size_t e = std::max(b.begin, e0_); e < std::min(b.end, e1_); ++e) {
        double s = 0;
        for (size_t q = 0; q < npts; ++q) s += b.plastic_strain[npts * (e - b.begin) + q];
        g_plastic_[e] = s / npts;
      }
    }
    par_.sum(g_plastic_.data(), E);
  }
}

void Solver::reportBad(const PassTotals& t) const {
  double c[3];
  centroid(static_cast<size_t>(t.bad_element), c);
  const char* what = t.bad_code == kBadVolume     ? "volume"
                     : t.bad_code == kBadJacobian ? "mid-step Jacobian"
                                                  : "stress";
  std::string block;
  for (const auto& b : blocks_) {
    if (static_cast<size_t>(t.bad_element) >= b.begin && static_cast<size_t>(t.bad_element) < b.end) {
      block = b.name;
    }
  }
  const std::string value = t.bad_code == kBadStress ? "is not finite" : strf("= %.4g", t.bad_value);
  throw PhysicsError(strf("element %ld (block '%s') at (%.6g, %.6g, %.6g): %s %s (%s) at step %ld, "
                          "t = %.6g s",
                          t.bad_element, block.c_str(), c[0], c[1], c[2], what, value.c_str(),
                          t.bad_code == kBadStress || !std::isfinite(t.bad_value)
                              ? "non-finite"
                              : "inverted element",
                          steps_, time_));
}

template <Model M>
void Solver::onePointBlock(BlockState& b, double dt, PassTotals& totals) {
  const MaterialParams mat = b.mat;
  const int32_t* __restrict hex = mesh_.hex.data();
  const double* __restrict X = x_.data();
  const double* __restrict V = v_.data();
  double* __restrict stress = stress_.data();
  double* __restrict cforce = corner_force_.data();
  double* __restrict vol = volume_.data();
  double* __restrict hgf = hg_force_.empty() ? nullptr : hg_force_.data();
  double* __restrict energy = elem_energy_.data();
  double* __restrict hg_energy = elem_hg_energy_.data();
  double* __restrict qv = q_.data();
  const double* __restrict emass = elem_mass_.data();
  const double* __restrict vol0 = volume0_.data();
  uint8_t* __restrict failed = failed_.empty() ? nullptr : failed_.data();
  double* __restrict ep_all = b.plastic_strain.empty() ? nullptr : b.plastic_strain.data();
  const double* __restrict efs = b.element_failure_strain.empty() ? nullptr : b.element_failure_strain.data();
  const double* __restrict eys = b.element_yield.empty() ? nullptr : b.element_yield.data();
  const bool stiff = hg_stiffness_, erosion = erosion_, fail = b.failure;
  const double hg_coef = hg_coef_, qlin = q_lin_, qquad2 = q_quad_ * q_quad_;
  const double fail_strain = b.failure_strain;
  const size_t begin = b.begin, end = std::min(b.end, e1_), first = std::max(b.begin, e0_);
#pragma omp parallel num_threads(threads_) if (threads_ > 1)
  {
    PassTotals local;
#pragma omp for schedule(static) nowait
    for (size_t e = first; e < end; ++e) {
      if (failed && failed[e] && erosion) continue;
      const bool damaged = failed && failed[e];
      const int32_t* h = &hex[8 * e];
      double x[8], y[8], z[8], vx[8], vy[8], vz[8];
      double cx = 0, cy = 0, cz = 0, mvx = 0, mvy = 0, mvz = 0;
      for (int k = 0; k < 8; ++k) {
        const double* p = &X[3 * h[k]];
        const double* u = &V[3 * h[k]];
        x[k] = p[0], y[k] = p[1], z[k] = p[2];
        vx[k] = u[0], vy[k] = u[1], vz[k] = u[2];
        cx += p[0], cy += p[1], cz += p[2];
        mvx += u[0], mvy += u[1], mvz += u[2];
      }
      cx *= 0.125, cy *= 0.125, cz *= 0.125, mvx *= 0.125, mvy *= 0.125, mvz *= 0.125;
      double xm[8], ym[8], zm[8];
      const double hdt = 0.5 * dt;
      for (int k = 0; k < 8; ++k) {
        x[k] -= cx, y[k] -= cy, z[k] -= cz;
        xm[k] = x[k] - hdt * (vx[k] - mvx);
        ym[k] = y[k] - hdt * (vy[k] - mvy);
        zm[k] = z[k] - hdt * (vz[k] - mvz);
      }
      // Strain rate and spin on the mid-step configuration.
      double gx[8], gy[8], gz[8];
      const double detm = centroidGradient(xm, ym, zm, gx, gy, gz);
      if (!(detm > 0)) {
        if (local.bad_element < 0 || static_cast<long>(e) < local.bad_element) {
          local.bad_element = static_cast<long>(e), local.bad_code = kBadJacobian;
          local.bad_value = detm;
        }
        continue;
      }
      double L[3][3] = {};
      for (int k = 0; k < 8; ++k) {
        L[0][0] += vx[k] * gx[k], L[0][1] += vx[k] * gy[k], L[0][2] += vx[k] * gz[k];
        L[1][0] += vy[k] * gx[k], L[1][1] += vy[k] * gy[k], L[1][2] += vy[k] * gz[k];
        L[2][0] += vz[k] * gx[k], L[2][1] += vz[k] * gy[k], L[2][2] += vz[k] * gz[k];
      }
      const double D[6] = {L[0][0], L[1][1], L[2][2], 0.5 * (L[0][1] + L[1][0]),
                           0.5 * (L[1][2] + L[2][1]), 0.5 * (L[2][0] + L[0][2])};
      const double w[3] = {0.5 * (L[2][1] - L[1][2]), 0.5 * (L[0][2] - L[2][0]),
                           0.5 * (L[1][0] - L[0][1])};
      // Geometry at x^{n+1}.
      double bx[8], by[8], bz[8], vnew, amax;
      volumeDerivative(x, y, z, bx, by, bz, vnew, amax);
      if (!(vnew > 0)) {
        if (local.bad_element < 0 || static_cast<long>(e) < local.bad_element) {
          local.bad_element = static_cast<long>(e), local.bad_code = kBadVolume;
          local.bad_value = vnew;
        }
        continue;
      }
      const double vold = vol[e];
      const double vmid = 0.5 * (vold + vnew);
      const double rho  = emass[e] / vnew;
      const double trD  = D[0] + D[1] + D[2];
      const double len  = vnew / amax;
      double* s = &stress[6 * e];
      rotateStress(w, dt, s);
      const double s_rot[6] = {s[0], s[1], s[2], s[3], s[4], s[5]};
      // Sound speed on the state at n (rho at n+1).
      double c;
      if constexpr (M == Model::MieGruneisenJ2) {
        const double p_old = -(s[0] + s[1] + s[2]) / 3.0;
        c = std::sqrt((mieGruneisenBulk(mat, rho, p_old, energy[e] / vol0[e]) + 4.0 / 3.0 * mat.mu) /
                      rho);
      } else {
        c = std::sqrt(mat.wave_modulus() / rho);
      }
      const double q = trD < 0 ? rho * len * (qquad2 * len * trD * trD - qlin * c * trD) : 0.0;
      const double de[6] = {D[0] * dt, D[1] * dt, D[2] * dt, D[3] * dt, D[4] * dt, D[5] * dt};
      const double dv    = vmid * trD * dt;
      double ep          = ep_all ? ep_all[e - begin] : 0.0;
      const double yield0 = eys ? eys[e - begin] : mat.yield;
      double rate = 0;
      if constexpr (M == Model::JohnsonCook) {
        const double t3 = trD / 3.0;
        const double d0 = D[0] - t3, d1 = D[1] - t3, d2 = D[2] - t3;
        rate = std::sqrt(2.0 / 3.0 * (d0 * d0 + d1 * d1 + d2 * d2 +
                                      2.0 * (D[3] * D[3] + D[4] * D[4] + D[5] * D[5])));
      }
      double e_new = 0;
      double e_star = 0;
      if constexpr (M == Model::MieGruneisenJ2) {
        // E* = E^n - q dv - p^n dv / 2 + deviatoric work (added after the return below).
        e_star = energy[e] - 0.5 * (qv[e] + q) * dv + 0.5 * (s_rot[0] + s_rot[1] + s_rot[2]) / 3.0 * dv;
        e_star += vmid * deviatoricStepWork(mat, yield0, s_rot, de, trD * dt, damaged, ep);
      }
      double secant = 1.0;
      materialUpdate<M>(mat, s, de, rate, rho, ep, yield0, e_star, vol0[e], dv, e_new, damaged,
                        secant);
      double avg[6];
      for (int i = 0; i < 6; ++i) avg[i] = 0.5 * (s_rot[i] + s[i]);
      double d_int;
      if constexpr (M == Model::MieGruneisenJ2) {
        d_int = e_new - energy[e];
      } else {
        // Bulk viscosity work: q acts on the nodes one step after it is computed, so the work of
        // the step takes the mean of the q that acted and the new one (trapezoidal, like sigma).
        d_int = vmid * ddot6(avg, de) - 0.5 * (qv[e] + q) * dv;
      }
      energy[e] += d_int;
      local.d_internal += d_int;
      if (ep_all) ep_all[e - begin] = ep;
      if (fail && !damaged && ep >= (efs ? efs[e - begin] : fail_strain)) {
        failed[e] = 2;
        ++local.newly_failed;
      }
      vol[e] = vnew;
      qv[e]  = q;
      if (!std::isfinite(s[0] + s[1] + s[2] + s[3] + s[4] + s[5] + energy[e])) {
        if (local.bad_element < 0 || static_cast<long>(e) < local.bad_element) {
          local.bad_element = static_cast<long>(e), local.bad_code = kBadStress;
        }
        continue;
      }
      // Hourglass (Flanagan-Belytschko) on x^{n+1}.
      double gamma[4][8];
      hourglassVectors(x, y, z, bx, by, bz, vnew, gamma);
      double qd[3][4];
      for (int a = 0; a < 4; ++a) {
        double s0 = 0, s1 = 0, s2 = 0;
        for (int k = 0; k < 8; ++k) {
          s0 += vx[k] * gamma[a][k], s1 += vy[k] * gamma[a][k], s2 += vz[k] * gamma[a][k];
        }
        qd[0][a] = s0, qd[1][a] = s1, qd[2][a] = s2;
      }
      double Q[3][4];
      double d_hg = 0;
      if (stiff) {
        double bb = 0;
        for (int k = 0; k < 8; ++k) bb += bx[k] * bx[k] + by[k] * by[k] + bz[k] * bz[k];
        const double kstiff = hg_coef * rho * c * c * bb / (8.0 * vnew) * secant;
        double* g = &hgf[12 * e];
        // The stored hourglass forces turn with the element (the same incremental rotation as
        // the stress), so a rigid rotation leaves them unchanged in the material frame.
        rotateVectors4(w, dt, g);
        for (int i = 0; i < 3; ++i) {
          for (int a = 0; a < 4; ++a) {
            const double old = g[4 * i + a];
            const double nw  = old + kstiff * dt * qd[i][a];
            d_hg += 0.5 * (old + nw) * qd[i][a] * dt;
            g[4 * i + a] = nw;
            Q[i][a]      = nw;
          }
        }
      } else {
        const double cv = 0.25 * hg_coef * rho * c * std::cbrt(vnew * vnew);
        for (int i = 0; i < 3; ++i) {
          for (int a = 0; a < 4; ++a) {
            Q[i][a] = cv * qd[i][a];
            d_hg += Q[i][a] * qd[i][a] * dt;
          }
        }
      }
      hg_energy[e] += d_hg;
      local.d_hourglass += d_hg;
      // Internal forces on the nodes: -(sigma - q I) B - sum_a Q_a gamma_a.
      const double sxx = s[0] - q, syy = s[1] - q, szz = s[2] - q, sxy = s[3], syz = s[4],
                   szx = s[5];
      double* F = &cforce[24 * e];
      for (int k = 0; k < 8; ++k) {
        double hx = 0, hy = 0, hz = 0;
        for (int a = 0; a < 4; ++a) {
          hx += Q[0][a] * gamma[a][k], hy += Q[1][a] * gamma[a][k], hz += Q[2][a] * gamma[a][k];
        }
        F[3 * k]     = -(sxx * bx[k] + sxy * by[k] + szx * bz[k]) - hx;
        F[3 * k + 1] = -(sxy * bx[k] + syy * by[k] + syz * bz[k]) - hy;
        F[3 * k + 2] = -(szx * bx[k] + syz * by[k] + szz * bz[k]) - hz;
      }
      // Element stable step.
      const double qs = trD < 0 ? qlin * c + qquad2 * len * (-trD) : 0.0;
      const double dte = len / (qs + std::sqrt(qs * qs + c * c));
      if (dte < local.min_dt) local.min_dt = dte, local.min_dt_element = static_cast<long>(e);
    }
#pragma omp critical(celeris_lagrange_totals)
    {
      totals.d_internal += local.d_internal;
      totals.d_hourglass += local.d_hourglass;
      if (local.min_dt < totals.min_dt) {
        totals.min_dt = local.min_dt, totals.min_dt_element = local.min_dt_element;
      }
      if (local.bad_element >= 0 &&
          (totals.bad_element < 0 || local.bad_element < totals.bad_element)) {
        totals.bad_element = local.bad_element, totals.bad_code = local.bad_code;
        totals.bad_value = local.bad_value;
      }
      totals.newly_failed += local.newly_failed;
    }
  }
}

template <Model M>
void Solver::bbarBlock(BlockState& b, double dt, PassTotals& totals) {
  // Fully integrated hexahedron (2x2x2 Gauss) with the mean-dilatation (B-bar) volumetric
  // strain rate: D_q = dev(D_q) + tr(D_bar)/3 I, tr(D_bar) = sum_q J_q tr(D_q) / sum_q J_q.
  constexpr double g = 0.57735026918962576451;
  const MaterialParams mat = b.mat;
  const double qlin = q_lin_, qquad2 = q_quad_ * q_quad_;
  const bool erosion = erosion_, fail = b.failure;
#pragma omp parallel num_threads(threads_) if (threads_ > 1)
  {
    PassTotals local;
#pragma omp for schedule(static) nowait
    for (size_t e = std::max(b.begin, e0_); e < std::min(b.end, e1_); ++e) {
      uint8_t* failed = failed_.empty() ? nullptr : failed_.data();
      if (failed && failed[e] && erosion) continue;
      const bool damaged = failed && failed[e];
      const int32_t* h = &mesh_.hex[8 * e];
      double x[8], y[8], z[8], vx[8], vy[8], vz[8], xm[8], ym[8], zm[8];
      double cx = 0, cy = 0, cz = 0, mvx = 0, mvy = 0, mvz = 0;
      for (int k = 0; k < 8; ++k) {
        const double* p = &x_[3 * h[k]];
        const double* u = &v_[3 * h[k]];
        x[k] = p[0], y[k] = p[1], z[k] = p[2], vx[k] = u[0], vy[k] = u[1], vz[k] = u[2];
        cx += p[0] / 8, cy += p[1] / 8, cz += p[2] / 8;
        mvx += u[0] / 8, mvy += u[1] / 8, mvz += u[2] / 8;
      }
      for (int k = 0; k < 8; ++k) {
        x[k] -= cx, y[k] -= cy, z[k] -= cz;
        xm[k] = x[k] - 0.5 * dt * (vx[k] - mvx);
        ym[k] = y[k] - 0.5 * dt * (vy[k] - mvy);
        zm[k] = z[k] - 0.5 * dt * (vz[k] - mvz);
      }
      double Lq[8][3][3], Jm[8], jsum = 0, trsum = 0;
      bool bad = false;
      for (int q = 0; q < 8; ++q) {
        double gx[8], gy[8], gz[8];
        Jm[q] = pointGradient(xm, ym, zm, g * kXi[q], g * kEta[q], g * kZeta[q], gx, gy, gz);
        if (!(Jm[q] > 0)) {
          bad = true;
          break;
        }
        double (&L)[3][3] = Lq[q];
        for (int i = 0; i < 3; ++i) L[i][0] = L[i][1] = L[i][2] = 0;
        for (int k = 0; k < 8; ++k) {
          L[0][0] += vx[k] * gx[k], L[0][1] += vx[k] * gy[k], L[0][2] += vx[k] * gz[k];
          L[1][0] += vy[k] * gx[k], L[1][1] += vy[k] * gy[k], L[1][2] += vy[k] * gz[k];
          L[2][0] += vz[k] * gx[k], L[2][1] += vz[k] * gy[k], L[2][2] += vz[k] * gz[k];
        }
        jsum += Jm[q];
        trsum += Jm[q] * (L[0][0] + L[1][1] + L[2][2]);
      }
      double bx[8], by[8], bz[8], vnew = 0, amax = 0;
      if (!bad) volumeDerivative(x, y, z, bx, by, bz, vnew, amax);
      if (bad || !(vnew > 0)) {
        if (local.bad_element < 0 || static_cast<long>(e) < local.bad_element) {
          local.bad_element = static_cast<long>(e);
          local.bad_code    = bad ? kBadJacobian : kBadVolume;
          local.bad_value   = vnew;
        }
        continue;
      }
      const double trbar = trsum / jsum;
      const double rho   = elem_mass_[e] / vnew;
      const double len   = vnew / amax;
      double c;
      if constexpr (M == Model::MieGruneisenJ2) {
        const double* s0 = &stress_[6 * e];
        const double p_old = -(s0[0] + s0[1] + s0[2]) / 3.0;
        c = std::sqrt((mieGruneisenBulk(mat, rho, p_old, elem_energy_[e] / volume0_[e]) +
                       4.0 / 3.0 * mat.mu) / rho);
      } else {
        c = std::sqrt(mat.wave_modulus() / rho);
      }
      const double q = trbar < 0 ? rho * len * (qquad2 * len * trbar * trbar - qlin * c * trbar) : 0.0;
      const double vmid = jsum;
      const double dv   = vmid * trbar * dt;
      double d_int      = -0.5 * (q_[e] + q) * dv;  // trapezoidal, as in the one-point pass
      double ep_mean = 0, mean_sigma = 0;
      double savg[6] = {0, 0, 0, 0, 0, 0};
      double* qs_all = &qp_stress_[48 * e];
      // The energy (Mie-Grueneisen) is shared by the points: E* per point is its volume share.
      double e_new_total = 0;
      for (int q8 = 0; q8 < 8; ++q8) {
        const double (&L)[3][3] = Lq[q8];
        const double trq = L[0][0] + L[1][1] + L[2][2];
        const double corr = (trbar - trq) / 3.0;
        const double D[6] = {L[0][0] + corr, L[1][1] + corr, L[2][2] + corr,
                             0.5 * (L[0][1] + L[1][0]), 0.5 * (L[1][2] + L[2][1]),
                             0.5 * (L[2][0] + L[0][2])};
        const double w[3] = {0.5 * (L[2][1] - L[1][2]), 0.5 * (L[0][2] - L[2][0]),
                             0.5 * (L[1][0] - L[0][1])};
        double* s = &qs_all[6 * q8];
        rotateStress(w, dt, s);
        const double s_rot[6] = {s[0], s[1], s[2], s[3], s[4], s[5]};
        const double de[6] = {D[0] * dt, D[1] * dt, D[2] * dt, D[3] * dt, D[4] * dt, D[5] * dt};
        double* ep_ptr = b.plastic_strain.empty() ? nullptr : &b.plastic_strain[8 * (e - b.begin) + q8];
        double ep = ep_ptr ? *ep_ptr : 0.0;
        const double yield0 = b.element_yield.empty() ? mat.yield : b.element_yield[e - b.begin];
        double rate = 0;
        if constexpr (M == Model::JohnsonCook) {
          const double t3 = trbar / 3.0;
          const double d0 = D[0] - t3, d1 = D[1] - t3, d2 = D[2] - t3;
          rate = std::sqrt(2.0 / 3.0 * (d0 * d0 + d1 * d1 + d2 * d2 +
                                        2.0 * (D[3] * D[3] + D[4] * D[4] + D[5] * D[5])));
        }
        const double share = Jm[q8] / jsum;
        double e_star = 0, e_new = 0;
        if constexpr (M == Model::MieGruneisenJ2) {
          const double mean = (s_rot[0] + s_rot[1] + s_rot[2]) / 3.0;
          e_star = share * (elem_energy_[e] - 0.5 * (q_[e] + q) * dv) + 0.5 * mean * share * dv +
                   Jm[q8] * deviatoricStepWork(mat, yield0, s_rot, de, trbar * dt, damaged, ep);
        }
        double secant = 1.0;
        materialUpdate<M>(mat, s, de, rate, rho, ep, yield0, e_star, share * volume0_[e],
                          share * dv, e_new, damaged, secant);
        if constexpr (M == Model::MieGruneisenJ2) {
          e_new_total += e_new;
        } else {
          double avg[6];
          for (int i = 0; i < 6; ++i) avg[i] = 0.5 * (s_rot[i] + s[i]);
          d_int += Jm[q8] * ddot6(avg, de);
        }
        if (ep_ptr) *ep_ptr = ep;
        ep_mean += ep / 8;
        for (int i = 0; i < 6; ++i) savg[i] += share * s[i];
        mean_sigma += share * (s[0] + s[1] + s[2]) / 3.0;
      }
      if constexpr (M == Model::MieGruneisenJ2) d_int = e_new_total - elem_energy_[e];
      elem_energy_[e] += d_int;
      local.d_internal += d_int;
      for (int i = 0; i < 6; ++i) stress_[6 * e + i] = savg[i];
      if (fail && !damaged) {
        const double limit = b.element_failure_strain.empty() ? b.failure_strain
                                                              : b.element_failure_strain[e - b.begin];
        if (ep_mean >= limit) {
          failed_[e] = 2;
          ++local.newly_failed;
        }
      }
      volume_[e] = vnew;
      q_[e]      = q;
      if (!std::isfinite(savg[0] + savg[1] + savg[2] + savg[3] + savg[4] + savg[5])) {
        if (local.bad_element < 0 || static_cast<long>(e) < local.bad_element) {
          local.bad_element = static_cast<long>(e), local.bad_code = kBadStress;
        }
        continue;
      }
      // Forces on x^{n+1}: deviatoric part per point, mean stress (and q) on the exact B.
      double F[8][3] = {};
      bool inverted = false;
      for (int q8 = 0; q8 < 8; ++q8) {
        double gx[8] = {}, gy[8] = {}, gz[8] = {};
        const double J = pointGradient(x, y, z, g * kXi[q8], g * kEta[q8], g * kZeta[q8], gx, gy, gz);
        if (!(J > 0)) inverted = true;
        const double* s = &qs_all[6 * q8];
        const double m  = (s[0] + s[1] + s[2]) / 3.0;
        const double sxx = s[0] - m, syy = s[1] - m, szz = s[2] - m;
        for (int k = 0; k < 8; ++k) {
          F[k][0] -= J * (sxx * gx[k] + s[3] * gy[k] + s[5] * gz[k]);
          F[k][1] -= J * (s[3] * gx[k] + syy * gy[k] + s[4] * gz[k]);
          F[k][2] -= J * (s[5] * gx[k] + s[4] * gy[k] + szz * gz[k]);
        }
      }
      if (inverted) {
        if (local.bad_element < 0 || static_cast<long>(e) < local.bad_element) {
          local.bad_element = static_cast<long>(e), local.bad_code = kBadJacobian;
          local.bad_value   = vnew;
        }
        continue;
      }
      const double pm = mean_sigma - q;
      double* Fo = &corner_force_[24 * e];
      for (int k = 0; k < 8; ++k) {
        Fo[3 * k]     = F[k][0] - pm * bx[k];
        Fo[3 * k + 1] = F[k][1] - pm * by[k];
        Fo[3 * k + 2] = F[k][2] - pm * bz[k];
      }
      const double qsp = trbar < 0 ? qlin * c + qquad2 * len * (-trbar) : 0.0;
      const double dte = len / (qsp + std::sqrt(qsp * qsp + c * c));
      if (dte < local.min_dt) local.min_dt = dte, local.min_dt_element = static_cast<long>(e);
    }
#pragma omp critical(celeris_lagrange_totals)
    {
      totals.d_internal += local.d_internal;
      if (local.min_dt < totals.min_dt) {
        totals.min_dt = local.min_dt, totals.min_dt_element = local.min_dt_element;
      }
      if (local.bad_element >= 0 &&
          (totals.bad_element < 0 || local.bad_element < totals.bad_element)) {
        totals.bad_element = local.bad_element, totals.bad_code = local.bad_code;
        totals.bad_value = local.bad_value;
      }
      totals.newly_failed += local.newly_failed;
    }
  }
}

void Solver::erodeNewlyFailed() {
  double moved[2] = {0, 0};  // internal and hourglass energy of the eroded elements (own)
  for (size_t e = 0; e < failed_.size(); ++e) {
    if (failed_[e] != 2) continue;
    failed_[e] = 1;
    if (!erosion_) continue;
    // The element leaves the mesh: its mass stays lumped at its nodes (mass and momentum are
    // kept), its stress and forces vanish, its energy moves to the eroded account.
    if (e >= e0_ && e < e1_) moved[0] += elem_energy_[e], moved[1] += elem_hg_energy_[e];
    for (int i = 0; i < 24; ++i) corner_force_[24 * e + i] = 0.0;
    for (int i = 0; i < 6; ++i) stress_[6 * e + i] = 0.0;
    q_[e] = 0;
  }
  if (par_.size > 1) par_.sum(moved, 2);
  energies_.eroded += moved[0] + moved[1];
  internal_total_ -= moved[0];
  hourglass_total_ -= moved[1];
  if (erosion_) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<uint8_t> active(failed_.size());
    for (size_t e = 0; e < failed_.size(); ++e) active[e] = failed_[e] ? 0 : 1;
    buildSurface(mesh_.hex.data(), mesh_.numElements(), mesh_.numNodes(), active.data(), surface_);
    wall_surface_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
}

// --- queries -----------------------------------------------------------------------------------

double Solver::totalMass() const {
  double m = 0;
  for (double x : node_mass_) m += x;
  return m;
}

void Solver::momentum(double p[3]) const {
  p[0] = p[1] = p[2] = 0;
  for (size_t n = 0; n < mesh_.numNodes(); ++n) {
    for (int i = 0; i < 3; ++i) p[i] += node_mass_[n] * v_[3 * n + i];
  }
}

bool Solver::anyPlastic() const {
  for (const auto& b : blocks_) {
    if (b.plastic) return true;
  }
  return false;
}

std::vector<double> Solver::plasticStrain() const {
  if (!anyPlastic()) return {};
  if (par_.size > 1) return g_plastic_;
  std::vector<double> out(mesh_.numElements(), 0.0);
  const size_t npts = bbar_ ? 8 : 1;
  for (const auto& b : blocks_) {
    if (!b.plastic) continue;
    for (size_t e = b.begin; e < b.end; ++e) {
      double s = 0;
      for (size_t q = 0; q < npts; ++q) s += b.plastic_strain[npts * (e - b.begin) + q];
      out[e] = s / npts;
    }
  }
  return out;
}

long Solver::failedCount() const {
  long n = 0;
  for (uint8_t f : failed_) n += f ? 1 : 0;
  return n;
}

void Solver::centroid(size_t e, double c[3]) const {
  c[0] = c[1] = c[2] = 0;
  for (int k = 0; k < 8; ++k) {
    for (int i = 0; i < 3; ++i) c[i] += x_[3 * mesh_.hex[8 * e + k] + i] / 8;
  }
}

void Solver::setInitialVelocity(const double* v) {
  std::copy(v, v + v_.size(), v_.begin());
  applyConstraints(v_.data());
  elementPass(0.0);
  syncElementState();
  energies_.kinetic = 0;
  for (size_t n = 0; n < mesh_.numNodes(); ++n) {
    const double* u = &v_[3 * n];
    energies_.kinetic += 0.5 * node_mass_[n] * (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
  }
  energies_.initial = energies_.kinetic + internal_total_ + hourglass_total_;
}

void Solver::setElementStress(size_t e, const double s[6]) {
  for (int i = 0; i < 6; ++i) stress_[6 * e + i] = s[i];
  if (!qp_stress_.empty()) {
    for (int q = 0; q < 8; ++q) {
      for (int i = 0; i < 6; ++i) qp_stress_[48 * e + 6 * q + i] = s[i];
    }
  }
  elementPass(0.0);
  syncElementState();
}

void Solver::internalForce(size_t n, double f[3]) const {
  f[0] = f[1] = f[2] = 0;
  for (int32_t k = node_corner_offset_[n]; k < node_corner_offset_[n + 1]; ++k) {
    for (int i = 0; i < 3; ++i) f[i] -= corner_force_[3 * node_corner_[k] + i];
  }
}

}  // namespace celeris::lagrange
