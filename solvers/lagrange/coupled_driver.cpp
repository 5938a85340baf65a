// celeris-lagrange in a coupled run (a scene with coupling:): the solver library driven through
// its coupling hook (coupling_hook.hpp) by libceleris_adapter. The coupler owns the clock: each
// step reads the traction forces, steps with the coupler's dt and answers with the body's state;
// a surface changed by erosion is sent again. Written by the coupling (issue 5); the solver code
// itself is untouched.
//
// Several MPI ranks (lagrange.ranks): the solver's own partition (solver.hpp, Partition): every
// rank holds all nodes and owns a contiguous range of elements. Every rank registers with the
// coupler with all nodes, rank 0 owning them all (their state is identical on every rank), and
// its own elements; rank 0 sends the whole boundary surface. The coupler sends the traction to
// rank 0's nodes (zeros to the others'), and the ranks sum it (MPI_Allreduce), so that every
// rank integrates the same external forces. Element stress and density are gathered with
// syncElementState() after each step (8 E doubles; each rank sends its own elements).
#include <mpi.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <vector>

#include "celeris/participant.hpp"
#include "core/app.hpp"
#include "core/error.hpp"
#include "core/json.hpp"
#include "core/log.hpp"
#include "solvers/coupled_loop.hpp"
#include "solvers/lagrange/coupling_hook.hpp"
#include "solvers/lagrange/mesh.hpp"
#include "solvers/lagrange/output.hpp"
#include "solvers/lagrange/solver.hpp"

namespace celeris::lagrange {

int runCoupled(const scene::Scene& sc, const app::Args& args) {
  using Clock = std::chrono::steady_clock;
  const auto wall = Clock::now();
  const scene::LagrangeSpec& spec = *sc.lagrange;
  Partition part;
  MPI_Comm_rank(MPI_COMM_WORLD, &part.rank);
  MPI_Comm_size(MPI_COMM_WORLD, &part.size);
  log::setIdentity("lagrange", part.rank);
  if (spec.ranks != part.size) {
    throw SceneError(strf("%s: lagrange.ranks = %d, but celeris-lagrange was started on %d MPI "
                          "process(es); start it with mpirun -np %d (./celeris run does)",
                          sc.file.c_str(), spec.ranks, part.size, spec.ranks));
  }
  part.sum = [](double* v, size_t n) {
    MPI_Allreduce(MPI_IN_PLACE, v, static_cast<int>(n), MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  };
  part.min = [](double* v, size_t n) {
    MPI_Allreduce(MPI_IN_PLACE, v, static_cast<int>(n), MPI_DOUBLE, MPI_MIN, MPI_COMM_WORLD);
  };
  const bool root = part.rank == 0, several = part.size > 1;
  Solver solver(spec, buildMesh(spec.mesh), part);
  SolverHook hook(solver);
  const size_t N = hook.numNodes();
  const size_t e0 = solver.ownedBegin(), e1 = solver.ownedEnd(), E = e1 - e0;  // own elements

  std::vector<int64_t> node_id(N), hex8(8 * E), elem_id(E), faces;
  std::vector<uint8_t> owned(N, root ? 1 : 0), alive(E, 1);
  std::iota(node_id.begin(), node_id.end(), 0);
  std::iota(elem_id.begin(), elem_id.end(), static_cast<int64_t>(e0));
  std::vector<int32_t> all_nodes(N);
  std::iota(all_nodes.begin(), all_nodes.end(), 0);
  for (size_t i = 0; i < 8 * E; ++i) hex8[i] = hook.connectivity()[8 * e0 + i];
  auto surface = [&] {
    if (root) faces.assign(hook.surfaceQuads(), hook.surfaceQuads() + 4 * hook.surfaceFaces());
    const uint8_t* failed = hook.elementFailed();
    for (size_t e = 0; e < E; ++e) alive[e] = (failed && failed[e0 + e] && spec.erosion) ? 0 : 1;
  };
  surface();
  uint64_t known_version = hook.surfaceVersion();
  long sent_version      = 1;

  std::vector<double> density(E), stress(6 * E), force(3 * N), totals(6);
  // added-mass stabilisation (coupling.stabilization, docs/stability.md): m_a and n per node
  const bool added_mass = sc.coupling && sc.coupling->stabilization == "added-mass";
  std::vector<double> node_added_mass(added_mass ? N : 0), node_normal(added_mass ? 3 * N : 0);
  auto refresh = [&](bool with_totals) {
    solver.syncElementState();  // collective; no-op on one rank
    for (size_t e = 0; e < E; ++e) density[e] = hook.elementDensity(e0 + e);
    std::copy(hook.elementStress() + 6 * e0, hook.elementStress() + 6 * e1, stress.begin());
    if (with_totals) {
      double pm[3];
      solver.momentum(pm);
      const Energies en = solver.energies();
      totals = {solver.totalMass(), pm[0], pm[1], pm[2], en.kinetic,
                en.internal + en.hourglass + en.eroded};
    }
  };

  Participant p("lagrange", sc, part.rank, part.size, args.option("--endpoint"));
  p.setMesh(node_id, owned, hex8, elem_id);
  p.setEarlyKinematics();  // the node pass's results go while the element pass runs
  p.setSurface(faces, sent_version);
  auto writeAll = [&] {
    p.writeData("node_position", {hook.position(), 3 * N});
    p.writeData("node_velocity", {hook.velocity(), 3 * N});
    p.writeData("node_acceleration", {hook.acceleration(), 3 * N});
    p.writeData("element_stress", stress);
    p.writeData("element_density", density);
    p.writeData("node_mass", {hook.nodalMass(), N});
    p.writeData("totals", totals);
  };
  refresh(true);
  p.setStableTimeStep(hook.stableDt());
  writeAll();

  std::unique_ptr<Output> out;  // rank 0 writes (element fields gathered by refresh())
  if (root) out = std::make_unique<Output>(args.out_dir, solver, sc.output);
  if (out) out->snapshot(solver);
  const double every = sc.output.every, t_end = sc.info.end_time;
  double next_out    = every;
  double solve_time  = 0;
  const CoupledLoopEnd end = runCoupledLoop(p, "lagrange", [&] {
    p.initialize();
    while (p.ongoing()) {
      p.readData("node_force", force);
      if (several) part.sum(force.data(), force.size());  // rank 0's traction on every rank
      hook.setExternalForces(all_nodes.data(), force.data(), N);
      if (added_mass) {
        p.readData("node_added_mass", node_added_mass);
        p.readData("node_normal", node_normal);
        hook.setNormalAddedMass(node_added_mass.data(), node_normal.data(), N);
      }
      const double dt = p.timeStep();
      const auto t0   = Clock::now();
      const std::span<const double> x3(hook.position(), 3 * N), v3(hook.velocity(), 3 * N),
          a3(hook.acceleration(), 3 * N);
      hook.step(dt, [&] { p.sendKinematics(x3, v3, a3); });
      refresh(p.needsTotals());
      solve_time += std::chrono::duration<double>(Clock::now() - t0).count();
      log::setStep(solver.steps());
      if (hook.surfaceVersion() != known_version) {
        known_version = hook.surfaceVersion();
        surface();
        p.setSurface(faces, ++sent_version);
        p.setElementAlive(alive);
        log::info("erosion changed the surface: %zu faces", faces.size() / 4);
      }
      if (hook.time() >= next_out * (1 - 1e-12) || hook.time() >= t_end * (1 - 1e-12)) {
        if (out) out->snapshot(solver);
        while (next_out <= hook.time() * (1 + 1e-12)) next_out += every;
      }
      p.setStableTimeStep(hook.stableDt());
      writeAll();
      p.advance(dt);
    }
    p.finalize();
  });
  const std::string& status = end.status;
  const std::string& reason = end.reason;
  if (out && out->lastTime() < hook.time()) out->snapshot(solver);
  if (out) out->close();
  Json s           = Json::object();
  s["status"]      = status;
  if (!reason.empty()) s["reason"] = reason;
  s["steps"]       = solver.steps();
  s["t_end"]       = hook.time();
  s["wall_time_s"] = std::chrono::duration<double>(Clock::now() - wall).count();
  Json t           = Json::object();
  t["solve_s"]     = solve_time;
  t["element_s"]   = solver.wallElement();
  t["node_s"]      = solver.wallNode();
  s["timing"]      = t;
  const Energies en = solver.energies();
  Json c           = Json::object();
  c["mass"]        = solver.totalMass();
  c["kinetic"]     = en.kinetic;
  c["internal"]    = en.internal + en.hourglass + en.eroded;
  c["external_work"] = en.external_work;
  c["balance_error"] = en.balanceError();
  s["conservation"] = c;
  s["coupled"]      = true;
  s["ranks"]       = part.size;
  if (root) writeFileAtomic(app::summaryPath(args, "lagrange"), s.dump() + "\n");
  return status == "ok" ? 0 : 1;
}

}  // namespace celeris::lagrange
