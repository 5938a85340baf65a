// The physics kernels of one step, one per phase (CloverLeaf-like names), each a free function
// over a Layout, an index range and raw arrays: noexcept, no allocation, no logging. Kernels that
// can meet a bad state return the number of offending entries; the driver finds and reports the
// first one (solver.cpp).
//
// Discretisation (docs/euler.md): staggered hex8 grid, nodal velocity, cell-centred
// thermodynamics. The Lagrange step uses the one-point hex8 gradient on the fixed grid,
// B_n = integral of grad N_n = (+-A_x/4, +-A_y/4, +-A_z/4), so that
//   nodal force        f_n = -sum_c sigma_c B_cn,
//   cell energy        m_c de_c = dt sigma_c : sum_n (v_n (x) B_cn)     (compatible: the work of
//                      the same corner forces with the time-centred velocity),
//   cell volume        V_L = V + dt sum_n B_cn . v_n.
// The remap is directionally split (CloverLeaf's volume bookkeeping), second order with the
// monotonised-central (van Leer) limiter for mass, energy and nodal momentum, and DeBar's
// kinetic energy fix.
#pragma once

#include "solvers/euler/eos.hpp"
#include "solvers/euler/layout.hpp"

namespace celeris::euler {

struct Geometry {
  double dx[3]{};    ///< cell size per direction, m
  double area[3]{};  ///< face area normal to each direction, m^2
  double volume = 0; ///< cell volume, m^3
};

/// Volume fraction below which a cell counts as void (no pressure, no sound speed).
inline constexpr double kPhiMin = 1e-8;

struct ViscosityCoeffs {
  double linear    = 0.2;  ///< c1: the linear term c1 rho c |du|
  double quadratic = 1.0;  ///< c2: the quadratic term c2 rho du^2
  bool limiter     = true; ///< Christensen's monotonic limiter on both terms
  bool tensor      = true; ///< tensor (edge) viscosity; false: the directional (diagonal) one
};

struct DtResult {
  double dt   = 0;
  long cell   = -1;  ///< local index of the limiting cell
  int reason  = 0;   ///< 0 sound speed + viscosity, 1 advection
  int dir     = 0;
};

struct StepConstants {
  Geometry g;
  double dt = 0;
};

// --- EOS --------------------------------------------------------------------------------------
/// p, c from rho, e on `r` (phi: void mixture, may be null). Returns the number of cells where
/// the EOS failed (off table, beyond limiting compression, non-finite).
long eosKernel(const Layout& L, const Range3& r, const Material& mat, const double* rho,
               const double* e, const double* phi, double* p, double* c) noexcept;

// --- artificial viscosity ----------------------------------------------------------------------
/// Directional viscosity: du_d = velocity jump across the cell in each direction (on cells(2)),
/// then the diagonal viscous stress q_d on `r` (at most cells(1)).
void viscosityKernel(const Layout& L, const Range3& r, const ViscosityCoeffs& k,
                     const double* const v[3], const double* rho, const double* c,
                     double* const du[3], double* const q[3]) noexcept;

/// Tensor viscosity (docs/euler.md): the divergence theta on cells(2) into `theta`, then on `r`
/// (at most cells(1)) the viscosity coefficient
///   mu = (1 - psi) rho l (c2 l |theta| + c1 c)  where theta < 0, else 0   (Pa s),
/// l the cell's length along the compression (l^2 = sum_d w_d dx_d^2 / sum_d w_d with
/// w_d = max(-G_dd, 0)), psi the compression-weighted Christensen limiter of the ratios of the
/// neighbours' divergences. The viscous stress is Q = mu grad(v), discretised on the 12 edges
/// of the cell (edgeWeights): a pair of opposite forces mu w_d (v_b - v_a) along each edge.
void tensorViscosityKernel(const Layout& L, const Range3& r, const Geometry& g,
                           const ViscosityCoeffs& k, const double* const v[3], const double* rho,
                           const double* c, double* theta, double* mu) noexcept;

/// tensorViscosityKernel and, in the same loop (it reads the same velocities, density and sound
/// speed), the time step of dtKernel with kappa 1 over the owned cells (r must contain them),
/// without the scratch array.
DtResult tensorViscosityDtKernel(const Layout& L, const Range3& r, const Geometry& g,
                                 const ViscosityCoeffs& k, const bool active[3],
                                 const double* const v[3], const double* rho, const double* c,
                                 double* theta, double* mu) noexcept;

/// Edge weights of the tensor viscosity, w_d = V / (4 dx_d^2) (m): the force along an edge of
/// direction d of a cell is mu w_d (v_b - v_a), its rate of work mu w_d |v_b - v_a|^2.
inline void edgeWeights(const Geometry& g, double w[3]) noexcept {
  for (int d = 0; d < 3; ++d) w[d] = g.volume / (4.0 * g.dx[d] * g.dx[d]);
}

// --- time step ---------------------------------------------------------------------------------
/// CFL time step per cell (sound speed with viscosity, and advection; before the Courant
/// factor) into `scratch`; returns the minimum over `r` and the first cell attaining it.
/// Directional viscosity: q (3 arrays); tensor viscosity: mu (q null), with the viscous signal
/// speed a = kappa 2 mu / (rho dx_d), kappa = tensor_kappa.
DtResult dtKernel(const Layout& L, const Range3& r, const Geometry& g, const bool active[3],
                  const double* const v[3], const double* rho, const double* c,
                  const double* const q[3], const double* mu, double tensor_kappa,
                  double* scratch) noexcept;

// --- Lagrange step -----------------------------------------------------------------------------
/// Nodal mass of the Lagrange step: 1/8 of the 8 surrounding cell masses (halo cells included).
void nodalMassKernel(const Layout& L, const Range3& nodes, const Geometry& g, const double* rho,
                     double* mass) noexcept;

struct CellState {
  const double* rho;
  const double* e;
  const double* p;
  const double* q[3];   ///< directional viscosity (null with the tensor viscosity)
  const double* mu;     ///< tensor viscosity coefficient (null with the directional one)
  const double* s[6];   ///< null without strength
  const double* phi;    ///< null without void
};

/// Half-step predictor: rho*, e* from v^n over dt/2 with sigma^n, then p* = EOS (into p_half).
long predictorKernel(const Layout& L, const Range3& r, const StepConstants& k, const Material& mat,
                     const CellState& cs, const double* const v[3], double* p_half) noexcept;

/// Nodal forces from the predicted stress (and the viscosity of the start-of-step velocity
/// v_old), acceleration and new velocity on `nodes`:
/// v_new = v_old + dt (f + f_ext) / (M + dM). f_ext, dm_ext may be null. v_old and v_new are
/// different arrays (the solver swaps them).
void accelerateKernel(const Layout& L, const Range3& nodes, const StepConstants& k,
                      const CellState& cs, const double* p_half, const double* mass,
                      const double* const f_ext[3], const double* dm_ext,
                      const double* const v_old[3], double* const v_new[3]) noexcept;

/// Net internal force on one node from the cells whose `real` flag is set (0..7 in
/// Layout::cellNodes order, relative to the node's lower cells), for boundary accounting; u is
/// the start-of-step velocity (the viscosity's).
void nodeForce(const Layout& L, long node, const StepConstants& k, const CellState& cs,
               const double* p_half, const double* const u[3], const bool real[8],
               double f[3]) noexcept;

/// The viscous stress of the tensor viscosity in a cell, mu sym(grad v) (xx yy zz xy yz zx).
void tensorViscousStress(const Layout& L, long cell, const Geometry& g, double mu,
                         const double* const v[3], double out[6]) noexcept;
/// The stress of `n` consecutive cells along x from `cell` with the tensor viscosity and no
/// strength: mu sym(grad v) - p I, 6 per cell into `out` -- tensorViscousStress() then minus p,
/// the same operations in the same order (bit for bit), over a row at a time (vectorised).
void tensorStressRow(const Layout& L, long cell, long n, const Geometry& g, const double* mu,
                     const double* p, const double* const v[3], double* out) noexcept;

/// Corrector: e^{n+1}, rho_L with the time-centred velocity (u + v)/2; deviator update (Jaumann
/// rate, radial return) with strength. Returns the number of cells with a bad state.
struct CorrectorOut {
  double* rho;
  double* e;
  double* s[6];
  double* eps_p;
};
long correctorKernel(const Layout& L, const Range3& r, const StepConstants& k, const Material& mat,
                     const CellState& cs, const double* p_half, const double* const v[3],
                     const double* const u[3], const CorrectorOut& out) noexcept;

// --- remap -------------------------------------------------------------------------------------
/// Volume swept through the lower d-face of each cell: dt A_d mean((u_d + v_d)/2) over the face.
void volumeFluxKernel(const Layout& L, const StepConstants& k, const double* const v[3],
                      const double* const u[3], double* const vol_flux[3]) noexcept;

struct SweepDirs {
  int d = 0;                 ///< sweep direction
  bool remaining[3]{};       ///< directions not yet swept (including d)
};

struct AdvectedCells {
  double* rho;
  double* e;
  double* phi = nullptr;       ///< material volume fraction; null without void
  double* extra[7]{};          ///< mass-weighted extras: deviator (6), plastic strain
  int n_extra = 0;             ///< 7 with strength, else 0
};

/// Fluxes through the lower d-face of each cell in one sweep (all but phi_flux and extra are
/// always present).
struct SweepFluxes {
  double* mass;                ///< kg
  double* energy;              ///< J (mass flux times the limited face energy)
  double* phi_flux = nullptr;  ///< material volume, m^3
  double* extra[7]{};
};

/// Volume of each cell on cells(2) before the sweep: V plus the divergence of the volume fluxes
/// of the directions not yet swept (CloverLeaf's split bookkeeping).
void preVolumeKernel(const Layout& L, const Geometry& g, const SweepDirs& sd,
                     const double* const vol_flux[3], double* pre_vol) noexcept;
/// All fluxes through the d-faces [0, n_d] of owned cells: mass = volume flux times a
/// limited upwind density (with void: limited volume fraction times limited material density),
/// mass-weighted quantities = mass flux times their limited upwind values.
void faceFluxKernel(const Layout& L, const SweepDirs& sd, const double* const vol_flux[3],
                    const double* pre_vol, const AdvectedCells& f, const SweepFluxes& out) noexcept;
/// Update owned cells in place from the stored fluxes, and their post_mass = rho * post-sweep
/// volume. Returns the number of cells left with a bad state (negative mass or energy,
/// non-positive volume, non-finite).
long cellAdvectKernel(const Layout& L, const SweepDirs& sd, const double* const vol_flux[3],
                      const double* pre_vol, const SweepFluxes& fl, const AdvectedCells& f,
                      double* post_mass) noexcept;
/// post_mass = rho * post-sweep volume on the halo cells of cells(2) (after the exchange of rho;
/// cellAdvectKernel wrote the owned ones).
void postMassKernel(const Layout& L, const SweepDirs& sd, const double* const vol_flux[3],
                    const double* pre_vol, const double* rho, double* post_mass) noexcept;

struct NodeSweepScratch {
  double* mass;     ///< post-sweep nodal mass (full array)
  double* mom[3];   ///< momentum flux through the dual faces of the sweep's first and last node
                    ///< planes (d-index 0 and n_d + 1), for the ledger (full arrays)
  double* ke;       ///< kinetic energy flux through the same dual faces (full array)
  double* plane[5]; ///< nodeSweepPlaneSize() entries each: the dual mass flux, momentum fluxes
                    ///< (3) and kinetic energy flux of the plane of nodes being swept
};

/// Entries of one plane buffer of the momentum remap: a plane of nodes normal to z (sweeps in x
/// and y) or to y (sweep in z), stored as rows along x of padded[0] entries.
inline long nodeSweepPlaneSize(const Layout& L) {
  return static_cast<long>(L.padded[0]) * (L.padded[1] > L.padded[2] ? L.padded[1] : L.padded[2]);
}

/// Momentum remap in direction d on owned nodes, with DeBar's kinetic energy defect added to
/// dke (J per node). One plane of nodes at a time (the sweep direction lies in the plane), so
/// that the dual and momentum fluxes of a plane live in cache-sized buffers between their
/// computation and the node update instead of in full arrays.
void nodeAdvectKernel(const Layout& L, int d, const double* mass_flux, const double* post_mass,
                      double* const v[3], const NodeSweepScratch& s, double* dke) noexcept;

/// Fraction of a cell's internal energy that DeBar's fix may take in one step to pay the kinetic
/// energy a remap created (a negative defect); the rest stays a debt of the node.
inline constexpr double kDebarMaxTake = 0.5;

/// DeBar's fix: return each node's kinetic energy defect dke (J) to the internal energy of its
/// 8 cells. A positive defect (kinetic energy the remap lost) heats them in proportion to their
/// share of the nodal mass `mass`. A negative one (kinetic energy the limited second-order remap
/// created) is paid from their internal energy in proportion to their shares of it, at most
/// kDebarMaxTake of it, so e stays positive; what is not paid stays in dke as the node's debt,
/// paid in later steps (the conserved energy is internal + kinetic + debt). `cell_mass`: the
/// cells' masses (0 outside the grid), `a`, `b`: node scratch. Owned cells and nodes.
void debarKernel(const Layout& L, double* dke, const double* mass, const double* cell_mass,
                 double* e, double* a, double* b) noexcept;
void clearKernel(const Layout& L, const Range3& r, double* a) noexcept;

}  // namespace celeris::euler
