// celeris::euler::Solver: the Eulerian (Lagrange + remap) shock hydrodynamics of one scene on one
// MPI communicator. A driver (main.cpp, or a coupled driver through the hook of
// coupling_hook.hpp) calls
//     while (solver.time() < t_end) { double dt = solver.stableDt(); ...; solver.step(dt); }
// step() accepts any dt (a coupled driver imposes the coupled step); a bad state throws
// PhysicsError on every rank with a message naming the first offending cell. Every failure
// decision is collective (coupling_hook.hpp, "Failures"): a rank never leaves the step loop
// alone.
#pragma once

#include <mpi.h>

#include <array>
#include <string>
#include <vector>

#include "core/json.hpp"
#include "core/scene.hpp"
#include "solvers/euler/coupling_hook.hpp"
#include "solvers/euler/eos.hpp"
#include "solvers/euler/fields.hpp"
#include "solvers/euler/halo.hpp"
#include "solvers/euler/kernels.hpp"

namespace celeris::euler {

/// Global totals over the grid (SI: kg, kg m/s, J).
struct Totals {
  double mass = 0;
  std::array<double, 3> momentum{};
  double internal = 0, kinetic = 0;
  /// DeBar's unpaid debt (<= 0, J): kinetic energy a remap created that the internal energy of
  /// cold cells could not yet pay (kernels.hpp, debarKernel); 0 in most runs.
  double debt = 0;
  /// The conserved total: internal + kinetic + debt.
  double energy() const { return internal + kinetic + debt; }
};

/// What came in through the boundaries and the external (hook) forces since the start.
struct Ledger {
  double mass = 0;                  ///< kg in through boundary faces
  std::array<double, 3> momentum{}; ///< momentum in: remap fluxes + boundary impulses
  double energy = 0;                ///< J in: remap fluxes + work of boundary forces
  double external_work = 0;         ///< J done by the hook's force (with its mass increment)
  std::array<double, 3> external_impulse{};
};

/// The energy-jump guard's balance of the last step (global, J): the total energy (internal +
/// kinetic + DeBar's debt) before and after it, the work accounted for in it (boundary fluxes and
/// forces, the hook's force) and what is left unexplained (after - before - work).
struct EnergyCheck {
  double before = 0, after = 0, work = 0, unexplained = 0;
};

struct Timing {
  double eos = 0, viscosity = 0, dt = 0, lagrange = 0, remap = 0, halo = 0;
};

class Solver {
public:
  Solver(const scene::Scene& scene, MPI_Comm comm);
  ~Solver();
  Solver(const Solver&)            = delete;
  Solver& operator=(const Solver&) = delete;

  /// EOS, artificial viscosity and the CFL time step (global minimum; dt_max, dt_growth and
  /// dt_initial of the scene applied). Remembers the limiting cell (limiterText()).
  double stableDt();
  /// Advance by dt (any dt; a coupled driver imposes it; every rank must pass the same dt).
  /// Collective. Ends with one agreement of all ranks: when any rank's guard tripped, any rank
  /// called noteFailure(), or the ranks were given different dt, it throws PhysicsError on
  /// every rank with the same message (the first offending cell, its position, quantity, step
  /// and time, from whichever rank found it).
  void step(double dt);

  // --- collective failures (coupling_hook.hpp, "Failures") -----------------------------------
  /// Local (no communication): record a failure this rank found outside the solver, e.g. the
  /// adapter refused a received array. The next step() or failedAnywhere() makes every rank fail
  /// with it. The first noted reason is kept.
  void noteFailure(const std::string& reason);
  /// Collective: true on every rank when any rank noted a failure or tripped a guard that has
  /// not been raised yet; failureReason() then holds the same text on every rank.
  bool failedAnywhere();
  /// The agreed reason of the last failure (empty while none); the same on every rank.
  const std::string& failureReason() const { return failure_reason_; }

  double time() const { return time_; }
  long steps() const { return steps_; }
  const Layout& layout() const { return L_; }
  const Geometry& geometry() const { return g_; }
  const Material& material() const { return mat_; }
  int rank() const { return rank_; }
  int size() const { return size_; }
  MPI_Comm comm() const { return cart_; }
  const std::array<int, 3>& processGrid() const { return dims_; }
  /// "cell (i, j, k) at (x, y, z) m: sound speed" for the last stableDt().
  std::string limiterText() const;
  const Timing& timing() const { return timing_; }
  bool hasStrength() const { return strength_; }
  bool hasVoid() const { return void_; }
  /// Bytes of field storage per owned cell on this rank (halos included in the storage).
  double bytesPerCell() const;
  /// Bytes of field storage per padded entry (the layout-independent figure).
  double bytesPerEntry() const;

  // --- conservation -------------------------------------------------------------------------
  /// Collective. `real_only` weights by (1 - artificial fraction) when coupled.
  Totals totals(bool real_only = false) const;
  const Ledger& ledger() const { return ledger_; }  ///< this rank's part; use ledgerTotal()
  /// The energy-jump guard's balance of the last step (zeros when the guard is off).
  const EnergyCheck& energyCheck() const { return echeck_; }
  Ledger ledgerTotal() const;                        ///< collective

  // --- coupling hook (coupling_hook.hpp) ------------------------------------------------------
  LocalBlock localBlock() const;
  void setExternalNodalForce(const double* f);   ///< 3 per owned node, N
  void setExternalNodalMass(const double* dm);   ///< 1 per owned node, kg
  /// Interface velocity for the next step (coupling_hook.hpp (a')): after the Lagrange step's
  /// velocity update every owned node takes v <- v + w (v_target - v); w 1 per owned node in
  /// [0, 1], v_target 3 per owned node, m/s.
  void setInterfaceVelocity(const double* w, const double* v_target);
  void cellStress(double* out);                  ///< 6 per owned cell, Pa (refreshes EOS)
  void cellDensity(double* out) const;           ///< kg/m^3
  void nodeVelocity(double* out) const;          ///< 3 per owned node, m/s
  void nodeMass(double* out) const;              ///< kg
  /// The same over a box of owned cells (nodes: of owned nodes) in local indices, x fastest:
  /// a coupled driver writes the coupler's reply window straight into the DATA's arrays.
  void cellStress(double* out, const Range3& cells);
  void cellDensity(double* out, const Range3& cells) const;
  void nodeVelocity(double* out, const Range3& nodes) const;
  /// Is every cell's stress diagonal by construction, its shear components identically 0?
  /// True without a strength model (no deviatoric stress) and with the scalar-per-direction
  /// artificial viscosity (-(p + q_d) on the diagonal only); false with tensor viscosity
  /// (mu sym(grad v) has shear) or strength. A property of the model, not of the values.
  bool diagonalStress() const { return !strength_ && !visc_.tensor; }
  /// The diagonal xx yy zz of cellStress() over `cells`, 3 per cell (the same values, bit for
  /// bit). Precondition: diagonalStress() (else UsageError-like InputError).
  void cellStressDiagonal(double* out, const Range3& cells);
  void enableArtificialFraction();
  bool hasArtificialFraction() const { return !f_.artificial.empty(); }
  void setArtificialFraction(const double* alpha);  ///< 1 per owned cell
  /// coupling.artificial_stress = exclude: the nodes feel each cell's stress (predicted
  /// pressure and viscosity) scaled by 1 - artificial fraction, so the artificial domain's own
  /// stress is left out exactly where the coupler adds only the body's; the cells' energy still
  /// takes the work of their whole stress (the artificial fluid is compressed as before), the
  /// difference booked as external work (docs/coupling.md). Not with strength (InputError).
  void excludeArtificialStress(bool on);
  bool excludesArtificialStress() const { return exclude_art_; }

  // --- output -------------------------------------------------------------------------------
  /// Copy a cell field of owned cells into `out` (x fastest): density, pressure, energy,
  /// sound_speed, volume_fraction, plastic_strain, artificial_fraction (1 per cell) or stress
  /// (6 per cell). False when this run does not have the field.
  bool cellField(const std::string& name, std::vector<double>& out);
  /// Owned unique nodes (interface nodes only on the lower rank) as for euler.h5.
  void uniqueNodeVelocity(std::vector<double>& out, std::array<int, 3>& lo,
                          std::array<int, 3>& count) const;
  /// Refresh p and c from the current state (for output between steps).
  void refreshEos();

  /// Kernel call-level access for tests and benchmarks.
  Fields& fields() { return f_; }

private:
  struct Guard {
    long index   = -1;  ///< local index of the first offending cell
    int phase    = 0;
    std::string quantity;
    double value = 0;
  };
  void initialState(const scene::Scene& scene);
  void eosAndViscosity();
  void lagrangeStep(double dt);
  void remap(double dt);
  void boundaryVelocityAfterLagrange();
  void boundaryVelocityAfterSweep(int d);
  void ledgerLagrange(double dt);
  void ledgerCellFaces(int d);
  void ledgerDualFaces(int d, const NodeSweepScratch& sc);
  CellState cellState() const;
  /// cellState() with the viscosity replaced by its copy scaled by 1 - artificial fraction
  /// (excludeArtificialStress(); for the nodal forces only).
  CellState forceCellState() const;
  /// p_scaled_ and visc_scaled_ = (1 - artificial fraction) x p_half and the viscosity, cells(1).
  void scaleArtificialStress();
  void check(long bad, int phase, const char* where);
  /// This rank's total energy (cell internal + kinetic shares + node debt), J; stores each owned
  /// cell's energy and, with `compare`, writes its change since the last call into p_half (a
  /// scratch after the remap) and returns the largest |change| in `dmax`.
  double localEnergy(bool compare, double& dmax);
  /// Collective: the energy-jump guard after a step (euler.guard_energy_jump); on a trip, the
  /// rank owning the cell whose energy changed most records it as a guard (phase kEnergy).
  void energyGuard();
  /// Collective agreement on noted failures, guards and (dt_check >= 0) the step's dt; true
  /// and failure_reason_ set on every rank when anything failed anywhere.
  bool agree(double dt_check);
  void raiseIfBad(double dt_check = -1);
  std::string cellText(long local) const;
  std::array<int, 3> globalCell(long local) const;
  bool ownsUniqueNode(int i, int j, int k) const;

  MPI_Comm cart_ = MPI_COMM_NULL;
  int rank_ = 0, size_ = 1;
  std::array<int, 3> dims_{1, 1, 1}, coords_{};
  Layout L_;
  Geometry g_;
  Material mat_;
  scene::EulerSpec spec_;
  std::array<double, 3> lower_{};
  Halo halo_;
  Fields f_;
  Array scratch_e_flux_;               ///< energy fluxes of a sweep
  std::vector<Array> scratch_extra_;   ///< fluxes of advected extras (strength, void)
  Array sweep_plane_[5];               ///< plane buffers of the momentum remap (nodeAdvectKernel)
  bool strength_ = false, void_ = false;
  bool active_[3] = {true, true, true};
  ViscosityCoeffs visc_;
  double time_ = 0, end_time_ = 0, last_dt_ = 0;
  long steps_ = 0;
  bool fresh_ = false;       ///< p, c, q are those of the current state
  bool ext_force_ = false, ext_mass_ = false, ext_pin_ = false;
  bool exclude_art_ = false;  ///< excludeArtificialStress()
  Array p_scaled_;            ///< (1 - artificial fraction) p_half, for the nodal forces
  Array visc_scaled_[3];      ///< the same of mu (tensor) or q[3] (directional)
  DtResult dt_local_;  ///< this rank's time step of the state of the last eosAndViscosity()
  DtResult limiter_;
  int limiter_rank_ = 0;
  std::array<int, 3> limiter_cell_{};
  Guard guard_;
  std::string noted_;           ///< failure noted on this rank by the driver (noteFailure)
  std::string failure_reason_;  ///< agreed by all ranks
  Ledger ledger_;
  Timing timing_;
  // energy-jump guard
  std::vector<float> cell_energy_;  ///< each cell's energy after the last step, J (localising)
  bool energy_valid_  = false;      ///< energy_prev_ and cell_energy_ describe the state
  double energy_prev_ = 0;          ///< global total energy after the last step, J
  double energy_max_  = 0;          ///< largest global total energy seen, J
  double work_prev_   = 0;          ///< this rank's ledger energy + external work at that time
  EnergyCheck echeck_;
};

}  // namespace celeris::euler
