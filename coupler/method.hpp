// The coupling method interface: what the staggered scheme (coupler/daemon.cpp) asks of a method.
// mIFEM (coupler/mifem.cpp) is one; another (the penalty method of the review, ZAPOTEC insertion)
// is one new file implementing this interface plus one line in makeMethod() (coupler/method.cpp).
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/scene.hpp"
#include "coupler/mifem_kernels.hpp"
#include "coupler/state.hpp"

namespace celeris::coupler {

struct MethodStats {
  KernelCounts counts;
  double power_background  = 0;  ///< W, interface power on the background side (traction . v^E)
  double body_volume       = 0;  ///< m^3, sum of the body's sample weights
  double artificial_volume = 0;  ///< m^3, sum of the artificial volume over the cells
};

/// Wall seconds of a method's phases, summed over the calls (the daemon reports the coupled
/// loop's in summary.json, timing.coupler_phases; docs/coupling.md, Performance): per phase the
/// wall time, of it the time inside the thread pool's runs, and of that the calling thread's
/// wait for the other threads' parts (the rest of the wall time is serial).
struct PhaseTimes {
  static constexpr int kCount = 6;
  /// "early": Method::early()'s calls, from their start to their end (the part of it after the
  /// body's DATA came is the daemon's to count as its compute)
  static constexpr const char* kNames[kCount] = {"sample", "deposit", "pin", "force", "traction",
                                                 "early"};
  double wall[kCount] = {}, parallel[kCount] = {}, wait[kCount] = {};
  /// Method::early(): the calls that did work; of their pins, those backgroundForce() used and
  /// those it had to redo (another time level, window or state than foreseen)
  long early_runs = 0, early_pin_used = 0, early_pin_redone = 0;
  // the pool's (Workers::Stats): runs, the parts its calling thread ran beyond its own (a
  // worker late), the other threads' first claims and their seconds after the runs' starts
  long runs = 0, extra_parts = 0, wakes = 0;
  double wake_s = 0;
};

class Method {
public:
  virtual ~Method() = default;
  virtual std::string name() const = 0;
  /// Background cells the method needs around the body's bounding box.
  virtual int margin() const = 0;
  /// Nodal forces on the body (N, 3) from the background data in bg's window, for the body in
  /// its current position.
  virtual void bodyForce(Background& bg, const Body& body, std::vector<double>& node_force,
                         MethodStats& stats) = 0;
  /// The background's coupling force, nodal mass change and artificial fractions over bg's
  /// window, from the body's current state. `dt` is the background step the force acts over;
  /// `v_shift` (s) moves the body's half-step velocities in time by v_shift * a.
  virtual void backgroundForce(Background& bg, const Body& body, double dt, double v_shift,
                               MethodStats& stats) = 0;
  /// While the body's solver computes its stresses (its kinematics came early,
  /// docs/protocol.md §4.4): the work of the next backgroundForce(bg, body, ., v_shift) that
  /// needs only the body's kinematics, for its current positions, velocities and accelerations
  /// (its stress and density still the last state's). On the calling thread while
  /// `body_busy()` (polled between parts) is true, on the method's threads once it is false.
  /// backgroundForce() then uses what was done if the body's state, the window and v_shift are
  /// those foreseen (and does it anew otherwise: the results never depend on it). Returns
  /// false when nothing was done.
  /// Whether early() can do work for this background (the daemon asks the body for its early
  /// kinematics only then: an unused early DATA is a message per step for nothing).
  virtual bool earlyUseful(const Background& bg) const {
    (void)bg;
    return false;
  }
  virtual bool early(Background& bg, const Body& body, double v_shift,
                     const std::function<bool()>& body_busy) {
    (void)bg, (void)body, (void)v_shift, (void)body_busy;
    return false;
  }
  /// A call (or parallel()) is coming soon: wake any threads of the method's own
  /// (coupling.threads), so that the daemon's work before it hides their wake-up; `soon` false:
  /// none is (the threads sleep again, e.g. before the solvers run).
  virtual void prepare(bool soon = true) { (void)soon; }
  /// f(part, parts) for every part on the method's threads (the daemon's own parallel work,
  /// e.g. the STEP's gathers); f must not throw.
  virtual void parallel(const std::function<void(int, int)>& f) { f(0, 1); }
  /// The phases' wall times so far (none for a method without them).
  virtual PhaseTimes phaseTimes() const { return {}; }
};

/// The method the scene names (coupling.method). Throws SceneError for an unknown one.
std::unique_ptr<Method> makeMethod(const scene::Scene& scene);

std::unique_ptr<Method> makeMifem(const scene::Scene& scene);

}  // namespace celeris::coupler
