// celeris-euler in a coupled run (a scene with coupling:): the solver library driven through its
// coupling hook (coupling_hook.hpp) by libceleris_adapter. The coupler owns the clock: each step
// reads the coupling force, mass change and artificial fraction (and, with
// coupling.interface_velocity: pin, the interface velocity), steps with the coupler's dt and
// answers with the stress, density and velocity (and, when asked, its conservation totals).
// Written by the coupling (issue 5); the solver code itself is untouched.
#include <mpi.h>

#include <chrono>
#include <cmath>
#include <vector>

#include "celeris/participant.hpp"
#include "core/app.hpp"
#include "core/error.hpp"
#include "core/json.hpp"
#include "core/log.hpp"
#include "solvers/coupled_loop.hpp"
#include "solvers/euler/output.hpp"
#include "solvers/euler/solver.hpp"

namespace celeris::euler {

int runCoupled(const scene::Scene& scene, const app::Args& args) {
  using Clock = std::chrono::steady_clock;
  const auto wall = Clock::now();
  // The coupler owns the clock and limits the growth of the coupled step itself (10 % a step):
  // the solver reports its plain CFL step. Its own growth limit, applied to the coupler's last
  // step, would shrink the step geometrically whenever coupling.dt_safety * euler.dt_growth < 1
  // (dt_safety 0.0125 with dt_growth 10: t = 1.3e-9 s after 332 steps, docs/coupling.md).
  scene::Scene solver_scene = scene;
  solver_scene.euler->dt_growth = INFINITY;
  Solver solver(solver_scene, MPI_COMM_WORLD);
  solver.enableArtificialFraction();
  solver.excludeArtificialStress(scene.coupling->artificial_stress == "exclude");
  Output out(solver, scene, args.out_dir);
  const LocalBlock b = solver.localBlock();
  const long nc = b.cellCount(), nn = b.nodeCount();
  std::vector<double> stress(6 * nc), density(nc), velocity(3 * nn), mass(nn), energy,
      force(3 * nn), dmass(nn), alpha(nc, 0.0), totals(11, 0.0);
  const bool pin = scene.coupling->interface_velocity == "pin";
  std::vector<double> pin_w(pin ? nn : 0), pin_v(pin ? 3 * nn : 0);
  solver.setArtificialFraction(alpha.data());
  const Totals start = solver.totals();

  auto refresh = [&](bool with_totals) {
    solver.cellStress(stress.data());
    solver.cellDensity(density.data());
    solver.nodeVelocity(velocity.data());
    solver.nodeMass(mass.data());
    solver.cellField("energy", energy);
    if (with_totals) {
      const Totals t = solver.totals(true);
      const Ledger l = solver.ledgerTotal();
      totals = {t.mass,       t.momentum[0], t.momentum[1], t.momentum[2], t.internal, t.kinetic,
                l.mass,       l.momentum[0], l.momentum[1], l.momentum[2], l.energy};
    }
  };

  Participant p("euler", scene, solver.rank(), solver.size(), args.option("--endpoint"));
  p.setGrid({b.cell_lo[0], b.cell_lo[1], b.cell_lo[2]}, {b.cell_hi[0], b.cell_hi[1], b.cell_hi[2]});
  const double dt0 = solver.stableDt();
  refresh(true);
  auto writeAll = [&] {
    p.writeData("cell_stress", stress);
    p.writeData("cell_density", density);
    p.writeData("node_velocity", velocity);
    p.writeData("cell_energy", energy);
    p.writeData("node_mass", mass);
    p.writeData("totals", totals);
  };
  p.setStableTimeStep(dt0);
  writeAll();

  int snapshot       = 0;
  double output_time = out.write(solver, snapshot++);
  const double every = scene.output.every, t_end = scene.info.end_time;
  double next_out    = every;
  double solve_time  = 0;
  const CoupledLoopEnd end = runCoupledLoop(p, "euler", [&] {
    p.initialize();
    while (p.ongoing()) {
      p.readData("node_force", force);
      p.readData("node_mass_increment", dmass);
      p.readData("cell_artificial_fraction", alpha);
      solver.setExternalNodalForce(force.data());
      solver.setExternalNodalMass(dmass.data());
      solver.setArtificialFraction(alpha.data());
      if (pin) {
        p.readData("node_pin_weight", pin_w);
        p.readData("node_pin_velocity", pin_v);
        solver.setInterfaceVelocity(pin_w.data(), pin_v.data());
      }
      const double dt = p.timeStep();
      const auto t0   = Clock::now();
      solver.step(dt);
      const double next_dt = solver.stableDt();
      refresh(p.needsTotals());
      solve_time += std::chrono::duration<double>(Clock::now() - t0).count();
      log::setStep(solver.steps());
      if (solver.time() >= next_out * (1 - 1e-12) || solver.time() >= t_end * (1 - 1e-12)) {
        output_time += out.write(solver, snapshot++);
        while (next_out <= solver.time() * (1 + 1e-12)) next_out += every;
        log::info("t = %.4g s, step %ld: snapshot %d; stable dt = %.4g s limited by %s",
                  solver.time(), solver.steps(), snapshot - 1, next_dt,
                  solver.limiterText().c_str());
      }
      p.setStableTimeStep(next_dt);
      writeAll();
      p.advance(dt);
    }
    p.finalize();
  });
  const std::string& status = end.status;
  const std::string& reason = end.reason;
  const Totals end_real = solver.totals(true);
  if (solver.rank() == 0) {
    Json s           = Json::object();
    s["status"]      = status;
    if (!reason.empty()) s["reason"] = reason;
    s["steps"]       = solver.steps();
    s["t_end"]       = solver.time();
    s["wall_time_s"] = std::chrono::duration<double>(Clock::now() - wall).count();
    Json t           = Json::object();
    t["solve_s"]     = solve_time;
    t["output_s"]    = output_time;
    s["timing"]      = t;
    Json c           = Json::object();
    c["mass_start"]  = start.mass;
    c["real_material_mass_end"]   = end_real.mass;
    c["real_material_energy_end"] = end_real.energy();
    s["conservation"] = c;
    s["coupled"]      = true;
    s["snapshots"]    = snapshot;
    writeFileAtomic(app::summaryPath(args, "euler"), s.dump() + "\n");
  }
  return status == "ok" ? 0 : 1;
}

}  // namespace celeris::euler
