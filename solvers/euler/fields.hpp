// Struct-of-arrays storage of the Eulerian state. Every array has Layout::size entries (the
// padded block including halos), 64-byte aligned. Units are SI: density kg/m^3, specific
// internal energy J/kg, pressure and stress Pa, velocity m/s, mass kg.
#pragma once

#include <cstddef>
#include <cstdlib>
#include <memory>
#include <new>
#include <vector>

namespace celeris::euler {

template <class T>
struct AlignedAllocator {
  using value_type = T;
  AlignedAllocator() = default;
  template <class U>
  AlignedAllocator(const AlignedAllocator<U>&) {}
  T* allocate(std::size_t n) {
    const std::size_t bytes = ((n * sizeof(T) + 63) / 64) * 64;
    void* p = std::aligned_alloc(64, bytes == 0 ? 64 : bytes);
    if (!p) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t) { std::free(p); }
  template <class U>
  bool operator==(const AlignedAllocator<U>&) const { return true; }
};

using Array = std::vector<double, AlignedAllocator<double>>;

/// Fields of one block. Optional groups are empty unless the scene needs them.
struct Fields {
  // --- cell state -------------------------------------------------------------------------------
  Array rho;    ///< cell density (mixture average with void), kg/m^3
  Array e;      ///< specific internal energy of the material, J/kg
  Array p;      ///< pressure of the cell (volume-fraction weighted), Pa
  Array c;      ///< sound speed, m/s  (scratch of the remap between steps)
  Array q[3];   ///< directional viscosity: viscous stress per direction (x, y, z), Pa
  Array mu;     ///< tensor viscosity: coefficient of Q = mu grad(v), Pa s
  Array p_half; ///< predicted (half-step) pressure of the Lagrange step; remap scratch after it
  // --- strength (only with a strength model) -----------------------------------------------------
  Array s[6];   ///< deviatoric stress xx yy zz xy yz zx, Pa
  Array eps_p;  ///< equivalent plastic strain
  // --- void mixture (only when a region is void) -----------------------------------------------
  Array phi;    ///< material volume fraction (the rest is void)
  // --- coupling (only when coupled) --------------------------------------------------------------
  Array artificial;  ///< artificial fraction set by the coupler
  // --- node state -------------------------------------------------------------------------------
  Array v[3];   ///< nodal velocity, m/s
  Array u[3];   ///< velocity at the start of the step (Lagrange); momentum fluxes (remap)
  Array mass;   ///< nodal mass of the Lagrange step; post-remap nodal mass (remap)
  Array dke;    ///< kinetic energy lost by the momentum remap (DeBar), J
  Array f_ext[3];  ///< external nodal force of the coupling hook, N (only when set)
  Array dm_ext;    ///< external nodal mass of the coupling hook, kg (only when set)
  Array pin_w, pin_v[3];  ///< the hook's interface velocity: weight, target m/s (only when set)
  // --- remap scratch ----------------------------------------------------------------------------
  Array vol_flux[3];  ///< volume swept through the lower face of a cell, per direction, m^3
  Array mass_flux;    ///< mass through the lower face in the current sweep direction, kg
  Array post_mass;    ///< cell mass after the current sweep (0 in boundary ghosts); scratch, kg

  /// Bytes held per padded cell.
  std::size_t bytesPerEntry() const;
};

}  // namespace celeris::euler
