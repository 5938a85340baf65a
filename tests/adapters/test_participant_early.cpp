// The body's kinematics early (docs/protocol.md §4.4), the adapter's side, against a fake coupler
// in a thread: HELLO says early=kinematics only after setEarlyKinematics() (and not with
// CELERIS_EARLY=off); a STEP flagged EARLY_KINEMATICS gets first a DATA flagged EARLY with the
// three node arrays that sendKinematics() was given, then the DATA with the rest and without
// them; advance() sends the early DATA itself when the solver did not; a STEP without the flag
// makes sendKinematics() a no-op and its DATA carries everything; a second call in a step, wrong
// sizes and a grid participant are usage errors.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "adapters/src/link.hpp"
#include "adapters/src/wire.hpp"
#include "celeris/participant.hpp"

namespace {
using celeris::wire::Link;
using celeris::wire::Message;
using celeris::wire::Type;
namespace flag = celeris::wire::flag;

const std::string kScene = std::string(CELERIS_SOURCE_DIR) + "/tests/adapters/dummy_scene.yaml";
constexpr uint64_t kNodes = 8, kElems = 1;

/// The coupler's side: registers the rank, sends one STEP with `flags` once its MESH came, keeps
/// every DATA that answers until one without EARLY, then STOP.
class FakeCoupler {
public:
  FakeCoupler(const std::string& endpoint, uint32_t flags)
      : link_(Link::Kind::Router, endpoint, "coupler", Link::Options{0.1, 50}),
        thread_([this, flags] { run(flags); }) {}
  ~FakeCoupler() {
    stop_ = true;
    thread_.join();
  }
  /// The DATA received, in order (waits up to 5 s for the last).
  const std::vector<Message>& data() {
    for (int i = 0; i < 50 && !done_; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    return data_;
  }
  std::atomic<bool> hello_seen{false};
  std::string hello_early;  ///< what HELLO said of `early` (valid once hello_seen)

private:
  void run(uint32_t flags) {
    std::string peer;
    bool stepped = false;
    const auto t0 = std::chrono::steady_clock::now();
    while (!stop_ && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(10)) {
      auto ev = link_.receive(50);
      if (ev.kind != Link::Event::Kind::Message) continue;
      Message& in = ev.message;
      if (in.type == Type::Hello) {
        peer        = ev.peer;
        hello_early = in.keyValues()["early"];
        hello_seen  = true;
        Message w(Type::Welcome);
        w.text = celeris::wire::keyValueText({{"method", "mifem"}, {"bulk", "zmq"}});
        link_.send(peer, std::move(w));
        link_.watch(peer);
      } else if (in.type == Type::Mesh && !stepped) {
        Message m(Type::Step);
        m.step = 1, m.time = 0, m.dt = 1e-6, m.flags = flags;
        double* f = m.addF64("node_force", {kNodes, 3});
        for (uint64_t i = 0; i < 3 * kNodes; ++i) f[i] = 0.0;
        link_.send(peer, std::move(m));
        stepped = true;
      } else if (in.type == Type::Data) {
        const bool early = in.flags & flag::kEarly;
        data_.push_back(std::move(in));
        if (!early) {
          link_.send(peer, Message(Type::Stop));
          done_ = true;
        }
      } else if (in.type == Type::Error) {
        done_ = true;
      }
    }
    done_ = true;
  }

  Link link_;
  std::atomic<bool> stop_{false}, done_{false};
  std::vector<Message> data_;
  std::thread thread_;
};

std::string endpoint(const char* tag) {
  return "ipc:///tmp/celeris-test-early-" + std::to_string(getpid()) + "-" + tag;
}

/// One unit hex, its arrays as a solver holds them (each value tells array, node and component
/// apart), written for advance().
struct Body {
  std::vector<int64_t> node_id{0, 1, 2, 3, 4, 5, 6, 7}, hex8{0, 1, 2, 3, 4, 5, 6, 7},
      elem_id{0}, faces{0, 3, 2, 1, 4, 5, 6, 7, 0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6, 3, 0, 4, 7};
  std::vector<uint8_t> owned = std::vector<uint8_t>(kNodes, 1);
  std::vector<double> x, v, a, stress = std::vector<double>(6 * kElems, -1e5),
                               rho = std::vector<double>(kElems, 2700.0),
                               mass = std::vector<double>(kNodes, 1.0);
  Body() {
    const double corner[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                 {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
    for (uint64_t n = 0; n < kNodes; ++n)
      for (int d = 0; d < 3; ++d) {
        x.push_back(0.3 + 0.1 * corner[n][d]);
        v.push_back(10.0 + n + 0.25 * d);
        a.push_back(-100.0 - n - 0.25 * d);
      }
  }
  celeris::Participant participant(const std::string& ep, bool early) {
    celeris::Participant p("lagrange", kScene, 0, 1, ep);
    p.setMesh(node_id, owned, hex8, elem_id);
    p.setSurface(faces, 1);
    p.setStableTimeStep(1e-6);
    if (early) p.setEarlyKinematics();
    p.writeData("node_position", x);
    p.writeData("node_velocity", v);
    p.writeData("node_acceleration", a);
    p.writeData("element_stress", stress);
    p.writeData("element_density", rho);
    p.writeData("node_mass", mass);
    return p;
  }
};

/// `m` carries `name` (`comps` values per item) with exactly `want`'s values.
void expectArray(const Message& m, const char* name, const std::vector<double>& want,
                 uint64_t comps) {
  ASSERT_TRUE(m.has(name)) << name;
  const auto got = comps == 1 ? m.f64(name, {want.size()})
                              : m.f64(name, {want.size() / comps, comps});
  ASSERT_EQ(got.size(), want.size()) << name;
  for (size_t i = 0; i < want.size(); ++i) EXPECT_EQ(got[i], want[i]) << name << "[" << i << "]";
}

/// `m` carries the three node arrays with exactly these values.
void expectKinematics(const Message& m, const std::vector<double>& x, const std::vector<double>& v,
                      const std::vector<double>& a) {
  expectArray(m, "node_position", x, 3);
  expectArray(m, "node_velocity", v, 3);
  expectArray(m, "node_acceleration", a, 3);
}

constexpr uint32_t kAsk = flag::kReplyArrays | flag::kEarlyKinematics;

/// A fake coupler that sends one STEP with `flags` and the body's participant (`early`: it
/// offers the kinematics early), initialized: the STEP is current.
struct Session {
  Session(const char* tag, uint32_t flags, bool early)
      : ep(endpoint(tag)), fake(ep, flags), p(b.participant(ep, early)) {
    p.initialize();
  }
  std::string ep;
  FakeCoupler fake;
  Body b;
  celeris::Participant p;
};

TEST(ParticipantEarly, SentKinematicsGoFirstAndTheDataCarriesTheRest) {
  Session s("sent", kAsk, true);
  auto& [ep, fake, b, p] = s;
  EXPECT_EQ(fake.hello_early, "kinematics");
  ASSERT_TRUE(p.earlyKinematicsRequested());
  // the step's kinematics, other values than the written ones: the early DATA carries these
  std::vector<double> x = b.x, v = b.v, a = b.a;
  for (auto& q : x) q += 1e-3;
  for (auto& q : v) q *= 2;
  for (auto& q : a) q *= 3;
  p.sendKinematics(x, v, a);
  EXPECT_FALSE(p.earlyKinematicsRequested());
  EXPECT_THROW(p.sendKinematics(x, v, a), celeris::UsageError);  // once a step
  p.advance(p.timeStep());
  const auto& d = fake.data();
  ASSERT_EQ(d.size(), 2u);
  EXPECT_TRUE(d[0].flags & flag::kEarly);
  EXPECT_EQ(d[0].step, 1);
  expectKinematics(d[0], x, v, a);
  EXPECT_FALSE(d[0].has("element_stress"));
  EXPECT_FALSE(d[1].flags & flag::kEarly);
  EXPECT_EQ(d[1].step, 1);
  EXPECT_FALSE(d[1].has("node_position"));
  EXPECT_FALSE(d[1].has("node_velocity"));
  EXPECT_FALSE(d[1].has("node_acceleration"));
  expectArray(d[1], "element_stress", b.stress, 6);
  expectArray(d[1], "element_density", b.rho, 1);
}

TEST(ParticipantEarly, AdvanceSendsThemEarlyWhenTheSolverDidNot) {
  Session s("late", kAsk, true);
  auto& [ep, fake, b, p] = s;
  p.advance(p.timeStep());
  const auto& d = fake.data();
  ASSERT_EQ(d.size(), 2u);
  EXPECT_TRUE(d[0].flags & flag::kEarly);
  expectKinematics(d[0], b.x, b.v, b.a);
  EXPECT_FALSE(d[1].has("node_velocity"));
  expectArray(d[1], "element_stress", b.stress, 6);
}

TEST(ParticipantEarly, AStepThatDoesNotAskGetsEverythingInOneData) {
  Session s("unasked", flag::kReplyArrays, true);
  auto& [ep, fake, b, p] = s;
  EXPECT_FALSE(p.earlyKinematicsRequested());
  std::vector<double> x(b.x.size(), -5.0);
  p.sendKinematics(x, b.v, b.a);  // not asked: nothing goes
  p.advance(p.timeStep());
  const auto& d = fake.data();
  ASSERT_EQ(d.size(), 1u);
  EXPECT_FALSE(d[0].flags & flag::kEarly);
  expectArray(d[0], "node_position", b.x, 3);  // the written arrays, not the unsent ones
  expectArray(d[0], "node_velocity", b.v, 3);
  expectArray(d[0], "element_density", b.rho, 1);
}

TEST(ParticipantEarly, HelloSaysItOnlyWhenOfferedAndNotSwitchedOff) {
  for (const bool switched_off : {false, true}) {
    // not offered; offered but CELERIS_EARLY=off in the environment
    if (switched_off) ::setenv("CELERIS_EARLY", "off", 1);
    Session s(switched_off ? "off" : "plain", flag::kReplyArrays, switched_off);
    ::unsetenv("CELERIS_EARLY");
    EXPECT_TRUE(s.fake.hello_seen);
    EXPECT_EQ(s.fake.hello_early, "");
    s.p.advance(s.p.timeStep());
    EXPECT_EQ(s.fake.data().size(), 1u);
  }
}

TEST(ParticipantEarly, WrongSizesAndAGridParticipantAreUsageErrors) {
  Session s("sizes", kAsk, true);
  auto& [ep, fake, b, p] = s;
  std::vector<double> short_v(3 * kNodes - 1, 0.0);
  try {
    p.sendKinematics(b.x, short_v, b.a);
    ADD_FAILURE() << "a short node_velocity was taken";
  } catch (const celeris::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("node_velocity"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(p.earlyKinematicsRequested());  // nothing went
  p.advance(p.timeStep());
  EXPECT_EQ(fake.data().size(), 2u);

  celeris::Participant g("euler", kScene, 0, 1, endpoint("grid"));
  g.setGrid({0, 0, 0}, {20, 10, 10});
  EXPECT_THROW(g.setEarlyKinematics(), celeris::UsageError);
}
}  // namespace
