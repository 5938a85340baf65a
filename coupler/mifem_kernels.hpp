// The mIFEM kernels (DESIGN §3): body sampling, indicator (artificial volume fractions), traction
// on the Lagrangian boundary from the background stress, and the coupling force and mass change
// on the background nodes. Flat loops over SoA arrays, no allocation, no logging, noexcept; the
// caller owns and preallocates every array (coupler/mifem.cpp).
//
// Background grid: uniform cells of size h from `lower`; cell (i, j, k) spans nodes (i..i+1, ...).
// The background's shape functions are the trilinear N_i of its hex8 cells. Cell-centred fields
// (stress, density) are interpolated trilinearly between cell centres; nodal velocity with N_i.
// Lagrangian hex8: node order and natural coordinates of solvers/lagrange/mesh.hpp (the usual
// one: bottom face 0-3 counter-clockwise, top 4-7). Stress as xx yy zz xy yz zx.
#pragma once

#include <cstddef>
#include <cstdint>

namespace celeris::coupler {

struct GridGeom {
  double lower[3] = {0, 0, 0};  ///< m
  double h[3]     = {1, 1, 1};  ///< m, cell size
  long n[3]       = {1, 1, 1};  ///< global cells
};

/// The body's deposit on a cell (WindowView::deposit), kDepLanes doubles per cell:
/// mass sum f w rho (kg), momentum sum f w rho v (3), inertial force sum f w rho a (3),
/// stress integral sum f w sigma (6), volume sum f w (m^3), 2 unused.
enum DepositLane : int {
  kDepMass     = 0,
  kDepMomentum = 1,
  kDepForce    = 4,
  kDepStress   = 7,
  kDepVolume   = 13,
  kDepLanes    = 16
};

/// A box of the background grid: cells [lo, hi), nodes [lo, hi]; every array x fastest.
struct WindowView {
  long lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  long nc[3] = {0, 0, 0};  ///< cells per direction (hi - lo)
  long nn[3] = {1, 1, 1};  ///< nodes per direction (hi - lo + 1)
  // inputs from the background
  const double* cell_stress   = nullptr;  ///< (cells, 6) Pa
  const double* cell_density  = nullptr;  ///< (cells) kg/m^3
  const double* node_velocity = nullptr;  ///< (nodes, 3) m/s
  // indicator (written by indicator())
  double* art_volume = nullptr;  ///< (cells) m^3 of body in the cell
  double* fraction   = nullptr;  ///< (cells) min(1, art_volume / cell volume)
  // scratch for the substituted stress of mostly artificial cells (traction())
  double* real_stress = nullptr;  ///< (cells, 6)
  uint8_t* real_state = nullptr;  ///< (cells): 0 not computed, 1 done
  // the body deposited on the cells (depositBody(); not used by indicator()): per cell the
  // kDepLanes values of DepositLane, packed so that a sample adds to a cell in 4 vector ops
  double* deposit = nullptr;  ///< (cells, kDepLanes)
  // outputs of couplingForce()
  double* node_force = nullptr;  ///< (nodes, 3) N
  double* node_dmass = nullptr;  ///< (nodes) kg
  /// node_force and node_dmass hold +0 already: couplingForceCellsLayers() leaves out its fill
  bool force_zeroed = false;

  long cells() const { return nc[0] * nc[1] * nc[2]; }
  long nodes() const { return nn[0] * nn[1] * nn[2]; }
  /// Local index of global cell (i, j, k), or -1 outside the window.
  long cell(long i, long j, long k) const {
    if (i < lo[0] || i >= hi[0] || j < lo[1] || j >= hi[1] || k < lo[2] || k >= hi[2]) return -1;
    return (i - lo[0]) + nc[0] * ((j - lo[1]) + nc[1] * (k - lo[2]));
  }
  long node(long i, long j, long k) const {
    if (i < lo[0] || i > hi[0] || j < lo[1] || j > hi[1] || k < lo[2] || k > hi[2]) return -1;
    return (i - lo[0]) + nn[0] * ((j - lo[1]) + nn[1] * (k - lo[2]));
  }
};

/// Per-kernel failure counts (the driver reports them; kernels never throw).
struct KernelCounts {
  long outside_grid   = 0;  ///< points outside the background grid (skipped)
  long outside_window = 0;  ///< points whose stencil left the data window (skipped)
  long bad_volume     = 0;  ///< sub-cells with non-positive volume (inverted element)
  long no_real_cell   = 0;  ///< mostly artificial cells with no mostly-real cell near (own stress used)
  long first_bad      = -1;  ///< index of the first offending element / face / sample
};

/// Trilinear shape functions and their gradients on the cell containing x (O(1) location:
/// cell = floor((x - lower) / h), clamped on the grid's upper faces). Returns false when x lies
/// outside the grid (by more than 1e-9 h). Nodes are in the order (0,0,0), (1,0,0), (0,1,0),
/// (1,1,0), (0,0,1), ... (x fastest); `cell` receives the global cell indices.
bool locate(const GridGeom& g, const double* x, long* cell, double* N, double* dN) noexcept;

/// Sample every alive element at k^3 sub-cell centres (1 <= k <= 8). Each sample's weight is the
/// exact current volume of its sub-cell (itself a trilinear hex: triple-product formula), so
/// the weights of an element sum to its volume; `sext` (3 per sample, may be null) receives the
/// sub-cell's axis-aligned extent at its centre. Velocities are shifted by `v_shift` * a (to
/// centre them in time, see coupler/mifem.cpp). Arrays of the samples: x (3), w, v (3), a (3),
/// rho, stress (6), elem. Returns the number of samples written (k^3 per alive element).
size_t sampleBody(size_t n_elem, const int64_t* hex8, const uint8_t* alive, const double* x,
                  const double* v, const double* a, const double* elem_stress,
                  const double* elem_density, int k, double v_shift, double* sx, double* sw,
                  double* sv, double* sa, double* srho, double* ssig, int64_t* selem,
                  KernelCounts& counts, double* sext = nullptr) noexcept;

/// sampleBody() for the elements [e_begin, e_end), writing from sample q_begin on (= k^3 times
/// the number of alive elements before e_begin): a part of the body for one thread, the same
/// values as the whole. Returns the number of samples written.
size_t sampleBodyRange(size_t e_begin, size_t e_end, size_t q_begin, const int64_t* hex8,
                       const uint8_t* alive, const double* x, const double* v, const double* a,
                       const double* elem_stress, const double* elem_density, int k,
                       double v_shift, double* sx, double* sw, double* sv, double* sa,
                       double* srho, double* ssig, int64_t* selem, KernelCounts& counts,
                       double* sext = nullptr) noexcept;

/// The indicator: artificial volume per cell and fraction = min(1, volume / cell volume).
/// Each sample deposits its weight over the cells its sub-cell box (centre sx, extent sext)
/// overlaps, in proportion to the overlap (exact for axis-aligned sub-cells; a body that moves
/// across cells changes the fractions smoothly, without the staircase of point sampling); with
/// `sext` null, into the cell containing the centre. Deposits sum to the sample weights, so the
/// artificial volume is the body volume to round-off. Zeroes the window's arrays first.
void indicator(const GridGeom& g, WindowView& w, size_t ns, const double* sx, const double* sw,
               KernelCounts& counts, const double* sext = nullptr) noexcept;

/// The indicator plus the body's deposit on the cells: with the same box-overlap weights f as
/// indicator(), accumulate per cell the body's mass, momentum, inertial force (rho a) and stress
/// integrals (w.deposit; zeroed first), for couplingForceCells().
void depositBody(const GridGeom& g, WindowView& w, size_t ns, const double* sx, const double* sw,
                 const double* sv, const double* sa, const double* srho, const double* ssig,
                 const double* sext, KernelCounts& counts) noexcept;

/// A slab of the window for one thread of depositBodySlab(): global cells [lo, hi) along `axis`.
struct DepositSlab {
  int axis = 0;
  long lo = 0, hi = 0;
};

/// depositBody() restricted to the cells of `slab` (null: the whole window): zeroes, deposits
/// into and sets the fractions of those cells only; every sample is visited in order, so each
/// cell gets the same sums as from depositBody(), whatever the slabs. A slab counts in `counts`
/// (outside the grid or the window) the samples whose centre cell, clamped to the window, it
/// holds, and the first slab those outside the grid: slabs that tile the window count each
/// sample once.
void depositBodySlab(const GridGeom& g, WindowView& w, size_t ns, const double* sx,
                     const double* sw, const double* sv, const double* sa, const double* srho,
                     const double* ssig, const double* sext, const DepositSlab* slab,
                     KernelCounts& counts) noexcept;

/// A sample's box on the grid (sampleBoxes()), what the deposit needs of its centre and extent:
/// per direction d the first cell the box overlaps, the number of cells with a non-zero
/// overlap, the fraction of the box in the first, in each middle and in the last cell
/// (f[0][d], f[1][d], f[2][d]; a box of one cell has its fraction in f[0][d]), and the cell of
/// the centre; whether the centre lies outside the grid, whether the box spans more cells than
/// the deposit takes (part lost). Lane 3 of each row is padding.
struct SampleBox {
  double f[3][4];
  int32_t first[4], count[4], centre[4];
  uint8_t outside_grid, lost;
};

/// The boxes of samples [q_begin, q_end) (centres sx, extents sext) on the grid: they depend on
/// the grid only, not on the window, and are computed once per sampling (split over the samples
/// for threads), instead of by every slab of depositBodySlab().
/// With `reach`, the boxes' reach is merged into it (SampleReach::add()).
struct SampleReach;
void sampleBoxes(const GridGeom& g, size_t q_begin, size_t q_end, const double* sx,
                 const double* sext, SampleBox* box, SampleReach* reach = nullptr) noexcept;

/// The grid cells the boxes of some samples (not outside the grid) reach: per direction the
/// least first cell and the greatest end (first + count); lane 3 unused. Empty: first > end.
struct SampleReach {
  int32_t first[4] = {INT32_MAX, INT32_MAX, INT32_MAX, 0}, end[4] = {INT32_MIN, INT32_MIN, INT32_MIN, 0};
  void add(const SampleBox& b) noexcept;
  void merge(const SampleReach& o) noexcept;
};

/// depositBodySlab() with the samples' boxes from sampleBoxes(): the same values. Only the
/// cells the boxes reach (`reach` of all ns boxes; null: found here) are zeroed and deposited
/// into; the others get artificial volume and fraction +0 and keep their deposit lanes as they
/// were (no kernel reads the deposit of a cell without artificial volume).
void depositBoxesSlab(const GridGeom& g, WindowView& w, size_t ns, const SampleBox* box,
                      const double* sw, const double* sv, const double* sa, const double* srho,
                      const double* ssig, const DepositSlab* slab, KernelCounts& counts,
                      const SampleReach* reach = nullptr) noexcept;

/// The indicator of depositBoxesSlab() alone: the same artificial volumes and fractions to the
/// bit (the same adds in the same order), the same counts, the deposit lanes left as they were.
/// Under pin (interface_velocity: pin) the deposit then follows for the cells that need it
/// (pinNeededCells(), depositNeededSlab()).
void depositVolumeSlab(const GridGeom& g, WindowView& w, size_t ns, const SampleBox* box,
                       const double* sw, const DepositSlab* slab, KernelCounts& counts,
                       const SampleReach* reach = nullptr) noexcept;

/// Under pin, the window cells whose deposit the cell force reads: artificial volume and a node
/// of weight < 1 (a cell whose 8 nodes all have weight 1 gives them nothing: the background
/// imposes their velocity; couplingForceCells() given `need` skips it). need (cells) 1 or 0 in the cell
/// layers [k_begin, k_end) (z), so that calls on disjoint layers run concurrently. Returns how
/// many of those cells need their deposit, and in `covered` (may be null) how many have
/// artificial volume.
long pinNeededCells(const WindowView& w, const double* weight, uint8_t* need, long k_begin,
                    long k_end, long* covered = nullptr) noexcept;

/// depositBoxesSlab()'s deposit lanes (not the volumes: depositVolumeSlab() made them) for the
/// cells with need[c] in the slab only, from the samples whose box holds one: the same bits in
/// those cells as depositBoxesSlab(); the other cells' lanes are left as they were. Counts
/// nothing (depositVolumeSlab() did). `planes`: nc[0] + nc[1] + nc[2] bytes of scratch per call.
void depositNeededSlab(WindowView& w, size_t ns, const SampleBox* box,
                       const double* sw, const double* sv, const double* sa, const double* srho,
                       const double* ssig, const DepositSlab* slab, const uint8_t* need,
                       uint8_t* planes) noexcept;

/// The coupling force and mass change with the background's own one-point quadrature per cell
/// applied to the body's deposit (depositBody()): for each cell c with artificial volume V^A_c,
///   F_i  += N_i(x_c) [ (P_c - v^E(x_c) M_c) / dt - Q_c ] + grad N_i(x_c) . (V^A_c sigma_c - S_c)
///   dM_i += N_i(x_c) (M_c - V^A_c rho_c)
/// (M, P, Q, S the deposited mass, momentum, inertial force and stress integrals; P is taken as
/// P + v_shift Q to move the body's velocities in time). It is the
/// integral of DESIGN §3 cell by cell, as the background integrates its own forces: in a covered
/// cell the background's stress cancels exactly and M + dM is the body's lumped mass.
/// `inertia_weight` (per window node, may be null = 1) scales each node's share of the inertial
/// term (coupling.interface_velocity: pin passes the interface weights: a node the background
/// pins gets the direct forcing, a fluid node outside the body is not pulled towards the body's
/// velocity by a fixed fraction per step; the stress and mass terms are unchanged).
/// With `background_stress` false the V^A_c sigma_c term is left out in the interior of the
/// artificial domain, where the background leaves its own stress out of its forces
/// (coupling.artificial_stress: exclude).
/// `need` (with inertia_weight; may be null): pinNeededCells() of these weights, when the
/// background imposes the interface velocity (Background::pin_imposed): a node of weight exactly
/// 1 then gets +0 force and mass change and only the cells with need[c] are run (their deposit
/// alone is read); every other node gets the same bits as without `need`.
void couplingForceCells(const GridGeom& g, WindowView& w, double dt, double v_shift = 0,
                        const double* inertia_weight = nullptr, bool background_stress = true,
                        const uint8_t* need = nullptr) noexcept;

/// couplingForceCells() over the window's cell layers [k_begin, k_end) (z): zeroes and adds to
/// node layers [k_begin, k_end] (k_begin = 0) or (k_begin, k_end], so that calls on adjacent
/// layer ranges run concurrently. With k_begin > 0 the contributions of layer k_begin's cells to
/// node layer k_begin (which the range below owns) go to `bottom` (nc[0] nc[1] cells x 4 nodes x
/// 4: force, mass change) for couplingForceCellsBottom() once both are done: every node then
/// gets the same sums in the same order as from couplingForceCells().
void couplingForceCellsLayers(const GridGeom& g, WindowView& w, double dt, double v_shift,
                              long k_begin, long k_end, double* bottom,
                              const double* inertia_weight = nullptr,
                              bool background_stress = true,
                              const uint8_t* need = nullptr) noexcept;
/// Add the contributions kept in `bottom` by couplingForceCellsLayers(k_begin = k) to node
/// layer k, in the order of the cells (with the same `inertia_weight`: it skips the same cells).
void couplingForceCellsBottom(WindowView& w, long k, const double* bottom,
                              const double* inertia_weight = nullptr,
                              const uint8_t* need = nullptr) noexcept;

/// Stress of cell `c` (local window index) for interpolation: its own when the cell is mostly
/// real (fraction <= 0.5), else that of the nearest mostly-real cells (by centre distance,
/// searched in shells of up to `radius` cells; the mean when several are equally near), each
/// extrapolated linearly to c from itself and the next mostly-real cell beyond it when there is
/// one (so a linear stress field reaches the body's faces exactly: no half-cell lag of the
/// load), memoised in w.real_stress/real_state.
const double* realStress(const GridGeom& g, WindowView& w, long c, int radius,
                         KernelCounts& counts) noexcept;

/// Background stress at x: trilinear between the 8 nearest cell centres (each mostly artificial
/// one replaced by realStress()); exact for a linear stress field. Returns false outside.
bool interpolateStress(const GridGeom& g, WindowView& w, const double* x, double* sigma,
                       KernelCounts& counts) noexcept;

/// Consistent nodal traction forces on the body's wetted boundary quads,
/// f_a = integral over the face of N_a sigma^E n dS (2x2 Gauss on the current bilinear face),
/// accumulated into node_force (N, 3; zeroed first). `power_background` receives
/// integral (sigma^E n) . v^E dS, the background side of the interface power (v^E interpolated
/// from the background nodes). Faces with wetted[f] == 0 are skipped.
void traction(const GridGeom& g, WindowView& w, size_t n_nodes, const double* x, size_t n_faces,
              const int64_t* faces, const uint8_t* wetted, double* node_force,
              double* power_background, KernelCounts& counts) noexcept;

/// traction() split for threads: tractionFaces() writes the nodal forces of the wetted faces
/// [f_begin, f_end) into face_force (F x 16: x of the face's 4 nodes, then y, z, 4 unused),
/// each thread with its own w.real_stress / w.real_state scratch; tractionScatter() then sums
/// them into node_force in the order of the faces, and tractionPowerAt() gives the power: the
/// same values as traction().
void tractionFaces(const GridGeom& g, WindowView& w, const double* x, size_t f_begin,
                   size_t f_end, const int64_t* faces, const uint8_t* wetted,
                   double* face_force, KernelCounts& counts) noexcept;
void tractionScatter(size_t n_nodes, size_t n_faces, const int64_t* faces,
                     const uint8_t* wetted, const double* face_force,
                     double* node_force) noexcept;
/// The background side of the power over the listed nodes (ascending; every loaded node among
/// them, e.g. the nodes of the wetted faces), summed in their order: traction()'s value, without
/// visiting the body's other nodes (their force is 0).
double tractionPowerAt(const GridGeom& g, const WindowView& w, size_t n, const int64_t* nodes,
                       const double* x, const double* node_force) noexcept;
/// tractionPowerAt() split for threads: the terms of the listed nodes [i_begin, i_end) (used 0
/// for a node not loaded or off the window), then their sum in list order (the same value).
void tractionPowerTermsAt(const GridGeom& g, const WindowView& w, size_t i_begin, size_t i_end,
                          const int64_t* nodes, const double* x, const double* node_force,
                          double* term, uint8_t* used) noexcept;
double tractionPowerTermsSum(size_t n, const double* term, const uint8_t* used) noexcept;

/// Coupling force and nodal mass change on the background nodes (zeroed first):
///   F_i  = sum_q w_q [ N_i rho_q (abar_q - a_q) + grad N_i . (sigma^A(x_q) - sigma_q) ]
///   dM_i = sum_q w_q N_i (rho_q - rho^E(x_q)),  abar_q = (v_q - v^E(x_q)) / dt,
/// with sigma^A, rho^E the background's values in the cell containing x_q (sigma^A left out
/// with `background_stress` false, as in couplingForceCells()).
void couplingForce(const GridGeom& g, WindowView& w, size_t ns, const double* sx,
                   const double* sw, const double* sv, const double* sa, const double* srho,
                   const double* ssig, double dt, KernelCounts& counts,
                   bool background_stress = true) noexcept;

/// Strong velocity continuity at the body's surface (coupling.interface_velocity: pin;
/// docs/coupling.md, "Interface velocity"): per window node a weight in [0, 1] and the body's
/// velocity there (v + v_shift a, the time level of the force), which the background imposes as
/// v <- v + weight (target - v) after its velocity update. Every node with some body in its
/// cells (w.fraction > 0) is located in the nearest alive element (inverse of the trilinear
/// map: the chord method from the centre's Jacobian for a nearly affine element, Newton's
/// otherwise and where the chord is slow; natural coordinates clamped into the element): the
/// target is the body's velocity there by the element's shape functions (exact for an affine
/// field), the weight 1 on and inside the surface and 1 - smoothstep(d / (h/2)) at a distance d
/// outside it (0 from half a cell out), so it is continuous in the body's position. `scratch` holds 1 double per window node.
void interfaceVelocity(const GridGeom& g, const WindowView& w, size_t n_elem, const int64_t* hex8,
                       const uint8_t* alive, const double* x, const double* v, const double* a,
                       double v_shift, double* weight, double* target, double* scratch) noexcept;

/// The pin's memory between calls (coupling.interface_velocity: pin; temporal coherence): per
/// window node the element it was found inside at the last call. A hint only: every call tries
/// each node to locate in its hinted element first (its polynomials and inverse formed once per
/// call, into `maps`) and keeps the result when the node is still inside it by the search's own
/// rule (the same inverse, clamp and snap; a hint to a dead element or past the mesh is not
/// used); the other nodes are searched as without the cache. On return each node of the call
/// hints the element it lies inside, -1 for none. `elem` is shared by the calls on disjoint
/// node ranges (each writes its own nodes only); `formed` and `maps` are each call's own.
struct PinCache {
  int32_t* elem   = nullptr;  ///< (window nodes) in/out; -1: no hint
  uint8_t* formed = nullptr;  ///< scratch, n_elem bytes
  void* maps      = nullptr;  ///< scratch, pinMapsBytes(n_elem) bytes
  /// scratch (may be null), (nn[0] + 1) (nn[1] + 1) (nn[2] + 1) of the window: the search
  /// skips exactly the elements whose box holds no node left to locate (the node planes'
  /// test otherwise)
  int32_t* pending = nullptr;
  long hits       = 0;        ///< out: the call's nodes located in their hinted element
  /// the hinted nodes of one element up to 4 at a time in vector lanes (false: one by one; the
  /// same bits, for the tests)
  bool lanes = true;
  long laned  = 0;  ///< out: of the hinted nodes, those solved in vector lanes
  long handed = 0;  ///< out: of those, the lanes the chord handed over to Newton
};

/// Bytes of PinCache::maps for a body of n_elem elements.
size_t pinMapsBytes(size_t n_elem) noexcept;

/// The hints of a window box's nodes (global nodes [old_lo, old_lo + old_nn), x fastest) moved
/// to another box's (lo, nn): the same global node keeps its hint, the new nodes get none (-1).
void shiftPinHints(const long old_lo[3], const long old_nn[3], const int32_t* old_hint,
                   const long lo[3], const long nn[3], int32_t* hint) noexcept;

/// interfaceVelocity() for the window nodes whose local index along `axis` lies in
/// [n_lo, n_hi) (the others are not touched), so that calls on disjoint ranges run
/// concurrently: each node gets the same values as from interfaceVelocity(). `planes`
/// (nn[0] + nn[1] + nn[2] doubles of scratch per call, may be null) lets the second pass skip
/// the elements near no node still to locate (and, with a `cache`, the first pass as well).
/// With a `cache` (PinCache) a node inside its hinted element gets that element's values (the
/// same bits as the search's when that is the element the search finds first: two elements
/// share the node only on a common face, where their values agree to round-off).
void interfaceVelocityNodes(const GridGeom& g, const WindowView& w, int axis, long n_lo,
                            long n_hi, size_t n_elem, const int64_t* hex8, const uint8_t* alive,
                            const double* x, const double* v, const double* a, double v_shift,
                            double* weight, double* target, double* scratch,
                            double* planes, PinCache* cache = nullptr,
                            const double* reach = nullptr) noexcept;

}  // namespace celeris::coupler
