// The adapter's checks of a STEP (docs/protocol.md §4.1) after they were fused into the pass
// that reads the data anyway: the sizes when the STEP arrives, the values in readData()'s copy
// (or at view()): finite, and the fractions and pin weights in [0, 1] (which implies finite). A fake coupler in a thread answers HELLO and sends one STEP;
// each case checks that a bad value is still rejected naming the array, index and value, that
// the coupler gets an ERROR saying so, and that good arrays are read into the block with zeros
// outside the sent box (against values built independently here).
#include <gtest/gtest.h>
#include <sched.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "adapters/src/link.hpp"
#include "adapters/src/wire.hpp"
#include "celeris/participant.hpp"

namespace {
using celeris::wire::DType;
using celeris::wire::Link;
using celeris::wire::Message;
using celeris::wire::Type;

const std::string kScene = std::string(CELERIS_SOURCE_DIR) + "/tests/adapters/dummy_scene.yaml";
// the dummy scene's grid: 20 x 10 x 10 cells, one rank; the STEP's boxes
constexpr long kCells[3] = {20, 10, 10};
const std::array<long, 3> kNodesLo{2, 3, 4}, kNodesHi{6, 5, 7};  // 4 x 2 x 3 = 24 nodes
const std::array<long, 3> kCellsLo{1, 1, 1}, kCellsHi{3, 2, 2};  // 2 cells
constexpr uint64_t kNodes = 24, kBoxCells = 2;

/// The coupler's side of one STEP: registers the rank, sends one STEP, records the text of an
/// ERROR that comes back, keeps the DATA that answers (then STOP ends the run). Either a force
/// STEP over kCellsLo..Hi / kNodesLo..Hi that `fill` completes, or (Reply) a STEP with nothing
/// to apply that asks for the reply arrays over those boxes, WELCOME saying `stress`.
class FakeCoupler {
public:
  struct Reply {
    std::string stress;  ///< diagonal or full
  };
  FakeCoupler(const std::string& endpoint, std::function<void(Message&)> fill)
      : FakeCoupler(endpoint, "", [fill](Message& m) {
          m.add("cells_lo", DType::I64, {3}, kCellsLo.data());
          m.add("cells_hi", DType::I64, {3}, kCellsHi.data());
          m.add("nodes_lo", DType::I64, {3}, kNodesLo.data());
          m.add("nodes_hi", DType::I64, {3}, kNodesHi.data());
          fill(m);
        }) {}
  FakeCoupler(const std::string& endpoint, const Reply& reply)
      : FakeCoupler(endpoint, reply.stress, [](Message& m) {
          m.flags = celeris::wire::flag::kReplyArrays;
          const std::array<long, 3> zero{0, 0, 0};
          m.add("cells_lo", DType::I64, {3}, zero.data());
          m.add("cells_hi", DType::I64, {3}, zero.data());
          m.add("nodes_lo", DType::I64, {3}, zero.data());
          m.add("nodes_hi", DType::I64, {3}, zero.data());
          m.add("reply_cells_lo", DType::I64, {3}, kCellsLo.data());
          m.add("reply_cells_hi", DType::I64, {3}, kCellsHi.data());
          m.add("reply_nodes_lo", DType::I64, {3}, kNodesLo.data());
          m.add("reply_nodes_hi", DType::I64, {3}, kNodesHi.data());
        }) {}
  ~FakeCoupler() {
    stop_ = true;
    thread_.join();
  }
  std::string errorText() {
    waitDone();
    return error_;
  }
  /// The DATA received (waits a few seconds); null if none came.
  const Message* data() {
    waitDone();
    return got_ ? &data_ : nullptr;
  }
  std::string hello_stress;  ///< what the participant's HELLO said of `stress`
  std::string hello_pin;     ///< and of `pin`

private:
  FakeCoupler(const std::string& endpoint, std::string stress,
              std::function<void(Message&)> step)
      : link_(Link::Kind::Router, endpoint, "coupler", Link::Options{0.1, 50}),
        thread_([this, stress, step] { run(stress, step); }) {}
  void waitDone() {
    for (int i = 0; i < 50 && !done_; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  void run(const std::string& stress, const std::function<void(Message&)>& step) {
    std::string peer;
    bool stepped = false;
    const auto t0 = std::chrono::steady_clock::now();
    while (!stop_ && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(10)) {
      auto ev = link_.receive(50);
      if (ev.kind != Link::Event::Kind::Message) continue;
      if (ev.message.type == Type::Hello) {
        peer         = ev.peer;
        hello_stress = ev.message.keyValues()["stress"];
        hello_pin    = ev.message.keyValues()["pin"];
        std::vector<std::pair<std::string, std::string>> kv{{"method", "mifem"}, {"bulk", "zmq"}};
        if (!stress.empty()) kv.emplace_back("stress", stress);
        Message w(Type::Welcome);
        w.text = celeris::wire::keyValueText(kv);
        link_.send(peer, std::move(w));
        link_.watch(peer);
      } else if (ev.message.type == Type::Mesh && !stepped) {
        Message m(Type::Step);
        m.step = 1, m.time = 0, m.dt = 1e-6, m.flags = 0;
        step(m);
        link_.send(peer, std::move(m));
        stepped = true;
      } else if (ev.message.type == Type::Data) {
        data_ = std::move(ev.message);
        got_  = true;
        link_.send(peer, Message(Type::Stop));
        done_ = true;
      } else if (ev.message.type == Type::Error) {
        error_ = ev.message.text;
        done_  = true;
      }
    }
    done_ = true;
  }

  Link link_;
  std::atomic<bool> stop_{false}, done_{false}, got_{false};
  std::string error_;
  Message data_;
  std::thread thread_;
};

std::string endpoint(const char* tag) {
  return "ipc:///tmp/celeris-test-step-" + std::to_string(getpid()) + "-" + tag;
}

celeris::Participant makeEuler(const std::string& ep) {
  celeris::Participant p("euler", kScene, 0, 1, ep);
  p.setGrid({0, 0, 0}, {kCells[0], kCells[1], kCells[2]});
  p.setStableTimeStep(1e-6);
  return p;
}

/// f() must throw E whose message contains `text` (`why`: the failure's message otherwise).
template <class E = celeris::CommError, class F>
void expectThrowNaming(F&& f, const std::string& text, const char* why) {
  try {
    f();
    ADD_FAILURE() << why;
  } catch (const E& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find(text), std::string::npos) << w;
  }
}

/// node item n of the box: a value that tells the item and component apart
double nodeValue(uint64_t n, int c) { return 1.0 + n + 0.25 * c; }

void fillGood(Message& m) {
  double* f  = m.addF64("node_force", {kNodes, 3});
  double* dm = m.addF64("node_mass_increment", {kNodes});
  double* fr = m.addF64("cell_artificial_fraction", {kBoxCells});
  for (uint64_t n = 0; n < kNodes; ++n) {
    for (int c = 0; c < 3; ++c) f[3 * n + c] = nodeValue(n, c);
    dm[n] = -nodeValue(n, 0);
  }
  fr[0] = 0.0, fr[1] = 1.0;
}

TEST(ParticipantStep, GoodArraysAreReadIntoTheBlockWithZerosElsewhere) {
  const std::string ep = endpoint("good");
  FakeCoupler fake(ep, fillGood);
  auto p = makeEuler(ep);
  p.initialize();
  EXPECT_EQ(fake.hello_pin, "");  // not said: the coupler sends the full force and mass change
  const long nx = kCells[0] + 1, ny = kCells[1] + 1, nz = kCells[2] + 1;
  std::vector<double> force(3 * nx * ny * nz, -7.0), dm(nx * ny * nz, -7.0);
  p.readData("node_force", force);
  p.readData("node_mass_increment", dm);
  uint64_t n = 0, nonzero = 0;
  for (long k = 0; k < nz; ++k)
    for (long j = 0; j < ny; ++j)
      for (long i = 0; i < nx; ++i) {
        const long q = i + nx * (j + ny * k);
        const bool in = i >= kNodesLo[0] && i < kNodesHi[0] && j >= kNodesLo[1] &&
                        j < kNodesHi[1] && k >= kNodesLo[2] && k < kNodesHi[2];
        for (int c = 0; c < 3; ++c) {
          ASSERT_EQ(force[3 * q + c], in ? nodeValue(n, c) : 0.0) << i << " " << j << " " << k;
        }
        ASSERT_EQ(dm[q], in ? -nodeValue(n, 0) : 0.0);
        if (in) ++n, ++nonzero;
      }
  EXPECT_EQ(nonzero, kNodes);
  std::vector<double> alpha(kCells[0] * kCells[1] * kCells[2], -7.0);
  p.readData("cell_artificial_fraction", alpha);
  const long c1 = 2 + kCells[0] * (1 + kCells[1] * 1);  // the box's second cell, (2, 1, 1)
  double sum = 0;
  for (double a : alpha) sum += a;
  EXPECT_EQ(alpha[c1], 1.0);
  EXPECT_EQ(sum, 1.0);
  p.abort("test over");
}

struct BadForce {
  static void fill(Message& m) {
    double* f  = m.addF64("node_force", {kNodes, 3});
    double* dm = m.addF64("node_mass_increment", {kNodes});
    for (uint64_t n = 0; n < kNodes; ++n) {
      for (int c = 0; c < 3; ++c) f[3 * n + c] = nodeValue(n, c);
      dm[n] = 0.5;
    }
    f[3 * 5 + 1] = std::numeric_limits<double>::quiet_NaN();
  }
};

TEST(ParticipantStep, ANonFiniteValueIsRejectedByReadDataNamingIt) {
  const std::string ep = endpoint("readnan");
  FakeCoupler fake(ep, BadForce::fill);
  auto p = makeEuler(ep);
  p.initialize();  // the sizes are right: accepted
  const long nn = (kCells[0] + 1) * (kCells[1] + 1) * (kCells[2] + 1);
  std::vector<double> dm(nn), force(3 * nn);
  p.readData("node_mass_increment", dm);  // finite: read
  EXPECT_EQ(dm[kNodesLo[0] + 21 * (kNodesLo[1] + 11 * kNodesLo[2])], 0.5);
  expectThrowNaming([&] { p.readData("node_force", force); },
                    "non-finite node_force[16] = nan (item 5, component 1) at step 1",
                    "a NaN in node_force must be rejected");
  const std::string err = fake.errorText();
  EXPECT_NE(err.find("node_force[16] = nan is not finite"), std::string::npos) << err;
}

TEST(ParticipantStep, ANonFiniteValueIsRejectedByView) {
  const std::string ep = endpoint("viewinf");
  FakeCoupler fake(ep, [](Message& m) {
    double* dm = m.addF64("node_mass_increment", {kNodes});
    for (uint64_t n = 0; n < kNodes; ++n) dm[n] = 1.0;
    dm[kNodes - 1] = -std::numeric_limits<double>::infinity();  // the last value
  });
  auto p = makeEuler(ep);
  p.initialize();
  expectThrowNaming([&] { (void)p.view("node_mass_increment"); },
                    "non-finite node_mass_increment[23] = -inf",
                    "an infinite node_mass_increment must be rejected");
}

TEST(ParticipantStep, APinWeightOutsideTheUnitIntervalIsRejectedWhenRead) {
  const std::string ep = endpoint("pin");
  FakeCoupler fake(ep, [](Message& m) {
    double* w = m.addF64("node_pin_weight", {kNodes});
    double* v = m.addF64("node_pin_velocity", {kNodes, 3});
    for (uint64_t n = 0; n < kNodes; ++n) {
      w[n] = n % 2 ? 1.0 : -0.0;  // both ends of [0, 1] (and -0) are inside
      for (int c = 0; c < 3; ++c) v[3 * n + c] = 0.0;
    }
    w[7] = std::nextafter(1.0, 2.0);
  });
  auto p = makeEuler(ep);
  p.initialize();  // the sizes are right
  const long nn = (kCells[0] + 1) * (kCells[1] + 1) * (kCells[2] + 1);
  std::vector<double> w(nn), v(3 * nn);
  p.readData("node_pin_velocity", v);
  expectThrowNaming([&] { p.readData("node_pin_weight", w); },
                    "node_pin_weight[7] = 1 at step 1, outside [0, 1]",
                    "a pin weight above 1 must be rejected");
  const std::string err = fake.errorText();
  EXPECT_NE(err.find("node_pin_weight[7] = 1 is not in [0, 1]"), std::string::npos) << err;
}

TEST(ParticipantStep, ANonFiniteFractionIsRejectedWhenReadAsNonFinite) {
  const std::string ep = endpoint("frac");
  FakeCoupler fake(ep, [](Message& m) {
    double* fr = m.addF64("cell_artificial_fraction", {kBoxCells});
    fr[0] = 0.5, fr[1] = std::numeric_limits<double>::quiet_NaN();
  });
  auto p = makeEuler(ep);
  p.initialize();
  std::vector<double> alpha(kCells[0] * kCells[1] * kCells[2]);
  expectThrowNaming([&] { p.readData("cell_artificial_fraction", alpha); },
                    "non-finite cell_artificial_fraction[1] = nan (item 1, component 0)",
                    "a NaN fraction must be rejected");
}

TEST(ParticipantStep, AWrongSizeIsRejectedOnArrival) {
  const std::string ep = endpoint("size");
  FakeCoupler fake(ep, [](Message& m) { m.addF64("node_force", {kNodes - 1, 3}); });
  auto p = makeEuler(ep);
  expectThrowNaming([&] { p.initialize(); },
                    "array 'node_force' is float64 (23, 3), expected float64 (24, 3)",
                    "a node_force of the wrong size must be rejected");
}

/// cell item c of the reply box (global cell g): a value that tells cell and component apart
double cellValue(long g, int comp) { return 100.0 * static_cast<double>(g) + comp; }

TEST(ParticipantStep, ReplyDataIsSentAsFilledAndADiagonalStressGoesAsItsThreeComponents) {
  const std::string ep = endpoint("reply");
  FakeCoupler fake(ep, FakeCoupler::Reply{"diagonal"});
  auto p = makeEuler(ep);
  p.setDiagonalStress();
  p.setInterfaceVelocityImposed();
  p.initialize();
  EXPECT_EQ(fake.hello_stress, "diagonal");
  EXPECT_EQ(fake.hello_pin, "impose");
  ASSERT_TRUE(p.diagonalStress());
  const auto rc = p.replyCells(), rn = p.replyNodes();
  EXPECT_EQ(rc, (std::array<long, 6>{1, 1, 1, 3, 2, 2}));
  EXPECT_EQ(rn, (std::array<long, 6>{2, 3, 4, 6, 5, 7}));
  EXPECT_THROW((void)p.replyData("cell_stress"), celeris::UsageError);  // agreed: the diagonal
  EXPECT_TRUE(p.replyData("cell_energy").empty());  // totals only
  auto s = p.replyData("cell_stress_diagonal");
  auto d = p.replyData("cell_density");
  auto v = p.replyData("node_velocity");
  ASSERT_EQ(s.size(), 3 * kBoxCells);
  ASSERT_EQ(d.size(), kBoxCells);
  ASSERT_EQ(v.size(), 3 * kNodes);
  for (uint64_t c = 0; c < kBoxCells; ++c) {
    for (int k = 0; k < 3; ++k) s[3 * c + k] = -cellValue(static_cast<long>(c), k);
    d[c] = cellValue(static_cast<long>(c), 7);
  }
  for (uint64_t n = 0; n < kNodes; ++n) {
    for (int k = 0; k < 3; ++k) v[3 * n + k] = nodeValue(n, k);
  }
  p.advance(1e-6);
  const Message* m = fake.data();
  ASSERT_NE(m, nullptr);
  EXPECT_FALSE(m->has("cell_stress"));
  const auto ms = m->f64("cell_stress_diagonal", {kBoxCells, 3});
  const auto md = m->f64("cell_density", {kBoxCells});
  const auto mv = m->f64("node_velocity", {kNodes, 3});
  for (uint64_t c = 0; c < kBoxCells; ++c) {
    for (int k = 0; k < 3; ++k) EXPECT_EQ(ms[3 * c + k], -cellValue(static_cast<long>(c), k));
    EXPECT_EQ(md[c], cellValue(static_cast<long>(c), 7));
  }
  for (uint64_t n = 0; n < kNodes; ++n) {
    for (int k = 0; k < 3; ++k) EXPECT_EQ(mv[3 * n + k], nodeValue(n, k));
  }
  EXPECT_EQ(m->i64("reply_cells_lo", {3})[0], 1);
  EXPECT_FALSE(p.ongoing());
  p.finalize();
}

/// the block-sized arrays of the writeData() path: cell (i, j, k) of the 20 x 10 x 10 block
std::vector<double> blockStress(double shear) {
  std::vector<double> s(6 * kCells[0] * kCells[1] * kCells[2]);
  for (size_t c = 0; c < s.size() / 6; ++c) {
    for (int k = 0; k < 3; ++k) s[6 * c + k] = -cellValue(static_cast<long>(c), k);
    s[6 * c + 3] = s[6 * c + 4] = 0.0;
    s[6 * c + 5] = shear;
  }
  return s;
}

TEST(ParticipantStep, AWrittenStressIsSentAsItsDiagonalAndItsShearMustBeZero) {
  for (double shear : {0.0, 1e-300}) {
    const std::string ep = endpoint(shear == 0 ? "diag0" : "diag1");
    FakeCoupler fake(ep, FakeCoupler::Reply{"diagonal"});
    auto p = makeEuler(ep);
    p.setDiagonalStress();
    const auto stress = blockStress(shear);
    const std::vector<double> dens(kCells[0] * kCells[1] * kCells[2], 1.5),
        vel(3 * 21 * 11 * 11, 2.5);
    p.writeData("cell_stress", stress);
    p.writeData("cell_density", dens);
    p.writeData("node_velocity", vel);
    p.initialize();
    if (shear != 0) {
      // a shear component that is not 0 breaks the promise: refused, naming it
      try {
        p.advance(1e-6);
        FAIL() << "a non-zero shear with a diagonal stress must be refused";
      } catch (const celeris::UsageError& e) {
        const std::string w = e.what();
        // the box's first cell (1, 1, 1) is cell 1 + 20 (1 + 10) = 221 of the block
        EXPECT_NE(w.find("cell_stress[1331] (cell 221, component 5) = 1e-300"), std::string::npos)
            << w;
      }
      continue;
    }
    p.advance(1e-6);
    const Message* m = fake.data();
    ASSERT_NE(m, nullptr);
    const auto ms = m->f64("cell_stress_diagonal", {kBoxCells, 3});
    // the box's cells: (1, 1, 1) and (2, 1, 1) of the block
    for (long c = 0; c < 2; ++c) {
      for (int k = 0; k < 3; ++k) EXPECT_EQ(ms[3 * c + k], -cellValue(221 + c, k));
    }
    EXPECT_EQ(m->f64("cell_density", {kBoxCells})[1], 1.5);
    p.finalize();
  }
}

TEST(WireChecks, TheFusedChecksFindTheFirstBadValueAnywhere) {
  // every position of a value in blocks, vector lanes and tails: 1100 values (two blocks of 512
  // and a tail), one bad value at a time
  const size_t n = 1100;
  std::vector<double> src(n), dst(n);
  for (size_t i = 0; i < n; ++i) src[i] = 0.001 * static_cast<double>(i % 997);
  ASSERT_TRUE(celeris::wire::allInUnit(src.data(), n));
  ASSERT_EQ(celeris::wire::copyFinite(src.data(), dst.data(), n), n);
  EXPECT_EQ(dst, src);
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(),
                        std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity()};
  ASSERT_EQ(celeris::wire::copyInUnit(src.data(), dst.data(), n), n);
  EXPECT_EQ(dst, src);
  for (size_t at : {size_t(0), size_t(3), size_t(511), size_t(512), size_t(1023), size_t(1099)}) {
    for (double b : bad) {
      std::vector<double> s = src;
      s[at] = b;
      EXPECT_EQ(celeris::wire::copyFinite(s.data(), dst.data(), n), at) << at << " " << b;
      EXPECT_EQ(celeris::wire::copyInUnit(s.data(), dst.data(), n), at) << at << " " << b;
      EXPECT_FALSE(celeris::wire::allInUnit(s.data(), n)) << at << " " << b;
    }
    for (double b : {std::nextafter(1.0, 2.0), -1e-300}) {
      std::vector<double> s = src;
      s[at] = b;
      EXPECT_FALSE(celeris::wire::allInUnit(s.data(), n)) << at << " " << b;
      EXPECT_EQ(celeris::wire::copyInUnit(s.data(), dst.data(), n), at) << at << " " << b;
      EXPECT_EQ(celeris::wire::copyFinite(s.data(), dst.data(), n), n);  // finite
    }
    std::vector<double> s = src;
    s[at] = -0.0;
    EXPECT_TRUE(celeris::wire::allInUnit(s.data(), n)) << at;
    EXPECT_EQ(celeris::wire::copyInUnit(s.data(), dst.data(), n), n) << at;
  }
}
// coupling.scheduling (docs/coupling.md, "Waking the ranks"): batch by default, the calling
// thread's policy left alone with normal. Each case in a thread of its own (the policy is per
// thread), both at once (a participant without a coupler takes a while to give up).
TEST(ParticipantScheduling, BatchByDefaultAndNormalLeavesThePolicyAlone) {
  int policy[2] = {-1, -1}, before[2] = {-1, -1};
  auto make = [&](int i, std::vector<std::string> overrides) {
    sched_param none{};  // threads inherit the policy: earlier tests' participants made it batch
    sched_setscheduler(0, SCHED_OTHER, &none);
    before[i] = sched_getscheduler(0);
    celeris::Participant p("euler", kScene, 0, 1, endpoint(i ? "normal" : "batch"), overrides);
    policy[i] = sched_getscheduler(0);
  };
  std::thread a(make, 0, std::vector<std::string>{});
  std::thread b(make, 1, std::vector<std::string>{"coupling.scheduling=normal"});
  a.join();
  b.join();
  EXPECT_EQ(before[0], SCHED_OTHER);
  EXPECT_EQ(policy[0], SCHED_BATCH);
  EXPECT_EQ(before[1], SCHED_OTHER);
  EXPECT_EQ(policy[1], SCHED_OTHER);
}
}  // namespace
