// Throughput of celeris-euler on a 3D hydro problem: ns per cell per step and bytes per cell,
// against a memory-bandwidth floor measured in the same run.
//
//   bench_euler [--cells N] [--steps S]           (run with mpirun -np R for R cores)
//
// The problem: an ideal-gas blast (a hot sphere) in a closed N^3 box, every cell active
// (pure hydro: no strength, no void). The floor: a stream-like loop that moves, per cell and
// step, the bytes the step's kernels read and write (counted below from the kernels' arrays)
// through arrays of the same size as the solver's; "x of floor" is solver time / floor time.
#include <mpi.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "core/log.hpp"
#include "core/scene.hpp"
#include "solvers/euler/solver.hpp"

using namespace celeris;
using Clock = std::chrono::steady_clock;

namespace {

double seconds(Clock::time_point a) {
  return std::chrono::duration<double>(Clock::now() - a).count();
}

/// Array passes (one double read or written per padded entry, from or to memory) of one step,
/// from the kernels of the default (tensor viscosity) path: EOS 4, viscosity with the time step
/// 11 (divergence 4, coefficient and time step 7), nodal mass 2, predictor 8, accelerate 10
/// (v_old -> v_new, no copy), corrector 12, volume fluxes 9, per sweep (pre-volume 4, face fluxes
/// 6, cell update with the post-sweep mass 9, node mass 2, dual flux 1, momentum fluxes 3, node
/// update 5) x 3, DeBar 11. The momentum remap runs one plane of nodes at a time: its dual and
/// momentum fluxes stay in plane buffers, and the node update reads the plane's nodal masses and
/// velocities from cache, so those are not counted (before: 218 passes, with dt 7, post mass 4
/// and the momentum remap's 26 per sweep as full-array passes).
constexpr int kPassesPerStep = 4 + 11 + 2 + 8 + 10 + 12 + 9 + 3 * (4 + 6 + 9 + 2 + 1 + 3 + 5) + 11;

/// The same traffic as a triad a = b + s c over arrays of `n` doubles: 3 passes per sweep.
double floorSeconds(long n, int passes, int repeats) {
  std::vector<double> a(n, 1.0), b(n, 2.0), c(n, 3.0);
  const int sweeps = passes / 3;
  double best      = 1e300;
  for (int r = 0; r < repeats; ++r) {
    MPI_Barrier(MPI_COMM_WORLD);
    const auto t0 = Clock::now();
    for (int s = 0; s < sweeps; ++s) {
      double* __restrict pa       = a.data();
      const double* __restrict pb = b.data();
      const double* __restrict pc = c.data();
      const double k              = 1.0 + 1e-9 * s;
      for (long i = 0; i < n; ++i) pa[i] = pb[i] + k * pc[i];
      std::swap(a, b);
    }
    MPI_Barrier(MPI_COMM_WORLD);
    best = std::min(best, seconds(t0));
  }
  if (a[n / 2] == 42.0) std::puts("");  // keep the loop
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  log::setIdentity("bench", rank);
  int n = 96, steps = 10;
  for (int i = 1; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--cells")) n = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--steps")) steps = std::atoi(argv[i + 1]);
  }
  const std::string text = strf(
      "scene: {name: bench, end_time: 1.0}\n"
      "euler:\n"
      "  ranks: %d\n"
      "  grid: {lower: [0, 0, 0], upper: [1, 1, 1], cells: [%d, %d, %d]}\n"
      "  materials: {gas: {eos: {type: ideal-gas, gamma: 1.4}}}\n"
      "  regions:\n"
      "    - {material: gas, box: {lower: [0, 0, 0], upper: [1, 1, 1]}, density: 1.0, pressure: 0.1}\n"
      "    - {material: gas, sphere: {center: [0.5, 0.5, 0.5], radius: 0.3}, density: 1.0, pressure: 1.0,\n"
      "       velocity: [0.1, 0.05, 0.02]}\n",
      size, n, n, n);
  const scene::Scene sc = scene::loadText(text, "bench");
  {
  euler::Solver solver(sc, MPI_COMM_WORLD);
  for (int s = 0; s < 2; ++s) solver.step(solver.stableDt());  // warm up
  const euler::Timing before = solver.timing();
  MPI_Barrier(MPI_COMM_WORLD);
  const auto t0 = Clock::now();
  for (int s = 0; s < steps; ++s) solver.step(solver.stableDt());
  MPI_Barrier(MPI_COMM_WORLD);
  const double wall = seconds(t0);
  const euler::Timing& tm = solver.timing();
  const double cells      = double(n) * n * n;
  const double ns         = 1e9 * wall / (cells * steps);
  const long entries      = solver.layout().size;
  const double fl         = floorSeconds(entries, kPassesPerStep, 3);
  const double owned      = double(solver.layout().n[0]) * solver.layout().n[1] * solver.layout().n[2];
  const double ns_floor   = 1e9 * fl / (owned);  // per owned cell of this rank, one step
  double floor_max        = ns_floor;
  MPI_Allreduce(&ns_floor, &floor_max, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  // the floor of the whole run: every rank streams its own share at the same time
  const double floor_run = floor_max * owned / cells * (cells / owned) / size;
  if (rank == 0) {
    const double per = 1e9 / (cells * steps);
    std::printf("celeris-euler benchmark: %d^3 cells, %d steps, %d rank(s) (process grid %d x %d x %d)\n",
                n, steps, size, solver.processGrid()[0], solver.processGrid()[1],
                solver.processGrid()[2]);
    std::printf("  bytes per cell: %.0f (%.0f per padded entry x %.3f padded entries per owned cell)\n",
                solver.bytesPerCell(), solver.bytesPerEntry(), solver.bytesPerCell() / solver.bytesPerEntry());
    std::printf("  time per cell per step: %.1f ns\n", ns);
    std::printf("    eos %.1f  viscosity (with the local dt) %.1f  dt (reduction) %.1f  lagrange %.1f  "
                "remap %.1f  halo %.1f ns\n",
                (tm.eos - before.eos) * per, (tm.viscosity - before.viscosity) * per,
                (tm.dt - before.dt) * per, (tm.lagrange - before.lagrange) * per,
                (tm.remap - before.remap) * per, (tm.halo - before.halo) * per);
    std::printf("  bandwidth floor (stream triad over the step's %d array passes, %.0f B/cell): "
                "%.1f ns per cell per step\n", kPassesPerStep, 8.0 * kPassesPerStep, floor_run);
    std::printf("  ratio: %.2f x of the bandwidth floor\n", ns / floor_run);
    std::printf("  targets on the reference machine: <= 250 ns (1 core), <= 130 ns (2 cores); "
                "CloverLeaf3D 252 / 128-137 ns\n");
  }
  }
  MPI_Finalize();
  return 0;
}
