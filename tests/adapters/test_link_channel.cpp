// The direct channel (docs/protocol.md §8): a participant's pipes, opened by the daemon's side
// through /proc/<pid>/fd at HELLO, carrying every message but heartbeats. Checks the switch-over
// at HELLO/WELCOME (a STEP the daemon sends right after WELCOME arrives after it), that MESH and
// DATA keep their order (a large message too, queued when the pipe is full), that bytes on a
// channel that are no message record are a Malformed event naming the peer (never a crash), that
// a killed peer is seen at once through its channel's EOF (well before the heartbeats' expiry),
// and the fallbacks: a pipe that cannot be opened or is not the announced one, and a peer that is
// told channel=zmq (another host, tcp) — then everything goes by ZeroMQ.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "adapters/src/channel.hpp"
#include "adapters/src/link.hpp"
#include "adapters/src/wire.hpp"
#include "core/error.hpp"

using namespace celeris::wire;
using K = Link::Event::Kind;
using Clock = std::chrono::steady_clock;

namespace {

std::string endpoint() {
  static int n = 0;
  return "ipc:///tmp/celeris-test-chan-" + std::to_string(getpid()) + "-" + std::to_string(++n) +
         ".sock";
}

/// The next event that is not a timeout, within `seconds`.
Link::Event next(Link& l, double seconds = 5.0, Link* other = nullptr) {
  const auto until = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < until) {
    auto ev = l.receive(10);
    if (ev.kind != K::Timeout) return ev;
    if (other) other->receive(0);  // lets a single-threaded other side flush its queue
  }
  return {};
}

Message hello(std::unique_ptr<ChannelOffer>& offer) {
  Message m(Type::Hello);
  std::vector<std::pair<std::string, std::string>> kv = {{"pid", std::to_string(getpid())}};
  if (offer) {
    for (auto& p : offer->helloKeys()) kv.push_back(p);
  }
  m.text = keyValueText(kv);
  return m;
}

/// The daemon's side of HELLO: open the offered channel (if `accept`), WELCOME by ZeroMQ, then
/// the channel; and with `step_at_once` a STEP right behind the WELCOME. Returns the peer.
std::string welcome(Link& router, bool accept, bool step_at_once) {
  auto ev = next(router);
  EXPECT_EQ(ev.kind, K::Message);
  EXPECT_EQ(ev.message.type, Type::Hello);
  auto kv = ev.message.keyValues();
  int r = -1, w = -1;
  std::string how = "zmq";
  if (accept && channelOffered(kv)) {
    openChannel(kv, r, w);
    how = "pipe";
  }
  Message m(Type::Welcome);
  m.text = keyValueText({{"channel", how}});
  router.send(ev.peer, std::move(m));
  if (how == "pipe") router.attachChannel(ev.peer, r, w);
  router.watch(ev.peer);
  if (step_at_once) {
    Message s(Type::Step);
    s.step = 1;
    s.dt   = 1e-6;
    router.send(ev.peer, std::move(s));
  }
  return ev.peer;
}

/// The participant's side: WELCOME (the first message), then the channel if it says pipe.
void useWelcome(Link& dealer, std::unique_ptr<ChannelOffer>& offer) {
  auto ev = next(dealer);
  ASSERT_EQ(ev.kind, K::Message);
  ASSERT_EQ(ev.message.type, Type::Welcome) << "WELCOME must be the first message";
  if (offer && ev.message.keyValues()["channel"] == "pipe") {
    int r = -1, w = -1;
    offer->take(r, w);
    dealer.attachChannel("", r, w);
  }
  offer.reset();
  dealer.watch("");
}

Message dataWith(Type t, long step, size_t n) {
  Message m(t);
  m.step = step;
  if (n) {
    double* p = m.addF64("payload", {n});
    for (size_t i = 0; i < n; ++i) p[i] = static_cast<double>(step) + 1e-3 * static_cast<double>(i);
  }
  return m;
}

bool payloadIs(const Message& m, long step, size_t n) {
  const auto* a = m.find("payload");
  if (!a || a->count() != n) return n == 0 && !a;
  const auto* p = static_cast<const double*>(a->data);
  for (size_t i = 0; i < n; ++i) {
    if (p[i] != static_cast<double>(step) + 1e-3 * static_cast<double>(i)) return false;
  }
  return true;
}

/// A participant rank in a child process: HELLO offering a channel, WELCOME, a MESH by the
/// channel, then `last` (its final sends); returns the child's pid (the parent's side).
template <class Last>
pid_t childPeer(const std::string& ep, Last last) {
  const pid_t child = fork();
  if (child == 0) {
    Link dealer(Link::Kind::Dealer, ep, "euler:0", {1.0, 10});
    auto offer = ChannelOffer::create();
    dealer.send("", hello(offer));
    useWelcome(dealer, offer);
    dealer.send("", dataWith(Type::Mesh, 0, 4));
    last(dealer);
    _exit(0);  // no close of the link: the process ends, as one killed after its last send
  }
  return child;
}

}  // namespace

TEST(LinkChannel, SwitchOverKeepsWelcomeFirstAndMeshBeforeData) {
  const std::string ep = endpoint();
  Link router(Link::Kind::Router, ep, "", {});
  Link dealer(Link::Kind::Dealer, ep, "lagrange:0", {});
  auto offer = ChannelOffer::create();
  dealer.send("", hello(offer));
  const std::string peer = welcome(router, true, true);  // STEP right behind the WELCOME
  ASSERT_TRUE(router.hasChannel(peer));
  useWelcome(dealer, offer);
  auto step = next(dealer);
  ASSERT_EQ(step.kind, K::Message);
  EXPECT_EQ(step.message.type, Type::Step);
  EXPECT_EQ(dealer.received().channel_messages, 1u);  // the STEP, through the channel

  // MESH, DATA pairs (a small array each) and one DATA of 4 MiB, more than the pipe holds
  const int pairs = 100;
  for (int i = 1; i <= pairs; ++i) {
    dealer.send("", dataWith(Type::Mesh, i, 8));
    dealer.send("", dataWith(Type::Data, i, i == 50 ? (size_t(1) << 19) : 3));
  }
  for (int i = 1; i <= pairs; ++i) {
    auto a = next(router, 10.0, &dealer);
    auto b = next(router, 10.0, &dealer);
    ASSERT_EQ(a.kind, K::Message) << a.error;
    ASSERT_EQ(b.kind, K::Message) << b.error;
    ASSERT_EQ(a.message.type, Type::Mesh) << "pair " << i;
    ASSERT_EQ(b.message.type, Type::Data) << "pair " << i;
    ASSERT_EQ(a.message.step, i);
    ASSERT_EQ(b.message.step, i);
    EXPECT_TRUE(payloadIs(a.message, i, 8));
    EXPECT_TRUE(payloadIs(b.message, i, i == 50 ? (size_t(1) << 19) : 3)) << "pair " << i;
    EXPECT_EQ(a.peer, "lagrange:0");
  }
  EXPECT_EQ(router.received().channel_messages, 2u * pairs);
  EXPECT_EQ(router.received().messages, 2u * pairs + 1);  // and the HELLO by ZeroMQ
}

TEST(LinkChannel, BytesThatAreNoRecordAreMalformedNamingThePeer) {
  const std::string ep = endpoint();
  Link router(Link::Kind::Router, ep, "", {});
  auto attach = [&](const std::string& peer, int& writer) {
    int up[2], down[2];
    ASSERT_EQ(pipe2(up, O_NONBLOCK), 0);
    ASSERT_EQ(pipe2(down, O_NONBLOCK), 0);
    router.attachChannel(peer, up[0], down[1]);  // not watched: no heartbeats to a fake peer
    writer = up[1];
    close(down[0]);
  };
  auto put = [](int fd, const std::vector<uint8_t>& b) {
    ASSERT_EQ(write(fd, b.data(), b.size()), static_cast<ssize_t>(b.size()));
  };
  // 1. garbage: Malformed, naming the peer; nothing more is read from that channel
  int w1 = -1;
  attach("euler:0", w1);
  put(w1, std::vector<uint8_t>{'g', 'a', 'r', 'b', 'a', 'g', 'e', '!', 0, 1, 2, 3});
  auto ev = next(router);
  ASSERT_EQ(ev.kind, K::Malformed);
  EXPECT_EQ(ev.peer, "euler:0");
  EXPECT_NE(ev.error.find("channel"), std::string::npos) << ev.error;
  // 2. a record of too many frames, and one of an absurd frame length
  int w2 = -1, w3 = -1;
  attach("euler:1", w2);
  std::vector<uint8_t> many = {'C', 'L', 'C', 'H', 0xe8, 0x03, 0, 0};  // 1000 frames
  put(w2, many);
  ev = next(router);
  ASSERT_EQ(ev.kind, K::Malformed);
  EXPECT_EQ(ev.peer, "euler:1");
  EXPECT_NE(ev.error.find("1000 frames"), std::string::npos) << ev.error;
  attach("euler:2", w3);
  std::vector<uint8_t> huge = {'C', 'L', 'C', 'H', 1, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0};  // 2^40 B
  put(w3, huge);
  ev = next(router);
  ASSERT_EQ(ev.kind, K::Malformed);
  EXPECT_EQ(ev.peer, "euler:2");
  // 3. a well-framed record whose header frame is bad: Malformed (the wire's check), and the
  //    channel goes on: the good message behind it arrives
  int w4 = -1;
  attach("lagrange:0", w4);
  std::vector<zmq::message_t> bad;
  bad.emplace_back("CLRS\x02\x00\x04\x00", 8);
  put(w4, channel::record(bad));
  Message good(Type::Data);
  good.step = 7;
  put(w4, channel::record(good.encode()));
  ev = next(router);
  ASSERT_EQ(ev.kind, K::Malformed);
  EXPECT_EQ(ev.peer, "lagrange:0");
  ev = next(router);
  ASSERT_EQ(ev.kind, K::Message) << ev.error;
  EXPECT_EQ(ev.message.type, Type::Data);
  EXPECT_EQ(ev.message.step, 7);
  // 4. a record cut short by the writer's exit: never a message (nor a crash)
  put(w4, std::vector<uint8_t>{'C', 'L', 'C', 'H', 1, 0, 0, 0, 48, 0});
  close(w4);
  ev = next(router, 0.3);
  EXPECT_EQ(ev.kind, K::Timeout);
  for (int fd : {w1, w2, w3}) close(fd);
}

TEST(LinkChannel, AKilledPeerIsSeenAtOnceThroughItsChannel) {
  const std::string ep = endpoint();
  const pid_t child  = childPeer(ep, [](Link&) { pause(); });  // killed there
  Link router(Link::Kind::Router, ep, "", {1.0, 10});  // heartbeats would take 10 s
  const std::string peer = welcome(router, true, false);
  auto mesh = next(router);
  ASSERT_EQ(mesh.kind, K::Message);
  EXPECT_EQ(mesh.message.type, Type::Mesh);
  EXPECT_EQ(router.received().channel_messages, 1u);
  kill(child, SIGKILL);
  auto ev = next(router, 5.0);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_EQ(ev.kind, K::PeerLost);
  EXPECT_EQ(ev.peer, "euler:0");
  // seen through the channel's EOF (the heartbeats' verdicts read "silent for 10.0 s" or "its
  // connection closed"), no wall time asserted
  EXPECT_NE(ev.error.find("its channel closed"), std::string::npos) << ev.error;
}

TEST(LinkChannel, ThePeersLastMessagesComeBeforeItsLoss) {
  // a participant sends its last messages (here MESH and BYE) by its channel and exits while
  // the router reads nothing; its next heartbeat to it fails (its ZeroMQ connection is gone):
  // what the channel holds must come first, then the loss. (The same order when the user
  // thread's receive() does the heartbeats, between two messages, is kept by the same rule in
  // Link::duties(); that interleaving, seen at the end of coupled runs as "euler rank 0 stopped
  // answering ... (its connection closed)" after its BYE, is not reproducible on demand here.)
  const std::string ep = endpoint();
  const pid_t child  = childPeer(ep, [](Link& dealer) { dealer.send("", Message(Type::Bye)); });
  Link router(Link::Kind::Router, ep, "", {0.05, 100});  // heartbeats every 50 ms
  welcome(router, true, false);
  int status = 0;
  waitpid(child, &status, 0);
  // a few heartbeat intervals without reading: the next receive() beats first
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  std::vector<Link::Event> evs;
  for (int i = 0; i < 3; ++i) evs.push_back(next(router, 5.0));
  ASSERT_EQ(evs[0].kind, K::Message) << evs[0].error;
  EXPECT_EQ(evs[0].message.type, Type::Mesh);
  ASSERT_EQ(evs[1].kind, K::Message) << evs[1].error;
  EXPECT_EQ(evs[1].message.type, Type::Bye);
  EXPECT_EQ(evs[2].kind, K::PeerLost);
}

TEST(LinkChannel, APeerToldZmqUsesZeroMqOnly) {
  // the daemon answers channel=zmq for a rank on another host or over tcp (coupler/daemon.cpp)
  const std::string ep = endpoint();
  Link router(Link::Kind::Router, ep, "", {});
  Link dealer(Link::Kind::Dealer, ep, "lagrange:0", {});
  auto offer = ChannelOffer::create();
  dealer.send("", hello(offer));
  const std::string peer = welcome(router, false, true);
  EXPECT_FALSE(router.hasChannel(peer));
  useWelcome(dealer, offer);
  EXPECT_FALSE(dealer.hasChannel(""));
  auto step = next(dealer);
  ASSERT_EQ(step.kind, K::Message);
  EXPECT_EQ(step.message.type, Type::Step);
  dealer.send("", dataWith(Type::Mesh, 1, 8));
  dealer.send("", dataWith(Type::Data, 1, 3));
  auto a = next(router), b = next(router);
  ASSERT_EQ(a.kind, K::Message);
  ASSERT_EQ(b.kind, K::Message);
  EXPECT_EQ(a.message.type, Type::Mesh);
  EXPECT_EQ(b.message.type, Type::Data);
  EXPECT_EQ(router.received().channel_messages, 0u);
  EXPECT_EQ(dealer.received().channel_messages, 0u);
}

TEST(LinkChannel, APipeThatIsNotTheAnnouncedOneIsRefused) {
  auto offer = ChannelOffer::create();
  auto keys  = offer->helloKeys();
  std::map<std::string, std::string> kv(keys.begin(), keys.end());
  kv["pid"] = std::to_string(getpid());
  int r = -1, w = -1;
  ASSERT_TRUE(channelOffered(kv));
  openChannel(kv, r, w);  // the real one opens
  EXPECT_GE(r, 0);
  EXPECT_GE(w, 0);
  close(r);
  close(w);
  auto refused = [&](std::map<std::string, std::string> bad, const char* why) {
    int r2 = -1, w2 = -1;
    try {
      openChannel(bad, r2, w2);
      ADD_FAILURE() << "opened a channel that is not the announced one (" << why << ")";
    } catch (const celeris::CommError& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  };
  auto wrong_ino = kv;
  wrong_ino["chan_down_ino"] = "12345";
  refused(wrong_ino, "not the announced pipe");
  auto closed_fd = kv;
  closed_fd["chan_up_fd"] = "987";
  refused(closed_fd, "cannot open");
  auto not_a_pipe = kv;
  const int file = open("/proc/self/exe", O_RDONLY);
  not_a_pipe["chan_up_fd"] = std::to_string(file);
  refused(not_a_pipe, "not the announced pipe");
  close(file);
  auto garbled = kv;
  garbled["chan_up_fd"] = "3x";
  refused(garbled, "bad channel announcement");
  EXPECT_FALSE(channelOffered({{"pid", "1"}}));  // an older participant offers none
}

namespace {
/// A router and a dealer on a fresh endpoint, without heartbeat sends of their own, after one
/// DATA (step 1) from the dealer: `first` is the router's event for it.
struct QuietPair {
  Link::Options slow = [] {
    Link::Options o;
    o.heartbeat_interval = 30.0;
    return o;
  }();
  std::string ep = endpoint();
  Link router{Link::Kind::Router, ep, "", slow};
  Link dealer{Link::Kind::Dealer, ep, "lagrange:0", slow};
  Link::Event first = [this] {
    Message m(Type::Data);
    m.step = 1;
    dealer.send("", std::move(m));
    return next(router);
  }();
};
}  // namespace

TEST(LinkWait, AMessageWhoseSignalASendTookIsStillReceived) {
  // receive() waits by poll(2) on the socket's descriptor, which ZeroMQ signals once per batch of
  // commands; a send processes those commands too, and then a message that has arrived is
  // readable without the descriptor saying so. receive() must still return it (not wait out the
  // timeout): after any send the socket is read before the wait (Link::net_dirty_).
  QuietPair q;
  Link& router = q.router;
  Link& dealer = q.dealer;
  const Link::Event& a = q.first;
  ASSERT_EQ(a.kind, K::Message);
  EXPECT_EQ(a.message.step, 1);
  for (int round = 2; round < 6; ++round) {
    Message m(Type::Data);
    m.step = round;
    dealer.send("", std::move(m));
    // the message and the command announcing it reach the router's socket meanwhile
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    Message s(Type::Step);
    s.step = round;
    s.dt   = 1e-6;
    router.send(a.peer, std::move(s));  // processes the socket's commands (takes the signal)
    auto b = router.receive(2000);      // one wait: the message is there already
    ASSERT_EQ(b.kind, K::Message) << "round " << round;
    EXPECT_EQ(b.message.step, round);
    auto c = next(dealer);
    ASSERT_EQ(c.kind, K::Message);
    EXPECT_EQ(c.message.step, round);
  }
}

TEST(LinkWait, AZeroTimeoutStillLooksOnce) {
  // receive(0) waits for nothing but looks at the descriptors once: a message that has arrived
  // is returned, and with nothing there it is a timeout at once
  QuietPair q;
  Link& router = q.router;
  Link& dealer = q.dealer;
  ASSERT_EQ(q.first.kind, K::Message);
  for (int round = 2; round < 5; ++round) {
    Message m(Type::Data);
    m.step = round;
    dealer.send("", std::move(m));
    std::this_thread::sleep_for(std::chrono::milliseconds(50));  // it reaches the router
    auto b = router.receive(0);
    ASSERT_EQ(b.kind, K::Message) << "round " << round;
    EXPECT_EQ(b.message.step, round);
  }
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(router.receive(0).kind, K::Timeout);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
}
