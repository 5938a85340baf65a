// The Celeris adapter: the only code a solver links to couple through celeris-coupler.
//
// A participant is one rank of one solver. The loop reads like preCICE's:
//
//   celeris::Participant p("euler", scene_file, rank, size, endpoint);
//   p.setGrid(cell_lo, cell_hi);                      // or setMesh(...) + setSurface(...)
//   p.setStableTimeStep(solver.stableDt());
//   p.writeData("cell_stress", stress); ...           // the initial state
//   p.initialize();                                   // registration, mesh exchange, first step
//   while (p.ongoing()) {
//     p.readData("node_force", force); ...            // what the coupler sent for this step
//     solver.step(p.timeStep());
//     p.setStableTimeStep(solver.stableDt());
//     p.writeData("cell_stress", stress); ...         // (grid: or fill replyData(...) in place)
//     p.advance(p.timeStep());                        // send, wait for the next step
//   }
//   p.finalize();
//
// Which data a participant writes and reads depends on its name (docs/protocol.md §4.1):
//   euler    (grid): writes cell_stress (6/cell), cell_density, node_velocity (3/node),
//                    cell_energy (J/kg, specific internal) and node_mass (kg, without the
//                    coupler's increment) -- the last two are sent only when needsTotals();
//                    reads  node_force (3/node), node_mass_increment, cell_artificial_fraction,
//                    and with coupling.interface_velocity: pin node_pin_weight (1/node, in
//                    [0, 1]) and node_pin_velocity (3/node, m/s) (docs/coupling.md).
//   lagrange (mesh): writes node_position, node_velocity, node_acceleration (3/node),
//                    element_stress (6/element), element_density, node_mass (sent only
//                    when needsTotals()); reads node_force (3/node), and with
//                    coupling.stabilization: added-mass node_added_mass (1/node, kg) and
//                    node_normal (3/node, unit) (docs/stability.md).
// Optional for both: "totals", the participant's own conservation totals, sent when
// needsTotals() (docs/protocol.md §4.3): euler 11 values (real-material mass, momentum x y z,
// internal and kinetic energy, then mass, momentum x y z and energy in through the boundaries
// since the start); lagrange 6 (mass, momentum x y z, kinetic energy, internal energy incl.
// hourglass and eroded). Without them the coupler computes the totals from the arrays.
// Arrays are row-major, components fastest; grid arrays cover this rank's block, x fastest
// (index i + nx*(j + ny*k) relative to the block's lower corner). Units are SI.
//
// Errors: a misuse of the API throws celeris::UsageError; a scene that does not validate
// celeris::SceneError; a refused registration, a dead or stopping coupler celeris::CommError
// (celeris::StopRequest when the coupler aborted the run because another process failed). The
// adapter never aborts the process: the solver decides (flush its output, exit 1).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace celeris {

namespace scene {
struct Scene;
}

/// A call made when its preconditions do not hold; the message names the call and the fix.
class UsageError : public Error {
public:
  using Error::Error;
};

/// The coupler stopped the run (another process failed, or it lost contact); what() says why.
class StopRequest : public CommError {
public:
  using CommError::CommError;
};

class Participant {
public:
  /// Load and validate `scene_file` (with `overrides`, as the launcher's --set) and connect to the
  /// coupler at `endpoint` (empty: the environment variable CELERIS_COUPLER_ENDPOINT).
  /// `name` is "euler" or "lagrange"; 0 <= rank < size, size = the scene's ranks for it.
  /// Throws SceneError, UsageError, CommError.
  Participant(const std::string& name, const std::string& scene_file, int rank, int size,
              const std::string& endpoint = "", const std::vector<std::string>& overrides = {});
  /// The same with an already loaded scene.
  Participant(const std::string& name, const scene::Scene& scene, int rank, int size,
              const std::string& endpoint = "");
  /// Without finalize() (a solver that threw), tells the coupler this rank failed.
  ~Participant();
  Participant(Participant&&) noexcept;
  Participant& operator=(Participant&&) noexcept;
  Participant(const Participant&)            = delete;
  Participant& operator=(const Participant&) = delete;

  const std::string& name() const;
  int rank() const;
  int size() const;

  // --- geometry (before initialize) ------------------------------------------------------------
  /// Grid participant: this rank's block of cells [cell_lo, cell_hi) of the scene's grid
  /// (euler.grid); its nodes are [cell_lo, cell_hi]. Precondition: name() is "euler".
  void setGrid(const std::array<long, 3>& cell_lo, const std::array<long, 3>& cell_hi);
  /// Mesh participant: the local nodes (global ids, 1 where this rank owns the node) and the local
  /// hex8 elements (8 global node ids each, in the solver's node order) with their global ids.
  /// The spans are copied. Precondition: name() is "lagrange".
  void setMesh(std::span<const int64_t> node_id, std::span<const uint8_t> node_owned,
               std::span<const int64_t> hex8, std::span<const int64_t> element_id);
  /// Mesh participant: the boundary quads (4 global node ids each, outward by the right-hand
  /// rule) and a version that increases whenever they change (erosion). Before initialize() and
  /// whenever the surface changes (then sent with the next advance()). Copied.
  void setSurface(std::span<const int64_t> faces, long version);
  /// Mesh participant: eroded elements (0) after a surface change; copied. Default: all alive.
  void setElementAlive(std::span<const uint8_t> alive);

  // --- the coupled loop ------------------------------------------------------------------------
  /// The stable step of the solver's next step, s (> 0). Before initialize() and each advance().
  void setStableTimeStep(double dt);
  /// Provide an array the coupler may ask for (names above). The span is not copied: it must
  /// stay valid and unchanged until the next initialize()/advance() returns.
  /// Precondition: the size matches this rank's block or mesh.
  void writeData(const std::string& name, std::span<const double> values);
  /// Grid participant, before initialize(): this solver's cell stress is diagonal by
  /// construction -- its shear components are identically 0 whatever the state (no strength
  /// model, a per-direction scalar viscosity) -- a property of the model, never of the values.
  /// Offered at HELLO (docs/protocol.md §4.1); when the coupler agrees (diagonalStress()), the
  /// DATA carries cell_stress_diagonal (3/cell: xx yy zz) instead of cell_stress (6/cell). A
  /// cell_stress written with writeData() is then sent as its diagonal, and its shear
  /// components must be 0 (UsageError otherwise, at the send).
  void setDiagonalStress();
  /// After initialize(): the coupler agreed to setDiagonalStress(): fill
  /// replyData("cell_stress_diagonal"), not "cell_stress".
  bool diagonalStress() const;
  /// Grid participant, before initialize(), with coupling.interface_velocity: pin: this solver
  /// imposes the interface velocity as the protocol says (docs/protocol.md §4.1): v <- v_target
  /// exactly at a node of node_pin_weight 1, v <- v + w (v_target - v) elsewhere. Said at HELLO
  /// (pin=impose); the coupler then sends node_force and node_mass_increment as +0 at the nodes
  /// of weight 1 (whose velocity they would not change) and leaves out the work only they need.
  /// A participant that does not call it gets the full force and mass change everywhere.
  void setInterfaceVelocityImposed();
  /// Mesh participant, before initialize(): this solver can send a step's node kinematics
  /// (position, velocity, acceleration) as soon as they are final, before its stress update
  /// (sendKinematics()). Said at HELLO (early=kinematics); the coupler may then ask for them
  /// early (docs/protocol.md §4.4) and start its work on the background while the solver
  /// computes its stresses. A participant that does not call it is never asked.
  void setEarlyKinematics();
  /// After initialize(), while ongoing(): the current step asks for the kinematics early and
  /// they have not been sent yet.
  bool earlyKinematicsRequested() const;
  /// Mesh participant, while ongoing(), after the step's velocity and position update (and
  /// before advance()): send node_position, node_velocity and node_acceleration of the step
  /// being taken (3 values per local node each; the values advance() would send: the solver
  /// must not change them afterwards in this step). Sent only when earlyKinematicsRequested();
  /// otherwise nothing happens (advance() sends them as usual). When the coupler asked and the
  /// solver did not call it, advance() sends them early on its behalf from writeData()'s
  /// arrays. Throws UsageError for wrong sizes, a grid participant, or a second call in a step.
  void sendKinematics(std::span<const double> position, std::span<const double> velocity,
                      std::span<const double> acceleration);
  /// Registration, mesh exchange, initial data; returns when the first step is known.
  /// Preconditions: setGrid or setMesh (+ setSurface), setStableTimeStep, and the initial
  /// writeData of every array the participant writes.
  void initialize();
  /// True while there is a step to take. After initialize().
  bool ongoing() const;
  /// The step to take now, s (the coupled step; half of it for the background's first and last
  /// step under css-offset; a substep when subcycling). After initialize(), while ongoing().
  double timeStep() const;
  /// Coupled time at the start of the step to take now, s, and its index.
  double time() const;
  long step() const;
  /// Whether this step's writeData must include the conservation arrays (cell_energy and
  /// node_mass for euler, node_mass for lagrange).
  bool needsTotals() const;
  /// Copy a received array for this step into `out`, which covers the whole local block (grid:
  /// zeros outside the box the coupler sent) or all local nodes (mesh). After initialize().
  void readData(const std::string& name, std::span<double> out) const;
  /// The received array as sent, no copy; valid until the next advance() (or longer while
  /// viewOwner() is held). Grid: cell arrays over receivedCells(), node arrays over
  /// receivedNodes(), x fastest. Empty when the coupler sent nothing this step.
  std::span<const double> view(const std::string& name) const;
  /// Grid participant: global half-open ranges {lo_x, lo_y, lo_z, hi_x, hi_y, hi_z} of the cells
  /// and of the nodes the received arrays cover (already within this rank's block).
  std::array<long, 6> receivedCells() const;
  std::array<long, 6> receivedNodes() const;
  /// Shared ownership of the buffers behind view(): a binding that holds it keeps its views valid
  /// past advance().
  std::shared_ptr<const void> viewOwner() const;
  /// Grid participant, while ongoing(), before advance(): the DATA array `name` that will answer
  /// this step, over replyCells() (cell arrays) or replyNodes() (node arrays), x fastest, to be
  /// filled in place by the solver -- it lies in the shared segment, so advance() sends it
  /// without gathering or copying anything. Empty when this step's reply does not carry `name`
  /// (cell_energy and node_mass outside needsTotals()) or its box is empty. A name asked for so
  /// is sent as filled (no longer from writeData(), whose span for it is forgotten: a later
  /// step must fill it again or write it again). Names: those writeData() takes, and
  /// cell_stress_diagonal in place of cell_stress when diagonalStress().
  std::span<double> replyData(const std::string& name);
  /// Grid participant, while ongoing(): the global half-open ranges {lo_x, lo_y, lo_z, hi_x,
  /// hi_y, hi_z} of the cells and of the nodes this step's DATA covers (within this rank's
  /// block; the whole block when needsTotals()).
  std::array<long, 6> replyCells() const;
  std::array<long, 6> replyNodes() const;
  /// Send the written data of the step just taken (of length `dt` = timeStep()) and wait for the
  /// next step. Throws StopRequest when the coupler aborts the run.
  void advance(double dt);
  /// Leave the coupling cleanly after ongoing() turned false (or to give up early: the coupler
  /// then treats this rank as failed).
  void finalize();
  /// Tell the coupler this rank failed (the reason goes into the run's summary). Never throws.
  void abort(const std::string& reason) noexcept;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace celeris
