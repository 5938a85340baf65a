// celeris::euler::Solver as a library: the coupling hook (coupling_hook.hpp), conservation with
// external forces and with void, guards. The solver runs as an MPI singleton.
#include <gtest/gtest.h>
#include <mpi.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/log.hpp"
#include "core/scene.hpp"
#include "solvers/euler/solver.hpp"

using namespace celeris;
using namespace celeris::euler;

namespace {

class MpiEnvironment : public ::testing::Environment {
public:
  void SetUp() override {
    int init = 0;
    MPI_Initialized(&init);
    if (!init) MPI_Init(nullptr, nullptr);
    log::setIdentity("euler-test", 0);
  }
  void TearDown() override { MPI_Finalize(); }
};
const auto* const kEnv = ::testing::AddGlobalTestEnvironment(new MpiEnvironment);

scene::Scene sceneOf(const std::string& euler, double end = 1.0) {
  return scene::loadText(strf("scene: {name: t, end_time: %g}\neuler:\n%s", end, euler.c_str()),
                         "test");
}

const char* kUniform =
    "  grid: {lower: [0, 0, 0], upper: [1, 0.5, 0.25], cells: [8, 4, 2]}\n"
    "  boundary: {x-: outflow, x+: outflow}\n"
    "  materials: {gas: {eos: {type: ideal-gas, gamma: 1.4}}}\n"
    "  regions:\n"
    "    - {material: gas, box: {lower: [0, 0, 0], upper: [1, 0.5, 0.25]}, density: 1.3, pressure: 2.0}\n";

}  // namespace

TEST(EulerHook, UniformForceAcceleratesAtForceOverMass) {
  Solver s(sceneOf(kUniform), MPI_COMM_WORLD);
  const LocalBlock b = s.localBlock();
  const long nn      = b.nodeCount();
  std::vector<double> m(nn), f(3 * nn), dm(nn), v(3 * nn);
  const double a[3] = {3.0, 0.0, 0.0};  // along x: tangential to the y and z walls
  s.nodeMass(m.data());
  for (long i = 0; i < nn; ++i) {
    for (int d = 0; d < 3; ++d) f[3 * i + d] = a[d] * m[i];
  }
  const double dt1 = s.stableDt();
  s.setExternalNodalForce(f.data());
  s.step(dt1);
  s.nodeVelocity(v.data());
  double worst = 0;
  long i = 0;
  for (int k = b.node_lo[2]; k < b.node_hi[2]; ++k) {
    for (int j = b.node_lo[1]; j < b.node_hi[1]; ++j) {
      for (int ii = b.node_lo[0]; ii < b.node_hi[0]; ++ii, ++i) {
        worst = std::max(worst, std::fabs(v[3 * i] - a[0] * dt1) / (a[0] * dt1));
        worst = std::max(worst, std::fabs(v[3 * i + 1]) + std::fabs(v[3 * i + 2]));
      }
    }
  }
  std::printf("one step with F = a M: max relative deviation of v from a dt: %.3g\n", worst);
  EXPECT_LT(worst, 1e-11);
  // the force held for one step only; then with the mass doubled the same force gives a/2
  const double dt2 = s.stableDt();
  s.step(dt2);
  std::vector<double> v2(3 * nn);
  s.nodeVelocity(v2.data());
  for (long n = 0; n < nn; ++n) EXPECT_NEAR(v2[3 * n], a[0] * dt1, 1e-12);
  s.nodeMass(m.data());
  for (long n = 0; n < nn; ++n) {
    dm[n] = m[n];
    for (int d = 0; d < 3; ++d) f[3 * n + d] = (d == 0 ? a[0] : 0.0) * m[n];
  }
  const double dt3 = s.stableDt();
  s.setExternalNodalForce(f.data());
  s.setExternalNodalMass(dm.data());
  s.step(dt3);
  s.nodeVelocity(v2.data());
  for (long n = 0; n < nn; ++n) {
    EXPECT_NEAR(v2[3 * n], a[0] * dt1 + 0.5 * a[0] * dt3, 1e-11 * a[0] * dt1);
  }
}

TEST(EulerHook, StressDensityBlockAndArtificialFraction) {
  Solver s(sceneOf(kUniform), MPI_COMM_WORLD);
  const LocalBlock b = s.localBlock();
  EXPECT_EQ(b.cell_hi[0] - b.cell_lo[0], 8);
  EXPECT_EQ(b.node_hi[2] - b.node_lo[2], 3);
  std::vector<double> sig(6 * b.cellCount()), rho(b.cellCount());
  s.cellStress(sig.data());
  s.cellDensity(rho.data());
  for (long c = 0; c < b.cellCount(); ++c) {
    EXPECT_NEAR(sig[6 * c], -2.0, 1e-12);  // -p at rest, no viscosity
    EXPECT_NEAR(sig[6 * c + 2], -2.0, 1e-12);
    EXPECT_EQ(sig[6 * c + 3], 0.0);
    EXPECT_NEAR(rho[c], 1.3, 1e-14);
  }
  EXPECT_FALSE(s.hasArtificialFraction());
  std::vector<double> alpha(b.cellCount(), 0.25);
  s.setArtificialFraction(alpha.data());
  const Totals all = s.totals(), real = s.totals(true);
  EXPECT_NEAR(real.mass / all.mass, 0.75, 1e-14);
  EXPECT_NEAR(real.internal / all.internal, 0.75, 1e-14);
  std::vector<double> out;
  ASSERT_TRUE(s.cellField("artificial_fraction", out));
  EXPECT_EQ(out[3], 0.25);
}

TEST(EulerHook, ClosedBoxBalancesTheWorkOfTheExternalForce) {
  Solver s(sceneOf("  grid: {lower: [0, 0, 0], upper: [1, 1, 1], cells: [10, 9, 8]}\n"
                   "  materials: {gas: {eos: {type: ideal-gas, gamma: 1.4}}}\n"
                   "  regions:\n"
                   "    - {material: gas, box: {lower: [0, 0, 0], upper: [1, 1, 1]}, density: 1.0, pressure: 1.0}\n"
                   "    - {material: gas, sphere: {center: [0.4, 0.5, 0.6], radius: 0.25}, density: 3.0, pressure: 5.0}\n"),
           MPI_COMM_WORLD);
  const LocalBlock b = s.localBlock();
  std::vector<double> f(3 * b.nodeCount()), dm(b.nodeCount());
  const Totals t0 = s.totals();
  for (int n = 0; n < 40; ++n) {
    long i = 0;
    for (int k = b.node_lo[2]; k < b.node_hi[2]; ++k) {
      for (int j = b.node_lo[1]; j < b.node_hi[1]; ++j) {
        for (int ii = b.node_lo[0]; ii < b.node_hi[0]; ++ii, ++i) {
          f[3 * i]     = 0.01 * std::sin(0.7 * ii + 0.3 * n);
          f[3 * i + 1] = 0.02 * std::cos(0.5 * j);
          f[3 * i + 2] = -0.01;
          dm[i]        = 0.001 * (1 + (ii + j + k) % 3);
        }
      }
    }
    s.setExternalNodalForce(f.data());
    s.setExternalNodalMass(dm.data());
    s.step(s.stableDt());
  }
  const Totals t1 = s.totals();
  const Ledger l  = s.ledgerTotal();
  const double err =
      std::fabs(t1.energy() - t0.energy() - l.energy - l.external_work) / t0.energy();
  std::printf("closed box with a hook force: external work %.6g J, boundary %.3g J, energy "
              "balance error %.3g, mass error %.3g\n",
              l.external_work, l.energy, err, std::fabs(t1.mass / t0.mass - 1));
  EXPECT_GT(std::fabs(l.external_work), 1e-6);
  EXPECT_LT(err, 1e-12);
  EXPECT_LT(std::fabs(t1.mass / t0.mass - 1), 1e-13);
}

TEST(EulerHook, ExcludedArtificialStressLeavesInteriorNodesUnloadedAndBalancesTheEnergy) {
  // coupling.artificial_stress = exclude: cells covered together with their 6 face neighbours
  // do not load their nodes; a node deep inside such cells keeps its velocity (no hook force
  // here), while the cells' energy takes the whole stress's work and the ledger books the
  // difference as external work.
  const std::string box =
      "  grid: {lower: [0, 0, 0], upper: [1, 1, 1], cells: [16, 15, 14]}\n"
      "  materials: {gas: {eos: {type: ideal-gas, gamma: 1.4}}}\n"
      "  regions:\n"
      "    - {material: gas, box: {lower: [0, 0, 0], upper: [1, 1, 1]}, density: 1.0, pressure: 1.0}\n"
      "    - {material: gas, sphere: {center: [0.5, 0.5, 0.5], radius: 0.2}, density: 3.0, pressure: 5.0}\n";
  const int nc[3] = {16, 15, 14};
  auto covered = [](int i, int j, int k) {
    return i >= 2 && i <= 13 && j >= 2 && j <= 12 && k >= 2 && k <= 11;
  };
  auto deep = [&](int i, int j, int k) {
    return covered(i, j, k) && covered(i - 1, j, k) && covered(i + 1, j, k) &&
           covered(i, j - 1, k) && covered(i, j + 1, k) && covered(i, j, k - 1) &&
           covered(i, j, k + 1);
  };
  double moved[2] = {0, 0};
  for (int exclude = 0; exclude < 2; ++exclude) {
    Solver s(sceneOf(box), MPI_COMM_WORLD);
    s.excludeArtificialStress(exclude == 1);
    const LocalBlock b = s.localBlock();
    std::vector<double> alpha(b.cellCount(), 0.0), v(3 * b.nodeCount());
    long c = 0;
    for (int k = 0; k < nc[2]; ++k)
      for (int j = 0; j < nc[1]; ++j)
        for (int i = 0; i < nc[0]; ++i, ++c) alpha[c] = covered(i, j, k) ? 1.0 : 0.0;
    const Totals t0 = s.totals();
    for (int n = 0; n < 20; ++n) {
      s.setArtificialFraction(alpha.data());
      s.step(s.stableDt());
      if (n == 0) {
        s.nodeVelocity(v.data());
        long m = 0;
        for (int k = 0; k <= nc[2]; ++k)
          for (int j = 0; j <= nc[1]; ++j)
            for (int i = 0; i <= nc[0]; ++i, ++m) {
              // every cell within 3 of the node is deep: neither the Lagrange step nor the
              // remap's stencil (2 cells) reaches a cell that loads its nodes
              bool inside = true;
              for (int dk = -3; dk < 3; ++dk)
                for (int dj = -3; dj < 3; ++dj)
                  for (int di = -3; di < 3; ++di) inside = inside && deep(i + di, j + dj, k + dk);
              if (!inside) continue;
              for (int d = 0; d < 3; ++d) moved[exclude] = std::fmax(moved[exclude], std::fabs(v[3 * m + d]));
            }
      }
    }
    const Totals t1 = s.totals();
    const Ledger l  = s.ledgerTotal();
    const double err =
        std::fabs(t1.energy() - t0.energy() - l.energy - l.external_work) / t0.energy();
    std::printf("artificial stress %s: largest speed of a node inside after one step %.3e m/s; "
                "external work %.4g J, energy balance error %.3g\n",
                exclude ? "excluded" : "kept", moved[exclude], l.external_work, err);
    EXPECT_LT(err, 1e-12);
    if (exclude) {
      EXPECT_GT(std::fabs(l.external_work), 1e-6);
    }
  }
  EXPECT_GT(moved[0], 1e-3);   // the sphere's pressure jump moves them without the exclusion
  EXPECT_EQ(moved[1], 0.0);    // and not at all with it
}

TEST(EulerSolver, UniformFlowStaysUniform) {
  Solver s(sceneOf("  grid: {lower: [0, 0, 0], upper: [1, 1, 1], cells: [6, 5, 4]}\n"
                   "  boundary: {x-: outflow, x+: outflow, y-: outflow, y+: outflow, z-: outflow, z+: outflow}\n"
                   "  materials: {gas: {eos: {type: ideal-gas, gamma: 1.4}}}\n"
                   "  regions:\n"
                   "    - {material: gas, box: {lower: [0, 0, 0], upper: [1, 1, 1]}, density: 2.0, pressure: 1.0,\n"
                   "       velocity: [0.3, -0.2, 0.1]}\n"),
           MPI_COMM_WORLD);
  for (int n = 0; n < 20; ++n) s.step(s.stableDt());
  std::vector<double> rho, e, v(3 * s.localBlock().nodeCount());
  s.cellField("density", rho);
  s.cellField("energy", e);
  s.nodeVelocity(v.data());
  double worst = 0;
  for (double r : rho) worst = std::max(worst, std::fabs(r / 2.0 - 1));
  for (double x : e) worst = std::max(worst, std::fabs(x / (1.0 / (0.4 * 2.0)) - 1));
  for (size_t i = 0; i < v.size(); i += 3) {
    worst = std::max({worst, std::fabs(v[i] / 0.3 - 1), std::fabs(v[i + 1] / -0.2 - 1),
                      std::fabs(v[i + 2] / 0.1 - 1)});
  }
  std::printf("uniform flow after 20 steps: max relative change %.3g\n", worst);
  EXPECT_LT(worst, 1e-12);
}

TEST(EulerSolver, GasExpandingIntoVoidConservesMassAndEnergy) {
  Solver s(sceneOf("  grid: {lower: [0, 0, 0], upper: [1, 1, 0.1], cells: [20, 20, 1]}\n"
                   "  materials: {gas: {eos: {type: ideal-gas, gamma: 1.4}}}\n"
                   "  regions:\n"
                   "    - {material: void, box: {lower: [0, 0, 0], upper: [1, 1, 0.1]}, density: 1.0}\n"
                   "    - {material: gas, sphere: {center: [0.3, 0.4, 0.05], radius: 0.2}, density: 1.0,\n"
                   "       pressure: 1.0}\n"),
           MPI_COMM_WORLD);
  ASSERT_TRUE(s.hasVoid());
  const Totals t0 = s.totals();
  while (s.time() < 0.3) s.step(std::min(s.stableDt(), 0.3 - s.time() + 1e-15));
  const Totals t1 = s.totals();
  std::vector<double> phi, rho;
  s.cellField("volume_fraction", phi);
  s.cellField("density", rho);
  double filled = 0;
  for (double f : phi) filled += f;
  std::printf("gas into void, t = %.3g (%ld steps): mass error %.3g, energy error %.3g, kinetic share %.3f, "
              "filled volume fraction %.3f (initially %.3f)\n",
              s.time(), s.steps(), std::fabs(t1.mass / t0.mass - 1), std::fabs(t1.energy() / t0.energy() - 1),
              t1.kinetic / t1.energy(), filled / phi.size(), 3.14159 * 0.04);
  EXPECT_LT(std::fabs(t1.mass / t0.mass - 1), 1e-12);
  EXPECT_LT(std::fabs(t1.energy() / t0.energy() - 1), 1e-10);
  EXPECT_GT(t1.kinetic, 0.2 * t1.energy()) << "the gas must have expanded into the void";
  EXPECT_GT(filled / phi.size(), 1.5 * 3.14159 * 0.04);
  for (size_t i = 0; i < phi.size(); ++i) {
    EXPECT_GE(phi[i], 0.0);
    EXPECT_LE(phi[i], 1.0);
    EXPECT_GE(rho[i], 0.0);
  }
}

TEST(EulerSolver, GuardNamesTheFirstOffendingCell) {
  Solver s(sceneOf("  grid: {lower: [0, 0, 0], upper: [1, 1, 1], cells: [8, 8, 8]}\n"
                   "  materials: {gas: {eos: {type: ideal-gas, gamma: 1.4}}}\n"
                   "  regions:\n"
                   "    - {material: gas, box: {lower: [0, 0, 0], upper: [1, 1, 1]}, density: 1.0, pressure: 1.0}\n"
                   "    - {material: gas, box: {lower: [0.25, 0.25, 0.25], upper: [0.75, 0.75, 0.75]}, density: 1.0,\n"
                   "       pressure: 1.0, velocity: [1.0, 0, 0]}\n"),
           MPI_COMM_WORLD);
  try {
    s.step(50 * s.stableDt());  // far beyond the CFL limit: cells turn inside out
    FAIL() << "a negative volume must stop the step";
  } catch (const PhysicsError& e) {
    const std::string m = e.what();
    std::printf("%s\n", m.c_str());
    EXPECT_NE(m.find("step 1, t = 0 s"), std::string::npos) << m;
    EXPECT_NE(m.find("cell ("), std::string::npos) << m;
    EXPECT_NE(m.find(") at ("), std::string::npos) << m;
    EXPECT_NE(m.find("negative"), std::string::npos) << m;
  }
}

// --- tensor viscosity (kernels.hpp: tensorViscosityKernel) ------------------------------------

namespace {

/// A planar compression v = -a (n . x) n on a cubic 8^3 block: the divergence is -a and the
/// velocity gradient -a n n^T in every cell, whatever the direction n.
struct PlanarCompression {
  Layout L{{8, 8, 8}, {0, 0, 0}, {8, 8, 8}};
  Geometry g;
  Array v[3], rho, c, theta, mu, du[3], q[3];
  PlanarCompression(const double n[3], double a) {
    for (int d = 0; d < 3; ++d) {
      g.dx[d] = 0.1;
      v[d].assign(L.size, 0.0), du[d].assign(L.size, 0.0), q[d].assign(L.size, 0.0);
    }
    g.area[0] = g.area[1] = g.area[2] = 0.01;
    g.volume                          = 1e-3;
    rho.assign(L.size, 1.5), c.assign(L.size, 2.0), theta.assign(L.size, 0.0);
    mu.assign(L.size, 0.0);
    for (int k = -kHalo; k <= 8 + kHalo; ++k) {
      for (int j = -kHalo; j <= 8 + kHalo; ++j) {
        for (int i = -kHalo; i <= 8 + kHalo; ++i) {
          const double s = 0.1 * (n[0] * i + n[1] * j + n[2] * k);
          for (int d = 0; d < 3; ++d) v[d][L.idx(i, j, k)] = -a * s * n[d];
        }
      }
    }
  }
  const double* const* vel() const {
    static thread_local const double* p[3];
    for (int d = 0; d < 3; ++d) p[d] = v[d].data();
    return p;
  }
};

}  // namespace

TEST(EulerViscosity, TensorViscosityOfAPlanarCompressionInAnyDirection) {
  // The normal viscous stress n.Q.n of a planar compression (no limiter: the limiter rightly
  // switches a linear field off) against the 1D formula rho (c2 du^2 + c1 c |du|) with the
  // velocity jump du = a l across the cell's breadth along n, l = sum_d |n_d| dx_d: the tensor
  // form gives it for every n (the directional q only along the axes).
  const double a = 3.0, s3 = 1.0 / std::sqrt(3.0);
  const double axis[3] = {1, 0, 0}, diag[3] = {s3, s3, s3}, oblique[3] = {0.8, 0.6, 0.0};
  ViscosityCoeffs k;
  k.limiter = false;
  for (const double* n : {axis, diag, oblique}) {
    const double l      = 0.1 * (std::fabs(n[0]) + std::fabs(n[1]) + std::fabs(n[2]));
    const double expect = 1.5 * (k.quadratic * (a * l) * (a * l) + k.linear * 2.0 * a * l);
    PlanarCompression pc(n, a);
    tensorViscosityKernel(pc.L, pc.L.cells(1), pc.g, k, pc.vel(), pc.rho.data(), pc.c.data(),
                          pc.theta.data(), pc.mu.data());
    const long cell = pc.L.idx(4, 4, 4);
    double sig[6];
    tensorViscousStress(pc.L, cell, pc.g, pc.mu[cell], pc.vel(), sig);
    const double nqn = sig[0] * n[0] * n[0] + sig[1] * n[1] * n[1] + sig[2] * n[2] * n[2] +
                       2 * (sig[3] * n[0] * n[1] + sig[4] * n[1] * n[2] + sig[5] * n[2] * n[0]);
    // the directional viscosity for comparison: n.Q.n = sum_d q_d n_d^2
    k.tensor = false;
    double* dup[3] = {pc.du[0].data(), pc.du[1].data(), pc.du[2].data()};
    double* qp[3]  = {pc.q[0].data(), pc.q[1].data(), pc.q[2].data()};
    viscosityKernel(pc.L, pc.L.cells(1), k, pc.vel(), pc.rho.data(), pc.c.data(), dup, qp);
    k.tensor = true;
    const double dir = pc.q[0][cell] * n[0] * n[0] + pc.q[1][cell] * n[1] * n[1] +
                       pc.q[2][cell] * n[2] * n[2];
    std::printf("n = (%.3f, %.3f, %.3f), breadth %.4f m: tensor -n.Q.n = %.6g, 1D formula %.6g; "
                "directional %.6g\n", n[0], n[1], n[2], l, -nqn, expect, dir);
    EXPECT_NEAR(-nqn / expect, 1.0, 1e-12);
    EXPECT_NEAR(pc.theta[cell], -a, 1e-12);
  }
}

TEST(EulerViscosity, LimiterSwitchesSmoothCompressionOffAndAJumpOn) {
  const double n[3] = {0, 1, 0};
  PlanarCompression pc(n, 3.0);
  ViscosityCoeffs k;  // limiter on
  tensorViscosityKernel(pc.L, pc.L.cells(1), pc.g, k, pc.vel(), pc.rho.data(), pc.c.data(),
                        pc.theta.data(), pc.mu.data());
  // linear velocity: smooth, no viscosity (up to the rounding of the ratios, 1e-12 of the
  // unlimited 1.5 * 0.1 * (0.1 * 3 + 0.2 * 2) = 0.105)
  std::printf("linear compression: mu %.3g (unlimited 0.105)\n", pc.mu[pc.L.idx(4, 4, 4)]);
  EXPECT_GE(pc.mu[pc.L.idx(4, 4, 4)], 0.0);
  EXPECT_LT(pc.mu[pc.L.idx(4, 4, 4)], 1e-12 * 0.105);
  // a velocity step across y = 0.45 (a shock): compression in the cells across it only
  for (int k2 = -kHalo; k2 <= 8 + kHalo; ++k2) {
    for (int j = -kHalo; j <= 8 + kHalo; ++j) {
      for (int i = -kHalo; i <= 8 + kHalo; ++i) pc.v[1][pc.L.idx(i, j, k2)] = j <= 4 ? 1.0 : 0.0;
    }
  }
  tensorViscosityKernel(pc.L, pc.L.cells(1), pc.g, k, pc.vel(), pc.rho.data(), pc.c.data(),
                        pc.theta.data(), pc.mu.data());
  const double mu_shock = pc.mu[pc.L.idx(3, 4, 3)];
  const double expect   = 1.5 * 0.1 * (k.quadratic * 0.1 * 10.0 + k.linear * 2.0);
  std::printf("velocity step: mu in the shocked cell %.6g (full, unlimited: %.6g), ahead %.3g\n",
              mu_shock, expect, pc.mu[pc.L.idx(3, 5, 3)]);
  EXPECT_NEAR(mu_shock, expect, 1e-12);
  EXPECT_EQ(pc.mu[pc.L.idx(3, 5, 3)], 0.0);
  EXPECT_EQ(pc.mu[pc.L.idx(3, 3, 3)], 0.0);
}

TEST(EulerViscosity, TimeStepInTheViscosityLoopIsTheTimeStepKernels) {
  // tensorViscosityDtKernel (the time step computed in the viscosity's loop) against
  // tensorViscosityKernel + dtKernel on a rough velocity field over a 9 x 7 x 5 block with
  // unequal cells: the same mu everywhere and the same dt, limiting cell, reason and direction.
  // A halo cell with a huge sound speed must not limit the step (only owned cells count), and
  // an inactive direction is left out.
  const Layout L{{9, 7, 5}, {0, 0, 0}, {9, 7, 5}};
  Geometry g;
  g.dx[0] = 0.1, g.dx[1] = 0.13, g.dx[2] = 0.05;
  g.area[0] = g.dx[1] * g.dx[2], g.area[1] = g.dx[0] * g.dx[2], g.area[2] = g.dx[0] * g.dx[1];
  g.volume = g.dx[0] * g.dx[1] * g.dx[2];
  Array v[3], rho(L.size), c(L.size), theta_a(L.size, 0.0), theta_b(L.size, 0.0),
      mu_a(L.size, 0.0), mu_b(L.size, 0.0), scratch(L.size, 0.0);
  unsigned long x = 12345;
  auto rnd = [&]() {  // uniform in [0, 1)
    x = x * 6364136223846793005UL + 1442695040888963407UL;
    return static_cast<double>(x >> 11) / 9007199254740992.0;
  };
  for (int d = 0; d < 3; ++d) {
    v[d].resize(L.size);
    for (auto& a : v[d]) a = 4.0 * rnd() - 2.0;
  }
  for (long i = 0; i < L.size; ++i) rho[i] = 0.5 + rnd(), c[i] = 1.0 + rnd();
  c[L.idx(-1, 3, 2)] = 1e6;  // in the halo ring of cells(1): computed, but not a limiter
  const double* vel[3] = {v[0].data(), v[1].data(), v[2].data()};
  ViscosityCoeffs k;
  double dt[2] = {0, 0};
  for (const bool z_active : {true, false}) {
    const bool active[3] = {true, true, z_active};
    const DtResult fused = tensorViscosityDtKernel(L, L.cells(1), g, k, active, vel, rho.data(),
                                                   c.data(), theta_a.data(), mu_a.data());
    tensorViscosityKernel(L, L.cells(1), g, k, vel, rho.data(), c.data(), theta_b.data(),
                          mu_b.data());
    const DtResult ref = dtKernel(L, L.cells(0), g, active, vel, rho.data(), c.data(), nullptr,
                                  mu_b.data(), 1.0, scratch.data());
    std::printf("z %s: dt %.17g (reference %.17g), cell %ld (%ld), reason %d (%d), dir %d (%d)\n",
                z_active ? "active" : "inactive", fused.dt, ref.dt, fused.cell, ref.cell,
                fused.reason, ref.reason, fused.dir, ref.dir);
    EXPECT_EQ(mu_a, mu_b);
    EXPECT_EQ(fused.dt, ref.dt);
    EXPECT_EQ(fused.cell, ref.cell);
    EXPECT_EQ(fused.reason, ref.reason);
    EXPECT_EQ(fused.dir, ref.dir);
    EXPECT_GT(fused.dt, 0.0);
    EXPECT_LT(fused.dt, 0.05);  // at most dx_min / c_min
    dt[z_active ? 0 : 1] = fused.dt;
  }
  EXPECT_LT(dt[0], dt[1]);  // the smallest cells are along z: without z the step is larger
}

// --- DeBar's fix with a negative defect (kernels.hpp: debarKernel) ----------------------------

TEST(EulerDebar, NegativeDefectNeverTakesMoreThanItsShareAndKeepsTheRestAsDebt) {
  // 4^3 cells, cell masses 2 kg; one node with a defect that the cold cells cannot pay, one the
  // warm cells can, one positive. Internal energy + debt must change by the sum of the defects.
  Layout L({4, 4, 4}, {0, 0, 0}, {4, 4, 4});
  Array dke(L.size, 0.0), mass(L.size, 0.0), cm(L.size, 0.0), e(L.size, 0.0), a(L.size), b(L.size);
  for (int k = -kHalo; k < 4 + kHalo; ++k) {
    for (int j = -kHalo; j < 4 + kHalo; ++j) {
      for (int i = -kHalo; i < 4 + kHalo; ++i) {
        const bool in = i >= 0 && i < 4 && j >= 0 && j < 4 && k >= 0 && k < 4;
        cm[L.idx(i, j, k)] = in ? 2.0 : 0.0;                 // no mass outside the grid
        e[L.idx(i, j, k)]  = i < 2 ? 1e-9 : 10.0;            // cold half, warm half
      }
    }
  }
  for (int k = 0; k <= 4; ++k) {
    for (int j = 0; j <= 4; ++j) {
      for (int i = 0; i <= 4; ++i) {
        const long n = L.idx(i, j, k);
        mass[n]      = 0.125 * (cm[n] + cm[n - 1] + cm[n - L.stride[1]] + cm[n - 1 - L.stride[1]] +
                           cm[n - L.stride[2]] + cm[n - 1 - L.stride[2]] +
                           cm[n - L.stride[1] - L.stride[2]] + cm[n - 1 - L.stride[1] - L.stride[2]]);
      }
    }
  }
  const long cold = L.idx(1, 2, 2), warm = L.idx(3, 2, 2), hot = L.idx(3, 1, 1);
  dke[cold] = -1.0;  // far more than the cold cells hold (8 x 2 kg x 1e-9 J/kg)
  dke[warm] = -1.0;
  dke[hot]  = +0.5;
  auto energy = [&] {
    double s = 0;
    for (int k = 0; k < 4; ++k) {
      for (int j = 0; j < 4; ++j) {
        for (int i = 0; i < 4; ++i) s += cm[L.idx(i, j, k)] * e[L.idx(i, j, k)];
      }
    }
    return s;
  };
  const Array e0 = e;
  const double before = energy() - 1.0 - 1.0 + 0.5;  // internal + the defects to be returned
  debarKernel(L, dke.data(), mass.data(), cm.data(), e.data(), a.data(), b.data());
  double debt = 0;
  for (int k = 0; k <= 4; ++k) {
    for (int j = 0; j <= 4; ++j) {
      for (int i = 0; i <= 4; ++i) debt += dke[L.idx(i, j, k)];
    }
  }
  const double after = energy() + debt;
  double worst = 1e300;
  for (int k = 0; k < 4; ++k) {
    for (int j = 0; j < 4; ++j) {
      for (int i = 0; i < 4; ++i) worst = std::min(worst, e[L.idx(i, j, k)] / e0[L.idx(i, j, k)]);
    }
  }
  std::printf("DeBar: debt of the cold node %.6g J (of -1), warm node %.3g, hot %.3g; energy + "
              "debt balance %.3g; smallest e / e_before %.4f\n", dke[cold], dke[warm], dke[hot],
              after - before, worst);
  EXPECT_NEAR(dke[cold], -1.0 + kDebarMaxTake * 0.125 * 8 * 2.0 * 1e-9, 1e-15);
  EXPECT_EQ(dke[warm], 0.0);  // paid in full by the warm cells
  EXPECT_EQ(dke[hot], 0.0);
  EXPECT_NEAR(after, before, 1e-12 * std::fabs(before));
  EXPECT_GE(worst, 1.0 - kDebarMaxTake - 1e-12);  // never more than the share of any cell
}

// --- guards of issue 7 (docs/stability.md, "Guards") ------------------------------------------

namespace {
const char* kBoxWithJet =
    "  grid: {lower: [0, 0, 0], upper: [1, 1, 1], cells: [8, 8, 8]}\n"
    "  materials: {gas: {eos: {type: ideal-gas, gamma: 1.4}}}\n"
    "  regions:\n"
    "    - {material: gas, box: {lower: [0, 0, 0], upper: [1, 1, 1]}, density: 1.0, pressure: 1.0}\n"
    "    - {material: gas, box: {lower: [0.25, 0.25, 0.25], upper: [0.75, 0.75, 0.75]}, density: 1.0,\n"
    "       pressure: 1.0, velocity: [1.0, 0, 0]}\n";
}  // namespace

TEST(EulerGuard, NonFiniteEnergyNamesTheCellQuantityStepAndTime) {
  Solver s(sceneOf(kBoxWithJet), MPI_COMM_WORLD);
  for (int n = 0; n < 3; ++n) s.step(s.stableDt());
  s.fields().e[s.layout().idx(5, 2, 6)] = std::nan("");
  try {
    s.step(s.stableDt());
    FAIL() << "a non-finite internal energy must stop the run";
  } catch (const PhysicsError& e) {
    const std::string m = e.what();
    std::printf("%s\n", m.c_str());
    EXPECT_NE(m.find("cell (5, 2, 6) at (0.6875, 0.3125, 0.8125) m"), std::string::npos) << m;
    EXPECT_NE(m.find("in the EOS cell"), std::string::npos) << m;  // found before step 4
    EXPECT_NE(m.find("non-finite internal energy"), std::string::npos) << m;
    EXPECT_NE(m.find("step 3, t = "), std::string::npos) << m;  // the state after step 3
  }
}

TEST(EulerGuard, NegativeDensityNamesTheCellQuantityStepAndTime) {
  Solver s(sceneOf(kBoxWithJet), MPI_COMM_WORLD);
  for (int n = 0; n < 2; ++n) s.step(s.stableDt());
  s.fields().rho[s.layout().idx(1, 6, 0)] = -0.5;
  try {
    s.step(s.stableDt());
    FAIL() << "a negative density must stop the run";
  } catch (const PhysicsError& e) {
    const std::string m = e.what();
    std::printf("%s\n", m.c_str());
    EXPECT_NE(m.find("step 2, t = "), std::string::npos) << m;
    EXPECT_NE(m.find("cell (1, 6, 0) at (0.1875, 0.8125, 0.0625) m: negative density = -0.5"),
              std::string::npos)
        << m;
  }
}

// The energy-jump guard (euler.guard_energy_jump, default 0.5): the step's scheme conserves the
// total energy to round-off, so an energy that appears without work is a broken step. The test
// hook: a cell's internal energy raised between steps (as a non-conservative step would leave
// it), which the cell guards accept (it stays positive and finite). Independent reference: the
// energy added, m_c e_c (k - 1), against the total before.
TEST(EulerGuard, EnergyJumpWithoutWorkStopsTheStepNamingTheCell) {
  for (const double k : {100.0, 1000.0}) {
    Solver s(sceneOf(kBoxWithJet), MPI_COMM_WORLD);
    for (int n = 0; n < 3; ++n) s.step(s.stableDt());
    const EnergyCheck healthy = s.energyCheck();
    std::printf("healthy step: %.6g J -> %.6g J, unexplained %.3g of the total\n",
                healthy.before, healthy.after, healthy.unexplained / healthy.after);
    EXPECT_LT(std::fabs(healthy.unexplained) / healthy.after, 1e-13);
    const long c       = s.layout().idx(3, 4, 5);
    const double added = s.fields().rho[c] * (1.0 / 512) * s.fields().e[c] * (k - 1);
    const double frac  = added / (healthy.after + added);  // of the energy after the step
    s.fields().e[c] *= k;
    std::string m;
    try {
      s.step(s.stableDt());
    } catch (const PhysicsError& e) {
      m = e.what();
    }
    const EnergyCheck jump = s.energyCheck();
    std::printf("e x %g in cell (3, 4, 5): %.6g J added (%.3f of the energy after): unexplained "
                "%.6g J; %s\n", k, added, frac, jump.unexplained, m.empty() ? "no trip" : m.c_str());
    EXPECT_NEAR(jump.unexplained / added, 1.0, 1e-6);
    if (frac < 0.5) {
      EXPECT_EQ(m, "") << "an unexplained " << frac << " of the energy is within the 0.5 guard";
    } else {
      EXPECT_NE(m.find("energy jump"), std::string::npos) << m;
      EXPECT_NE(m.find("cell (3, 4, 5) at (0.4375, 0.5625, 0.6875) m"), std::string::npos) << m;
      EXPECT_NE(m.find("step 4, t = "), std::string::npos) << m;
      EXPECT_NE(m.find("euler.guard_energy_jump = 0.5"), std::string::npos) << m;
    }
  }
}

// The guard does not trip on a strong shock (Toro's test 3, pressure ratio 1e5, to its end) nor
// on a box driven by an external nodal force and mass (the coupling hook's work is accounted):
// the unexplained energy stays at round-off, far below the factor 0.5.
TEST(EulerGuard, StrongShockAndHookForceDoNotTripTheEnergyGuard) {
  Solver s(scene::load(std::string(CELERIS_SOURCE_DIR) + "/configs/strong_shock.yaml"),
           MPI_COMM_WORLD);
  double worst = 0;
  while (s.time() < 0.012) {
    s.step(std::min(s.stableDt(), 0.012 - s.time() + 1e-15));
    worst = std::max(worst, std::fabs(s.energyCheck().unexplained) / s.energyCheck().after);
  }
  std::printf("strong shock, %ld steps: largest unexplained energy of a step %.3g of the total\n",
              s.steps(), worst);
  EXPECT_GT(s.steps(), 100);
  EXPECT_LT(worst, 1e-12);

  Solver h(sceneOf(kBoxWithJet), MPI_COMM_WORLD);
  const LocalBlock b = h.localBlock();
  std::vector<double> f(3 * b.nodeCount()), dm(b.nodeCount());
  double hook_worst = 0, work = 0;
  for (int n = 0; n < 30; ++n) {
    for (long i = 0; i < b.nodeCount(); ++i) {
      f[3 * i]     = 0.05 * std::sin(0.7 * i + 0.3 * n);
      f[3 * i + 1] = 0.02 * std::cos(0.5 * i);
      f[3 * i + 2] = -0.01;
      dm[i]        = 0.001 * (1 + i % 3);
    }
    h.setExternalNodalForce(f.data());
    h.setExternalNodalMass(dm.data());
    h.step(h.stableDt());
    work += h.energyCheck().work;
    hook_worst = std::max(hook_worst, std::fabs(h.energyCheck().unexplained) / h.energyCheck().after);
  }
  std::printf("box with a hook force, 30 steps: work accounted %.6g J, largest unexplained %.3g of "
              "the total\n", work, hook_worst);
  EXPECT_GT(std::fabs(work), 1e-4);
  EXPECT_LT(hook_worst, 1e-12);
}

TEST(EulerViscosity, TheRowStressIsThePerCellStressMinusPressureBitForBit) {
  // tensorStressRow (the coupled DATA's stress, a row at a time) against the per-cell
  // tensorViscousStress minus p, on rows of 70 cells (two chunks of the row kernel and a tail)
  // with velocities, mu and p that differ in every cell and component
  const Layout L({70, 3, 2}, {0, 0, 0}, {70, 3, 2});
  Geometry g;
  g.dx[0] = 0.1, g.dx[1] = 0.07, g.dx[2] = 0.03;
  Array v[3], mu(L.size, 0.0), p(L.size, 0.0);
  unsigned long long x = 12345;
  auto rnd = [&] {
    x = x * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<double>(x >> 11) / 9007199254740992.0 - 0.5;
  };
  for (int d = 0; d < 3; ++d) {
    v[d].assign(L.size, 0.0);
    for (auto& e : v[d]) e = 100.0 * rnd();
  }
  for (long i = 0; i < L.size; ++i) mu[i] = rnd() > 0 ? 0.0 : 3.0 * rnd(), p[i] = 1e5 * rnd();
  const double* vel[3] = {v[0].data(), v[1].data(), v[2].data()};
  long compared = 0;
  for (int k = 0; k < 2; ++k) {
    for (int j = 0; j < 3; ++j) {
      for (long start : {0L, 5L}) {
        const long n = 70 - start;
        std::vector<double> row(6 * n);
        tensorStressRow(L, L.idx(static_cast<int>(start), j, k), n, g, mu.data(), p.data(), vel,
                        row.data());
        for (long i = 0; i < n; ++i) {
          const long c = L.idx(static_cast<int>(start + i), j, k);
          double o[6];
          tensorViscousStress(L, c, g, mu[c], vel, o);
          for (int d = 0; d < 3; ++d) o[d] -= p[c];
          for (int m = 0; m < 6; ++m, ++compared) {
            ASSERT_EQ(std::memcmp(&row[6 * i + m], &o[m], sizeof(double)), 0)
                << "cell " << start + i << " " << j << " " << k << " component " << m << ": "
                << row[6 * i + m] << " vs " << o[m];
          }
        }
      }
    }
  }
  EXPECT_EQ(compared, 6 * 6 * (70 + 65));
}

TEST(EulerHook, BoxAccessorsGiveTheBlockValuesAndTheDiagonalStressHasNoShearByConstruction) {
  // a compressing flow (viscosity on) with the directional viscosity: diagonalStress(), the
  // diagonal accessor equal to cellStress() bit for bit and its shear exactly 0; the box
  // accessors equal to the block accessors' values over the box; with tensor viscosity not
  // diagonal (mu sym(grad v) has shear)
  for (const char* visc : {"directional", "tensor"}) {
    const std::string text = strf(
        "  grid: {lower: [0, 0, 0], upper: [1, 0.5, 0.25], cells: [8, 4, 2]}\n"
        "  boundary: {x-: outflow, x+: outflow}\n"
        "  viscosity: {type: %s}\n"
        "  materials: {gas: {eos: {type: ideal-gas, gamma: 1.4}}}\n"
        "  regions:\n"
        "    - {material: gas, box: {lower: [0, 0, 0], upper: [0.5, 0.5, 0.25]}, density: 1.3, "
        "pressure: 2.0, velocity: [1, 0.3, 0.1]}\n"
        "    - {material: gas, box: {lower: [0.5, 0, 0], upper: [1, 0.5, 0.25]}, density: 1.0, "
        "pressure: 1.0, velocity: [-1, 0, 0]}\n",
        visc);
    Solver s(sceneOf(text), MPI_COMM_WORLD);
    s.step(0.5 * s.stableDt());
    (void)s.stableDt();
    const bool directional = std::string(visc) == "directional";
    EXPECT_EQ(s.diagonalStress(), directional);
    const LocalBlock b = s.localBlock();
    std::vector<double> sig(6 * b.cellCount()), rho(b.cellCount()), vel(3 * b.nodeCount());
    s.cellStress(sig.data());
    s.cellDensity(rho.data());
    s.nodeVelocity(vel.data());
    const Range3 box{{2, 1, 0}, {7, 3, 2}}, nodes{{3, 0, 1}, {9, 4, 3}};
    std::vector<double> bs(6 * box.count()), bd(3 * box.count()), br(box.count()),
        bv(3 * nodes.count());
    s.cellStress(bs.data(), box);
    s.cellDensity(br.data(), box);
    s.nodeVelocity(bv.data(), nodes);
    if (directional) {
      s.cellStressDiagonal(bd.data(), box);
    } else {
      EXPECT_THROW(s.cellStressDiagonal(bd.data(), box), InputError);
    }
    long m = 0, shear = 0;
    for (int k = box.lo[2]; k < box.hi[2]; ++k)
      for (int j = box.lo[1]; j < box.hi[1]; ++j)
        for (int i = box.lo[0]; i < box.hi[0]; ++i, ++m) {
          const long c = i + 8 * (j + 4 * k);
          for (int q = 0; q < 6; ++q) {
            ASSERT_EQ(std::memcmp(&bs[6 * m + q], &sig[6 * c + q], 8), 0) << c << " " << q;
            if (q >= 3 && sig[6 * c + q] != 0.0) ++shear;
          }
          if (directional) {
            for (int q = 0; q < 3; ++q) ASSERT_EQ(std::memcmp(&bd[3 * m + q], &sig[6 * c + q], 8), 0);
          }
          ASSERT_EQ(br[m], rho[c]);
        }
    m = 0;
    for (int k = nodes.lo[2]; k < nodes.hi[2]; ++k)
      for (int j = nodes.lo[1]; j < nodes.hi[1]; ++j)
        for (int i = nodes.lo[0]; i < nodes.hi[0]; ++i, ++m) {
          const long n = i + 9 * (j + 5 * k);
          for (int q = 0; q < 3; ++q) ASSERT_EQ(bv[3 * m + q], vel[3 * n + q]);
        }
    // the viscosity is on where the flows meet; its shear only with the tensor form
    EXPECT_EQ(shear > 0, !directional) << visc;
  }
}
