// celeris::lagrange::Solver — explicit updated-Lagrangian solid dynamics on 8-node hexahedra.
//
// Time integration: central differences with a variable step (slides, "mIFEM solution
// algorithm", step 2):
//   a^n       = M^-1 (f_ext^n - f_int^n)
//   v^{n+1/2} = v^{n-1/2} + (dt^{n-1/2} + dt^{n+1/2}) / 2 a^n      (then boundary conditions)
//   x^{n+1}   = x^n + dt^{n+1/2} v^{n+1/2}
// then, per element, the strain rate from v^{n+1/2} on the mid-step configuration, the objective
// stress update to sigma^{n+1} (Hughes-Winget incremental rotation of the Jaumann rate), the bulk
// viscosity, the hourglass forces and the internal forces f_int^{n+1} on x^{n+1}, and the element
// stable step. After step(dt): time() = t^{n+1}, position() = x^{n+1}, velocity() = v^{n+1/2},
// acceleration() = a^n, elementStress() = sigma^{n+1}.
//
// The coupling hook (coupling_hook.hpp) is the part of this class an outside code uses:
// setExternalForces() before step(), and the read-only views.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/scene_lagrange.hpp"
#include "solvers/lagrange/material.hpp"
#include "solvers/lagrange/mesh.hpp"
#include "solvers/lagrange/surface.hpp"

namespace celeris::lagrange {

/// Energy account, J. `balanceError()` = (kinetic + internal + hourglass + eroded - initial -
/// external_work) / max(initial, |external_work|, kinetic + internal + hourglass + eroded).
/// Evaluated at whole steps (kinetic = 1/2 sum m v^{n-1/2} . v^{n+1/2}, the energy central
/// differences conserve exactly for a linear system at constant step).
struct Energies {
  double time          = 0;  ///< s, the whole step these values belong to
  double kinetic       = 0;
  double internal      = 0;  ///< stress work incl. bulk viscosity, active elements
  double hourglass     = 0;  ///< hourglass work, active elements
  double external_work = 0;  ///< external forces and boundary-condition reactions
  double eroded        = 0;  ///< internal + hourglass energy of eroded elements
  double initial       = 0;
  double total() const { return kinetic + internal + hourglass + eroded; }
  double balanceError() const;
};

/// Per block: material, element range and the state only that material needs.
struct BlockState {
  std::string name;  ///< material name
  size_t begin = 0, end = 0;
  MaterialParams mat;
  bool plastic = false;
  bool failure = false;
  double failure_strain = 0;         ///< uniform value (no Weibull)
  std::vector<double> plastic_strain;  ///< per element (plastic blocks)
  std::vector<double> element_failure_strain;  ///< per element (Weibull of failure_strain)
  std::vector<double> element_yield;           ///< per element (Weibull of yield_stress)
};

/// Element partition over MPI ranks: every rank holds all nodes (replicated) and owns a
/// contiguous range of elements; the corner forces of each rank's elements are summed over the
/// ranks once per step (3N doubles), after which every rank integrates the same nodal state.
/// The library stays free of MPI: the caller supplies in-place all-reduce operations (main.cpp
/// uses MPI_Allreduce). Default: one rank.
struct Partition {
  int rank = 0, size = 1;
  std::function<void(double*, size_t)> sum;  ///< in-place all-reduce sum over the ranks
  std::function<void(double*, size_t)> min;  ///< in-place all-reduce min over the ranks
};

class Solver {
public:
  /// Build the solver state for `mesh` (validated, sorted by block) and the scene section.
  /// Throws InputError/SceneError for boundary conditions that do not fit the mesh. With a
  /// partition of several ranks the constructor, step() and syncElementState() are collective.
  Solver(const scene::LagrangeSpec& spec, Mesh mesh, Partition partition = {});

  // --- time stepping ----------------------------------------------------------------------
  /// Stable step for the next step(): time_step_scale x min over elements of the element CFL
  /// step l / (Q + sqrt(Q^2 + c^2)) on the current state (l = V / A_max, Q from the bulk
  /// viscosity).
  double stableDt() const { return stable_dt_; }
  /// The element that limits stableDt().
  long limitingElement() const { return limiting_element_; }
  /// Advance by dt (imposed from outside; normally <= stableDt()). Throws PhysicsError, after
  /// the step, naming the first element (index, block, centroid) or node with a negative volume
  /// or a non-finite value, the step and the time. `after_nodes`, when given, is called once
  /// the node pass has made this step's positions, velocities and accelerations final and
  /// before the element pass (a coupled solver sends its kinematics there: the coupler starts
  /// on them while the stresses are updated).
  void step(double dt, const std::function<void()>& after_nodes = {});
  double time() const { return time_; }
  long steps() const { return steps_; }
  /// Wall time spent in the node pass, the element pass and surface rebuilds, s.
  double wallNode() const { return wall_node_; }
  double wallElement() const { return wall_element_; }
  double wallSurface() const { return wall_surface_; }

  // --- coupling hook (coupling_hook.hpp) ------------------------------------------------------
  /// External nodal forces (N) for the next step only: forces[3i..3i+2] on node nodes[i].
  /// Repeated nodes add. Cleared by step().
  void setExternalForces(const int32_t* nodes, const double* forces, size_t count);
  /// Added mass in the normal direction for the next step only (docs/stability.md): node i
  /// (count = numNodes()) takes dv = dt/m [F - m_a/(m + m_a) (F . n) n], m_a = added_mass[i]
  /// (kg, >= 0), n = normal[3i..3i+2] (unit). The force of the correction,
  /// -m m_a/(m + m_a) (a . n) n, is booked as external work. nullptr: none. Cleared by step().
  /// Throws InputError on a negative or non-finite mass or a normal that is not unit length.
  void setNormalAddedMass(const double* added_mass, const double* normal, size_t count);
  size_t numNodes() const { return mesh_.numNodes(); }
  size_t numElements() const { return mesh_.numElements(); }
  const double* position() const { return x_.data(); }        ///< (N,3) x^{n+1}, m
  const double* velocity() const { return v_.data(); }        ///< (N,3) v^{n+1/2}, m/s
  const double* acceleration() const { return a_.data(); }    ///< (N,3) a^n, m/s^2
  const double* nodalMass() const { return node_mass_.data(); }  ///< (N) lumped, kg
  const double* referencePosition() const { return mesh_.nodes.data(); }  ///< (N,3), m
  const int32_t* connectivity() const { return mesh_.hex.data(); }  ///< (E,8)
  /// Element fields. With several ranks a rank computes only its own elements: call
  /// syncElementState() (collective) first to see all of them.
  const double* elementStress() const { return par_.size > 1 ? g_stress_.data() : stress_.data(); }   ///< (E,6) Cauchy, Pa
  const double* elementVolume() const { return par_.size > 1 ? g_volume_.data() : volume_.data(); }  ///< (E) current, m^3
  const double* elementMass() const { return elem_mass_.data(); }  ///< (E) kg
  double elementDensity(size_t e) const { return elem_mass_[e] / elementVolume()[e]; }
  /// Gather the element fields of all ranks (stress, volume, energy, plastic strain) so that
  /// every rank can read them (collective; a no-op on one rank).
  void syncElementState();
  const Partition& partition() const { return par_; }
  /// [first, last) elements this rank owns.
  size_t ownedBegin() const { return e0_; }
  size_t ownedEnd() const { return e1_; }
  /// (E) 1 for failed elements; nullptr when no block can fail.
  const uint8_t* elementFailed() const { return failed_.empty() ? nullptr : failed_.data(); }
  /// Boundary faces of the active elements, outward; surface().version changes with erosion.
  const Surface& surface() const { return surface_; }

  // --- state for drivers, output and tests --------------------------------------------------
  const Mesh& mesh() const { return mesh_; }
  const std::vector<BlockState>& blocks() const { return blocks_; }
  Energies energies() const { return energies_; }
  double totalMass() const;
  void momentum(double p[3]) const;  ///< sum m v^{n+1/2}
  /// Equivalent plastic strain per element (0 in elastic blocks); empty if no block is plastic.
  std::vector<double> plasticStrain() const;
  bool anyPlastic() const;
  bool anyFailure() const { return !failed_.empty(); }
  long failedCount() const;
  double elementInternalEnergy(size_t e) const {
    return par_.size > 1 ? g_energy_[e] : elem_energy_[e];
  }
  void centroid(size_t e, double c[3]) const;

  /// Set the velocity field before the first step (initial conditions; constraints reapplied).
  void setInitialVelocity(const double* v);
  /// Set the stress of element e (initial stress), before the first step.
  void setElementStress(size_t e, const double s[6]);
  /// Drive the motion kinematically: called after the velocity update of every step with
  /// (t^{n+1/2}, dt, v) so the caller can overwrite v^{n+1/2} (tests: rigid rotations, patch
  /// tests). Empty function: none.
  void setVelocityOverride(std::function<void(double, double, double*)> f) {
    override_ = std::move(f);
  }
  /// Internal force of node n on the current configuration (minus the sum of corner forces).
  void internalForce(size_t n, double f[3]) const;

private:
  struct Constraint {
    int32_t node;
    int kind;          // 0: projection (symmetry), 1: prescribed velocity
    double P[9];       // projection I - sum n n^T
    double v[3];       // prescribed velocity
  };
  struct PassTotals {
    double d_internal = 0, d_hourglass = 0;
    double min_dt = 1e300;
    long min_dt_element = -1;
    long bad_element = -1;
    int bad_code = 0;
    double bad_value = 0;
    long newly_failed = 0;
  };

  void setupBlocks(const scene::LagrangeSpec& spec);
  void setupConstraints(const scene::LagrangeSpec& spec);
  void applyConstraints(double* v) const;
  void pressureForces();
  void nodePass(double dt_avg, double dt);
  void elementPass(double dt);
  template <Model M>
  void onePointBlock(BlockState& b, double dt, PassTotals& totals);
  template <Model M>
  void bbarBlock(BlockState& b, double dt, PassTotals& totals);
  void erodeNewlyFailed();
  void reduceTotals(PassTotals& t);
  /// Guard: of the body's energy after a step (physical kinetic + internal), no more than
  /// kEnergyJumpFactor may have appeared in that step beyond the work done on it
  /// (docs/stability.md). Throws PhysicsError naming the fastest node.
  void energyJumpGuard();
  static constexpr double kEnergyJumpFactor = 0.5;
  [[noreturn]] void reportBad(const PassTotals& t) const;

  Mesh mesh_;
  std::vector<BlockState> blocks_;
  Partition par_;
  size_t e0_ = 0, e1_ = 0;  // owned elements
  std::vector<double> f_node_;  // (N, 3) nodal force summed over ranks (several ranks only)
  std::vector<double> g_stress_, g_volume_, g_energy_, g_plastic_;  // synced (several ranks)
  // options
  bool bbar_ = false;
  bool hg_stiffness_ = true;
  double hg_coef_ = 0.05, q_lin_ = 0.06, q_quad_ = 1.2, dt_scale_ = 0.9;
  bool erosion_ = true;
  int threads_ = 1;
  // nodes (N,3) / (N)
  std::vector<double> x_, v_, a_, node_mass_, f_ext_;
  std::vector<int32_t> node_corner_offset_, node_corner_;  // CSR node -> corners 8e+k
  std::vector<int32_t> node_constraint_;                  // index into constraints_, or -1
  std::vector<Constraint> constraints_;
  std::vector<scene::RigidWall> walls_;
  struct PressureFace {
    int32_t element;
    int32_t node[4];
    double pressure;
  };
  std::vector<PressureFace> pressure_faces_;
  std::vector<double> f_pressure_;  // (N, 3) when pressure faces exist
  std::vector<int32_t> ext_nodes_;
  bool has_external_ = false;
  std::vector<double> added_mass_, added_normal_;  // (N), (N, 3): setNormalAddedMass
  bool has_added_mass_ = false;
  // elements
  std::vector<double> stress_;     // (E, 6) element stress (B-bar: mean of the points)
  std::vector<double> qp_stress_;  // (E, 8, 6) B-bar only
  std::vector<double> q_;        // (E) bulk viscosity, Pa
  std::vector<double> volume_, volume0_, elem_mass_, elem_energy_, elem_hg_energy_;
  std::vector<double> hg_force_;  // (E, 12) stiffness hourglass generalized forces
  std::vector<double> corner_force_;  // (E, 8, 3) scratch, force on the node (-f_int)
  std::vector<uint8_t> failed_;
  std::vector<int32_t> newly_failed_;
  Surface surface_;
  std::function<void(double, double, double*)> override_;
  // clock and accounts
  double time_ = 0, dt_prev_ = 0, stable_dt_ = 0;
  long steps_ = 0, limiting_element_ = -1;
  Energies energies_;
  double hourglass_total_ = 0, internal_total_ = 0;
  double step_work_ = 0, kinetic_half_ = 0, energy_prev_ = 0, energy_max_ = 0;  // energyJumpGuard
  double energy_noise_ = 0;
  double wall_node_ = 0, wall_element_ = 0, wall_surface_ = 0;
};

}  // namespace celeris::lagrange
