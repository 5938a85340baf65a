#include "solvers/euler/solver.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "core/artificial_stress.hpp"
#include "core/error.hpp"
#include "core/log.hpp"

namespace celeris::euler {

using Type = scene::EulerBoundary::Type;

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

constexpr const char* kPhaseName[] = {"", "in the EOS", "in the Lagrange predictor",
                                      "after the Lagrange step", "after the remap",
                                      "energy jump in the step at"};
// kEnergy last: a cell guard of the same step is the more specific report and wins
enum Phase { kEos = 1, kPredictor = 2, kLagrange = 3, kRemap = 4, kEnergy = 5 };

/// Sum over the 8 corner nodes of cell c of |v|^2 (the energy guard's kinetic share).
inline __attribute__((always_inline)) double corners2(const double* __restrict v0,
                                                      const double* __restrict v1,
                                                      const double* __restrict v2, long c,
                                                      long sy, long sz) noexcept {
  auto sq = [&](long n) { return v0[n] * v0[n] + v1[n] * v1[n] + v2[n] * v2[n]; };
  return (sq(c) + sq(c + 1)) + (sq(c + sy) + sq(c + 1 + sy)) + (sq(c + sz) + sq(c + 1 + sz)) +
         (sq(c + sy + sz) + sq(c + 1 + sy + sz));
}

/// Parity of the deviator components xx yy zz xy yz zx under a mirror normal to x, y, z.
constexpr std::array<std::array<int, 3>, 6> kDevParity = {{{1, 1, 1},
                                                           {1, 1, 1},
                                                           {1, 1, 1},
                                                           {-1, -1, 1},
                                                           {1, -1, -1},
                                                           {-1, 1, -1}}};

}  // namespace

// --- decomposition ------------------------------------------------------------------------------

Decomposition Decomposition::choose(const std::array<int, 3>& cells, int ranks) {
  Decomposition best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int px = 1; px <= ranks; ++px) {
    if (ranks % px) continue;
    for (int py = 1; py <= ranks / px; ++py) {
      if ((ranks / px) % py) continue;
      const int pz                = ranks / px / py;
      const std::array<int, 3> p = {px, py, pz};
      bool ok                     = true;
      for (int d = 0; d < 3; ++d) ok = ok && (p[d] == 1 || cells[d] / p[d] >= kHalo);
      if (!ok) continue;
      const double cost = double(px - 1) * cells[1] * cells[2] +
                          double(py - 1) * cells[0] * cells[2] +
                          double(pz - 1) * cells[0] * cells[1];
      if (cost < best_cost) {
        best_cost = cost;
        best.dims = p;
      }
    }
  }
  if (!std::isfinite(best_cost)) {
    throw InputError(strf("euler.ranks: cannot split a %d x %d x %d grid over %d ranks with at "
                          "least %d cells per rank along every split direction; use fewer ranks",
                          cells[0], cells[1], cells[2], ranks, kHalo));
  }
  return best;
}

void Decomposition::block(const std::array<int, 3>& cells, const std::array<int, 3>& coord,
                          std::array<int, 3>& first, std::array<int, 3>& count) const {
  for (int d = 0; d < 3; ++d) {
    const int base = cells[d] / dims[d], rem = cells[d] % dims[d];
    first[d]       = coord[d] * base + std::min(coord[d], rem);
    count[d]       = base + (coord[d] < rem ? 1 : 0);
  }
}

std::size_t Fields::bytesPerEntry() const {
  std::size_t n = 0;
  auto add      = [&](const Array& a) { n += a.empty() ? 0 : 1; };
  add(rho), add(e), add(p), add(c), add(p_half), add(mu), add(eps_p), add(phi), add(artificial),
      add(mass),
      add(dke), add(dm_ext), add(mass_flux), add(post_mass);
  for (int i = 0; i < 3; ++i) add(q[i]), add(v[i]), add(u[i]), add(f_ext[i]), add(vol_flux[i]);
  for (int i = 0; i < 6; ++i) add(s[i]);
  return n * sizeof(double);
}

// --- construction and initial state --------------------------------------------------------------

Solver::Solver(const scene::Scene& scene, MPI_Comm comm) {
  if (!scene.euler) throw InputError(scene.file + ": the scene has no euler: section");
  spec_     = *scene.euler;
  end_time_ = scene.info.end_time;
  MPI_Comm_size(comm, &size_);
  const auto& grid       = spec_.grid;
  const Decomposition dc = Decomposition::choose(grid.cells, size_);
  dims_                  = dc.dims;
  int periods[3]         = {0, 0, 0};
  MPI_Cart_create(comm, 3, dims_.data(), periods, 0, &cart_);
  MPI_Comm_rank(cart_, &rank_);
  MPI_Cart_coords(cart_, rank_, 3, coords_.data());
  std::array<int, 3> first{}, count{};
  dc.block(grid.cells, coords_, first, count);
  L_ = Layout(count, first, grid.cells);
  const auto h = grid.spacing();
  for (int d = 0; d < 3; ++d) {
    g_.dx[d]  = h[d];
    lower_[d] = grid.lower[d];
  }
  g_.area[0] = h[1] * h[2];
  g_.area[1] = h[0] * h[2];
  g_.area[2] = h[0] * h[1];
  g_.volume  = h[0] * h[1] * h[2];

  // The one material of the run (plus void).
  int used = -1;
  for (size_t r = 0; r < spec_.regions.size(); ++r) {
    const auto& name = spec_.regions[r].material;
    if (name == "void") continue;
    const int m = spec_.materialIndex(name);
    if (used >= 0 && m != used) {
      throw InputError(strf("%s: euler.regions[%zu].material: celeris-euler supports one material "
                            "plus void per scene, but the regions use '%s' and '%s'; use one "
                            "material (multi-material cells beyond material + void are not "
                            "implemented)", scene.file.c_str(), r,
                            spec_.materials[used].name.c_str(), name.c_str()));
    }
    used = m;
  }
  if (used < 0) {
    throw InputError(scene.file + ": euler.regions: every region is void; give at least one "
                                  "region a material");
  }
  mat_      = Material::from(spec_.materials[used]);
  strength_ = mat_.has_strength;
  for (int d = 0; d < 3; ++d) {
    active_[d] = !(grid.cells[d] == 1 && spec_.boundary[2 * d].type == Type::Symmetry &&
                   spec_.boundary[2 * d + 1].type == Type::Symmetry);
  }
  visc_.linear    = spec_.q_linear;
  visc_.quadratic = spec_.q_quadratic;
  visc_.limiter   = spec_.q_limiter;
  visc_.tensor    = spec_.q_tensor;

  const long n = L_.size;
  auto alloc   = [&](Array& a) { a.assign(n, 0.0); };
  alloc(f_.rho), alloc(f_.e), alloc(f_.p), alloc(f_.c), alloc(f_.p_half), alloc(f_.mass),
      alloc(f_.dke), alloc(f_.mass_flux), alloc(f_.post_mass);
  for (int i = 0; i < 3; ++i) alloc(f_.v[i]), alloc(f_.u[i]), alloc(f_.vol_flux[i]);
  if (visc_.tensor) {
    alloc(f_.mu);
  } else {
    for (int i = 0; i < 3; ++i) alloc(f_.q[i]);
  }
  if (strength_) {
    for (int i = 0; i < 6; ++i) alloc(f_.s[i]);
    alloc(f_.eps_p);
    scratch_extra_.resize(7);
    for (auto& a : scratch_extra_) alloc(a);
  }
  for (auto& a : sweep_plane_) a.assign(nodeSweepPlaneSize(L_), 0.0);
  halo_ = Halo(cart_, L_, spec_.boundary, 16);
  initialState(scene);
  log::info("%s", mat_.describe().c_str());
  log::info("grid %d x %d x %d cells over %d rank(s) as %d x %d x %d; %s%s; %.0f bytes per cell",
            grid.cells[0], grid.cells[1], grid.cells[2], size_, dims_[0], dims_[1], dims_[2],
            strength_ ? "strength on" : "no strength", void_ ? ", void mixture on" : "",
            bytesPerCell());
}

Solver::~Solver() {
  if (cart_ != MPI_COMM_NULL) MPI_Comm_free(&cart_);
}

void Solver::initialState(const scene::Scene& scene) {
  struct RegionState {
    bool is_void = false;
    double rho = 0, e = 0;
    scene::Vec3 vel{};
    const scene::Shape* shape = nullptr;
    bool total                = false;
    double total_energy       = 0;
  };
  std::vector<RegionState> regions;
  for (size_t r = 0; r < spec_.regions.size(); ++r) {
    const auto& reg = spec_.regions[r];
    RegionState s;
    s.shape   = &reg.shape;
    s.vel     = reg.velocity;
    s.is_void = reg.material == "void";
    s.rho     = s.is_void ? 0.0 : reg.density;
    if (!s.is_void) {
      switch (reg.energy_kind) {
        case scene::Region::Energy::Specific: s.e = reg.energy; break;
        case scene::Region::Energy::Total:
          s.total        = true;
          s.total_energy = reg.energy;
          break;
        case scene::Region::Energy::Pressure: {
          bool exact = true;
          try {
            s.e = mat_.energyFromPressure(reg.density, reg.pressure, exact);
          } catch (const InputError& e) {
            throw InputError(strf("%s: euler.regions[%zu]: %s", scene.file.c_str(), r, e.what()));
          }
          if (!exact) {
            double p = 0, c = 0;
            mat_.eval(reg.density, s.e, p, c);
            log::warn("euler.regions[%zu]: pressure %g Pa cannot be imposed at density %g kg/m^3 "
                      "with gamma0 = 0 (p does not depend on e); the EOS gives %g Pa, which is "
                      "used. Set the density to match, or give gamma0 > 0",
                      r, reg.pressure, reg.density, p);
          }
          break;
        }
      }
    }
    regions.push_back(s);
  }
  constexpr int ns = 3;  // sub-samples per direction and cell
  auto sampleRegion = [&](const scene::Vec3& x) {
    int found = -1;
    for (size_t r = 0; r < regions.size(); ++r) {
      if (regions[r].shape->contains(x)) found = static_cast<int>(r);
    }
    return found;
  };
  auto forSamples = [&](int i, int j, int k, auto&& fn) {
    for (int c = 0; c < ns; ++c) {
      for (int b = 0; b < ns; ++b) {
        for (int a = 0; a < ns; ++a) {
          const scene::Vec3 x = {lower_[0] + (L_.offset[0] + i + (a + 0.5) / ns) * g_.dx[0],
                                 lower_[1] + (L_.offset[1] + j + (b + 0.5) / ns) * g_.dx[1],
                                 lower_[2] + (L_.offset[2] + k + (c + 0.5) / ns) * g_.dx[2]};
          fn(sampleRegion(x));
        }
      }
    }
  };
  // Pass 1: volumes of total-energy regions, void and uncovered samples.
  std::vector<double> volume(regions.size(), 0.0);
  double counts[2] = {0, 0};  // void samples, uncovered samples
  const double sample_volume = g_.volume / (ns * ns * ns);
  for (int k = 0; k < L_.n[2]; ++k) {
    for (int j = 0; j < L_.n[1]; ++j) {
      for (int i = 0; i < L_.n[0]; ++i) {
        forSamples(i, j, k, [&](int r) {
          if (r < 0) {
            counts[1] += 1;
          } else {
            volume[r] += sample_volume;
            if (regions[r].is_void) counts[0] += 1;
          }
        });
      }
    }
  }
  MPI_Allreduce(MPI_IN_PLACE, volume.data(), static_cast<int>(volume.size()), MPI_DOUBLE, MPI_SUM,
                cart_);
  MPI_Allreduce(MPI_IN_PLACE, counts, 2, MPI_DOUBLE, MPI_SUM, cart_);
  bool any_void_region = false;
  for (const auto& r : regions) any_void_region = any_void_region || r.is_void;
  if (counts[1] > 0 && !any_void_region) {
    throw InputError(strf("%s: euler.regions: %.0f%% of the grid is in no region; add a region "
                          "that covers the grid (first, so that later ones overwrite it), or "
                          "mark empty space with material: void",
                          scene.file.c_str(), 100.0 * counts[1] * sample_volume /
                          (g_.volume * spec_.grid.cells[0] * spec_.grid.cells[1] *
                           spec_.grid.cells[2])));
  }
  for (size_t r = 0; r < regions.size(); ++r) {
    if (regions[r].total) {
      if (!(volume[r] > 0)) {
        throw InputError(strf("%s: euler.regions[%zu]: the region covers no cell centre "
                              "sample, so its total_energy cannot be placed; make it at least "
                              "a cell wide", scene.file.c_str(), r));
      }
      regions[r].e = regions[r].total_energy / (regions[r].rho * volume[r]);
    }
  }
  void_ = counts[0] + counts[1] > 0;
  if (void_) {
    f_.phi.assign(L_.size, 0.0);
    scratch_extra_.emplace_back(L_.size, 0.0);
  }
  // Pass 2: cell averages.
  for (int k = 0; k < L_.n[2]; ++k) {
    for (int j = 0; j < L_.n[1]; ++j) {
      for (int i = 0; i < L_.n[0]; ++i) {
        double mat = 0, rho = 0, rho_e = 0;
        forSamples(i, j, k, [&](int r) {
          if (r < 0 || regions[r].is_void) return;
          mat += 1;
          rho += regions[r].rho;
          rho_e += regions[r].rho * regions[r].e;
        });
        const long c = L_.idx(i, j, k);
        const double nsamp = ns * ns * ns;
        f_.rho[c]          = rho / nsamp;
        f_.e[c]            = rho > 0 ? rho_e / rho : 0.0;
        if (void_) f_.phi[c] = mat / nsamp;
      }
    }
  }
  // Nodal velocity: momentum-weighted mean over sub-samples of the node's dual cell (so a node on
  // a velocity discontinuity takes the mean, and momentum matches the cell masses).
  for (int k = 0; k <= L_.n[2]; ++k) {
    for (int j = 0; j <= L_.n[1]; ++j) {
      for (int i = 0; i <= L_.n[0]; ++i) {
        double m = 0, mv[3] = {0, 0, 0};
        for (int c = 0; c < ns; ++c) {
          for (int b = 0; b < ns; ++b) {
            for (int a = 0; a < ns; ++a) {
              const scene::Vec3 x = {lower_[0] + (L_.offset[0] + i + (a + 0.5) / ns - 0.5) * g_.dx[0],
                                     lower_[1] + (L_.offset[1] + j + (b + 0.5) / ns - 0.5) * g_.dx[1],
                                     lower_[2] + (L_.offset[2] + k + (c + 0.5) / ns - 0.5) * g_.dx[2]};
              const int r = sampleRegion(x);
              if (r < 0 || regions[r].is_void) continue;
              m += regions[r].rho;
              for (int d = 0; d < 3; ++d) mv[d] += regions[r].rho * regions[r].vel[d];
            }
          }
        }
        const long n = L_.idx(i, j, k);
        for (int d = 0; d < 3; ++d) f_.v[d][n] = m > 0 ? mv[d] / m : 0.0;
      }
    }
  }
  boundaryVelocityAfterLagrange();
  halo_.exchange({HaloField::cell(f_.rho.data()), HaloField::cell(f_.e.data()),
                  HaloField::node(f_.v[0].data(), f_.v[1].data(), f_.v[2].data())});
  if (void_) halo_.exchange({HaloField::cell(f_.phi.data())});
  if (strength_) {
    for (int i = 0; i < 6; ++i) halo_.exchange({HaloField::cell(f_.s[i].data(), kDevParity[i])});
    halo_.exchange({HaloField::cell(f_.eps_p.data())});
  }
  // Initial EOS failures are input errors (e.g. a state off the table).
  eosAndViscosity();
  try {
    raiseIfBad();  // collective
  } catch (const PhysicsError& e) {
    failure_reason_.clear();
    throw InputError(std::string("initial state: ") + e.what());
  }
}

// --- helpers ----------------------------------------------------------------------------------

std::array<int, 3> Solver::globalCell(long local) const {
  long r     = local;
  const int k = static_cast<int>(r / L_.stride[2]) - kHalo;
  r %= L_.stride[2];
  const int j = static_cast<int>(r / L_.stride[1]) - kHalo;
  const int i = static_cast<int>(r % L_.stride[1]) - kHalo;
  return {i + L_.offset[0], j + L_.offset[1], k + L_.offset[2]};
}

std::string Solver::cellText(long local) const {
  const auto gc = globalCell(local);
  return strf("cell (%d, %d, %d) at (%.6g, %.6g, %.6g) m", gc[0], gc[1], gc[2],
              lower_[0] + (gc[0] + 0.5) * g_.dx[0], lower_[1] + (gc[1] + 0.5) * g_.dx[1],
              lower_[2] + (gc[2] + 0.5) * g_.dx[2]);
}

bool Solver::ownsUniqueNode(int i, int j, int k) const {
  const int ix[3] = {i, j, k};
  for (int d = 0; d < 3; ++d) {
    if (ix[d] < 0 || ix[d] > L_.n[d]) return false;
    if (ix[d] == L_.n[d] && L_.offset[d] + L_.n[d] != L_.global[d]) return false;
  }
  return true;
}

CellState Solver::cellState() const {
  CellState cs{};
  cs.rho = f_.rho.data();
  cs.e   = f_.e.data();
  cs.p   = f_.p.data();
  for (int d = 0; d < 3; ++d) cs.q[d] = visc_.tensor ? nullptr : f_.q[d].data();
  cs.mu = visc_.tensor ? f_.mu.data() : nullptr;
  for (int i = 0; i < 6; ++i) cs.s[i] = strength_ ? f_.s[i].data() : nullptr;
  cs.phi = void_ ? f_.phi.data() : nullptr;
  return cs;
}

void Solver::check(long bad, int phase, const char* where) {
  (void)where;
  if (bad == 0 || guard_.index >= 0) return;
  // Find the first offending owned cell (global order) and what is wrong with it.
  for (int k = 0; k < L_.n[2]; ++k) {
    for (int j = 0; j < L_.n[1]; ++j) {
      for (int i = 0; i < L_.n[0]; ++i) {
        const long c  = L_.idx(i, j, k);
        const double r = f_.rho[c], e = f_.e[c];
        const double phi = void_ ? f_.phi[c] : 1.0;
        std::string what;
        double value = 0;
        if (!std::isfinite(r)) {
          what = "non-finite density", value = r;
        } else if (r < 0) {
          what = phase == kLagrange ? "negative volume (density)" : "negative density", value = r;
        } else if (!std::isfinite(e)) {
          what = "non-finite internal energy", value = e;
        } else if (e < 0 && r > 0) {
          what = "negative internal energy", value = e;
        } else if (phase == kPredictor && !std::isfinite(f_.p_half[c])) {
          what = "non-finite predicted pressure", value = f_.p_half[c];
        } else if (phase == kPredictor || phase == kEos) {
          double p, cc;
          if (phi >= kPhiMin && !mat_.eval(r / phi, e, p, cc)) {
            what  = strf("EOS out of its domain at density %g kg/m^3, energy %g J/kg",
                         r / phi, e);
            if (mat_.kind == Material::Kind::Tabulated) {
              what += strf(" (table %s covers rho in [%g, %g], e in [%g, %g]; write a larger "
                           "table)", mat_.table.path().c_str(), mat_.table.rhoMin(),
                           mat_.table.rhoMax(), mat_.table.eMin(), mat_.table.eMax());
            }
            value = r / phi;
          }
        }
        if (!what.empty()) {
          guard_.index    = c;
          guard_.phase    = phase;
          guard_.quantity = what;
          guard_.value    = value;
          return;
        }
      }
    }
  }
}

bool Solver::agree(double dt_check) {
  // One reduction decides for every rank: the lowest key wins, noted failures (key 0) before
  // guard trips (1 + phase, then global cell order), ties to the lowest rank. Keys stay below
  // 2^53, so they travel exactly as doubles beside the dt check (min dt and min -dt).
  constexpr double none = 9.0e15;
  double key            = none;
  if (!noted_.empty()) {
    key = 0;
  } else if (guard_.index >= 0) {
    const auto gc        = globalCell(guard_.index);
    const double ncells  = double(L_.global[0]) * L_.global[1] * L_.global[2];
    const double in_cell = (double(gc[2]) * L_.global[1] + gc[1]) * L_.global[0] + gc[0];
    key                  = 1 + guard_.phase * ncells + in_cell;
  }
  double in[3] = {key * size_ + rank_, dt_check, -dt_check}, out[3];
  MPI_Allreduce(in, out, 3, MPI_DOUBLE, MPI_MIN, cart_);
  const bool dt_differs = dt_check >= 0 && out[1] != -out[2];
  if (out[0] >= none * size_ && !dt_differs) return false;
  std::string msg;
  if (out[0] < none * size_) {
    const int owner = static_cast<int>(std::fmod(out[0], double(size_)));
    if (rank_ == owner) {
      if (!noted_.empty()) {
        msg = strf("step %ld, t = %.6g s, rank %d: %s", steps_ + 1, time_, rank_, noted_.c_str());
      } else {
        // the step being taken (1 = the first) and the time at its start
        msg = strf("step %ld, t = %.6g s: %s %s: %s = %.6g",
                   steps_ + (guard_.phase == kEos ? 0 : 1), time_, kPhaseName[guard_.phase],
                   cellText(guard_.index).c_str(), guard_.quantity.c_str(), guard_.value);
        if (size_ > 1) msg += strf(" (found by rank %d)", rank_);
      }
    }
    int len = static_cast<int>(msg.size());
    MPI_Bcast(&len, 1, MPI_INT, owner, cart_);
    msg.resize(len);
    MPI_Bcast(msg.data(), len, MPI_CHAR, owner, cart_);
  } else {
    msg = strf("step %ld, t = %.6g s: the ranks were given different time steps (%.17g to "
               "%.17g s); a driver must pass every rank the same dt",
               steps_ + 1, time_, out[1], -out[2]);
  }
  failure_reason_ = msg;
  return true;
}

void Solver::raiseIfBad(double dt_check) {
  if (agree(dt_check)) throw PhysicsError(failure_reason_);
}

void Solver::noteFailure(const std::string& reason) {
  if (noted_.empty()) noted_ = reason.empty() ? std::string("unnamed failure") : reason;
}

bool Solver::failedAnywhere() { return agree(-1); }

double Solver::bytesPerEntry() const {
  double b = static_cast<double>(f_.bytesPerEntry());
  for (const auto& a : scratch_extra_) b += a.empty() ? 0 : sizeof(double);
  if (spec_.guard_energy_jump > 0) b += sizeof(float);  // the energy guard's cell energies
  return b;
}

double Solver::bytesPerCell() const {
  const double owned = static_cast<double>(L_.n[0]) * L_.n[1] * L_.n[2];
  return bytesPerEntry() * static_cast<double>(L_.size) / owned;
}

// --- the step -----------------------------------------------------------------------------------

void Solver::eosAndViscosity() {
  auto t0        = Clock::now();
  const long bad = eosKernel(L_, L_.cells(kHalo), mat_, f_.rho.data(), f_.e.data(),
                             void_ ? f_.phi.data() : nullptr, f_.p.data(), f_.c.data());
  check(bad, kEos, "eos");
  timing_.eos += since(t0);
  t0 = Clock::now();
  const double* v[3] = {f_.v[0].data(), f_.v[1].data(), f_.v[2].data()};
  if (visc_.tensor) {
    // the local time step comes with the viscosity (same loop), for stableDt()
    dt_local_ = tensorViscosityDtKernel(L_, L_.cells(1), g_, visc_, active_, v, f_.rho.data(),
                                        f_.c.data(), f_.mass_flux.data(), f_.mu.data());
  } else {
    double* du[3] = {f_.mass_flux.data(), f_.post_mass.data(), f_.vol_flux[0].data()};
    double* q[3]  = {f_.q[0].data(), f_.q[1].data(), f_.q[2].data()};
    viscosityKernel(L_, L_.cells(1), visc_, v, f_.rho.data(), f_.c.data(), du, q);
  }
  timing_.viscosity += since(t0);
  fresh_ = true;
}

void Solver::refreshEos() {
  eosAndViscosity();
  raiseIfBad();
}

double Solver::stableDt() {
  if (!fresh_) {
    eosAndViscosity();
    raiseIfBad();
  }
  const auto t0 = Clock::now();
  if (visc_.tensor) {
    limiter_ = dt_local_;  // computed with the viscosity of the current state
  } else {
    const double* v[3] = {f_.v[0].data(), f_.v[1].data(), f_.v[2].data()};
    const CellState cs = cellState();
    limiter_ = dtKernel(L_, L_.cells(0), g_, active_, v, f_.rho.data(), f_.c.data(), cs.q,
                        nullptr, 1.0, f_.p_half.data());
  }
  struct {
    double dt;
    int rank;
  } in{limiter_.dt, rank_}, out{};
  MPI_Allreduce(&in, &out, 1, MPI_DOUBLE_INT, MPI_MINLOC, cart_);
  limiter_rank_ = out.rank;
  int info[5]   = {0, 0, 0, limiter_.reason, limiter_.dir};
  if (rank_ == out.rank && limiter_.cell >= 0) {
    const auto gc = globalCell(limiter_.cell);
    info[0] = gc[0], info[1] = gc[1], info[2] = gc[2];
  }
  MPI_Bcast(info, 5, MPI_INT, out.rank, cart_);
  limiter_cell_   = {info[0], info[1], info[2]};
  limiter_.reason = info[3];
  limiter_.dir    = info[4];
  double dt       = spec_.cfl * out.dt;
  if (!std::isfinite(dt)) dt = spec_.dt_max > 0 ? spec_.dt_max : end_time_;
  if (steps_ == 0 && spec_.dt_initial > 0) dt = std::min(dt, spec_.dt_initial);
  if (last_dt_ > 0) dt = std::min(dt, spec_.dt_growth * last_dt_);
  if (spec_.dt_max > 0) dt = std::min(dt, spec_.dt_max);
  timing_.dt += since(t0);
  return dt;
}

std::string Solver::limiterText() const {
  const char* dir = limiter_.dir == 0 ? "x" : limiter_.dir == 1 ? "y" : "z";
  return strf("cell (%d, %d, %d) at (%.6g, %.6g, %.6g) m, %s along %s", limiter_cell_[0],
              limiter_cell_[1], limiter_cell_[2], lower_[0] + (limiter_cell_[0] + 0.5) * g_.dx[0],
              lower_[1] + (limiter_cell_[1] + 0.5) * g_.dx[1],
              lower_[2] + (limiter_cell_[2] + 0.5) * g_.dx[2],
              limiter_.reason == 0 ? "sound speed and viscosity" : "advection", dir);
}

void Solver::step(double dt) {
  // Never throw before the collective end of the step: a bad dt on one rank is noted, that
  // rank steps with dt = 0 and the agreement below stops every rank.
  const double dt_given = dt;
  if (!(dt > 0) || !std::isfinite(dt)) {
    noteFailure(strf("time step %g s is not positive and finite", dt));
    dt = 0;
  }
  if (spec_.guard_energy_jump > 0 && !energy_valid_) {
    // the guard's baseline: the state before the first step
    double dmax = 0, e = localEnergy(false, dmax);
    MPI_Allreduce(MPI_IN_PLACE, &e, 1, MPI_DOUBLE, MPI_SUM, cart_);
    energy_prev_  = e;
    energy_max_   = std::fabs(e);
    work_prev_    = ledger_.energy + ledger_.external_work;
    energy_valid_ = true;
  }
  if (!fresh_) eosAndViscosity();
  lagrangeStep(dt);
  remap(dt);
  energyGuard();
  raiseIfBad(std::isfinite(dt_given) ? std::fabs(dt_given) : 0.0);
  time_ += dt;
  ++steps_;
  last_dt_ = dt;
  fresh_   = false;
  ext_force_ = ext_mass_ = ext_pin_ = false;
  log::setStep(steps_);
}

void Solver::boundaryVelocityAfterLagrange() {
  // velocity faces first, then symmetry (zero normal component wins on shared edges)
  for (int pass = 0; pass < 2; ++pass) {
    for (int f = 0; f < 6; ++f) {
      const int d = f / 2, side = f % 2;
      const auto& bc = spec_.boundary[f];
      if (!halo_.physical(f)) continue;
      if ((pass == 0) != (bc.type == Type::Velocity)) continue;
      if (bc.type == Type::Outflow) continue;
      Range3 r  = L_.nodes(0);
      r.lo[d]   = side == 0 ? 0 : L_.n[d];
      r.hi[d]   = r.lo[d] + 1;
      for (int k = r.lo[2]; k < r.hi[2]; ++k) {
        for (int j = r.lo[1]; j < r.hi[1]; ++j) {
          for (int i = r.lo[0]; i < r.hi[0]; ++i) {
            const long n = L_.idx(i, j, k);
            if (bc.type == Type::Symmetry) {
              f_.v[d][n] = 0.0;
            } else {
              for (int c = 0; c < 3; ++c) f_.v[c][n] = bc.velocity[c];
            }
          }
        }
      }
    }
  }
}

void Solver::boundaryVelocityAfterSweep(int d_sweep) {
  (void)d_sweep;
  const double* M = f_.mass.data();  // post-sweep nodal mass (real cells only)
  for (int pass = 0; pass < 2; ++pass) {
    for (int f = 0; f < 6; ++f) {
      const int d = f / 2, side = f % 2;
      const auto& bc = spec_.boundary[f];
      if (!halo_.physical(f)) continue;
      // an inactive direction's normal velocity is 0 at every node and stays 0 in the remap
      if (!active_[d]) continue;
      if ((pass == 0) != (bc.type == Type::Velocity)) continue;
      if (bc.type == Type::Outflow) continue;
      Range3 r = L_.nodes(0);
      r.lo[d]  = side == 0 ? 0 : L_.n[d];
      r.hi[d]  = r.lo[d] + 1;
      for (int k = r.lo[2]; k < r.hi[2]; ++k) {
        for (int j = r.lo[1]; j < r.hi[1]; ++j) {
          for (int i = r.lo[0]; i < r.hi[0]; ++i) {
            const long n     = L_.idx(i, j, k);
            const bool owned = ownsUniqueNode(i, j, k);
            if (bc.type == Type::Symmetry) {
              const double vn = f_.v[d][n];
              f_.dke[n] += 0.5 * M[n] * vn * vn;  // into heat (DeBar), a wall does no work
              if (owned) ledger_.momentum[d] -= M[n] * vn;
              f_.v[d][n] = 0.0;
            } else {
              double ke = 0;
              for (int c = 0; c < 3; ++c) {
                const double vo = f_.v[c][n], vp = bc.velocity[c];
                ke += 0.5 * M[n] * (vp * vp - vo * vo);
                if (owned) ledger_.momentum[c] += M[n] * (vp - vo);
                f_.v[c][n] = vp;
              }
              if (owned) ledger_.energy += ke;
            }
          }
        }
      }
    }
  }
}

void Solver::ledgerLagrange(double dt) {
  const StepConstants k{g_, dt};
  const CellState cs = cellState();
  // the excluded artificial stress is booked like the hook's force: work from outside
  const bool hook = ext_force_ || ext_mass_ || ext_pin_ || exclude_art_;
  auto visit         = [&](int i, int j, int kk, bool boundary) {
    const long n = L_.idx(i, j, kk);
    const int gi[3] = {L_.offset[0] + i, L_.offset[1] + j, L_.offset[2] + kk};
    bool real[8];
    double m = 0;
    const long sy = L_.stride[1], sz = L_.stride[2];
    for (int c = 0; c < 8; ++c) {
      const int b[3] = {c & 1, (c >> 1) & 1, (c >> 2) & 1};
      bool in        = true;
      for (int d = 0; d < 3; ++d) {
        const int cell = gi[d] - 1 + b[d];
        in             = in && cell >= 0 && cell < L_.global[d];
      }
      real[c] = in;
      if (in) m += 0.125 * g_.volume * f_.rho[n - (1 - b[0]) - (1 - b[1]) * sy - (1 - b[2]) * sz];
    }
    double force[3];
    const double* u[3] = {f_.u[0].data(), f_.u[1].data(), f_.u[2].data()};
    nodeForce(L_, n, k, cs, f_.p_half.data(), u, real, force);
    double w = 0, imp[3];
    for (int d = 0; d < 3; ++d) {
      imp[d] = m * (f_.v[d][n] - f_.u[d][n]) - dt * force[d];
      w += 0.5 * (f_.v[d][n] + f_.u[d][n]) * imp[d];
    }
    if (boundary) {
      for (int d = 0; d < 3; ++d) ledger_.momentum[d] += imp[d];
      ledger_.energy += w;
    } else {
      for (int d = 0; d < 3; ++d) ledger_.external_impulse[d] += imp[d];
      ledger_.external_work += w;
    }
  };
  if (hook) {
    // an interior node the hook leaves alone (no force, no mass, not pinned) has m (v - u) =
    // dt f to round-off: only the boundary nodes and those the hook touches are visited (the
    // coupler's window, not the whole grid); with the excluded artificial stress every node is
    const double* fx = ext_force_ ? f_.f_ext[0].data() : nullptr;
    const double* fy = ext_force_ ? f_.f_ext[1].data() : nullptr;
    const double* fz = ext_force_ ? f_.f_ext[2].data() : nullptr;
    const double* dm = ext_mass_ ? f_.dm_ext.data() : nullptr;
    const double* pw = ext_pin_ ? f_.pin_w.data() : nullptr;
    auto touched = [&](long n) {
      return exclude_art_ || (fx && (fx[n] != 0.0 || fy[n] != 0.0 || fz[n] != 0.0)) ||
             (dm && dm[n] != 0.0) || (pw && pw[n] != 0.0);
    };
    for (int kk = 0; kk <= L_.n[2]; ++kk) {
      for (int j = 0; j <= L_.n[1]; ++j) {
        for (int i = 0; i <= L_.n[0]; ++i) {
          if (!ownsUniqueNode(i, j, kk)) continue;
          const int gi[3] = {L_.offset[0] + i, L_.offset[1] + j, L_.offset[2] + kk};
          bool boundary   = false;
          for (int d = 0; d < 3; ++d) boundary = boundary || gi[d] == 0 || gi[d] == L_.global[d];
          if (!boundary && !touched(L_.idx(i, j, kk))) continue;
          visit(i, j, kk, boundary);
        }
      }
    }
    return;
  }
  // Faces normal to an inactive direction (one cell, symmetry on both sides: every node lies on
  // them in a 1D or 2D run) are left out: the mirror images make the real half's impulse and
  // work zero there, and the two faces' wall impulses cancel.
  for (int f = 0; f < 6; ++f) {
    if (!halo_.physical(f) || !active_[f / 2]) continue;
    const int d = f / 2, side = f % 2;
    Range3 r = L_.nodes(0);
    r.lo[d]  = side == 0 ? 0 : L_.n[d];
    r.hi[d]  = r.lo[d] + 1;
    for (int kk = r.lo[2]; kk < r.hi[2]; ++kk) {
      for (int j = r.lo[1]; j < r.hi[1]; ++j) {
        for (int i = r.lo[0]; i < r.hi[0]; ++i) {
          if (!ownsUniqueNode(i, j, kk)) continue;
          // visit each boundary node once: skip it on faces after the first it lies on
          const int ix[3] = {i, j, kk};
          bool earlier    = false;
          for (int f2 = 0; f2 < f; ++f2) {
            const int d2 = f2 / 2;
            if (!halo_.physical(f2) || !active_[d2]) continue;
            earlier = earlier || ix[d2] == (f2 % 2 == 0 ? 0 : L_.n[d2]);
          }
          if (!earlier) visit(i, j, kk, true);
        }
      }
    }
  }
}

void Solver::ledgerCellFaces(int d) {
  const long s = L_.stride[d];
  for (int side = 0; side < 2; ++side) {
    if (!halo_.physical(2 * d + side)) continue;
    Range3 r = L_.cells(0);
    r.lo[d]  = side == 0 ? 0 : L_.n[d] - 1;
    r.hi[d]  = r.lo[d] + 1;
    const double sign = side == 0 ? 1.0 : -1.0;
    for (int k = r.lo[2]; k < r.hi[2]; ++k) {
      for (int j = r.lo[1]; j < r.hi[1]; ++j) {
        for (int i = r.lo[0]; i < r.hi[0]; ++i) {
          const long face = L_.idx(i, j, k) + (side == 0 ? 0 : s);
          ledger_.mass += sign * f_.mass_flux[face];
          ledger_.energy += sign * f_.p_half[face];  // energy flux scratch
        }
      }
    }
  }
}

void Solver::ledgerDualFaces(int d, const NodeSweepScratch& sc) {
  const long s = L_.stride[d];
  for (int side = 0; side < 2; ++side) {
    if (!halo_.physical(2 * d + side)) continue;
    Range3 r = L_.nodes(0);
    r.lo[d]  = side == 0 ? 0 : L_.n[d];
    r.hi[d]  = r.lo[d] + 1;
    const double sign = side == 0 ? 1.0 : -1.0;
    for (int k = r.lo[2]; k < r.hi[2]; ++k) {
      for (int j = r.lo[1]; j < r.hi[1]; ++j) {
        for (int i = r.lo[0]; i < r.hi[0]; ++i) {
          if (!ownsUniqueNode(i, j, k)) continue;
          const long face = L_.idx(i, j, k) + (side == 0 ? 0 : s);
          for (int c = 0; c < 3; ++c) ledger_.momentum[c] += sign * sc.mom[c][face];
          ledger_.energy += sign * sc.ke[face];
        }
      }
    }
  }
}

void Solver::lagrangeStep(double dt) {
  const auto t0 = Clock::now();
  const StepConstants k{g_, dt};
  nodalMassKernel(L_, L_.nodes(0), g_, f_.rho.data(), f_.mass.data());
  const CellState cs = cellState();
  double* v[3]       = {f_.v[0].data(), f_.v[1].data(), f_.v[2].data()};
  double* u[3]       = {f_.u[0].data(), f_.u[1].data(), f_.u[2].data()};
  const double* cv[3] = {v[0], v[1], v[2]};
  const double* cu[3] = {u[0], u[1], u[2]};
  check(predictorKernel(L_, L_.cells(1), k, mat_, cs, cv, f_.p_half.data()), kPredictor,
        "predictor");
  // coupling.artificial_stress = exclude: the nodes feel (1 - artificial fraction) of each
  // cell's stress; the cell's energy still takes the work of its whole stress, and the ledger
  // (the unscaled forces) books the difference as work done on the background from outside
  if (exclude_art_) scaleArtificialStress();
  const CellState cl = exclude_art_ ? forceCellState() : cs;
  const double* p_force = exclude_art_ ? p_scaled_.data() : f_.p_half.data();
  const double* fe[3] = {nullptr, nullptr, nullptr};
  if (ext_force_) {
    for (int d = 0; d < 3; ++d) fe[d] = f_.f_ext[d].data();
  }
  // v^n moves to u (its halo is valid: v's was), v^{n+1} is written into the old u storage
  for (int d = 0; d < 3; ++d) f_.v[d].swap(f_.u[d]);
  for (int d = 0; d < 3; ++d) {
    v[d] = f_.v[d].data(), u[d] = f_.u[d].data();
    cv[d] = v[d], cu[d] = u[d];
  }
  accelerateKernel(L_, L_.nodes(0), k, cl, p_force, f_.mass.data(), fe,
                   ext_mass_ ? f_.dm_ext.data() : nullptr, cu, v);
  if (ext_pin_) {
    // the hook's interface velocity (before the boundary conditions, which win); the ledger
    // below books the momentum it adds as the hook's impulse, the corrector sees it
    const Range3 r = L_.nodes(0);
    for (int kk = r.lo[2]; kk < r.hi[2]; ++kk) {
      for (int j = r.lo[1]; j < r.hi[1]; ++j) {
        for (int i = r.lo[0]; i < r.hi[0]; ++i) {
          const long n  = L_.idx(i, j, kk);
          const double w = f_.pin_w[n];
          if (w == 0) continue;
          // w = 1: the target itself, to the bit (v + (v_target - v) can differ from it in the
          // last bit), so a pinned node's velocity does not depend on its force and mass
          // increment (the coupler sends 0 for them there)
          if (w == 1) {
            for (int d = 0; d < 3; ++d) v[d][n] = f_.pin_v[d][n];
            continue;
          }
          for (int d = 0; d < 3; ++d) v[d][n] += w * (f_.pin_v[d][n] - v[d][n]);
        }
      }
    }
  }
  boundaryVelocityAfterLagrange();
  ledgerLagrange(dt);
  const auto th = Clock::now();
  halo_.exchange({HaloField::node(v[0], v[1], v[2])});
  const double halo1 = since(th);
  timing_.halo += halo1;
  CorrectorOut out{};
  out.rho = f_.rho.data();
  out.e   = f_.e.data();
  for (int i = 0; i < 6; ++i) out.s[i] = strength_ ? f_.s[i].data() : nullptr;
  out.eps_p = strength_ ? f_.eps_p.data() : nullptr;
  check(correctorKernel(L_, L_.cells(0), k, mat_, cs, f_.p_half.data(), cv, cu, out), kLagrange,
        "corrector");
  const auto th2 = Clock::now();
  if (strength_) {
    halo_.exchange({HaloField::cell(f_.rho.data()), HaloField::cell(f_.e.data()),
                    HaloField::cell(f_.s[0].data(), kDevParity[0]),
                    HaloField::cell(f_.s[1].data(), kDevParity[1]),
                    HaloField::cell(f_.s[2].data(), kDevParity[2]),
                    HaloField::cell(f_.s[3].data(), kDevParity[3]),
                    HaloField::cell(f_.s[4].data(), kDevParity[4]),
                    HaloField::cell(f_.s[5].data(), kDevParity[5]),
                    HaloField::cell(f_.eps_p.data())});
  } else {
    halo_.exchange({HaloField::cell(f_.rho.data()), HaloField::cell(f_.e.data())});
  }
  const double halo2 = since(th2);
  timing_.halo += halo2;
  timing_.lagrange += since(t0) - halo2 - halo1;
}

void Solver::remap(double dt) {
  const auto t0 = Clock::now();
  double halo_time = 0;
  const StepConstants k{g_, dt};
  double* v[3]        = {f_.v[0].data(), f_.v[1].data(), f_.v[2].data()};
  const double* cv[3] = {v[0], v[1], v[2]};
  const double* cu[3] = {f_.u[0].data(), f_.u[1].data(), f_.u[2].data()};
  double* vf[3]       = {f_.vol_flux[0].data(), f_.vol_flux[1].data(), f_.vol_flux[2].data()};
  const double* cvf[3] = {vf[0], vf[1], vf[2]};
  volumeFluxKernel(L_, k, cv, cu, vf);
  const int order[2][3] = {{0, 1, 2}, {2, 1, 0}};
  SweepDirs sd;
  for (int d = 0; d < 3; ++d) sd.remaining[d] = active_[d];
  AdvectedCells ac{};
  ac.rho = f_.rho.data();
  ac.e   = f_.e.data();
  SweepFluxes fl{};
  fl.mass   = f_.mass_flux.data();
  fl.energy = f_.p_half.data();  // the predicted pressure is scratch after the Lagrange step
  if (strength_) {
    for (int i = 0; i < 6; ++i) ac.extra[i] = f_.s[i].data();
    ac.extra[6] = f_.eps_p.data();
    ac.n_extra  = 7;
    for (int i = 0; i < 7; ++i) fl.extra[i] = scratch_extra_[i].data();
  }
  if (void_) {
    ac.phi      = f_.phi.data();
    fl.phi_flux = scratch_extra_.back().data();
  }
  NodeSweepScratch sc{};
  sc.mass = f_.mass.data();
  for (int i = 0; i < 3; ++i) sc.mom[i] = f_.u[i].data();  // u is free once the fluxes exist
  sc.ke = f_.c.data();
  for (int i = 0; i < 5; ++i) sc.plane[i] = sweep_plane_[i].data();
  for (int step = 0; step < 3; ++step) {
    const int d = order[steps_ % 2][step];
    // an inactive direction has no volume flux (its nodes' normal velocity is 0): no sweep
    if (!active_[d]) continue;
    sd.d        = d;
    double* pre_vol = f_.c.data();  // the sound speed is scratch until the next EOS
    preVolumeKernel(L_, g_, sd, cvf, pre_vol);
    faceFluxKernel(L_, sd, cvf, pre_vol, ac, fl);
    ledgerCellFaces(d);
    check(cellAdvectKernel(L_, sd, cvf, pre_vol, fl, ac, f_.post_mass.data()), kRemap,
          "advection");
    auto th = Clock::now();
    if (strength_ && void_) {
      halo_.exchange({HaloField::cell(f_.rho.data()), HaloField::cell(f_.e.data()),
                      HaloField::face(f_.mass_flux.data(), d), HaloField::cell(f_.phi.data()),
                      HaloField::cell(f_.s[0].data(), kDevParity[0]),
                      HaloField::cell(f_.s[1].data(), kDevParity[1]),
                      HaloField::cell(f_.s[2].data(), kDevParity[2]),
                      HaloField::cell(f_.s[3].data(), kDevParity[3]),
                      HaloField::cell(f_.s[4].data(), kDevParity[4]),
                      HaloField::cell(f_.s[5].data(), kDevParity[5]),
                      HaloField::cell(f_.eps_p.data())});
    } else if (strength_) {
      halo_.exchange({HaloField::cell(f_.rho.data()), HaloField::cell(f_.e.data()),
                      HaloField::face(f_.mass_flux.data(), d),
                      HaloField::cell(f_.s[0].data(), kDevParity[0]),
                      HaloField::cell(f_.s[1].data(), kDevParity[1]),
                      HaloField::cell(f_.s[2].data(), kDevParity[2]),
                      HaloField::cell(f_.s[3].data(), kDevParity[3]),
                      HaloField::cell(f_.s[4].data(), kDevParity[4]),
                      HaloField::cell(f_.s[5].data(), kDevParity[5]),
                      HaloField::cell(f_.eps_p.data())});
    } else if (void_) {
      halo_.exchange({HaloField::cell(f_.rho.data()), HaloField::cell(f_.e.data()),
                      HaloField::face(f_.mass_flux.data(), d), HaloField::cell(f_.phi.data())});
    } else {
      halo_.exchange({HaloField::cell(f_.rho.data()), HaloField::cell(f_.e.data()),
                      HaloField::face(f_.mass_flux.data(), d)});
    }
    halo_time += since(th);
    postMassKernel(L_, sd, cvf, pre_vol, f_.rho.data(), f_.post_mass.data());
    // ghost cells outside the grid hold no mass of the domain
    for (int f = 0; f < 6; ++f) {
      if (!halo_.physical(f)) continue;
      const int dd = f / 2, side = f % 2;
      Range3 r = L_.cells(kHalo);
      r.lo[dd] = side == 0 ? -kHalo : L_.n[dd];
      r.hi[dd] = side == 0 ? 0 : L_.n[dd] + kHalo;
      for (int kk = r.lo[2]; kk < r.hi[2]; ++kk) {
        for (int j = r.lo[1]; j < r.hi[1]; ++j) {
          for (int i = r.lo[0]; i < r.hi[0]; ++i) f_.post_mass[L_.idx(i, j, kk)] = 0.0;
        }
      }
    }
    nodeAdvectKernel(L_, d, f_.mass_flux.data(), f_.post_mass.data(), v, sc, f_.dke.data());
    ledgerDualFaces(d, sc);
    boundaryVelocityAfterSweep(d);
    th = Clock::now();
    halo_.exchange({HaloField::node(v[0], v[1], v[2])});
    halo_time += since(th);
    sd.remaining[d] = false;
  }
  // the sound speed and the predicted pressure are scratch until the next EOS
  debarKernel(L_, f_.dke.data(), f_.mass.data(), f_.post_mass.data(), f_.e.data(), f_.c.data(),
              f_.p_half.data());
  const auto th = Clock::now();
  halo_.exchange({HaloField::cell(f_.e.data())});
  halo_time += since(th);
  timing_.halo += halo_time;
  timing_.remap += since(t0) - halo_time;
}

// --- the energy-jump guard ----------------------------------------------------------------------

double Solver::localEnergy(bool compare, double& dmax) {
  // Cell c's energy: m_c (e_c + 1/2 <|v|^2> over its 8 corner nodes). Summed over the cells this
  // is exactly the internal energy plus sum_n 1/2 M_n |v_n|^2 with M_n the real cells' eighths,
  // i.e. totals() (a node on a rank interface gets its share from the cells of both ranks).
  if (cell_energy_.size() != static_cast<std::size_t>(L_.size)) cell_energy_.assign(L_.size, 0.0f);
  const long sy = L_.stride[1], sz = L_.stride[2];
  const double vol = g_.volume;
  const double* __restrict rho = f_.rho.data();
  const double* __restrict e   = f_.e.data();
  const double* __restrict v0  = f_.v[0].data();
  const double* __restrict v1  = f_.v[1].data();
  const double* __restrict v2  = f_.v[2].data();
  float* __restrict prev       = cell_energy_.data();
  double* __restrict change    = f_.p_half.data();  // scratch after the remap
  const int n0 = L_.n[0];
  double sum = 0, mx = 0;
  for (int k = 0; k < L_.n[2]; ++k) {
    for (int j = 0; j < L_.n[1]; ++j) {
      const long c0 = L_.idx(0, j, k);
      if (compare) {
#pragma omp simd reduction(+ : sum) reduction(max : mx)
        for (int i = 0; i < n0; ++i) {
          const long c    = c0 + i;
          const double k2 = corners2(v0, v1, v2, c, sy, sz);
          const double ec = rho[c] * vol * (e[c] + 0.0625 * k2);
          const double dc = ec - static_cast<double>(prev[c]);
          sum += ec;
          change[c] = dc;
          mx        = std::max(mx, std::fabs(dc));
          prev[c]   = static_cast<float>(ec);
        }
      } else {
#pragma omp simd reduction(+ : sum)
        for (int i = 0; i < n0; ++i) {
          const long c    = c0 + i;
          const double k2 = corners2(v0, v1, v2, c, sy, sz);
          const double ec = rho[c] * vol * (e[c] + 0.0625 * k2);
          sum += ec;
          prev[c] = static_cast<float>(ec);
        }
      }
    }
  }
  // DeBar's debt lives on the nodes (owned unique nodes, as in totals())
  int hi[3];
  for (int d = 0; d < 3; ++d) hi[d] = L_.n[d] + (L_.offset[d] + L_.n[d] == L_.global[d] ? 1 : 0);
  const double* __restrict dke = f_.dke.data();
  for (int k = 0; k < hi[2]; ++k) {
    for (int j = 0; j < hi[1]; ++j) {
      const long n0n = L_.idx(0, j, k);
#pragma omp simd reduction(+ : sum)
      for (int i = 0; i < hi[0]; ++i) sum += dke[n0n + i];
    }
  }
  dmax = mx;
  return sum;
}

void Solver::energyGuard() {
  const double factor = spec_.guard_energy_jump;
  if (!(factor > 0)) return;
  double dmax          = 0;
  const double w_local = ledger_.energy + ledger_.external_work;
  double in[2]         = {localEnergy(true, dmax), w_local - work_prev_};
  work_prev_           = w_local;
  MPI_Allreduce(MPI_IN_PLACE, in, 2, MPI_DOUBLE, MPI_SUM, cart_);
  const double before = energy_prev_, after = in[0], work = in[1];
  const double unexplained = after - before - work;
  echeck_      = {before, after, work, unexplained};
  energy_prev_ = after;
  energy_max_  = std::max(energy_max_, std::fabs(after));
  // against the energy itself (after the step, or before it plus the work); below 1e-12 of the
  // largest energy of the run (or of the step's work) a difference is round-off
  const double ref   = std::max(std::fabs(after), std::fabs(before + work));
  const double noise = 1e-12 * std::max({energy_max_, std::fabs(before), std::fabs(work)});
  if (!(std::fabs(unexplained) > factor * ref && std::fabs(unexplained) > noise)) return;
  // tripped (the same decision on every rank): the cell whose energy changed most
  struct {
    double value;
    int rank;
  } mine{dmax, rank_}, top{};
  MPI_Allreduce(&mine, &top, 1, MPI_DOUBLE_INT, MPI_MAXLOC, cart_);
  if (rank_ != top.rank || guard_.index >= 0) return;
  const double* change = f_.p_half.data();
  for (int k = 0; k < L_.n[2] && guard_.index < 0; ++k) {
    for (int j = 0; j < L_.n[1] && guard_.index < 0; ++j) {
      for (int i = 0; i < L_.n[0]; ++i) {
        const long c = L_.idx(i, j, k);
        if (std::fabs(change[c]) != top.value) continue;
        guard_.index    = c;
        guard_.phase    = kEnergy;
        guard_.value    = change[c];
        guard_.quantity = strf(
            "the total energy (internal + kinetic) went from %.6g J to %.6g J with %.6g J of "
            "work accounted for in the step (boundaries, coupling force): %.6g J unexplained, "
            "more than euler.guard_energy_jump = %g of it; this cell's energy changed most, "
            "by (J)",
            before, after, work, unexplained, factor);
        break;
      }
    }
  }
}

// --- conservation -------------------------------------------------------------------------------

Totals Solver::totals(bool real_only) const {
  double s[8] = {0, 0, 0, 0, 0, 0, 0, 0};  // mass, momentum x3, internal, kinetic, debt
  const bool art = real_only && !f_.artificial.empty();
  for (int k = 0; k < L_.n[2]; ++k) {
    for (int j = 0; j < L_.n[1]; ++j) {
      for (int i = 0; i < L_.n[0]; ++i) {
        const long c   = L_.idx(i, j, k);
        const double w = art ? 1.0 - f_.artificial[c] : 1.0;
        const double m = w * f_.rho[c] * g_.volume;
        s[0] += m;
        s[4] += m * f_.e[c];
      }
    }
  }
  const long sy = L_.stride[1], sz = L_.stride[2];
  for (int k = 0; k <= L_.n[2]; ++k) {
    for (int j = 0; j <= L_.n[1]; ++j) {
      for (int i = 0; i <= L_.n[0]; ++i) {
        if (!ownsUniqueNode(i, j, k)) continue;
        const long n    = L_.idx(i, j, k);
        const int gi[3] = {L_.offset[0] + i, L_.offset[1] + j, L_.offset[2] + k};
        double m        = 0;
        for (int c = 0; c < 8; ++c) {
          const int b[3] = {c & 1, (c >> 1) & 1, (c >> 2) & 1};
          bool in        = true;
          for (int d = 0; d < 3; ++d) {
            const int cell = gi[d] - 1 + b[d];
            in             = in && cell >= 0 && cell < L_.global[d];
          }
          if (!in) continue;
          const long cc = n - (1 - b[0]) - (1 - b[1]) * sy - (1 - b[2]) * sz;
          m += 0.125 * g_.volume * f_.rho[cc] * (art ? 1.0 - f_.artificial[cc] : 1.0);
        }
        double v2 = 0;
        for (int d = 0; d < 3; ++d) {
          s[1 + d] += m * f_.v[d][n];
          v2 += f_.v[d][n] * f_.v[d][n];
        }
        s[5] += 0.5 * m * v2;
        s[6] += f_.dke[n];  // DeBar's unpaid debt (kinetic energy the remap created)
      }
    }
  }
  MPI_Allreduce(MPI_IN_PLACE, s, 8, MPI_DOUBLE, MPI_SUM, cart_);
  Totals t;
  t.mass     = s[0];
  t.momentum = {s[1], s[2], s[3]};
  t.internal = s[4];
  t.kinetic  = s[5];
  t.debt     = s[6];
  return t;
}

Ledger Solver::ledgerTotal() const {
  double s[9] = {ledger_.mass,        ledger_.momentum[0],         ledger_.momentum[1],
                 ledger_.momentum[2], ledger_.energy,              ledger_.external_work,
                 ledger_.external_impulse[0], ledger_.external_impulse[1],
                 ledger_.external_impulse[2]};
  MPI_Allreduce(MPI_IN_PLACE, s, 9, MPI_DOUBLE, MPI_SUM, cart_);
  Ledger l;
  l.mass             = s[0];
  l.momentum         = {s[1], s[2], s[3]};
  l.energy           = s[4];
  l.external_work    = s[5];
  l.external_impulse = {s[6], s[7], s[8]};
  return l;
}

// --- coupling hook --------------------------------------------------------------------------------

LocalBlock Solver::localBlock() const {
  LocalBlock b;
  for (int d = 0; d < 3; ++d) {
    b.cell_lo[d] = L_.offset[d];
    b.cell_hi[d] = L_.offset[d] + L_.n[d];
    b.node_lo[d] = L_.offset[d];
    b.node_hi[d] = L_.offset[d] + L_.n[d] + 1;
    b.lower[d]   = lower_[d];
    b.spacing[d] = g_.dx[d];
  }
  return b;
}

void Solver::setExternalNodalForce(const double* f) {
  for (int d = 0; d < 3; ++d) {
    if (f_.f_ext[d].empty()) f_.f_ext[d].assign(L_.size, 0.0);
  }
  long m = 0;
  for (int k = 0; k <= L_.n[2]; ++k) {
    for (int j = 0; j <= L_.n[1]; ++j) {
      for (int i = 0; i <= L_.n[0]; ++i, ++m) {
        const long n = L_.idx(i, j, k);
        for (int d = 0; d < 3; ++d) f_.f_ext[d][n] = f[3 * m + d];
      }
    }
  }
  ext_force_ = true;
}

void Solver::setExternalNodalMass(const double* dm) {
  if (f_.dm_ext.empty()) f_.dm_ext.assign(L_.size, 0.0);
  long m = 0;
  for (int k = 0; k <= L_.n[2]; ++k) {
    for (int j = 0; j <= L_.n[1]; ++j) {
      for (int i = 0; i <= L_.n[0]; ++i) f_.dm_ext[L_.idx(i, j, k)] = dm[m++];
    }
  }
  ext_mass_ = true;
}

void Solver::setInterfaceVelocity(const double* w, const double* vt) {
  if (f_.pin_w.empty()) {
    f_.pin_w.assign(L_.size, 0.0);
    for (int d = 0; d < 3; ++d) f_.pin_v[d].assign(L_.size, 0.0);
  }
  long m = 0;
  for (int k = 0; k <= L_.n[2]; ++k) {
    for (int j = 0; j <= L_.n[1]; ++j) {
      for (int i = 0; i <= L_.n[0]; ++i, ++m) {
        const long n = L_.idx(i, j, k);
        f_.pin_w[n]  = w[m];
        for (int d = 0; d < 3; ++d) f_.pin_v[d][n] = vt[3 * m + d];
      }
    }
  }
  ext_pin_ = true;
}

void Solver::cellStress(double* out) { cellStress(out, L_.cells()); }

void Solver::cellStress(double* out, const Range3& b) {
  if (!fresh_) refreshEos();
  const double* v[3] = {f_.v[0].data(), f_.v[1].data(), f_.v[2].data()};
  if (visc_.tensor && !strength_) {
    // the common case a row at a time (the same values as below, vectorised)
    const long nx = b.hi[0] - b.lo[0];
    if (nx <= 0) return;
    for (int k = b.lo[2]; k < b.hi[2]; ++k) {
      for (int j = b.lo[1]; j < b.hi[1]; ++j, out += 6 * nx) {
        tensorStressRow(L_, L_.idx(b.lo[0], j, k), nx, g_, f_.mu.data(), f_.p.data(), v, out);
      }
    }
    return;
  }
  const double* p = f_.p.data();
  const double* q[3] = {f_.q[0].data(), f_.q[1].data(), f_.q[2].data()};
  long m = 0;
  for (int k = b.lo[2]; k < b.hi[2]; ++k) {
    for (int j = b.lo[1]; j < b.hi[1]; ++j) {
      for (int i = b.lo[0]; i < b.hi[0]; ++i, ++m) {
        const long c     = L_.idx(i, j, k);
        const double phi = void_ ? f_.phi[c] : 1.0;
        double* o        = out + 6 * m;
        if (visc_.tensor) {
          tensorViscousStress(L_, c, g_, f_.mu[c], v, o);  // mu sym(grad v)
          for (int d = 0; d < 3; ++d) o[d] -= p[c];
        } else {
          for (int d = 0; d < 3; ++d) o[d] = -(p[c] + q[d][c]);
          o[3] = o[4] = o[5] = 0.0;
        }
        if (strength_) {
          for (int n = 0; n < 6; ++n) o[n] += phi * f_.s[n][c];
        }
      }
    }
  }
}

void Solver::cellStressDiagonal(double* out, const Range3& b) {
  if (!diagonalStress()) {
    throw InputError("Solver::cellStressDiagonal: this run's stress has shear components "
                     "(strength or tensor viscosity); use cellStress()");
  }
  if (!fresh_) refreshEos();
  const double* p = f_.p.data();
  const double* qx = f_.q[0].data();
  const double* qy = f_.q[1].data();
  const double* qz = f_.q[2].data();
  for (int k = b.lo[2]; k < b.hi[2]; ++k) {
    for (int j = b.lo[1]; j < b.hi[1]; ++j) {
      const long c0 = L_.idx(0, j, k);
      for (int i = b.lo[0]; i < b.hi[0]; ++i, out += 3) {
        const long c = c0 + i;
        out[0] = -(p[c] + qx[c]);
        out[1] = -(p[c] + qy[c]);
        out[2] = -(p[c] + qz[c]);
      }
    }
  }
}

void Solver::cellDensity(double* out) const { cellDensity(out, L_.cells()); }

void Solver::cellDensity(double* out, const Range3& b) const {
  const long nx = b.hi[0] - b.lo[0];
  if (nx <= 0) return;
  for (int k = b.lo[2]; k < b.hi[2]; ++k) {
    for (int j = b.lo[1]; j < b.hi[1]; ++j, out += nx) {
      const double* src = f_.rho.data() + L_.idx(b.lo[0], j, k);
      std::copy(src, src + nx, out);
    }
  }
}

void Solver::nodeVelocity(double* out) const { nodeVelocity(out, L_.nodes()); }

void Solver::nodeVelocity(double* out, const Range3& b) const {
  const double* vx = f_.v[0].data();
  const double* vy = f_.v[1].data();
  const double* vz = f_.v[2].data();
  for (int k = b.lo[2]; k < b.hi[2]; ++k) {
    for (int j = b.lo[1]; j < b.hi[1]; ++j) {
      const long c0 = L_.idx(0, j, k);
      for (int i = b.lo[0]; i < b.hi[0]; ++i, out += 3) {
        const long c = c0 + i;
        out[0] = vx[c];
        out[1] = vy[c];
        out[2] = vz[c];
      }
    }
  }
}

void Solver::nodeMass(double* out) const {
  // The lumped mass of the momentum equation: 1/8 of the 8 cells around the node, including
  // the ghost cells of symmetry (mirror) and outflow (copy) faces.
  const long sy = L_.stride[1], sz = L_.stride[2];
  long m        = 0;
  for (int k = 0; k <= L_.n[2]; ++k) {
    for (int j = 0; j <= L_.n[1]; ++j) {
      for (int i = 0; i <= L_.n[0]; ++i) {
        const double* r = f_.rho.data() + L_.idx(i, j, k);
        out[m++] = 0.125 * g_.volume *
                   ((r[0] + r[-1] + r[-sy] + r[-sy - 1]) +
                    (r[-sz] + r[-sz - 1] + r[-sz - sy] + r[-sz - sy - 1]));
      }
    }
  }
}

void Solver::enableArtificialFraction() {
  if (f_.artificial.empty()) f_.artificial.assign(L_.size, 0.0);
}

void Solver::excludeArtificialStress(bool on) {
  if (on && strength_) {
    throw InputError(
        "coupling.artificial_stress: exclude is not available with a strength model in the "
        "background (its deviatoric stress is not scaled yet); use cancel");
  }
  exclude_art_ = on;
  if (on) {
    enableArtificialFraction();
    p_scaled_.assign(L_.size, 0.0);
    for (int d = 0; d < (visc_.tensor ? 1 : 3); ++d) visc_scaled_[d].assign(L_.size, 0.0);
  }
}

CellState Solver::forceCellState() const {
  CellState cs = cellState();
  if (exclude_art_) {
    if (visc_.tensor) {
      cs.mu = visc_scaled_[0].data();
    } else {
      for (int d = 0; d < 3; ++d) cs.q[d] = visc_scaled_[d].data();
    }
  }
  return cs;
}

void Solver::scaleArtificialStress() {
  // the fraction of the ring of ghost cells: the predicted stress there loads the block's
  // boundary nodes
  halo_.exchange({HaloField::cell(f_.artificial.data())});
  const Range3 r             = L_.cells(1);
  const double* __restrict a = f_.artificial.data();
  const double* __restrict p = f_.p_half.data();
  double* __restrict ps      = p_scaled_.data();
  const int nv               = visc_.tensor ? 1 : 3;
  const long sy = L_.stride[1], sz = L_.stride[2];
  const double* src[3];
  double* dst[3];
  for (int d = 0; d < nv; ++d) {
    src[d] = visc_.tensor ? f_.mu.data() : f_.q[d].data();
    dst[d] = visc_scaled_[d].data();
  }
  for (int k = r.lo[2]; k < r.hi[2]; ++k) {
    for (int j = r.lo[1]; j < r.hi[1]; ++j) {
      const long b = L_.idx(r.lo[0], j, k), e = b + (r.hi[0] - r.lo[0]);
      for (long c = b; c < e; ++c) {
        const double nb[6] = {a[c - 1], a[c + 1], a[c - sy], a[c + sy], a[c - sz], a[c + sz]};
        const double keep  = 1.0 - excludedArtificialFraction(a[c], nb, 6);
        ps[c]              = keep * p[c];
        for (int d = 0; d < nv; ++d) dst[d][c] = keep * src[d][c];
      }
    }
  }
}

void Solver::setArtificialFraction(const double* alpha) {
  enableArtificialFraction();
  long m = 0;
  for (int k = 0; k < L_.n[2]; ++k) {
    for (int j = 0; j < L_.n[1]; ++j) {
      for (int i = 0; i < L_.n[0]; ++i) f_.artificial[L_.idx(i, j, k)] = alpha[m++];
    }
  }
}

// --- output helpers ---------------------------------------------------------------------------------

bool Solver::cellField(const std::string& name, std::vector<double>& out) {
  const long count = static_cast<long>(L_.n[0]) * L_.n[1] * L_.n[2];
  const Array* src = nullptr;
  if (name == "density") src = &f_.rho;
  if (name == "pressure") src = &f_.p;
  if (name == "energy") src = &f_.e;
  if (name == "sound_speed") src = &f_.c;
  if (name == "volume_fraction") src = void_ ? &f_.phi : nullptr;
  if (name == "plastic_strain") src = strength_ ? &f_.eps_p : nullptr;
  if (name == "artificial_fraction") src = f_.artificial.empty() ? nullptr : &f_.artificial;
  if (name == "stress") {
    out.resize(6 * count);
    cellStress(out.data());
    return true;
  }
  if (!src) return false;
  out.resize(count);
  long m = 0;
  for (int k = 0; k < L_.n[2]; ++k) {
    for (int j = 0; j < L_.n[1]; ++j) {
      for (int i = 0; i < L_.n[0]; ++i) out[m++] = (*src)[L_.idx(i, j, k)];
    }
  }
  return true;
}

void Solver::uniqueNodeVelocity(std::vector<double>& out, std::array<int, 3>& lo,
                                std::array<int, 3>& count) const {
  for (int d = 0; d < 3; ++d) {
    lo[d]    = L_.offset[d];
    count[d] = L_.n[d] + (L_.offset[d] + L_.n[d] == L_.global[d] ? 1 : 0);
  }
  out.resize(3L * count[0] * count[1] * count[2]);
  long m = 0;
  for (int k = 0; k < count[2]; ++k) {
    for (int j = 0; j < count[1]; ++j) {
      for (int i = 0; i < count[0]; ++i, ++m) {
        for (int d = 0; d < 3; ++d) out[3 * m + d] = f_.v[d][L_.idx(i, j, k)];
      }
    }
  }
}

}  // namespace celeris::euler
