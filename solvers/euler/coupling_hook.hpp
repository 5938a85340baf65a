// The coupling hook of celeris-euler: what a coupled driver (the adapter, a later issue) may do
// with a Solver between and before steps. This header defines the data types; the calls are
// members of celeris::euler::Solver (solver.hpp). No coupling code lives here (DESIGN §1): the
// hook only moves arrays in and out of the solver.
//
// Per rank, on its local block:
//
//  (a) Before a step: an external nodal force F (3 per node, N) and an external nodal mass
//      increment dM (1 per node, kg) can be set with Solver::setExternalNodalForce /
//      setExternalNodalMass. They enter the nodal momentum equation of the Lagrange step as
//          (M + dM) a = f_ext - f_int + F,    f_int_i = sum_cells integral(grad N_i . sigma) dV
//      for that step only: step() clears them. (DESIGN §3: F is the mIFEM force, dM the mass
//      change that gives the artificial domain the body's density.)
//
//  (a') Before a step, optionally: an interface velocity, a weight w in [0, 1] and a target
//      velocity per node (Solver::setInterfaceVelocity). Right after the Lagrange step's
//      velocity update (before the boundary conditions and the corrector) each node takes
//          v <- v + w (v_target - v)   (v <- v_target exactly where w = 1),
//      for that step only: a node of weight 1 takes the target whatever F and dM say. (docs/coupling.md "Interface velocity": coupling.interface_velocity:
//      pin, strong velocity continuity at the body's surface.) The momentum it adds is booked
//      with the hook's force in the ledger (external impulse and work).
//
//  (b) Between steps: read access to the owned cells' Cauchy stress
//      sigma = -(p + q) I + s (6 components xx yy zz xy yz zx; q the artificial viscous stress),
//      cell density, nodal velocity and nodal mass M, with the global
//      index ranges of the block (LocalBlock) so that the daemon can be sent a sub-box.
//      M is the lumped mass of the momentum equation above, 1/8 sum rho V over the 8 cells
//      around the node, where cells outside the grid are the ghost images of the boundary
//      condition: at a symmetry plane the mirror image (so M is twice the mass of the real
//      half-cells, and the internal force is twice the real half's as well), at an outflow
//      face a copy of the boundary cell. A force F therefore accelerates a node by F / (M + dM)
//      exactly; a coupler that integrates F over the real domain only must double it on symmetry
//      planes to act as on the mirrored whole.
//
//  (c) An optional per-cell "artificial fraction" alpha in [0, 1] that the coupler sets (only
//      allocated after Solver::enableArtificialFraction()); it is written to the output as
//      `artificial_fraction` and the conservation report adds totals over real material only,
//      weighting each cell by (1 - alpha) and each node by the (1 - alpha)-weighted mass.
//
//  (d) Failures are collective. A rank must never leave the step loop alone: its neighbours
//      would wait for it forever in the next halo exchange (MPI_Waitall) while it waits in a
//      reduction (e.g. Solver::totals()). The solver's own decisions are collective already:
//      step() ends with one agreement of all ranks (a single MPI_Allreduce of a failure key and
//      the step's dt) and throws PhysicsError on every rank with the same message when any
//      rank tripped a guard (the first offending cell by global index: cell, position, quantity,
//      value, step, time, and the rank that found it), when any rank noted a failure, or when
//      the ranks were given different dt. stableDt() and refreshEos() agree the same way.
//      A failure the driver finds on one rank outside the solver (the adapter refuses a received
//      array, a file cannot be written) must be handed to the solver rather than thrown past it:
//          try { adapter.readData(...); } catch (const celeris::Error& e) {
//            solver.noteFailure(e.what());           // local, no communication
//          }
//          if (solver.failedAnywhere()) {            // collective: true on every rank
//            status = "failed"; reason = solver.failureReason(); break;  // same on every rank
//          }
//          solver.step(dt);                          // collective; throws on every rank
//      failedAnywhere() costs one small MPI_Allreduce; a driver that calls step() right after
//      noteFailure() can skip it (step() folds the noted failure into its own agreement and
//      throws PhysicsError with the noted reason on every rank; the step still runs on the
//      failing rank with whatever hook arrays it was given, and the run stops after it). Noted
//      failures win over guard trips; among equal kinds, the lowest rank's is reported.
//
// Array layout of every hook array: the block's owned cells or nodes in the order of the global
// arrays of euler.h5 — x fastest, then y, then z — with extents LocalBlock::cells or
// LocalBlock::nodes; vectors and tensors interleave their components (node-major: fx fy fz of
// node 0, then node 1, ...). Nodes on an interface between two ranks belong to both blocks:
// each rank must be given the same values there (the hook does not reconcile them), and
// read-back gives identical values on both.
#pragma once

#include <array>

namespace celeris::euler {

/// Global index ranges of a rank's block: cells [cell_lo, cell_hi), nodes [node_lo, node_hi)
/// (node_hi = cell_hi + 1: interface nodes are shared).
struct LocalBlock {
  std::array<int, 3> cell_lo{}, cell_hi{};
  std::array<int, 3> node_lo{}, node_hi{};
  std::array<double, 3> lower{};    ///< global grid lower corner, m
  std::array<double, 3> spacing{};  ///< cell size, m
  long cellCount() const {
    return static_cast<long>(cell_hi[0] - cell_lo[0]) * (cell_hi[1] - cell_lo[1]) *
           (cell_hi[2] - cell_lo[2]);
  }
  long nodeCount() const {
    return static_cast<long>(node_hi[0] - node_lo[0]) * (node_hi[1] - node_lo[1]) *
           (node_hi[2] - node_lo[2]);
  }
};

}  // namespace celeris::euler
