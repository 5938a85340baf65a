// What the daemon knows of the two domains: the background grid with its ranks' blocks and the
// data window around the body, and the Lagrangian body assembled over its ranks. Filled from
// validated MESH and DATA messages (coupler/daemon.cpp); read by the coupling method.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "adapters/src/wire.hpp"
#include "core/scene.hpp"
#include "coupler/mifem_kernels.hpp"

namespace celeris::coupler {

/// A half-open global index box.
struct Box3 {
  std::array<long, 3> lo{0, 0, 0}, hi{0, 0, 0};
  long count() const {
    long n = 1;
    for (int d = 0; d < 3; ++d) n *= (hi[d] > lo[d] ? hi[d] - lo[d] : 0);
    return n;
  }
  bool empty() const { return count() == 0; }
  Box3 intersect(const Box3& o) const {
    Box3 r;
    for (int d = 0; d < 3; ++d) {
      r.lo[d] = std::max(lo[d], o.lo[d]);
      r.hi[d] = std::max(r.lo[d], std::min(hi[d], o.hi[d]));
    }
    return r;
  }
  /// Nodes [lo, hi] of a cell box, as a half-open node box.
  Box3 nodes() const {
    Box3 r = *this;
    for (int d = 0; d < 3; ++d) r.hi[d] += 1;
    return r;
  }
  bool operator==(const Box3& o) const { return lo == o.lo && hi == o.hi; }
};

/// The background: its grid, its ranks' blocks, and the data of the current window.
struct Background {
  scene::Grid grid;
  GridGeom geom;
  std::array<scene::EulerBoundary, 6> boundary;
  std::vector<Box3> blocks;  ///< cells of each rank (set by MESH)
  std::vector<bool> has_block;

  // the data window (cells), and the data received for it
  Box3 window;
  long data_step = -1;  ///< step of the DATA that filled the window
  double data_time = 0;
  std::vector<double> cell_stress, cell_density, node_velocity;
  /// When one rank's DATA covers the window exactly, its arrays are the window's stress,
  /// density and velocity, read in place (no copy into the vectors above; view() points into
  /// them): the message is held here until the next DATA is assembled.
  std::optional<wire::Message> window_data;
  const double* in_stress = nullptr;
  const double* in_density = nullptr;
  const double* in_velocity = nullptr;
  std::vector<double> art_volume, fraction, real_stress, node_force, node_dmass;
  std::vector<double> deposit;  ///< (cells, kDepLanes) the body's deposit (WindowView)
  /// coupling.interface_velocity: pin — per window node the weight and target velocity the
  /// background imposes after its velocity update (interfaceVelocity(); empty with relax)
  std::vector<double> node_pin_weight, node_pin_velocity, pin_scratch;
  /// every euler rank imposes the interface velocity (HELLO pin=impose): v = target at weight 1,
  /// so the method leaves those nodes' force and mass change out (+0)
  bool pin_imposed = false;
  /// coupling.interface_velocity: pin (setWindow() sizes the pin's vectors with the window's)
  bool pin = false;
  /// Where the method writes the background's next STEP arrays over the window's nodes (force,
  /// mass change, pin weight and target): the STEP's own arrays when the daemon composed it
  /// ahead (Daemon::prepareEuler(): the window inside one rank's block, so that the STEP is
  /// sent without a copy), the vectors above otherwise. Every writer rewrites all of them, so
  /// their values never carry over from one set to another; `out_generation` increases with
  /// every change (a pin made into one set is not used from another).
  double* forceOut() { return out_force_ ? out_force_ : node_force.data(); }
  double* dmassOut() { return out_dmass_ ? out_dmass_ : node_dmass.data(); }
  double* pinWeightOut() { return out_pin_weight_ ? out_pin_weight_ : node_pin_weight.data(); }
  double* pinVelocityOut() {
    return out_pin_velocity_ ? out_pin_velocity_ : node_pin_velocity.data();
  }
  const double* forceOut() const { return const_cast<Background*>(this)->forceOut(); }
  const double* dmassOut() const { return const_cast<Background*>(this)->dmassOut(); }
  const double* pinWeightOut() const { return const_cast<Background*>(this)->pinWeightOut(); }
  /// The outputs to the given arrays (each over the window's nodes; pin's null without pin).
  void useOutputs(double* force, double* dmass, double* pin_weight, double* pin_velocity) {
    out_force_ = force, out_dmass_ = dmass;
    out_pin_weight_ = pin_weight, out_pin_velocity_ = pin_velocity;
    out_zeroed = false;
    ++out_generation;
  }
  /// The outputs back to the vectors (the STEP they were in was sent, or dropped).
  void dropOutputs() {
    if (!out_force_) return;
    out_force_ = out_dmass_ = out_pin_weight_ = out_pin_velocity_ = nullptr;
    out_zeroed = false;
    ++out_generation;
  }
  bool outputsInStep() const { return out_force_ != nullptr; }
  /// the outputs' force and mass change are +0 (zeroed by the daemon while it waited for the
  /// body; view() tells the force kernels, which then write without zeroing first), until the
  /// method's next force writes them
  bool out_zeroed = false;
  long out_generation = 0;
  long window_version = 0;  ///< increases whenever the window box changes
  long data_version   = 0;  ///< increases with every DATA assembled into the window
  std::vector<uint8_t> real_state;
  // the whole grid's fields for conservation totals (filled on TOTALS steps only)
  bool totals_valid = false;
  double totals_time = 0;
  std::vector<double> all_density, all_energy, all_velocity, all_stress, all_fraction;
  std::vector<double> reported_totals;  ///< the participant's own "totals" (11), if it sends them

private:
  double *out_force_ = nullptr, *out_dmass_ = nullptr;
  double *out_pin_weight_ = nullptr, *out_pin_velocity_ = nullptr;

public:
  Box3 gridBox() const { return {{0, 0, 0}, {grid.cells[0], grid.cells[1], grid.cells[2]}}; }
  /// Resize the window arrays for `box` (kept when the box is unchanged).
  void setWindow(const Box3& box);
  /// Stop reading the window in place (view() uses the vectors again) and release the DATA.
  void releaseWindowData() {
    window_data.reset();
    in_stress = in_density = in_velocity = nullptr;
  }
  WindowView view();
  /// Check that the ranks' blocks tile the grid; throws CommError naming the offending rank.
  void checkTiling() const;
};

/// The Lagrangian body, assembled from its ranks by global ids.
struct Body {
  struct RankPart {
    std::vector<int64_t> node;   ///< local node -> body node
    std::vector<uint8_t> owned;  ///< local node owned by this rank
    std::vector<int64_t> elem;   ///< local element -> body element
    bool has_mesh = false;
    /// this rank holds every body node (element) in the body's order (one rank, ids assigned
    /// in order): its arrays are copied whole (set by build())
    bool whole_nodes = false, whole_elems = false;
  };
  std::vector<RankPart> ranks;
  std::vector<int64_t> node_gid, elem_gid;
  std::unordered_map<int64_t, int64_t> node_index, elem_index;
  std::vector<int64_t> hex8;   ///< (E, 8) body node indices
  std::vector<uint8_t> alive;  ///< (E)
  std::vector<int64_t> faces;  ///< (F, 4) body node indices
  std::vector<uint8_t> wetted; ///< (F): 0 on a symmetry plane of the grid
  long faces_version = 0;
  long surface_version = 0;  ///< increases whenever faces or wetted change (build(), markWetted())

  // the latest state
  std::vector<double> x, v, a, stress, density, mass;
  std::vector<double> reported_totals;  ///< the participant's own "totals" (6), if it sends them
  long state_step = -1;
  long version    = 0;  ///< increases with every new state or mesh
  /// increases with every new stress and density (with `version`, or alone when the kinematics
  /// of the state came early: docs/protocol.md §4.4)
  long material_version = 0;

  size_t nodes() const { return node_gid.size(); }
  size_t elems() const { return elem_gid.size(); }
  mutable long bounds_version = -1;  ///< the version of bounds_memo (bounds())
  mutable double bounds_memo[6] = {};
  /// Assemble from every rank's MESH message (or re-assemble the surface after erosion): global
  /// ids to body indices, connectivity, the surface (faces reported by two ranks are interior and
  /// dropped). Checks every id; throws wire::ProtocolError naming rank and array.
  void build(const std::vector<const wire::Message*>& meshes);
  /// Faces lying on a symmetry plane of the grid get no traction.
  void markWetted(const Background& bg);
  /// Axis-aligned bounds of the current positions, memoised per `version` (positions change
  /// only with a new state or mesh, which bumps it).
  void bounds(double lo[3], double hi[3]) const;
  double volume() const;  ///< exact current volume (sum of hex8 volumes)
};

}  // namespace celeris::coupler
