// celeris-euler in a coupled run (a scene with coupling:): the solver library driven through its
// coupling hook (coupling_hook.hpp) by libceleris_adapter. The coupler owns the clock: each step
// reads the coupling force, mass change and artificial fraction (and, with
// coupling.interface_velocity: pin, the interface velocity), steps with the coupler's dt and
// answers with the stress, density and velocity (and, when asked, its conservation totals).
// Written by the coupling (issue 5); the solver code itself is untouched.
#include <mpi.h>

#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdlib>
#include <cstring>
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

  // the conservation arrays and totals (docs/protocol.md §4.3), on the steps that send them
  auto refreshTotals = [&] {
    solver.nodeMass(mass.data());
    solver.cellField("energy", energy);
    const Totals t = solver.totals(true);
    const Ledger l = solver.ledgerTotal();
    totals = {t.mass,       t.momentum[0], t.momentum[1], t.momentum[2], t.internal, t.kinetic,
              l.mass,       l.momentum[0], l.momentum[1], l.momentum[2], l.energy};
  };
  // the initial state, whole block (the coupler's data request inside initialize())
  auto refresh = [&] {
    solver.cellStress(stress.data());
    solver.cellDensity(density.data());
    solver.nodeVelocity(velocity.data());
    refreshTotals();
  };

  Participant p("euler", scene, solver.rank(), solver.size(), args.option("--endpoint"));
  p.setGrid({b.cell_lo[0], b.cell_lo[1], b.cell_lo[2]}, {b.cell_hi[0], b.cell_hi[1], b.cell_hi[2]});
  // CELERIS_EULER_REPLY=gather: the way before 2026-12-17, for comparisons -- every step the
  // whole block's arrays copied for writeData() and the adapter gathering the reply window from
  // them, the stress always with 6 components
  const char* reply_env = std::getenv("CELERIS_EULER_REPLY");
  const bool gather     = reply_env && std::strcmp(reply_env, "gather") == 0;
  // without strength or tensor viscosity the stress is -(p + q_d) on the diagonal, its shear 0
  // by construction: the DATA carries 3 components per cell instead of 6 (docs/protocol.md)
  if (solver.diagonalStress() && !gather) p.setDiagonalStress();
  if (pin) p.setInterfaceVelocityImposed();  // Solver::lagrangeStep(): v = target at weight 1
  const double dt0 = solver.stableDt();
  refresh();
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
  // Each step the solver writes the coupler's reply window straight into the DATA's arrays (in
  // the shared segment): no block-sized copies, no gather at advance(). Local boxes of the
  // reply's global ranges.
  auto local = [](const std::array<long, 6>& g, const std::array<int, 3>& lo) {
    Range3 r;
    for (int d = 0; d < 3; ++d) {
      r.lo[d] = static_cast<int>(g[d] - lo[d]);
      r.hi[d] = static_cast<int>(g[3 + d] - lo[d]);
    }
    return r;
  };
  // s, the reply's arrays filled (the Euler side's part of the exchange): wall, and this
  // thread's CPU time (the same without the load's preemptions)
  double reply_time = 0, reply_cpu = 0;
  auto cpuNow = [] {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  };
  auto fillReply = [&] {
    const auto t0 = Clock::now();
    const double c0 = cpuNow();
    if (gather) {
      solver.cellStress(stress.data());
      solver.cellDensity(density.data());
      solver.nodeVelocity(velocity.data());
      solver.nodeMass(mass.data());
      solver.cellField("energy", energy);
      reply_time += std::chrono::duration<double>(Clock::now() - t0).count();
      reply_cpu += cpuNow() - c0;
      if (p.needsTotals()) refreshTotals();
      writeAll();
      return;
    }
    const Range3 rc = local(p.replyCells(), b.cell_lo), rn = local(p.replyNodes(), b.node_lo);
    if (p.diagonalStress()) {
      const auto s = p.replyData("cell_stress_diagonal");
      if (!s.empty()) solver.cellStressDiagonal(s.data(), rc);
    } else {
      const auto s = p.replyData("cell_stress");
      if (!s.empty()) solver.cellStress(s.data(), rc);
    }
    const auto d = p.replyData("cell_density");
    if (!d.empty()) solver.cellDensity(d.data(), rc);
    const auto v = p.replyData("node_velocity");
    if (!v.empty()) solver.nodeVelocity(v.data(), rn);
    reply_time += std::chrono::duration<double>(Clock::now() - t0).count();
    reply_cpu += cpuNow() - c0;
    if (p.needsTotals()) {
      // whole block (the coupler asks for it on totals steps), rarely: through writeData
      refreshTotals();
      p.writeData("cell_energy", energy);
      p.writeData("node_mass", mass);
      p.writeData("totals", totals);
    }
  };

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
      solve_time += std::chrono::duration<double>(Clock::now() - t0).count();
      fillReply();
      log::setStep(solver.steps());
      if (solver.time() >= next_out * (1 - 1e-12) || solver.time() >= t_end * (1 - 1e-12)) {
        output_time += out.write(solver, snapshot++);
        while (next_out <= solver.time() * (1 + 1e-12)) next_out += every;
        log::info("t = %.4g s, step %ld: snapshot %d; stable dt = %.4g s limited by %s",
                  solver.time(), solver.steps(), snapshot - 1, next_dt,
                  solver.limiterText().c_str());
      }
      p.setStableTimeStep(next_dt);
      p.advance(dt);
    }
    p.finalize();
  });
  const double per = solver.steps() > 0 ? 1e6 / static_cast<double>(solver.steps()) : 0.0;
  log::info("rank %d: the DATA's arrays filled (%s) in %.3f s over %ld steps (%.1f us a step, "
            "%.1f us of CPU; totals apart)",
            solver.rank(), gather ? "gather: whole block copied" : "in place", reply_time,
            solver.steps(), per * reply_time, per * reply_cpu);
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
