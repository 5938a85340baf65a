// The coupling hook of celeris-lagrange: what a coupling (the mIFEM adapter in celeris-lagrange's
// coupled mode, or any other driver) may do with the solver, and nothing more. It does not talk
// to the daemon; it is the solver-side surface an adapter is written against.
//
// A coupled step (DESIGN §3, step 2) with it:
//
//   celeris::lagrange::Solver solver(spec, buildMesh(spec.mesh));
//   celeris::lagrange::SolverHook hook(solver);
//   while (...) {
//     const double dt = std::min(hook.stableDt(), dt_from_daemon);      // the coupled step
//     if (hook.surfaceVersion() != known) { re-send hook.surfaceQuads(); known = ...; }
//     hook.setExternalForces(nodes, forces, n);   // f_a = int_Gamma N_a sigma^E n dS, (n, 3)
//     hook.setNormalAddedMass(m_a, normals, N);   // optional: added-mass stabilisation
//     hook.step(dt);                              // a = M^-1 (f_ext - f_int), v, x
//     read hook.position(), velocity(), acceleration(), elementStress(), elementVolume(), ...
//   }
//
// Time levels after step(dt) from t^n to t^{n+1} (central differences, solver.hpp):
//   position()      x^{n+1}            (N, 3) m
//   velocity()      v^{n+1/2}          (N, 3) m/s   the half-step velocity
//   acceleration()  a^n                (N, 3) m/s^2 of the step just taken, external forces in
//   elementStress() sigma^{n+1}        (E, 6) Pa, Cauchy, (xx, yy, zz, xy, yz, zx)
//   elementVolume() V^{n+1}            (E) m^3; elementDensity(e) = mass_e / V_e
// No whole-step velocity is kept: v^{n+1} is not known before the next forces; a coupling that
// needs a whole-step estimate takes v^{n+1/2} + dt/2 a^n (first order) or averages two halves.
// External forces are in N, given per node (repeated nodes add), used by the next step() only
// and then cleared; they enter a = M^-1 (f_ext - f_int) and the energy account (external work).
// The boundary surface is the set of element faces that belong to one active element, as quads
// of 4 node ids ordered counter-clockwise seen from outside in the current configuration
// (outward area vector ((x2 - x0) x (x3 - x1)) / 2); surfaceVersion() increments whenever
// erosion changes it. Eroded elements keep their mass on their nodes (nodes left without any
// active element fly on ballistically), so nodal masses never change.
// With several MPI ranks (Solver's Partition) nodes are replicated and every rank must pass the
// same external forces; element fields are those of the rank's own elements until
// syncElementState() (collective) gathers them all.
#pragma once

#include <cstdint>
#include <vector>

#include "solvers/lagrange/solver.hpp"
#include "solvers/lagrange/surface.hpp"

namespace celeris::lagrange {

/// A non-owning view of a Solver restricted to the coupling hook (no virtual calls, no copies).
class SolverHook {
public:
  explicit SolverHook(Solver& solver) : s_(solver) {}

  // --- clock ---------------------------------------------------------------------------------
  double stableDt() const { return s_.stableDt(); }
  /// Solver::step(): `after_nodes` runs between the node pass and the element pass.
  void step(double dt, const std::function<void()>& after_nodes = {}) { s_.step(dt, after_nodes); }
  double time() const { return s_.time(); }

  // --- loads ---------------------------------------------------------------------------------
  /// Nodal forces (count, 3) on `nodes` for the next step; throws InputError on an index out of
  /// range or a non-finite force (a bad peer message must not reach the kernels).
  void setExternalForces(const int32_t* nodes, const double* forces, size_t count) {
    s_.setExternalForces(nodes, forces, count);
  }
  /// Added-mass stabilisation for the next step (docs/stability.md): per node (count =
  /// numNodes()) an added mass m_a (kg) in the direction of the unit normal n (count, 3): the
  /// node takes dv = dt/m [F - m_a/(m + m_a) (F . n) n]. Throws InputError on bad values.
  void setNormalAddedMass(const double* added_mass, const double* normal, size_t count) {
    s_.setNormalAddedMass(added_mass, normal, count);
  }

  // --- nodes -----------------------------------------------------------------------------------
  size_t numNodes() const { return s_.numNodes(); }
  const double* position() const { return s_.position(); }
  const double* referencePosition() const { return s_.referencePosition(); }
  const double* velocity() const { return s_.velocity(); }
  const double* acceleration() const { return s_.acceleration(); }
  const double* nodalMass() const { return s_.nodalMass(); }

  // --- elements --------------------------------------------------------------------------------
  size_t numElements() const { return s_.numElements(); }
  const int32_t* connectivity() const { return s_.connectivity(); }
  const double* elementStress() const { return s_.elementStress(); }
  const double* elementVolume() const { return s_.elementVolume(); }
  const double* elementMass() const { return s_.elementMass(); }
  double elementDensity(size_t e) const { return s_.elementDensity(e); }
  /// (E) 1 = failed (eroded when lagrange.erosion), nullptr when no material can fail.
  const uint8_t* elementFailed() const { return s_.elementFailed(); }

  // --- boundary surface ------------------------------------------------------------------------
  size_t surfaceFaces() const { return s_.surface().size(); }
  const int32_t* surfaceQuads() const { return s_.surface().quads.data(); }       ///< (F, 4)
  const int32_t* surfaceElements() const { return s_.surface().element.data(); }  ///< (F)
  const std::vector<int32_t>& surfaceNodes() const { return s_.surface().nodes; }
  uint64_t surfaceVersion() const { return s_.surface().version; }
  /// Outward area vectors (F, 3) of the surface quads in the current configuration.
  void surfaceAreaVectors(double* out) const {
    lagrange::surfaceAreaVectors(s_.surface(), s_.position(), out);
  }

private:
  Solver& s_;
};

}  // namespace celeris::lagrange
