// coupling.artificial_stress: exclude — which part of a background cell's stress the background
// leaves out of its own nodal forces (and the coupler out of its force). One rule for both
// processes, which must agree cell by cell: celeris-euler (Solver::scaleArtificialStress) and
// celeris-coupler (couplingForceCells, couplingForce). docs/stability.md, "Leaving the
// artificial stress out".
#pragma once

namespace celeris {

/// A cell counts as covered by the body from this artificial fraction on.
inline constexpr double kCoveredFraction = 1.0 - 1e-9;

/// The excluded fraction of a cell: its artificial fraction `self` when it and its face
/// neighbours `nb[0..n)` (those that exist; a neighbour outside the grid is the cell's own
/// mirror or copy) are covered — the interior of the artificial domain — else 0: the cells at
/// the body's surface keep their own stress, cancelled by the coupler.
inline double excludedArtificialFraction(double self, const double* nb, int n) {
  if (self < kCoveredFraction) return 0.0;
  for (int m = 0; m < n; ++m) {
    if (nb[m] < kCoveredFraction) return 0.0;
  }
  return self;
}

}  // namespace celeris
