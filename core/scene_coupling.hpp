// The `coupling:` section (how the daemon couples the solvers) and the `reference:` section (what
// the report compares the result with).
#pragma once

#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

#include "core/schema.hpp"
#include "core/scene_types.hpp"

namespace celeris::scene {

struct CouplingSpec {
  std::string method = "mifem";  ///< mifem (later: penalty)
  std::string scheme = "css-offset";  ///< css | css-offset
  double dt_safety   = 0.5;
  int subcycles      = 1;   ///< Lagrangian substeps per coupled step; 0: automatic
  int samples        = 2;   ///< k: k^3 sample points per Lagrangian element for the indicator
  std::string quadrature = "cell";  ///< cell | sample: how the mIFEM force integral is evaluated
  std::string artificial_stress = "cancel";  ///< cancel | exclude (docs/coupling.md)
  /// relax | pin: the background's velocity at the body's surface (docs/coupling.md,
  /// "Interface velocity")
  std::string interface_velocity = "relax";
  std::string transport = "ipc";  ///< ipc | tcp
  int port              = 0;      ///< tcp port on 127.0.0.1; 0: any free port
  std::string bulk      = "auto"; ///< auto | shm | zmq: bulk arrays by shared memory or frames
  double connect_timeout = 60.0;  ///< s, for every participant to register
  double heartbeat_interval = 0.25;  ///< s
  int heartbeat_liveness    = 8;     ///< missed heartbeats before a peer is declared dead
  double step_timeout       = 600.0;  ///< s, the longest a coupled step may wait for data
  std::string stabilization = "none";  ///< none | added-mass (docs/stability.md)
  double added_mass_factor  = 1.0;     ///< m_a = factor Z_E A dt on the wetted nodes
  double guard_energy_growth = 0.5;  ///< daemon guard: energy gained / largest mechanical energy
  int threads = 0;  ///< the coupler's compute threads; 0: min(2, hardware threads)
  std::string scheduling = "batch";  ///< batch | normal: the participants' CPU policy (Linux)
};

struct ReferenceSpec {
  std::string kind;
  std::vector<std::string> fields;
  bool has_box = false;
  Box box;  ///< compare only inside this box (default: the whole domain)
  std::string geometry;     ///< sedov, noh: planar | cylindrical | spherical ("" = from the grid)
  bool has_center = false;
  Vec3 center{};            ///< sedov, noh: centre of the solution, m
};

schema::SpecPtr couplingSpec();
CouplingSpec couplingFrom(const YAML::Node& resolved);
schema::SpecPtr referenceSpec();
ReferenceSpec referenceFrom(const YAML::Node& resolved);

}  // namespace celeris::scene
