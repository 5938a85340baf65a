// Schema and conversion of the `coupling:` and `reference:` sections.
#include "core/scene_coupling.hpp"

#include "core/scene_common.hpp"

namespace celeris::scene {

using namespace schema;

SpecPtr couplingSpec() {
  static const SpecPtr spec = map({
      opt("method", oneOf({"mifem"}), "mifem", "coupling method (DESIGN §3)"),
      opt("scheme", oneOf({"css", "css-offset"}), "css-offset",
          "staggered time stepping: conventional, or with a half-step temporal offset (§4)"),
      opt("dt_safety", realRange(0.0, 1.0, true), "0.5",
          "coupled step = dt_safety x min(stable steps of the solvers)"),
      opt("subcycles", integer(0, 1000), "1",
          "Lagrangian substeps per coupled step; 0 picks the number from the stable steps"),
      opt("samples", integer(1, 8), "2",
          "k: each Lagrangian element is sampled at k^3 points for the indicator and force"),
      opt("quadrature", oneOf({"cell", "sample"}), "cell",
          "mIFEM force integral: per background cell with its one-point rule on the body's "
          "deposit (cell), or at the k^3 sample points (sample)"),
      opt("artificial_stress", oneOf({"cancel", "exclude"}), "cancel",
          "the background's own stress in the artificial domain: cancelled by the coupling "
          "force as DESIGN §3 writes it (cancel), or, in the covered cells whose 6 face "
          "neighbours are covered too, left out of the background's nodal forces, the coupler "
          "adding only the body's stress there (exclude: experimental, docs/stability.md)"),
      opt("interface_velocity", oneOf({"relax", "pin"}), "pin",
          "background velocity at the body's surface: relaxed towards the body's by the direct "
          "forcing of every covered cell, a fixed fraction per step (relax; first order in time "
          "at best), or set to the body's after each background step on and inside the surface, "
          "smoothly to half a cell outside, with the direct forcing only on the nodes so set "
          "(pin: second order with css-offset; docs/coupling.md, \"Interface velocity\")"),
      opt("transport", oneOf({"ipc", "tcp"}), "ipc",
          "ZeroMQ transport: ipc:// in the run directory, or tcp:// on 127.0.0.1"),
      opt("port", integer(0, 65535), "0", "tcp port; 0 picks a free one"),
      opt("bulk", oneOf({"auto", "shm", "zmq"}), "auto",
          "how the bulk arrays of each step travel: in a shared-memory segment per rank and "
          "direction, ZeroMQ carrying only the headers (shm; the processes must share the host), "
          "or in ZeroMQ frames (zmq); auto: shm with transport ipc, falling back to zmq when a "
          "segment cannot be set up, zmq with tcp (docs/protocol.md §7)"),
      opt("connect_timeout", positive(), "60.0", "s for every participant to register"),
      opt("heartbeat_interval", positive(), "0.25", "s between heartbeats"),
      opt("heartbeat_liveness", integer(2, 1000), "8",
          "heartbeats missed before a peer is declared dead"),
      opt("step_timeout", positive(), "600.0", "s a coupled step may wait for a participant"),
      opt("stabilization", oneOf({"none", "added-mass"}), "none",
          "added-mass: the wetted nodes of the body take the fluid's acoustic response to their "
          "own velocity change implicitly, m_a = Z_E A dt in the normal direction "
          "(docs/stability.md)"),
      opt("added_mass_factor", realRange(0.0, 10.0), "1.0",
          "added-mass stabilisation: m_a = factor x Z_E A dt"),
      opt("guard_energy_growth", nonNegative(), "0.5",
          "the daemon stops the run when the coupled system (both domains, real material, net of "
          "the boundary inflow) has gained more than this fraction of its largest mechanical "
          "energy so far, checked at output times: energy created by an unstable exchange (0: "
          "off; docs/stability.md)"),
      opt("threads", integer(0, 64), "0",
          "threads of the coupler's compute (sampling, deposit, traction, force), which runs "
          "while the solvers wait; 0: min(2, hardware threads). Results do not depend on it "
          "(docs/coupling.md, Performance)"),
      opt("scheduling", oneOf({"batch", "normal"}), "batch",
          "CPU scheduling policy the adapter gives a participant's calling thread and the "
          "adapter's own threads (Linux): batch (SCHED_BATCH, no privilege needed): a participant "
          "woken by the coupler's message does not preempt the coupler before it has sent the "
          "other ranks theirs; normal: the policy is left as it is (docs/coupling.md, \"Waking "
          "the ranks\")"),
  });
  return spec;
}

CouplingSpec couplingFrom(const YAML::Node& n) {
  CouplingSpec c;
  c.method             = n["method"].as<std::string>();
  c.scheme             = n["scheme"].as<std::string>();
  c.dt_safety          = n["dt_safety"].as<double>();
  c.subcycles          = n["subcycles"].as<int>();
  c.samples            = n["samples"].as<int>();
  c.quadrature         = n["quadrature"].as<std::string>();
  c.artificial_stress  = n["artificial_stress"].as<std::string>();
  c.interface_velocity = n["interface_velocity"].as<std::string>();
  c.transport          = n["transport"].as<std::string>();
  c.port               = n["port"].as<int>();
  c.bulk               = n["bulk"].as<std::string>();
  c.connect_timeout    = n["connect_timeout"].as<double>();
  c.heartbeat_interval = n["heartbeat_interval"].as<double>();
  c.heartbeat_liveness = n["heartbeat_liveness"].as<int>();
  c.step_timeout       = n["step_timeout"].as<double>();
  c.stabilization      = n["stabilization"].as<std::string>();
  c.added_mass_factor  = n["added_mass_factor"].as<double>();
  c.guard_energy_growth = n["guard_energy_growth"].as<double>();
  c.threads            = n["threads"].as<int>();
  c.scheduling         = n["scheduling"].as<std::string>();
  return c;
}

SpecPtr referenceSpec() {
  static const SpecPtr spec = [] {
    auto common = [] {
      return std::vector<Field>{
          opt("fields", list(oneOf({"density", "pressure", "velocity", "energy", "stress"}), 1), "",
              "fields compared (default: those the reference has)"),
          opt("box", detail::boxSpec(), "", "compare only inside this box (default: everywhere)")};
    };
    auto withCentre = [](std::vector<Field> fields) {
      fields.push_back(opt("geometry", oneOf({"planar", "cylindrical", "spherical"}), "",
                           "symmetry of the solution (default: from the directions of the grid "
                           "with more than one cell)"));
      fields.push_back(opt("center", detail::vec3Spec(), "",
                           "centre (point, axis or plane) of the solution, m (default: sedov the "
                           "centre of the energy region, noh the lower corner of the grid)"));
      return fields;
    };
    return variant(
        "kind",
        {{"riemann-exact", map(common()),
          "exact ideal-gas Riemann solution (Toro ch. 4); states from the first two regions"},
         {"linear-acoustic-riemann", map(common()),
          "linear acoustics: a jump dp splits into two waves of dp/2 at +-c0"},
         {"acoustic-slab", map(common()),
          "plane wave through a slab: T = 2 Z2 / (Z1 + Z2), R = (Z2 - Z1) / (Z1 + Z2)"},
         {"sedov", map(withCentre(common())),
          "Sedov-Taylor point blast similarity solution; E from the region with total_energy"},
         {"noh", map(withCentre(common())),
          "Noh's implosion: an ideal gas streaming at |velocity| of the first region towards the "
          "centre"},
         {"elastic-bar", map(common()),
          "uniaxial-strain elastic wave from a velocity boundary: speed c_L, stress -rho c_L V"}});
  }();
  return spec;
}

ReferenceSpec referenceFrom(const YAML::Node& n) {
  ReferenceSpec r;
  r.kind = n["kind"].as<std::string>();
  if (n["fields"]) {
    for (const auto& f : n["fields"]) r.fields.push_back(f.as<std::string>());
  }
  if (n["box"]) {
    r.has_box   = true;
    r.box.lower = detail::vec3(n["box"]["lower"]);
    r.box.upper = detail::vec3(n["box"]["upper"]);
  }
  if (n["geometry"]) r.geometry = n["geometry"].as<std::string>();
  if (n["center"]) {
    r.has_center = true;
    r.center     = detail::vec3(n["center"]);
  }
  return r;
}

}  // namespace celeris::scene
