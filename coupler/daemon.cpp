#include "coupler/daemon.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <iterator>
#include <chrono>
#include <cstring>
#include <ctime>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <span>

#include "adapters/src/channel.hpp"
#include "adapters/src/link.hpp"
#include "adapters/src/wire.hpp"
#include "core/error.hpp"
#include "core/h5.hpp"
#include "core/json.hpp"
#include "core/log.hpp"
#include "coupler/method.hpp"
#include "coupler/stabilization.hpp"
#include "coupler/state.hpp"

namespace celeris::coupler {

namespace {
using Clock = std::chrono::steady_clock;
using wire::DType;
using wire::Message;
using wire::Type;
namespace flag = wire::flag;

double now() { return std::chrono::duration<double>(Clock::now().time_since_epoch()).count(); }
/// This thread's CPU time, s.
double cpuNow() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

/// Thrown to end the run: `reason` names who failed and when.
struct Failure {
  std::string reason;
};

/// One registered (or registering) rank of a participant.
struct Rank {
  std::string id;
  std::string participant;
  int rank = 0;
  bool hello = false, lost = false, bye = false;
  std::shared_ptr<Message> mesh;
  long awaiting = -1;  // step of the STEP whose DATA is outstanding
  std::optional<Message> data;
  double stable_dt = 0, wall_solve = 0;
  std::string pid, host;
  bool local = false;      ///< on the daemon's host: its clocks are the daemon's (legs below)
  double step_sent = 0;    ///< when the last STEP left the daemon
  /// per answered STEP, s: delivery (sent -> off the rank's socket), acceptance (-> back in the
  /// solver), packing (advance() -> DATA sent), return (-> off the daemon's socket)
  std::vector<float> legs[4];
  static constexpr size_t kMaxLegs = size_t(1) << 20;
  double received_at = 0;  ///< the rank's clock when its last answered STEP arrived (0: none)
  std::string bulk = "zmq";  ///< coupling.bulk as agreed at HELLO: shm or zmq
  std::string channel = "zmq";  ///< messages by the direct channel (pipe) or ZeroMQ (§8)
  /// euler: its stress is diagonal by construction (HELLO stress=diagonal, docs/protocol.md
  /// §4.1): its DATA carries cell_stress_diagonal (cells, 3) instead of cell_stress (cells, 6)
  bool diagonal_stress = false;
  /// euler: it imposes the interface velocity as the protocol says (HELLO pin=impose): v =
  /// target at weight 1, so the force and mass change there are not needed (sent as +0)
  bool pin_imposed = false;
  /// lagrange: it can send a step's kinematics early (HELLO early=kinematics); `early_asked`:
  /// the outstanding STEP asks for them; `early_data`: their DATA (flag EARLY), held until the
  /// next STEP (docs/protocol.md §4.4)
  bool early = false, early_asked = false;
  std::optional<Message> early_data;
};

/// Is the environment variable `name` set to "off" (a switch for comparisons)?
bool envOff(const char* name) {
  const char* e = std::getenv(name);
  return e && std::strcmp(e, "off") == 0;
}

std::string vecText(const std::array<long, 3>& v) { return strf("(%ld, %ld, %ld)", v[0], v[1], v[2]); }

/// Rows of `comps` = 3 values (xx yy zz) expanded into rows of 6 with zero shear (xy yz zx), n
/// rows, each value tested for finiteness in the same pass (the exponent test of
/// wire::allFinite, or-reduced without a branch): false when some value is not finite (dst
/// then partly written).
bool expandDiagonal(const double* src, double* dst, size_t n) noexcept {
  constexpr uint64_t kExponent = 0x7ff0000000000000ull;
  uint64_t bad = 0;
  for (size_t i = 0; i < n; ++i, src += 3, dst += 6) {
    uint64_t b0, b1, b2;
    std::memcpy(&b0, src, 8);
    std::memcpy(&b1, src + 1, 8);
    std::memcpy(&b2, src + 2, 8);
    bad |= ((b0 & kExponent) == kExponent) | ((b1 & kExponent) == kExponent) |
           ((b2 & kExponent) == kExponent);
    dst[0] = src[0];
    dst[1] = src[1];
    dst[2] = src[2];
    dst[3] = dst[4] = dst[5] = 0.0;
  }
  return bad == 0;
}

/// The first non-finite value of a received f64 array as (item, component), item = row of an
/// (n, comps) array; {-1, -1} when every value is finite or the array is absent.
std::pair<long, int> firstNonFinite(const Message& m, const char* name) {
  const wire::ArrayView* a = m.find(name);
  if (!a || a->dtype != DType::F64) return {-1, -1};
  const auto* v = static_cast<const double*>(a->data);
  const size_t n = a->count(), comps = a->ndim > 1 ? a->shape[1] : 1;
  if (wire::allFinite(v, n)) return {-1, -1};  // the common case, vectorised
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) return {static_cast<long>(i / comps), static_cast<int>(i % comps)};
  }
  return {-1, -1};
}

bool loopback(const std::string& ep) {
  if (ep.rfind("ipc://", 0) == 0 || ep.rfind("inproc://", 0) == 0) return true;
  for (const char* p : {"tcp://127.0.0.1:", "tcp://localhost:", "tcp://[::1]:"}) {
    if (ep.rfind(p, 0) == 0) return true;
  }
  return false;
}

/// Per-step diagnostics buffered in memory and appended to coupler.h5 in blocks.
struct Series {
  static constexpr const char* kNames[] = {"time",          "dt",
                                           "limiter",       "interface_work_euler",
                                           "interface_work_lagrange", "wall_euler",
                                           "wall_lagrange", "wall_coupler",
                                           "wall_wait",     "body_volume",
                                           "artificial_volume", "substeps",
                                           "beta",          "body_kinetic",
                                           "wetted_speed_max"};
  static constexpr size_t kCount = sizeof(kNames) / sizeof(kNames[0]);
  std::vector<double> rows[kCount];
  void add(const double (&v)[kCount]) {
    for (size_t i = 0; i < kCount; ++i) rows[i].push_back(v[i]);
  }
};

/// coupler.h5 /totals/<name>: one value per totals time, in this order (Daemon::recordTotals)
constexpr const char* kTotalsNames[] = {
    "time",          "mass",           "momentum_x",      "momentum_y",
    "momentum_z",    "energy",         "body_mass",       "body_momentum_x",
    "body_energy",   "background_mass", "background_momentum_x", "background_energy",
    "inflow_mass",   "inflow_momentum_x", "inflow_energy", "background_kinetic",
    "body_kinetic",  "split_energy"};

struct Totals {
  double time = 0;
  double body_mass = 0, body_momentum[3] = {0, 0, 0}, body_kinetic = 0, body_strain = 0;
  double bg_mass = 0, bg_momentum[3] = {0, 0, 0}, bg_kinetic = 0, bg_internal = 0;
  // boundary inflow rates of the background (per second)
  double in_mass = 0, in_momentum[3] = {0, 0, 0}, in_energy = 0;
  bool strain_known = true;
  bool ledger = false;  ///< the background reported its cumulative boundary inflow
  double ledger_mass = 0, ledger_momentum[3] = {0, 0, 0}, ledger_energy = 0;
  double reported_bg_mass = 0, reported_bg_momentum_x = 0, reported_bg_energy = 0;
  double mass() const { return body_mass + bg_mass; }
  double momentum(int d) const { return body_momentum[d] + bg_momentum[d]; }
  double energy() const { return body_kinetic + body_strain + bg_kinetic + bg_internal; }
};

class Daemon {
public:
  Daemon(const scene::Scene& s, const app::Args& args) : scene_(s), args_(args) {
    char here[256] = {0};
    gethostname(here, sizeof(here) - 1);
    host_ = here;
    coupling_ = *s.coupling;
    offset_   = coupling_.scheme == "css-offset";
    endpoint_ = args.option("--endpoint");
    if (endpoint_.empty()) {
      endpoint_ = "ipc://" + (std::filesystem::absolute(args.out_dir) / "coupler.sock").string();
    }
    if (!loopback(endpoint_)) {
      throw InputError(strf("--endpoint %s: binding a non-loopback address would expose the "
                            "coupler to the network, which needs CURVE keys this version does not "
                            "support; use ipc:// or tcp://127.0.0.1:PORT",
                            endpoint_.c_str()));
    }
    method_ = makeMethod(s);
    bg_.grid     = s.euler->grid;
    bg_.boundary = s.euler->boundary;
    const auto h = s.euler->grid.spacing();
    for (int d = 0; d < 3; ++d) {
      bg_.geom.lower[d] = s.euler->grid.lower[d];
      bg_.geom.h[d]     = h[d];
      bg_.geom.n[d]     = s.euler->grid.cells[d];
    }
    bg_.blocks.assign(s.euler->ranks, {});
    bg_.has_block.assign(s.euler->ranks, false);
    for (int r = 0; r < s.euler->ranks; ++r) addExpected("euler", r);
    for (int r = 0; r < s.lagrange->ranks; ++r) addExpected("lagrange", r);
    std::filesystem::create_directories(args.out_dir);
    h5_path_ = (std::filesystem::path(args.out_dir) / "coupler.h5").string();
  }

  int run();

private:
  // --- bookkeeping -----------------------------------------------------------------------------
  void addExpected(const std::string& p, int r) {
    Rank k;
    k.id          = strf("%s:%d", p.c_str(), r);
    k.participant = p;
    k.rank        = r;
    (p == "euler" ? euler_ : lagrange_).push_back(k.id);
    ranks_[k.id] = std::move(k);
  }
  Rank& rank(const std::string& id) { return ranks_.at(id); }
  std::vector<std::string>& group(const std::string& p) { return p == "euler" ? euler_ : lagrange_; }
  std::string who(const Rank& k) const { return strf("%s rank %d", k.participant.c_str(), k.rank); }
  std::string when() const { return strf("at step %ld, t = %.3g s", step_, time_); }

  [[noreturn]] void fail(const std::string& reason) { throw Failure{reason}; }

  void reply(const std::string& peer, const std::string& text) {
    Message m(Type::Error);
    m.step = step_;
    m.time = time_;
    m.text = text;
    link_->send(peer, std::move(m));
  }

  // --- the event pump --------------------------------------------------------------------------
  /// Handle events until `done()` holds; `what` names the wait for timeout messages.
  template <typename Pred, typename Why>
  void pump(Pred done, double timeout, Why why) {
    const double deadline = now() + timeout;
    while (!done()) {
      auto ev = link_->receive(50);
      if (ev.kind == wire::Link::Event::Kind::Timeout) {
        if (now() > deadline) fail(why());
        continue;
      }
      handle(std::move(ev));
    }
  }

  /// One event of the link: a lost or malformed peer, or a message to dispatch().
  void handle(wire::Link::Event&& ev) {
    using K = wire::Link::Event::Kind;
    auto it = ranks_.find(ev.peer);
    const bool known = it != ranks_.end() && it->second.hello;
    if (ev.kind == K::PeerLost) {
      if (known && !it->second.bye) {
        it->second.lost = true;
        fail(strf("%s stopped answering %s (%s)", who(it->second).c_str(), when().c_str(),
                  ev.error.c_str()));
      }
      return;
    }
    if (ev.kind == K::Malformed) {
      ++rejected_;
      log::warn("rejected a malformed message from '%s': %s", ev.peer.c_str(), ev.error.c_str());
      reply(ev.peer, "rejected: " + ev.error);
      if (known) {
        fail(strf("%s sent a malformed message %s: %s", who(it->second).c_str(), when().c_str(),
                  ev.error.c_str()));
      }
      return;
    }
    dispatch(ev.peer, std::move(ev.message));
  }

  /// The events already there, handled without waiting.
  void drainEvents() {
    while (true) {
      auto ev = link_->receive(0);
      if (ev.kind == wire::Link::Event::Kind::Timeout) return;
      handle(std::move(ev));
    }
  }

  void dispatch(const std::string& peer, Message&& m) {
    auto it = ranks_.find(peer);
    if (m.type == Type::Hello) {
      hello(peer, m);
      return;
    }
    if (it == ranks_.end() || !it->second.hello) {
      ++rejected_;
      log::warn("rejected %s from '%s': not a registered participant rank",
                wire::typeName(m.type), peer.c_str());
      reply(peer, strf("rejected %s: '%s' is not a registered participant rank; a participant "
                       "starts with HELLO",
                       wire::typeName(m.type), peer.c_str()));
      return;
    }
    Rank& k = it->second;
    switch (m.type) {
      case Type::Error:
        fail(strf("%s failed %s: %s", who(k).c_str(), when().c_str(), m.text.c_str()));
      case Type::Bye:
        k.bye = true;
        if (!finished_) fail(strf("%s left the coupling %s, before the run ended", who(k).c_str(),
                                  when().c_str()));
        return;
      case Type::Mesh:
        k.mesh = std::make_shared<Message>(std::move(m));
        if (registered_ && defer_surface_) {
          deferred_surface_.push_back(peer);  // the method is reading the body (earlyWork())
        } else if (registered_) {
          surfaceChanged(k);
        }
        return;
      case Type::Data:
        if (m.flags & wire::flag::kEarly) {
          // the kinematics of the outstanding step, ahead of the rest (docs/protocol.md §4.4)
          if (k.awaiting < 0 || m.step != k.awaiting || !k.early_asked || k.early_data) {
            const bool again = k.early_data && m.step == k.awaiting;
            reply(peer, strf("rejected early DATA for step %lld: %s",
                             static_cast<long long>(m.step),
                             again ? "the kinematics of that step came already"
                                   : "no early kinematics of that step are outstanding"));
            fail(strf("%s sent early DATA for step %lld, %s, %s", who(k).c_str(),
                      static_cast<long long>(m.step),
                      again ? "a second time" : "which was not asked for", when().c_str()));
          }
          k.early_data = std::move(m);
          return;
        }
        if (k.early_asked && !k.early_data && m.step == k.awaiting) {
          reply(peer, "rejected DATA: the STEP asked for the kinematics early (EARLY_KINEMATICS) "
                      "and no early DATA came first");
          fail(strf("%s answered step %lld without the early kinematics it was asked for, %s",
                    who(k).c_str(), static_cast<long long>(m.step), when().c_str()));
        }
        if (k.awaiting < 0 || m.step != k.awaiting) {
          reply(peer, strf("rejected DATA for step %lld: no step of that number is outstanding",
                           static_cast<long long>(m.step)));
          fail(strf("%s sent DATA for step %lld, which was not asked for, %s", who(k).c_str(),
                    static_cast<long long>(m.step), when().c_str()));
        }
        try {
          k.stable_dt = m.scalar("stable_dt");
          k.wall_solve = m.scalar("wall_solve");
          if (k.local && m.has("clocks")) {
            const auto c = m.f64("clocks", {4});
            const double t[6] = {k.step_sent, c[0], c[1], c[2], c[3], now()};
            bool ordered = k.step_sent > 0;  // a data request has no solver legs: skipped
            for (int i = 0; i < 5; ++i) ordered = ordered && t[i] <= t[i + 1];
            k.step_sent   = 0;  // one answer per STEP sent
            k.received_at = ordered ? c[0] : 0.0;
            if (ordered && k.legs[0].size() < Rank::kMaxLegs) {  // the first million, ~16 MB per rank
              for (int i = 0; i < 4; ++i) {
                k.legs[i].push_back(static_cast<float>(t[i + 1 + (i > 1)] - t[i + (i > 1)]));
              }
            }
          }
          if (!(k.stable_dt > 0)) throw wire::ProtocolError("stable_dt must be positive");
        } catch (const wire::ProtocolError& e) {
          reply(peer, std::string("rejected DATA: ") + e.what());
          fail(strf("%s sent invalid DATA %s: %s", who(k).c_str(), when().c_str(), e.what()));
        }
        k.data     = std::move(m);
        k.awaiting = -1;
        return;
      default:
        ++rejected_;
        log::warn("rejected unexpected %s from %s", wire::typeName(m.type), who(k).c_str());
        reply(peer, strf("rejected %s: participants do not send it", wire::typeName(m.type)));
        return;
    }
  }

  void hello(const std::string& peer, const Message& m) {
    auto kv = m.keyValues();
    const std::string part = kv["participant"];
    auto it = ranks_.find(peer);
    std::string problem;
    const std::string expect_id = part + ":" + kv["rank"];
    if (registered_) {
      problem = "registration is closed (the run has started)";
    } else if (it == ranks_.end()) {
      problem = strf("'%s' is not a participant rank of this scene (expected euler:0..%zu, "
                     "lagrange:0..%zu)",
                     peer.c_str(), euler_.size() - 1, lagrange_.size() - 1);
    } else if (expect_id != peer) {
      problem = strf("HELLO says %s but the socket identity is '%s'", expect_id.c_str(), peer.c_str());
    } else if (kv["protocol"] != std::to_string(wire::kVersion)) {
      problem = strf("protocol %s is not supported (this celeris-coupler speaks %u)",
                     kv["protocol"].c_str(), wire::kVersion);
    } else if (kv["size"] != std::to_string(group(part).size())) {
      problem = strf("%s runs on %s ranks but the scene says %zu", part.c_str(), kv["size"].c_str(),
                     group(part).size());
    } else if (kv["scene_hash"] != scene_.hash) {
      problem = strf("%s rank %s was started with scene hash %s (%s) but the coupler runs %s (%s): "
                     "start every process with the same scene and overrides",
                     part.c_str(), kv["rank"].c_str(), kv["scene_hash"].c_str(),
                     kv["scene_file"].c_str(), scene_.hash.c_str(), scene_.file.c_str());
    } else if (it->second.hello) {
      problem = strf("%s is already registered", peer.c_str());
    } else if (kv.count("stress") && kv["stress"] != "full" &&
               !(kv["stress"] == "diagonal" && part == "euler")) {
      problem = strf("HELLO says stress=%s: a participant announces stress=full, or (euler "
                     "only) stress=diagonal when its stress has no shear by construction",
                     kv["stress"].c_str());
    } else if (kv.count("early") && !(kv["early"] == "kinematics" && part == "lagrange")) {
      problem = strf("HELLO says early=%s: only the lagrange participant announces "
                     "early=kinematics (it sends a step's kinematics before its stresses, "
                     "docs/protocol.md §4.4)",
                     kv["early"].c_str());
    } else if (kv.count("pin") && !(kv["pin"] == "impose" && part == "euler")) {
      problem = strf("HELLO says pin=%s: only the euler participant announces pin=impose (it "
                     "imposes the interface velocity, docs/protocol.md §4.1)",
                     kv["pin"].c_str());
    }
    if (!problem.empty()) {
      ++rejected_;
      log::warn("refused registration of '%s': %s", peer.c_str(), problem.c_str());
      reply(peer, "refused: " + problem);
      if (it != ranks_.end() && !it->second.hello && !registered_ &&
          (kv["scene_hash"] != scene_.hash || kv["size"] != std::to_string(group(part).size()))) {
        fail(strf("%s was refused: %s", peer.c_str(), problem.c_str()));
      }
      return;
    }
    // coupling.bulk (docs/protocol.md §7): map the rank's two segments, or say why not
    std::string bulk = "zmq", bulk_why;
    std::shared_ptr<wire::Segment> up, down;
    if (problem.empty() && coupling_.bulk != "zmq") {
      if (!kv.count("shm_up_fd") || !kv.count("shm_down_fd")) {
        bulk_why = "the participant offered no shared-memory segment";
      } else if (kv["host"] != host_) {
        bulk_why = strf("the participant runs on %s, the coupler on %s", kv["host"].c_str(),
                        host_.c_str());
      } else {
        try {
          up   = wire::Segment::open(std::atol(kv["pid"].c_str()),
                                     std::atoi(kv["shm_up_fd"].c_str()), kv["shm_up_token"]);
          down = wire::Segment::open(std::atol(kv["pid"].c_str()),
                                     std::atoi(kv["shm_down_fd"].c_str()), kv["shm_down_token"]);
          bulk = "shm";
        } catch (const CommError& e) {
          bulk_why = e.what();
        }
      }
      if (bulk != "shm" && coupling_.bulk == "shm") {
        problem = strf("coupling.bulk is shm but the shared-memory segments of %s cannot be "
                       "used: %s",
                       peer.c_str(), bulk_why.c_str());
      }
    }
    if (!problem.empty()) {
      ++rejected_;
      log::warn("refused registration of '%s': %s", peer.c_str(), problem.c_str());
      reply(peer, "refused: " + problem);
      if (coupling_.bulk == "shm" && bulk != "shm") fail(strf("%s was refused: %s", peer.c_str(),
                                                              problem.c_str()));
      return;
    }
    if (bulk == "shm") {
      link_->attachSegments(peer, std::make_shared<wire::SegmentWriter>(down),
                            std::make_shared<wire::SegmentReader>(up));
    } else if (coupling_.bulk == "auto") {
      log::info("%s: bulk arrays by ZeroMQ frames (%s)", peer.c_str(), bulk_why.c_str());
    }
    Rank& k = it->second;
    k.hello = true;
    k.pid   = kv["pid"];
    k.host  = kv["host"];
    k.local = k.host == host_;
    k.bulk  = bulk;
    k.diagonal_stress = kv["stress"] == "diagonal";
    k.pin_imposed     = kv["pin"] == "impose";
    k.early           = kv["early"] == "kinematics";
    // the direct channel (docs/protocol.md §8): a rank on this host that offers one, over ipc
    int chan_r = -1, chan_w = -1;
    std::string chan_why;
    if (!wire::channelOffered(kv)) {
      chan_why = "the participant offered none";
    } else if (!k.local || endpoint_.rfind("ipc://", 0) != 0) {
      chan_why = "not on this host over ipc://";
    } else if (bulk != "shm") {
      // the pipe carries header frames; bulk arrays in frames would be copied through it twice
      chan_why = "its bulk arrays go by ZeroMQ frames (coupling.bulk)";
    } else {
      try {
        wire::openChannel(kv, chan_r, chan_w);
        k.channel = "pipe";
      } catch (const CommError& e) {
        chan_why = e.what();
      }
    }
    if (k.channel != "pipe") {
      log::info("%s: messages by ZeroMQ, no direct channel (%s)", peer.c_str(), chan_why.c_str());
    }
    Message w(Type::Welcome);
    w.text = wire::keyValueText({{"method", coupling_.method},
                                 {"scheme", coupling_.scheme},
                                 {"heartbeat_interval", strf("%g", coupling_.heartbeat_interval)},
                                 {"heartbeat_liveness", strf("%d", coupling_.heartbeat_liveness)},
                                 {"bulk", bulk},
                                 {"channel", k.channel},
                                 {"stress", k.diagonal_stress ? "diagonal" : "full"}});
    link_->send(peer, std::move(w));
    // the WELCOME went by ZeroMQ; everything after it goes through the channel
    if (k.channel == "pipe") link_->attachChannel(peer, chan_r, chan_w);
    link_->watch(peer);
    log::info("registered %s (pid %s on %s, bulk arrays by %s, messages by %s)", peer.c_str(),
              k.pid.c_str(), k.host.c_str(), bulk == "shm" ? "shared memory" : "ZeroMQ frames",
              k.channel == "pipe" ? "its direct channel" : "ZeroMQ");
  }

  // --- registration and meshes -----------------------------------------------------------------
  void registration();
  void buildBackground();
  void buildBody();
  void surfaceChanged(Rank& k);

  // --- steps -----------------------------------------------------------------------------------
  void sendEuler(double dt, double t, uint32_t flags, bool with_force, const Box3& reply);
  /// Compose the background's next STEP ahead, its force, mass change and pin arrays handed to
  /// the method as its outputs (Background::useOutputs()), so that sendEuler() sends it without
  /// gathering them: when the window lies inside one euler rank's block (its arrays are then
  /// the window's). Does nothing when one is composed already for this window, or otherwise.
  /// `beside`: called while a solver computes (earlyWork(), during the body's node pass): its
  /// time is the work beside the body (early_overlap_s_), not the coupler's compute.
  void prepareEuler(bool beside = false);
  struct PreparedStep {
    std::optional<Message> m;
    size_t rank = 0;           ///< index in euler_
    long generation = -1;      ///< bg_.out_generation its arrays got
    double* fraction = nullptr;  ///< (window cells), filled by sendEuler()
  };
  PreparedStep prepared_;
  /// CELERIS_TEST_BESIDE=off: every background DATA tested when it is assembled (comparisons)
  bool test_beside_ = !envOff("CELERIS_TEST_BESIDE");
  /// CELERIS_STEP_AHEAD=off: every STEP gathered (comparisons; the same bits either way)
  bool step_ahead_ = !envOff("CELERIS_STEP_AHEAD");
  long prepared_sent_ = 0, prepared_dropped_ = 0;  ///< STEPs sent without a gather; dropped
  void collect(const std::string& participant, const std::string& what);
  /// Send a STEP to `k`. A send over the direct channel wakes the participant inside the write;
  /// the time this thread then spends off the CPU (the participant running on its core) is
  /// counted as waiting, not as the coupler's compute (send_off_cpu_).
  /// Returns those seconds off the CPU.
  double sendStep(Rank& k, Message&& m);
  /// The background's state from its ranks' DATA. With `defer` (not on totals steps) the
  /// values' finiteness test waits for testEulerData(), which the loop calls while the body
  /// runs its step; what reads them before (the traction) has its output tested instead
  /// (tractionFinite()), a non-finite value read making it non-finite.
  void assembleEuler(bool totals, bool defer = false);
  /// ERROR and the end of the run for the first non-finite value of `name` in a background
  /// DATA `m` over the boxes rc (cells) and rn (nodes), naming the cell or node, its position,
  /// and the step and time of the DATA.
  void rejectNonFinite(Rank& k, const Message& m, const Box3& rc, const Box3& rn,
                       const char* name, long step, double time);
  void testEulerMessage(Rank& k, const Message& m, const Box3& rc, const Box3& rn, long step,
                        double time, bool serial = false);
  /// The finiteness test of the background DATA assembleEuler(., true) left untested (none:
  /// nothing to do). Before anything else reads them: the background's force and STEP
  /// (sendEuler() calls it first, before it releases the DATA the entries point to).
  void testEulerData();
  /// The body's traction (and its power) from untested background data is finite; if not, the
  /// data are tested now (which names the offending value and ends the run).
  void tractionFinite(const std::vector<double>& force, double power);
  struct UntestedData {
    Rank* k;
    const Message* m;
    Box3 rc, rn;
    long step;
    double time;
  };
  std::vector<UntestedData> untested_;
  double tested_beside_s_ = 0;  ///< testEulerData()'s seconds (beside the body's step)
  void sendLagrange(double dt, double t, uint32_t flags, const std::vector<double>* force);
  /// The body's state from its ranks' DATA; with `early`, its kinematics came first (early
  /// DATA, assembleKinematics(true) in earlyWork()) and the DATA carries the rest.
  void assembleLagrange(bool totals, bool early = false);
  /// node_position, node_velocity, node_acceleration of every lagrange rank into the body, from
  /// the early DATA (finiteness tested here) or the DATA (tested by assembleLagrange()).
  void assembleKinematics(bool early);
  /// ERROR and the end of the run for the first non-finite value of `names` in `m`, naming the
  /// node or element, its last position, the step and time.
  void guardLagrange(Rank& k, const Message& m, size_t part_index,
                     std::span<const char* const> names);
  /// the body's DATA arrays: all of them, the early DATA's, those of a DATA after early ones
  static constexpr const char* kStateArrays[] = {"node_position", "node_velocity",
                                                 "node_acceleration", "element_stress",
                                                 "element_density"};
  static constexpr std::span<const char* const> kKinematicArrays{kStateArrays, 3};
  static constexpr std::span<const char* const> kMaterialArrays{kStateArrays + 3, 2};
  /// Under an early STEP (docs/protocol.md §4.4): wait for every lagrange rank's early DATA,
  /// assemble the kinematics and run the method's early work while the body computes; adds
  /// to `t_comp` the part of it after the body's DATA came.
  void earlyWork(double v_shift, double& t_comp);
  long early_version_ = -1;  ///< body_.version after the last early kinematics
  double early_overlap_s_ = 0, early_after_s_ = 0;  ///< earlyWork(): beside the body, after it
  long early_steps_ = 0;
  /// earlyWork(): a new surface (MESH) that comes while the method reads the body is applied
  /// after it (surfaceChanged() rebuilds the body)
  bool defer_surface_ = false;
  long early_deferred_ = 0;  ///< of them, the surfaces applied after the early work
  std::vector<std::string> deferred_surface_;
  Box3 windowAround() const;
  void mirrorSymmetryPlanes();
  /// The cell box of the non-zero fractions; `nodes` gets the node box of the non-zero forces
  /// and mass changes (sendEuler() ships only these).
  Box3 forceBoxes(Box3& nodes) const;
  void coupledLoop();
  Totals totals() const;
  void recordTotals(double t);
  double splitEnergy(const Totals& b) const;
  void energyGuard();
  double beta();
  void flushSeries();
  void writeSummary(const std::string& status, const std::string& reason, double wall);
  void abortAll(const std::string& reason);

  const scene::Scene& scene_;
  const app::Args& args_;
  scene::CouplingSpec coupling_;
  bool offset_ = false;
  std::string endpoint_, h5_path_;
  std::unique_ptr<wire::Link> link_;
  std::unique_ptr<Method> method_;
  std::map<std::string, Rank> ranks_;
  std::vector<std::string> euler_, lagrange_;
  bool registered_ = false, finished_ = false;
  long rejected_ = 0;

  Background bg_;
  Body body_;
  long step_   = 0;
  double time_ = 0;

  // diagnostics
  std::unique_ptr<h5::File> h5_;
  Series series_;
  size_t series_written_ = 0;
  double last_flush_ = 0;
  std::vector<Totals> totals_;
  double inflow_mass_ = 0, inflow_momentum_[3] = {0, 0, 0}, inflow_energy_ = 0;
  std::string host_;  ///< this host's name (a participant on it may use segments and a channel)
  double wall_euler_ = 0, wall_lagrange_ = 0, wall_coupler_ = 0, wall_loop_ = 0;
  std::vector<size_t> send_order_;  ///< sendEuler(): the ranks, the largest STEP first
  // the coupler's message work (building STEPs, checking and scattering DATA), part of its
  // compute: wall_pack_ in sendEuler/sendLagrange, wall_unpack_ in assembleEuler/assembleLagrange
  double wall_pack_ = 0, wall_unpack_ = 0, loop_pack_ = 0, loop_unpack_ = 0;
  std::map<std::string, std::vector<float>> start_skew_;  ///< per participant, s (collect())
  double work_euler_ = 0, work_lagrange_ = 0;
  // coupledLoop()'s phases (css-offset), summary timing.coupler_phases_ms_per_step
  enum { kPhAssembleLagrange, kPhBackground, kPhMirror, kPhPackEuler, kPhAssembleEuler, kPhBody,
         kPhCount };
  double phase_[kPhCount] = {};
  Json phase_timing_;
  double beta_ = 0;
  double beta_dt_ = 0, beta_z_ = 0, beta_m_ = 0;  ///< the dt, Z_E and m that beta_ was computed with
  // added-mass stabilisation (coupling.stabilization; coupler/stabilization.hpp)
  bool added_mass_ = false;
  ImpedanceModel impedance_;
  std::vector<double> node_added_mass_, node_normal_;
  std::vector<double> x_old_;  ///< the body's positions before the step (interface work)
  double added_mass_max_ratio_ = 0;  ///< largest m_a / m of a node seen (diagnostic)
  long warnings_counts_ = 0;
};

// --- registration --------------------------------------------------------------------------------
void Daemon::registration() {
  auto all = [&] {
    for (auto& [id, k] : ranks_) {
      if (!k.hello || !k.mesh) return false;
    }
    return true;
  };
  auto missing = [&] {
    std::string s;
    for (auto& [id, k] : ranks_) {
      if (!k.hello || !k.mesh) s += (s.empty() ? "" : ", ") + who(k);
    }
    return s;
  };
  const double t0 = now();
  const double deadline = t0 + coupling_.connect_timeout;
  while (!all()) {
    pump([&] { return all() || now() > deadline; }, coupling_.connect_timeout + 1.0,
         [] { return std::string("registration timed out"); });
    if (!all()) {
      fail(strf("%s did not register within %.0f s (coupling.connect_timeout)", missing().c_str(),
                coupling_.connect_timeout));
    }
  }
  try {
    buildBackground();
    buildBody();
  } catch (const CommError& e) {
    fail(strf("invalid mesh: %s", e.what()));
  }
  registered_ = true;
  // pin's nodes of weight 1 get +0 force and mass change (and the work only they need is left
  // out) when every euler rank said it imposes the interface velocity
  bool imposed = coupling_.interface_velocity == "pin" && !euler_.empty();
  for (const std::string& r : euler_) imposed = imposed && rank(r).pin_imposed;
  bg_.pin_imposed = imposed;
  bg_.pin          = coupling_.interface_velocity == "pin";
  if (coupling_.interface_velocity == "pin") {
    log::info("interface velocity: pin, %s", imposed ? "imposed by every euler rank (pin=impose): "
                                                       "no force or mass change at nodes of weight 1"
                                                     : "not announced by every euler rank: the full "
                                                       "force and mass change at every node");
  }
  log::info("all %zu ranks registered in %.2f s: grid %d x %d x %d cells on %zu rank(s), body of "
            "%zu nodes, %zu elements, %zu boundary faces on %zu rank(s)",
            ranks_.size(), now() - t0, bg_.grid.cells[0], bg_.grid.cells[1], bg_.grid.cells[2],
            euler_.size(), body_.nodes(), body_.elems(), body_.faces.size() / 4,
            lagrange_.size());
}

void Daemon::buildBackground() {
  for (size_t r = 0; r < euler_.size(); ++r) {
    Rank& k = rank(euler_[r]);
    const Message& m = *k.mesh;
    try {
      const auto lo = m.f64("grid_lower", {3}), hi = m.f64("grid_upper", {3});
      const auto cells = m.i64("grid_cells", {3});
      const auto clo = m.i64("cell_lo", {3}), chi = m.i64("cell_hi", {3});
      for (int d = 0; d < 3; ++d) {
        const double tol = 1e-12 * (std::abs(bg_.grid.upper[d] - bg_.grid.lower[d]));
        if (std::abs(lo[d] - bg_.grid.lower[d]) > tol || std::abs(hi[d] - bg_.grid.upper[d]) > tol ||
            cells[d] != bg_.grid.cells[d]) {
          throw wire::ProtocolError("grid_lower/grid_upper/grid_cells differ from the scene's "
                                    "euler.grid");
        }
        if (clo[d] < 0 || chi[d] > cells[d] || clo[d] >= chi[d]) {
          throw wire::ProtocolError(strf("cell block [%lld, %lld) in direction %d is empty or "
                                         "outside the grid",
                                         static_cast<long long>(clo[d]),
                                         static_cast<long long>(chi[d]), d));
        }
        bg_.blocks[r].lo[d] = clo[d];
        bg_.blocks[r].hi[d] = chi[d];
      }
      bg_.has_block[r] = true;
    } catch (const wire::ProtocolError& e) {
      reply(k.id, std::string("rejected MESH: ") + e.what());
      throw CommError(strf("euler rank %zu MESH: %s", r, e.what()));
    }
  }
  bg_.checkTiling();
}

void Daemon::buildBody() {
  std::vector<const Message*> meshes;
  for (const auto& id : lagrange_) meshes.push_back(rank(id).mesh.get());
  try {
    body_.build(meshes);
  } catch (const wire::ProtocolError& e) {
    for (const auto& id : lagrange_) reply(id, std::string("rejected MESH: ") + e.what());
    throw CommError(e.what());
  }
}

void Daemon::surfaceChanged(Rank& k) {
  try {
    const auto x = body_.x;
    buildBody();
    if (!x.empty() && x.size() == body_.x.size()) body_.x = x;
    body_.markWetted(bg_);
    log::info("%s sent a new surface (version %ld): %zu boundary faces", who(k).c_str(),
              body_.faces_version, body_.faces.size() / 4);
  } catch (const CommError& e) {
    fail(strf("%s sent an invalid surface %s: %s", who(k).c_str(), when().c_str(), e.what()));
  }
}

// --- exchanges -----------------------------------------------------------------------------------
void Daemon::collect(const std::string& participant, const std::string& what) {
  auto& ids = group(participant);
  auto done = [&] {
    for (const auto& id : ids) {
      if (rank(id).awaiting >= 0) return false;
    }
    return true;
  };
  auto late = [&] {
    std::string s;
    for (const auto& id : ids) {
      if (rank(id).awaiting >= 0) s += (s.empty() ? "" : ", ") + who(rank(id));
    }
    return strf("%s did not answer %s within %.0f s (coupling.step_timeout) %s", s.c_str(),
                what.c_str(), coupling_.step_timeout, when().c_str());
  };
  pump(done, coupling_.step_timeout, late);
  // how far apart the ranks' STEPs arrived (docs/coupling.md, "Waking the ranks")
  if (ids.size() < 2) return;
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& id : ids) {
    Rank& k = rank(id);
    if (!(k.received_at > 0)) return;  // a rank elsewhere, or a data request
    lo = std::min(lo, k.received_at);
    hi = std::max(hi, k.received_at);
    k.received_at = 0;
  }
  auto& skew = start_skew_[participant];
  if (skew.size() < Rank::kMaxLegs) skew.push_back(static_cast<float>(hi - lo));
}

namespace {
/// Is the value anything but +0 (bitwise: -0 counts, so that leaving it out changes no bit)?
inline bool nonzeroBits(double v) {
  uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b != 0;
}

/// Copy the sub-box `sub` of an array over box `from` (x fastest, `comps` values per item) into
/// a compact array over `sub`, row by row; part `part` of `parts` equal ranges of the rows.
void gatherRows(const Box3& from, const Box3& sub, int comps, const double* src, double* dst,
                int part = 0, int parts = 1) {
  const long nx = from.hi[0] - from.lo[0], ny = from.hi[1] - from.lo[1];
  const size_t row = static_cast<size_t>(comps) * static_cast<size_t>(sub.hi[0] - sub.lo[0]);
  const long sy = sub.hi[1] - sub.lo[1], rows = sy * (sub.hi[2] - sub.lo[2]);
  const long r0 = rows * part / parts, r1 = rows * (part + 1) / parts;
  dst += row * static_cast<size_t>(r0);
  for (long r = r0; r < r1; ++r) {
    const long j = sub.lo[1] + r % sy, k = sub.lo[2] + r / sy;
    const long w = (sub.lo[0] - from.lo[0]) + nx * ((j - from.lo[1]) + ny * (k - from.lo[2]));
    std::memcpy(dst, src + static_cast<size_t>(comps) * w, row * sizeof(double));
    dst += row;
  }
}
}  // namespace

Box3 Daemon::forceBoxes(Box3& nodes) const {
  // the cells with a non-zero fraction and the nodes with a non-zero force or mass change: the
  // STEP's arrays cover only these (the participant reads zeros elsewhere). Row by row: the
  // first and the last non-zero item of each row.
  auto box = [](const Box3& over, auto&& nonzero) {
    Box3 b;
    bool any = false;
    const long nx = over.hi[0] - over.lo[0];
    long q = 0;
    for (long k = over.lo[2]; k < over.hi[2]; ++k)
      for (long j = over.lo[1]; j < over.hi[1]; ++j, q += nx) {
        long i0 = 0, i1 = nx;
        while (i0 < nx && !nonzero(q + i0)) ++i0;
        if (i0 == nx) continue;
        while (!nonzero(q + i1 - 1)) --i1;
        const long lo[3] = {over.lo[0] + i0, j, k}, hi[3] = {over.lo[0] + i1, j + 1, k + 1};
        for (int d = 0; d < 3; ++d) {
          b.lo[d] = any ? std::min(b.lo[d], lo[d]) : lo[d];
          b.hi[d] = any ? std::max(b.hi[d], hi[d]) : hi[d];
        }
        any = true;
      }
    return b;
  };
  const double* fr = bg_.fraction.data();
  const double* f  = bg_.forceOut();
  const double* dm = bg_.dmassOut();
  // interface_velocity: pin — a pinned node (weight > 0) is shipped even where its force is 0
  const double* pw = bg_.pin ? bg_.pinWeightOut() : nullptr;
  nodes = box(bg_.window.nodes(), [&](long q) {
    return nonzeroBits(f[3 * q]) || nonzeroBits(f[3 * q + 1]) || nonzeroBits(f[3 * q + 2]) ||
           nonzeroBits(dm[q]) || (pw && nonzeroBits(pw[q]));
  });
  return box(bg_.window, [&](long q) { return nonzeroBits(fr[q]); });
}

void Daemon::prepareEuler(bool beside) {
  if (!step_ahead_) return;
  if (prepared_.m && prepared_.generation == bg_.out_generation) return;  // composed already
  if (prepared_.m) {
    prepared_.m.reset();  // for outputs the method no longer writes (abandoned: never sent)
    ++prepared_dropped_;
  }
  const Box3 cells = bg_.window, nodes = cells.nodes();
  if (cells.empty()) return;
  size_t r = euler_.size();
  for (size_t i = 0; i < euler_.size(); ++i) {
    if (cells.intersect(bg_.blocks[i]) == cells) r = i;
  }
  if (r == euler_.size()) return;  // the window spans blocks: sendEuler() gathers
  const double t0 = now();
  Rank& k   = rank(euler_[r]);
  Message m = link_->compose(k.id, Type::Step);
  const uint64_t nc = static_cast<uint64_t>(cells.count()), nn = static_cast<uint64_t>(nodes.count());
  m.add("cells_lo", DType::I64, {3}, cells.lo.data());
  m.add("cells_hi", DType::I64, {3}, cells.hi.data());
  m.add("nodes_lo", DType::I64, {3}, nodes.lo.data());
  m.add("nodes_hi", DType::I64, {3}, nodes.hi.data());
  // the same arrays in the same order as sendEuler()'s gathered STEP, over the whole window
  double* f  = m.addF64("node_force", {nn, 3});
  double* dm = m.addF64("node_mass_increment", {nn});
  double* fr = m.addF64("cell_artificial_fraction", {nc});
  double* pw = bg_.pin ? m.addF64("node_pin_weight", {nn}) : nullptr;
  double* pv = bg_.pin ? m.addF64("node_pin_velocity", {nn, 3}) : nullptr;
  bg_.useOutputs(f, dm, pw, pv);
  // the force and mass change zeroed now (the body runs its node pass meanwhile), not by the
  // method after the body's DATA came
  std::memset(f, 0, 3 * nn * sizeof(double));
  std::memset(dm, 0, nn * sizeof(double));
  bg_.out_zeroed           = true;
  prepared_.m              = std::move(m);
  prepared_.rank           = r;
  prepared_.generation     = bg_.out_generation;
  prepared_.fraction       = fr;
  (beside ? early_overlap_s_ : wall_pack_) += now() - t0;
}

void Daemon::sendEuler(double dt, double t, uint32_t flags, bool with_force, const Box3& reply) {
  testEulerData();  // (done beside the body in the loop; k.data is released below)
  const double t0 = now();
  double off_cpu = 0;  // s off the CPU inside the sends (counted as waiting)
  const Box3 wcells = bg_.window, wnodes = bg_.window.nodes();
  // the STEP composed ahead, its arrays the method's outputs since (prepareEuler()): sent as it
  // is, the window's every node and cell (the other ranks' blocks miss the window: theirs are
  // empty); otherwise the boxes of the non-zero values, gathered from wherever the outputs are
  // (a new window drops the outputs, Background::setWindow(): another generation)
  const bool prepared = with_force && prepared_.m && prepared_.generation == bg_.out_generation;
  if (with_force && prepared_.m && !prepared) {
    prepared_.m.reset();
    ++prepared_dropped_;
  }
  Box3 fcells, fnodes;
  if (prepared) {
    fcells = wcells, fnodes = wnodes;
  } else if (with_force) {
    fcells = forceBoxes(fnodes);
  }
  // the rank with the most to read first (its acceptance and reading start sooner; a rank
  // without the body answers an empty STEP quickly anyway); ties in rank order
  std::vector<size_t>& order = send_order_;
  order.resize(euler_.size());
  for (size_t r = 0; r < order.size(); ++r) order[r] = r;
  if (with_force) {
    auto items = [&](size_t r) {
      return 8 * fnodes.intersect(bg_.blocks[r].nodes()).count() +
             fcells.intersect(bg_.blocks[r]).count();
    };
    std::stable_sort(order.begin(), order.end(),
                     [&](size_t a, size_t b) { return items(a) > items(b); });
  }
  for (const size_t r : order) {
    Rank& k = rank(euler_[r]);
    const Box3 block = bg_.blocks[r];
    const bool ahead = prepared && r == prepared_.rank;
    Message m = ahead ? std::move(*prepared_.m) : link_->compose(k.id, Type::Step);
    m.step  = step_;
    m.time  = t;
    m.dt    = dt;
    m.flags = flags;
    if (ahead) {
      prepared_.m.reset();
      std::memcpy(prepared_.fraction, bg_.fraction.data(), wcells.count() * sizeof(double));
      bg_.dropOutputs();  // the receiver's now: the method writes the vectors again
      ++prepared_sent_;
    } else {
      const Box3 cells = with_force ? fcells.intersect(block) : Box3{};
      const Box3 nodes = with_force ? fnodes.intersect(block.nodes()) : Box3{};
      m.add("cells_lo", DType::I64, {3}, cells.lo.data());
      m.add("cells_hi", DType::I64, {3}, cells.hi.data());
      m.add("nodes_lo", DType::I64, {3}, nodes.lo.data());
      m.add("nodes_hi", DType::I64, {3}, nodes.hi.data());
      if (with_force) {
        double* f  = m.addF64("node_force", {static_cast<uint64_t>(nodes.count()), 3});
        double* dm = m.addF64("node_mass_increment", {static_cast<uint64_t>(nodes.count())});
        double* fr = m.addF64("cell_artificial_fraction", {static_cast<uint64_t>(cells.count())});
        // coupling.interface_velocity: pin
        const bool pin = bg_.pin;
        double* pw = pin ? m.addF64("node_pin_weight", {static_cast<uint64_t>(nodes.count())})
                         : nullptr;
        double* pv = pin ? m.addF64("node_pin_velocity", {static_cast<uint64_t>(nodes.count()), 3})
                         : nullptr;
        // the rows over the method's threads (the copies are most of the packing)
        const double* of  = bg_.forceOut();
        const double* odm = bg_.dmassOut();
        const double* opw = pin ? bg_.pinWeightOut() : nullptr;
        const double* opv = pin ? bg_.pinVelocityOut() : nullptr;
        auto gather = [&](int part, int parts) {
          if (!nodes.empty()) {
            gatherRows(wnodes, nodes, 3, of, f, part, parts);
            gatherRows(wnodes, nodes, 1, odm, dm, part, parts);
            if (pin) {
              gatherRows(wnodes, nodes, 1, opw, pw, part, parts);
              gatherRows(wnodes, nodes, 3, opv, pv, part, parts);
            }
          }
          if (!cells.empty()) gatherRows(wcells, cells, 1, bg_.fraction.data(), fr, part, parts);
        };
        if (nodes.count() + cells.count() > 4096) {
          method_->parallel(gather);
        } else {
          gather(0, 1);
        }
      }
    }
    const bool totals = flags & flag::kTotals;
    const Box3 rc = totals ? block : reply.intersect(block);
    const Box3 rn = totals ? block.nodes() : reply.nodes().intersect(block.nodes());
    m.add("reply_cells_lo", DType::I64, {3}, rc.lo.data());
    m.add("reply_cells_hi", DType::I64, {3}, rc.hi.data());
    m.add("reply_nodes_lo", DType::I64, {3}, rn.lo.data());
    m.add("reply_nodes_hi", DType::I64, {3}, rn.hi.data());
    k.awaiting = step_;
    k.data.reset();
    method_->prepare(false);  // the solvers run now: the method's threads sleep
    off_cpu += sendStep(k, std::move(m));
  }
  wall_pack_ += now() - t0 - off_cpu;
}

double Daemon::sendStep(Rank& k, Message&& m) {
  const double w0 = now(), c0 = cpuNow();
  k.step_sent = w0;  // the participant may take the STEP before the write returns
  link_->send(k.id, std::move(m));
  return std::max(0.0, (now() - w0) - (cpuNow() - c0));
}

void Daemon::rejectNonFinite(Rank& k, const Message& m, const Box3& rc, const Box3& rn,
                             const char* name, long step, double time) {
  // guard: non-finite data names the cell or node, its position, the step and the time
  const auto [item, comp] = firstNonFinite(m, name);
  if (item < 0) return;
  const bool node = name[0] == 'n';
  const Box3& b   = node ? rn : rc;
  const long nx = b.hi[0] - b.lo[0], ny = b.hi[1] - b.lo[1];
  const long gi[3] = {b.lo[0] + item % nx, b.lo[1] + (item / nx) % ny, b.lo[2] + item / (nx * ny)};
  double x[3];
  for (int d = 0; d < 3; ++d) x[d] = bg_.geom.lower[d] + (gi[d] + (node ? 0.0 : 0.5)) * bg_.geom.h[d];
  const wire::ArrayView* av = m.find(name);
  const size_t comps = av->ndim > 1 ? av->shape[1] : 1;
  const double val = static_cast<const double*>(av->data)[item * comps + comp];
  reply(k.id, strf("rejected DATA: %s is not finite", name));
  fail(strf("%s sent a non-finite %s[%d] = %g at %s (%ld, %ld, %ld) at (%.6g, %.6g, %.6g) m "
            "at step %ld, t = %.6g s: the background's state is not finite",
            who(k).c_str(), name, comp, val, node ? "node" : "cell", gi[0], gi[1], gi[2], x[0],
            x[1], x[2], step, time));
}

void Daemon::testEulerMessage(Rank& k, const Message& m, const Box3& rc, const Box3& rn,
                              long step, double time, bool serial) {
  // (a diagonal rank sends no cell_stress: its cell_stress_diagonal is tested as expanded)
  // The test in parts on the method's threads (the arrays, ~1 MB a step on the seed, come
  // cold from the rank: two cores read them faster than one); the first bad value is then
  // looked for serially (rejectNonFinite(), which fails the run).
  static constexpr const char* kTested[] = {"cell_stress", "cell_density", "cell_energy",
                                            "node_velocity"};
  const wire::ArrayView* tested[4] = {};
  for (int a = 0; a < 4; ++a) {
    const wire::ArrayView* av = m.find(kTested[a]);
    tested[a] = av && av->dtype == DType::F64 ? av : nullptr;
  }
  std::atomic<bool> any_bad{false};
  auto test = [&](int part, int parts) {
    const size_t p = static_cast<size_t>(part), np = static_cast<size_t>(parts);
    bool ok = true;
    for (const wire::ArrayView* av : tested) {
      if (!av) continue;
      const size_t n = av->count(), lo = n * p / np, hi = n * (p + 1) / np;
      ok = ok && wire::allFinite(static_cast<const double*>(av->data) + lo, hi - lo);
    }
    if (!ok) any_bad.store(true, std::memory_order_relaxed);
  };
  if (serial) {
    test(0, 1);
  } else {
    method_->parallel(test);
  }
  if (any_bad.load(std::memory_order_relaxed)) {
    for (const char* name : kTested) rejectNonFinite(k, m, rc, rn, name, step, time);
  }
}

void Daemon::tractionFinite(const std::vector<double>& force, double power) {
  if (untested_.empty()) return;
  if (!wire::allFinite(force.data(), force.size()) || !std::isfinite(power)) testEulerData();
}

void Daemon::testEulerData() {
  if (untested_.empty()) return;
  const double t0 = now();
  // on this thread alone: the body's solver has the other core
  for (const UntestedData& u : untested_) {
    testEulerMessage(*u.k, *u.m, u.rc, u.rn, u.step, u.time, true);
  }
  untested_.clear();
  tested_beside_s_ += now() - t0;
}

void Daemon::assembleEuler(bool totals, bool defer) {
  const double t0 = now();
  defer = defer && !totals;  // (the totals' arrays are tested with them)
  const Box3 win = bg_.window, wn = win.nodes();
  const Box3 grid = bg_.gridBox(), gn = grid.nodes();
  if (totals) {
    bg_.all_density.assign(grid.count(), 0.0);
    bg_.all_energy.assign(grid.count(), 0.0);
    bg_.all_stress.assign(6 * grid.count(), 0.0);
    bg_.all_velocity.assign(3 * gn.count(), 0.0);
  }
  // the previous DATA read in place is released; a rank whose reply covers the whole window
  // (the body inside one rank's block) is read in place again, the others scattered
  bg_.releaseWindowData();
  long in_place = -1;
  for (size_t r = 0; r < euler_.size(); ++r) {
    Rank& k = rank(euler_[r]);
    const Message& m = *k.data;
    Box3 rc, rn;
    try {
      auto get = [&](const char* n, std::array<long, 3>& out) {
        const auto v = m.i64(n, {3});
        for (int d = 0; d < 3; ++d) out[d] = v[d];
      };
      get("reply_cells_lo", rc.lo), get("reply_cells_hi", rc.hi);
      get("reply_nodes_lo", rn.lo), get("reply_nodes_hi", rn.hi);
      const Box3 block = bg_.blocks[r];
      const Box3 want_c = totals ? block : win.intersect(block);
      const Box3 want_n = totals ? block.nodes() : wn.intersect(block.nodes());
      auto same = [](const Box3& a, const Box3& b) { return a == b || (a.empty() && b.empty()); };
      if (!same(rc, want_c) || !same(rn, want_n)) {
        throw wire::ProtocolError(strf("DATA covers cells %s-%s, nodes %s-%s but %s-%s, %s-%s "
                                       "were asked for",
                                       vecText(rc.lo).c_str(), vecText(rc.hi).c_str(),
                                       vecText(rn.lo).c_str(), vecText(rn.hi).c_str(),
                                       vecText(want_c.lo).c_str(), vecText(want_c.hi).c_str(),
                                       vecText(want_n.lo).c_str(), vecText(want_n.hi).c_str()));
      }
      const uint64_t nc = rc.count(), nn = rn.count();
      // the stress as announced at HELLO: 6 components, or the diagonal 3 (expanded here, its
      // values tested for finiteness in the same pass)
      const bool diag         = k.diagonal_stress;
      const char* stress_name = diag ? "cell_stress_diagonal" : "cell_stress";
      if (m.has(diag ? "cell_stress" : "cell_stress_diagonal")) {
        throw wire::ProtocolError(strf("DATA carries %s but the rank announced stress=%s at HELLO "
                                       "(it must send %s)",
                                       diag ? "cell_stress" : "cell_stress_diagonal",
                                       diag ? "diagonal" : "full", stress_name));
      }
      auto reject = [&](const char* name) { rejectNonFinite(k, m, rc, rn, name, step_, time_); };
      if (defer) {
        // tested while the body runs its step (testEulerData(); what reads them before, the
        // traction, has its output tested: a non-finite value read makes it non-finite)
        untested_.push_back({&k, &m, rc, rn, step_, time_});
      } else {
        testEulerMessage(k, m, rc, rn, step_, time_);
      }
      // (tested for finiteness above: firstNonFinite; a diagonal stress below)
      const auto stress = m.f64Checked(stress_name, {nc, diag ? 3u : 6u});
      const auto dens   = m.f64Checked("cell_density", {nc});
      const auto vel    = m.f64Checked("node_velocity", {nn, 3});
      std::span<const double> energy;
      if (totals) {
        energy = m.f64Checked("cell_energy", {nc});
        m.f64("node_mass", {nn});
        if (m.has("totals")) {
          const auto t = m.f64("totals", {11});
          if (r == 0) bg_.reported_totals.assign(t.begin(), t.end());
        }
      }
      // scatter into the window (the part of it this rank holds), row by row, and the
      // whole-grid arrays; a diagonal stress (3 in, 6 out) expanded with zero shear and tested
      auto scatter = [](const Box3& from, const Box3& to, int comps, const double* src,
                        double* dst, int src_comps = 0) {
        const Box3 sub = from.intersect(to);
        if (sub.empty()) return true;
        const int sc = src_comps ? src_comps : comps;
        const long fx = from.hi[0] - from.lo[0], fy = from.hi[1] - from.lo[1];
        const long tx = to.hi[0] - to.lo[0], ty = to.hi[1] - to.lo[1];
        const size_t items = static_cast<size_t>(sub.hi[0] - sub.lo[0]);
        const size_t row   = static_cast<size_t>(comps) * items;
        bool finite = true;
        for (long kk = sub.lo[2]; kk < sub.hi[2]; ++kk)
          for (long j = sub.lo[1]; j < sub.hi[1]; ++j) {
            const long a = (sub.lo[0] - from.lo[0]) + fx * ((j - from.lo[1]) + fy * (kk - from.lo[2]));
            const long b = (sub.lo[0] - to.lo[0]) + tx * ((j - to.lo[1]) + ty * (kk - to.lo[2]));
            if (sc == comps) {
              std::memcpy(dst + static_cast<size_t>(comps) * b,
                          src + static_cast<size_t>(comps) * a, row * sizeof(double));
            } else {
              finite &= expandDiagonal(src + 3 * a, dst + 6 * b, items);
            }
          }
        return finite;
      };
      if (rc == win && rn == wn && !win.empty()) {
        in_place = static_cast<long>(r);
        if (diag && !scatter(rc, win, 6, stress.data(), bg_.cell_stress.data(), 3)) {
          reject(stress_name);
        }
      } else {
        if (!scatter(rc, win, 6, stress.data(), bg_.cell_stress.data(), diag ? 3 : 6)) {
          reject(stress_name);
        }
        scatter(rc, win, 1, dens.data(), bg_.cell_density.data());
        scatter(rn, wn, 3, vel.data(), bg_.node_velocity.data());
      }
      if (totals) {
        scatter(rc, grid, 1, dens.data(), bg_.all_density.data());
        scatter(rc, grid, 1, energy.data(), bg_.all_energy.data());
        if (!scatter(rc, grid, 6, stress.data(), bg_.all_stress.data(), diag ? 3 : 6)) {
          reject(stress_name);
        }
        scatter(rn, gn, 3, vel.data(), bg_.all_velocity.data());
      }
    } catch (const wire::ProtocolError& e) {
      reply(k.id, std::string("rejected DATA: ") + e.what());
      fail(strf("%s sent invalid DATA %s: %s", who(k).c_str(), when().c_str(), e.what()));
    }
  }
  if (in_place >= 0) {
    // held until the next DATA (the participant writes that one elsewhere in its segment)
    const Message* was = &*rank(euler_[in_place]).data;
    bg_.window_data = std::move(*rank(euler_[in_place]).data);
    const Message& m = *bg_.window_data;
    for (UntestedData& u : untested_) {
      if (u.m == was) u.m = &m;
    }
    const uint64_t nc = win.count(), nn = wn.count();
    // a diagonal stress was expanded into the window's own array above
    if (!rank(euler_[in_place]).diagonal_stress) {
      bg_.in_stress = m.f64Checked("cell_stress", {nc, 6}).data();
    }
    bg_.in_density  = m.f64Checked("cell_density", {nc}).data();
    bg_.in_velocity = m.f64Checked("node_velocity", {nn, 3}).data();
  }
  bg_.totals_valid = totals;
  ++bg_.data_version;
  wall_unpack_ += now() - t0;
}

void Daemon::sendLagrange(double dt, double t, uint32_t flags, const std::vector<double>* force) {
  const double t0 = now();
  double off_cpu = 0;
  for (size_t r = 0; r < lagrange_.size(); ++r) {
    Rank& k = rank(lagrange_[r]);
    const auto& part = body_.ranks[r];
    Message m = link_->compose(k.id, Type::Step);
    m.step  = step_;
    m.time  = t;
    m.dt    = dt;
    m.flags = flags;
    if (force) {
      double* f = m.addF64("node_force", {part.node.size(), 3});
      for (size_t i = 0; i < part.node.size(); ++i) {
        const int64_t b = part.node[i];
        for (int d = 0; d < 3; ++d) f[3 * i + d] = part.owned[i] ? (*force)[3 * b + d] : 0.0;
      }
      if (added_mass_) {
        if (r == 0) {
          WindowView w = bg_.view();
          addedMass(bg_.geom, w, body_, impedance_, dt, coupling_.added_mass_factor,
                    node_added_mass_, node_normal_);
          for (size_t i = 0; i < body_.nodes(); ++i) {
            if (body_.mass[i] > 0) {
              added_mass_max_ratio_ = std::max(added_mass_max_ratio_,
                                               node_added_mass_[i] / body_.mass[i]);
            }
          }
        }
        // every rank's nodes carry the whole added mass (the forces are summed, masses not)
        double* ma = m.addF64("node_added_mass", {part.node.size()});
        double* nn = m.addF64("node_normal", {part.node.size(), 3});
        for (size_t i = 0; i < part.node.size(); ++i) {
          const int64_t b = part.node[i];
          ma[i] = node_added_mass_[b];
          for (int d = 0; d < 3; ++d) nn[3 * i + d] = node_normal_[3 * b + d];
        }
      }
    }
    k.awaiting    = step_;
    k.early_asked = (flags & wire::flag::kEarlyKinematics) != 0;
    k.data.reset();
    k.early_data.reset();
    off_cpu += sendStep(k, std::move(m));
  }
  wall_pack_ += now() - t0 - off_cpu;
}

void Daemon::guardLagrange(Rank& k, const Message& m, size_t part_index,
                           std::span<const char* const> names) {
  const auto& part = body_.ranks[part_index];
  const uint64_t n = part.node.size(), e = part.elem.size();
  // non-finite data names the node or element, its last position, the step and time
  for (const char* name : names) {
    const auto [item, comp] = firstNonFinite(m, name);
    if (item < 0) continue;
    const bool node = name[0] == 'n';
    double x[3] = {0, 0, 0};
    long id = -1;
    if (node && static_cast<size_t>(item) < n) {
      id = part.node[item];
      for (int d = 0; d < 3; ++d) x[d] = body_.x[3 * id + d];
    } else if (!node && static_cast<size_t>(item) < e) {
      id = part.elem[item];
      for (int c = 0; c < 8; ++c)
        for (int d = 0; d < 3; ++d) x[d] += 0.125 * body_.x[3 * body_.hex8[8 * id + c] + d];
    }
    reply(k.id, strf("rejected DATA: %s is not finite", name));
    fail(strf("%s sent a non-finite %s[%d] at %s %ld (last position (%.6g, %.6g, %.6g) m) %s: "
              "the body's state is not finite",
              who(k).c_str(), name, comp, node ? "node" : "element", id, x[0], x[1], x[2],
              when().c_str()));
  }
}

void Daemon::assembleKinematics(bool early) {
  for (size_t r = 0; r < lagrange_.size(); ++r) {
    Rank& k = rank(lagrange_[r]);
    const Message& m = early ? *k.early_data : *k.data;
    const auto& part = body_.ranks[r];
    const uint64_t n = part.node.size();
    if (early) guardLagrange(k, m, r, kKinematicArrays);
    try {
      // (tested for finiteness: guardLagrange())
      const auto x = m.f64Checked("node_position", {n, 3});
      const auto v = m.f64Checked("node_velocity", {n, 3});
      const auto a = m.f64Checked("node_acceleration", {n, 3});
      if (part.whole_nodes) {
        std::memcpy(body_.x.data(), x.data(), 3 * n * sizeof(double));
        std::memcpy(body_.v.data(), v.data(), 3 * n * sizeof(double));
        std::memcpy(body_.a.data(), a.data(), 3 * n * sizeof(double));
      } else {
        for (size_t i = 0; i < n; ++i) {
          if (!part.owned[i] && lagrange_.size() > 1) continue;
          const int64_t b = part.node[i];
          for (int d = 0; d < 3; ++d) {
            body_.x[3 * b + d] = x[3 * i + d];
            body_.v[3 * b + d] = v[3 * i + d];
            body_.a[3 * b + d] = a[3 * i + d];
          }
        }
      }
    } catch (const wire::ProtocolError& ex) {
      reply(k.id, std::string("rejected DATA: ") + ex.what());
      fail(strf("%s sent invalid %sDATA %s: %s", who(k).c_str(), early ? "early " : "",
                when().c_str(), ex.what()));
    }
  }
  body_.state_step = step_;
  ++body_.version;
}

void Daemon::earlyWork(double v_shift, double& t_comp) {
  prepareEuler(true);  // (while the body runs its node pass) the early pin goes into the STEP
  auto arrived = [&](bool either) {
    for (const auto& id : lagrange_) {
      const Rank& k = rank(id);
      if (!(k.early_data || (either && k.awaiting < 0))) return false;
    }
    return true;
  };
  pump([&] { return arrived(true); }, coupling_.step_timeout, [&] {
    return strf("the lagrange ranks did not send the early kinematics of step %ld within %.0f s "
                "(coupling.step_timeout) %s",
                step_, coupling_.step_timeout, when().c_str());
  });
  const double t0 = now();
  if (!arrived(false)) return;
  assembleKinematics(true);
  early_version_ = body_.version;
  // the body is busy while some rank's DATA is outstanding: the events there are handled
  // between the method's parts
  double done_at = 0;
  auto busy = [&] {
    drainEvents();
    for (const auto& id : lagrange_) {
      if (rank(id).awaiting >= 0) return true;
    }
    if (!(done_at > 0)) done_at = now();
    return false;
  };
  defer_surface_ = true;
  method_->early(bg_, body_, v_shift, busy);
  const double t1 = now();
  busy();  // when the body finished, if not seen yet
  defer_surface_ = false;
  for (const std::string& id : deferred_surface_) surfaceChanged(rank(id));
  early_deferred_ += static_cast<long>(deferred_surface_.size());
  deferred_surface_.clear();
  // the part after the body's DATA came is the coupler's compute; the rest overlapped the body
  const double after = std::max(0.0, t1 - std::max(t0, std::min(done_at, t1)));
  t_comp += after;
  early_after_s_ += after;
  early_overlap_s_ += (t1 - t0) - after;
  ++early_steps_;
}

void Daemon::assembleLagrange(bool totals, bool early) {
  const double t0 = now();
  for (size_t r = 0; r < lagrange_.size(); ++r) {
    Rank& k = rank(lagrange_[r]);
    // every array the DATA carries, before anything is copied (the guard names last positions)
    guardLagrange(k, *k.data, r, early ? kMaterialArrays : kStateArrays);
  }
  // the kinematics: from the DATA, or, when they came early, again only if a new surface
  // (a MESH between the two DATA) rebuilt the body since
  if (!early || body_.version != early_version_) assembleKinematics(early);
  for (size_t r = 0; r < lagrange_.size(); ++r) {
    Rank& k = rank(lagrange_[r]);
    const Message& m = *k.data;
    const auto& part = body_.ranks[r];
    const uint64_t n = part.node.size(), e = part.elem.size();
    try {
      const auto s = m.f64Checked("element_stress", {e, 6});
      const auto rho = m.f64Checked("element_density", {e});
      if (totals) {
        const auto mass = m.f64("node_mass", {n});
        if (part.whole_nodes) {
          std::memcpy(body_.mass.data(), mass.data(), n * sizeof(double));
        } else {
          for (size_t i = 0; i < n; ++i) {
            if (!part.owned[i] && lagrange_.size() > 1) continue;
            body_.mass[part.node[i]] = mass[i];
          }
        }
        if (m.has("totals")) {
          const auto t = m.f64("totals", {6});
          body_.reported_totals.assign(t.begin(), t.end());
        }
      }
      const bool whole = part.whole_elems;
      bool positive = true;  // (branch-free over the elements; the message from the loop below)
      for (size_t q = 0; q < e && whole; ++q) positive &= !(!(rho[q] > 0) && body_.alive[q]);
      if (whole && positive) {
        std::memcpy(body_.stress.data(), s.data(), 6 * e * sizeof(double));
        std::memcpy(body_.density.data(), rho.data(), e * sizeof(double));
      } else {
        for (size_t q = 0; q < e; ++q) {
          const int64_t b = part.elem[q];
          if (!(rho[q] > 0) && body_.alive[b]) {
            throw wire::ProtocolError(strf("element_density[%zu] = %g is not positive", q, rho[q]));
          }
          for (int c = 0; c < 6; ++c) body_.stress[6 * b + c] = s[6 * q + c];
          body_.density[b] = rho[q];
        }
      }
    } catch (const wire::ProtocolError& ex) {
      reply(k.id, std::string("rejected DATA: ") + ex.what());
      fail(strf("%s sent invalid DATA %s: %s", who(k).c_str(), when().c_str(), ex.what()));
    }
  }
  ++body_.material_version;
  wall_unpack_ += now() - t0;
}

Box3 Daemon::windowAround() const {
  double lo[3], hi[3];
  body_.bounds(lo, hi);
  Box3 b;
  for (int d = 0; d < 3; ++d) {
    const double h = bg_.geom.h[d];
    // margin for the method's stencils, plus the distance the body can move in one step
    const long extra = method_->margin() + 1;
    b.lo[d] = std::max(0L, static_cast<long>(std::floor((lo[d] - bg_.geom.lower[d]) / h)) - extra);
    b.hi[d] = std::min<long>(bg_.geom.n[d],
                             static_cast<long>(std::floor((hi[d] - bg_.geom.lower[d]) / h)) + 1 + extra);
    if (b.hi[d] <= b.lo[d]) b.hi[d] = std::min<long>(bg_.geom.n[d], b.lo[d] + 1);
  }
  return b;
}

/// The background's nodes on a symmetry plane carry the mirror image of their half cells (its
/// nodal mass is twice the real half's, coupling_hook.hpp of celeris-euler): the mirrored body
/// adds the same tangential force and mass change, and cancels the normal force.
void Daemon::mirrorSymmetryPlanes() {
  const Box3 wn = bg_.window.nodes();
  const long nx = wn.hi[0] - wn.lo[0], ny = wn.hi[1] - wn.lo[1];
  const long stride[3] = {1, nx, nx * ny};
  double* force = bg_.forceOut();
  double* dmass = bg_.dmassOut();
  // only the nodes on each symmetry plane the window reaches (a node on two planes gets both)
  for (int d = 0; d < 3; ++d) {
    for (int side = 0; side < 2; ++side) {
      if (bg_.boundary[2 * d + side].type != scene::EulerBoundary::Type::Symmetry) continue;
      const long plane = side ? bg_.geom.n[d] : 0;
      if (plane < wn.lo[d] || plane >= wn.hi[d]) continue;
      const int d1 = (d + 1) % 3, d2 = (d + 2) % 3;
      for (long b = 0; b < wn.hi[d2] - wn.lo[d2]; ++b)
        for (long a = 0; a < wn.hi[d1] - wn.lo[d1]; ++a) {
          const long w = (plane - wn.lo[d]) * stride[d] + a * stride[d1] + b * stride[d2];
          for (int c = 0; c < 3; ++c) force[3 * w + c] *= (c == d ? 0.0 : 2.0);
          dmass[w] *= 2.0;
        }
    }
  }
}

// --- conservation ----------------------------------------------------------------------------------
Totals Daemon::totals() const {
  Totals t;
  // body
  for (size_t i = 0; i < body_.nodes(); ++i) {
    const double m = body_.mass[i];
    t.body_mass += m;
    double v2 = 0;
    for (int d = 0; d < 3; ++d) {
      t.body_momentum[d] += m * body_.v[3 * i + d];
      v2 += body_.v[3 * i + d] * body_.v[3 * i + d];
    }
    t.body_kinetic += 0.5 * m * v2;
  }
  // strain energy of a linear-elastic body: 1/2 sigma : C^-1 : sigma V per element
  const auto& mats = scene_.lagrange->materials;
  if (mats.size() == 1 && mats[0].model == "linear-elastic") {
    const double E = mats[0].youngs_modulus, nu = mats[0].poisson_ratio;
    std::vector<double> sx(3 * body_.elems()), sw(body_.elems()), sv(3 * body_.elems()),
        sa(3 * body_.elems()), sr(body_.elems()), ss(6 * body_.elems());
    std::vector<int64_t> se(body_.elems());
    KernelCounts c;
    const size_t n = sampleBody(body_.elems(), body_.hex8.data(), body_.alive.data(),
                                body_.x.data(), body_.v.data(), body_.a.data(),
                                body_.stress.data(), body_.density.data(), 1, 0.0, sx.data(),
                                sw.data(), sv.data(), sa.data(), sr.data(), ss.data(), se.data(), c);
    for (size_t q = 0; q < n; ++q) {
      const double* s = &ss[6 * q];
      const double tr = s[0] + s[1] + s[2];
      const double ss2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2] +
                         2 * (s[3] * s[3] + s[4] * s[4] + s[5] * s[5]);
      t.body_strain += 0.5 * sw[q] * ((1 + nu) * ss2 - nu * tr * tr) / E;
    }
  } else {
    t.strain_known = false;
  }
  // background, real material only: cell mass (1 - fraction) rho V; nodes get 1/8 of it
  const Box3 grid = bg_.gridBox(), gn = grid.nodes();
  const double vc = bg_.geom.h[0] * bg_.geom.h[1] * bg_.geom.h[2];
  std::vector<double> node_mass(gn.count(), 0.0);
  const Box3 win = bg_.window;
  for (long k = 0; k < grid.hi[2]; ++k)
    for (long j = 0; j < grid.hi[1]; ++j)
      for (long i = 0; i < grid.hi[0]; ++i) {
        const long c = i + grid.hi[0] * (j + grid.hi[1] * k);
        double f = 0;
        if (i >= win.lo[0] && i < win.hi[0] && j >= win.lo[1] && j < win.hi[1] && k >= win.lo[2] &&
            k < win.hi[2]) {
          f = bg_.fraction[(i - win.lo[0]) + (win.hi[0] - win.lo[0]) *
                                                 ((j - win.lo[1]) + (win.hi[1] - win.lo[1]) * (k - win.lo[2]))];
        }
        const double m = (1 - f) * bg_.all_density[c] * vc;
        t.bg_mass += m;
        t.bg_internal += m * bg_.all_energy[c];
        for (int a = 0; a < 8; ++a) {
          const long nd = (i + (a & 1)) + gn.hi[0] * ((j + ((a >> 1) & 1)) + gn.hi[1] * (k + ((a >> 2) & 1)));
          node_mass[nd] += 0.125 * m;
        }
        // boundary inflow through open faces (outflow: the outside state equals the cell's)
        const long idx[3] = {i, j, k};
        for (int d = 0; d < 3; ++d) {
          for (int side = 0; side < 2; ++side) {
            if (idx[d] != (side ? grid.hi[d] - 1 : 0)) continue;
            const auto type = bg_.boundary[2 * d + side].type;
            if (type == scene::EulerBoundary::Type::Symmetry) continue;
            const double area = vc / bg_.geom.h[d];
            const double n_out = side ? 1.0 : -1.0;
            // face velocity: mean of the face's 4 nodes
            double v[3] = {0, 0, 0};
            for (int a = 0; a < 8; ++a) {
              const int b[3] = {a & 1, (a >> 1) & 1, (a >> 2) & 1};
              if (b[d] != side) continue;
              const long nd = (i + b[0]) + gn.hi[0] * ((j + b[1]) + gn.hi[1] * (k + b[2]));
              for (int q = 0; q < 3; ++q) v[q] += 0.25 * bg_.all_velocity[3 * nd + q];
            }
            const double* s = &bg_.all_stress[6 * c];
            const int S[3][3] = {{0, 3, 5}, {3, 1, 4}, {5, 4, 2}};
            const double rho = (1 - f) * bg_.all_density[c];
            const double vn = v[d] * n_out;
            double tr[3], power = 0, v2 = 0;
            for (int q = 0; q < 3; ++q) {
              tr[q] = (1 - f) * s[S[q][d]] * n_out;  // sigma n
              power += tr[q] * v[q];
              v2 += v[q] * v[q];
            }
            t.in_mass += -rho * vn * area;
            for (int q = 0; q < 3; ++q) t.in_momentum[q] += (tr[q] - rho * v[q] * vn) * area;
            t.in_energy += (power - rho * (bg_.all_energy[c] + 0.5 * v2) * vn) * area;
          }
        }
      }
  for (long n = 0; n < gn.count(); ++n) {
    double v2 = 0;
    for (int d = 0; d < 3; ++d) {
      t.bg_momentum[d] += node_mass[n] * bg_.all_velocity[3 * n + d];
      v2 += bg_.all_velocity[3 * n + d] * bg_.all_velocity[3 * n + d];
    }
    t.bg_kinetic += 0.5 * node_mass[n] * v2;
  }
  // the participants' own accounts, where they send them (exact boundary ledger, their energy)
  if (bg_.reported_totals.size() == 11) {
    // The solver's own real-material totals are a cross-check only (at t = 0 it has no
    // fraction yet); its boundary ledger (r[6..10]) also books the coupling force at nodes on
    // the grid's faces (symmetry planes) as boundary impulse, so the inflow is the coupler's
    // own estimate from the open faces' stress and velocity (recordTotals).
    const auto& r = bg_.reported_totals;
    t.reported_bg_mass = r[0];
    t.reported_bg_momentum_x = r[1];
    t.reported_bg_energy = r[4] + r[5];
    t.ledger_mass = r[6];
    for (int d = 0; d < 3; ++d) t.ledger_momentum[d] = r[7 + d];
    t.ledger_energy = r[10];
  }
  if (body_.reported_totals.size() == 6) {
    const auto& r = body_.reported_totals;
    t.body_mass = r[0];
    for (int d = 0; d < 3; ++d) t.body_momentum[d] = r[1 + d];
    t.body_kinetic = r[4];
    t.body_strain  = r[5];
    t.strain_known = true;
  }
  return t;
}

void Daemon::recordTotals(double t) {
  Totals now_t = totals();
  now_t.time   = t;
  if (now_t.ledger && !totals_.empty()) {
    // cumulative since the start, relative to the first record
    const Totals& f = totals_.front();
    inflow_mass_ = now_t.ledger_mass - f.ledger_mass;
    for (int d = 0; d < 3; ++d) inflow_momentum_[d] = now_t.ledger_momentum[d] - f.ledger_momentum[d];
    inflow_energy_ = now_t.ledger_energy - f.ledger_energy;
  } else if (!totals_.empty()) {
    const Totals& p = totals_.back();
    const double dt = t - p.time;
    inflow_mass_ += 0.5 * (p.in_mass + now_t.in_mass) * dt;
    for (int d = 0; d < 3; ++d) inflow_momentum_[d] += 0.5 * (p.in_momentum[d] + now_t.in_momentum[d]) * dt;
    inflow_energy_ += 0.5 * (p.in_energy + now_t.in_energy) * dt;
  }
  totals_.push_back(now_t);
  if (h5_) {
    const double row[] = {t,
                          now_t.mass(),
                          now_t.momentum(0),
                          now_t.momentum(1),
                          now_t.momentum(2),
                          now_t.energy(),
                          now_t.body_mass,
                          now_t.body_momentum[0],
                          now_t.body_kinetic + now_t.body_strain,
                          now_t.bg_mass,
                          now_t.bg_momentum[0],
                          now_t.bg_kinetic + now_t.bg_internal,
                          inflow_mass_,
                          inflow_momentum_[0],
                          inflow_energy_,
                          now_t.bg_kinetic,
                          now_t.body_kinetic,
                          splitEnergy(now_t)};
    static_assert(sizeof(row) / sizeof(row[0]) == std::size(kTotalsNames));
    for (size_t i = 0; i < std::size(kTotalsNames); ++i) {
      h5_->append(std::string("/totals/") + kTotalsNames[i], &row[i], 1);
    }
  }
}

/// The energy the real-material split's mass error carries at `b` (recorded as
/// /totals/split_energy, subtracted by the energy guard and by benchmarks/stability/stability.py).
/// The real-material totals conserve mass only as well as the deposit splits a covered cell into
/// body and fluid (about 2e-7 relative on the kicked slab at rest): material the split gains or
/// loses carries the background's specific energy, which is accounting, not energy created by
/// the exchange. In water at rest (1e5 J/kg) that is 3e-9 J, as much as a 1 m/s kick's 4e-9 J,
/// so energy balances are counted at the start's mass (docs/stability.md, "Guards").
double Daemon::splitEnergy(const Totals& b) const {
  if (totals_.empty()) return 0.0;
  const double dm = b.mass() - totals_.front().mass() - inflow_mass_;
  return b.bg_mass > 0 ? dm * (b.bg_kinetic + b.bg_internal) / b.bg_mass : 0.0;
}

/// Guard (docs/stability.md): the coupled system (both domains' real material, net of the
/// boundary inflow) may not have gained more than coupling.guard_energy_growth times the largest
/// mechanical energy (kinetic of both, strain of the body) it has had so far: energy created by
/// the exchange, with no source, checked at every totals sample (output times).
void Daemon::energyGuard() {
  const double f = coupling_.guard_energy_growth;
  if (f <= 0 || totals_.size() < 2) return;
  double mech = 0;
  for (const auto& t : totals_) mech = std::max(mech, t.bg_kinetic + t.body_kinetic + t.body_strain);
  const Totals& p = totals_.front();
  const Totals& b = totals_.back();
  const double split = splitEnergy(b);
  const double gain  = b.energy() - p.energy() - inflow_energy_ - split;
  if (!(mech > 0) || !(gain > f * mech)) return;
  // where: the fastest node of the body
  long fast = -1;
  double vmax = 0;
  for (size_t i = 0; i < body_.nodes(); ++i) {
    const double* v = &body_.v[3 * i];
    const double sp = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (sp > vmax) vmax = sp, fast = static_cast<long>(i);
  }
  const double x[3] = {fast >= 0 ? body_.x[3 * fast] : 0.0, fast >= 0 ? body_.x[3 * fast + 1] : 0.0,
                       fast >= 0 ? body_.x[3 * fast + 2] : 0.0};
  fail(strf("energy guard: the coupled system gained %.4g J from t = %.6g to %.6g s, %.3g "
            "times its largest mechanical energy %.4g J (limit coupling.guard_energy_growth = %g; "
            "net of %.3g J carried by the real-material mass balance's error) "
            "with no source: energy created by the exchange (unstable, or not conservative; "
            "beta = %.3g at start-up; docs/stability.md); fastest body node %ld at (%.6g, %.6g, "
            "%.6g) m, %.4g m/s, at "
            "step %ld",
            gain, p.time, b.time, gain / mech, mech, f, split, beta_, fast, x[0], x[1], x[2], vmax,
            step_));
}

double Daemon::beta() {
  // Z_E of the region at the body's centre; m = element mass per wetted face area
  double lo[3], hi[3];
  body_.bounds(lo, hi);
  const scene::Vec3 c{0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])};
  const auto& eu = *scene_.euler;
  double z = 0;
  for (const auto& r : eu.regions) {
    if (!r.shape.contains(c) || r.material == "void") continue;
    const int mi = eu.materialIndex(r.material);
    if (mi < 0) continue;
    const auto& eos = eu.materials[mi].eos;
    double cs = 0;
    if (eos.type == "mie-gruneisen") cs = eos.c0;
    else if (eos.type == "ideal-gas" && r.density > 0) cs = std::sqrt(eos.gamma * std::max(r.pressure, 0.0) / r.density);
    z = r.density * cs;
  }
  // smallest element mass per area of a wetted face
  std::vector<double> sx(3 * body_.elems()), sw(body_.elems()), sv(3 * body_.elems()),
      sa(3 * body_.elems()), sr(body_.elems()), ss(6 * body_.elems());
  std::vector<int64_t> se(body_.elems());
  KernelCounts kc;
  sampleBody(body_.elems(), body_.hex8.data(), nullptr, body_.x.data(), body_.v.data(),
             body_.a.data(), body_.stress.data(), body_.density.data(), 1, 0.0, sx.data(),
             sw.data(), sv.data(), sa.data(), sr.data(), ss.data(), se.data(), kc);
  // map faces to elements by their node sets
  std::map<std::array<int64_t, 4>, size_t> face_elem;
  static const int fl[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                               {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
  for (size_t e = 0; e < body_.elems(); ++e) {
    for (const auto& f : fl) {
      std::array<int64_t, 4> k{body_.hex8[8 * e + f[0]], body_.hex8[8 * e + f[1]],
                               body_.hex8[8 * e + f[2]], body_.hex8[8 * e + f[3]]};
      std::sort(k.begin(), k.end());
      face_elem[k] = e;
    }
  }
  double m_min = INFINITY;
  for (size_t f = 0; f < body_.faces.size() / 4; ++f) {
    if (!body_.wetted[f]) continue;
    std::array<int64_t, 4> k{body_.faces[4 * f], body_.faces[4 * f + 1], body_.faces[4 * f + 2],
                             body_.faces[4 * f + 3]};
    const double* p[4];
    for (int b = 0; b < 4; ++b) p[b] = &body_.x[3 * k[b]];
    const double d1[3] = {p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]};
    const double d2[3] = {p[3][0] - p[1][0], p[3][1] - p[1][1], p[3][2] - p[1][2]};
    const double cr[3] = {d1[1] * d2[2] - d1[2] * d2[1], d1[2] * d2[0] - d1[0] * d2[2],
                          d1[0] * d2[1] - d1[1] * d2[0]};
    const double area = 0.5 * std::sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
    std::sort(k.begin(), k.end());
    auto it = face_elem.find(k);
    if (it == face_elem.end() || area <= 0) continue;
    m_min = std::min(m_min, body_.density[it->second] * sw[it->second] / area);
  }
  double dte = INFINITY, dtl = INFINITY;
  for (const auto& id : euler_) dte = std::min(dte, ranks_.at(id).stable_dt);
  for (const auto& id : lagrange_) dtl = std::min(dtl, ranks_.at(id).stable_dt);
  const int k = coupling_.subcycles > 0 ? coupling_.subcycles
                                        : std::max(1, static_cast<int>(std::ceil(dte / dtl)));
  const double dt = coupling_.dt_safety * std::min(dte, k * dtl);
  beta_dt_ = dt, beta_z_ = z, beta_m_ = std::isfinite(m_min) ? m_min : 0.0;
  return std::isfinite(m_min) && m_min > 0 ? z * dt / m_min : 0.0;
}

// --- diagnostics files -----------------------------------------------------------------------------
void Daemon::flushSeries() {
  if (!h5_) return;
  const size_t n = series_.rows[0].size();
  if (n > series_written_) {
    for (size_t i = 0; i < Series::kCount; ++i) {
      h5_->append(std::string("/steps/") + Series::kNames[i], series_.rows[i].data() + series_written_,
                  n - series_written_);
    }
    series_written_ = n;
  }
  h5_->flush();
  last_flush_ = now();
}

void Daemon::writeSummary(const std::string& status, const std::string& reason, double wall) {
  Json j = Json::object();
  j["status"] = status;
  if (!reason.empty()) j["reason"] = reason;
  j["steps"]       = step_;
  j["t_end"]       = time_;
  j["wall_time_s"] = wall;
  Json timing      = Json::object();
  const double wait = std::max(0.0, wall_loop_ - wall_euler_ - wall_lagrange_ - wall_coupler_);
  timing["euler_s"]    = wall_euler_;
  timing["lagrange_s"] = wall_lagrange_;
  timing["coupler_s"]  = wall_coupler_;
  // of which message work: building STEPs, checking and scattering DATA (the rest is the method)
  timing["coupler_messages_s"] = loop_pack_ + loop_unpack_;
  timing["coupler_pack_s"]     = loop_pack_;    // building STEPs
  timing["coupler_unpack_s"]   = loop_unpack_;  // checking and scattering DATA
  timing["wait_s"]     = wait;
  timing["loop_s"]     = wall_loop_;
  timing["overhead_fraction"] = wall_loop_ > 0 ? (wall_coupler_ + wait) / wall_loop_ : 0.0;
  // the messages' legs of each co-located rank, medians in µs (docs/coupling.md, "Where the
  // waiting goes"): the waiting above is their sum plus the solvers' imbalance
  Json legs = Json::object();
  for (auto& [peer, k] : ranks_) {
    if (k.legs[0].empty()) continue;
    Json o = Json::object();
    static const char* kLeg[4] = {"deliver", "accept", "pack", "return"};
    for (int i = 0; i < 4; ++i) {
      std::vector<float> v = k.legs[i];
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      o[kLeg[i]] = 1e6 * static_cast<double>(v[v.size() / 2]);
    }
    o["messages"] = static_cast<double>(k.legs[0].size());
    legs[k.id] = o;
  }
  timing["legs_median_us"] = legs;
  // the spread of the STEP's arrival over a participant's co-located ranks, per exchange, µs
  Json skews = Json::object();
  for (auto& [part, v] : start_skew_) {
    if (v.empty()) continue;
    std::vector<float> s = v;
    std::sort(s.begin(), s.end());
    double sum = 0;
    for (float x : s) sum += x;
    Json o = Json::object();
    o["median"]    = 1e6 * static_cast<double>(s[s.size() / 2]);
    o["p90"]       = 1e6 * static_cast<double>(s[(9 * s.size()) / 10]);
    o["mean"]      = 1e6 * sum / static_cast<double>(s.size());
    o["max"]       = 1e6 * static_cast<double>(s.back());
    o["exchanges"] = static_cast<double>(s.size());
    skews[part] = o;
  }
  timing["start_skew_us"] = skews;
  if (finished_) timing["coupler_phases_ms_per_step"] = phase_timing_;
  j["timing"] = timing;
  if (link_) {
    // what the daemon's socket carried (docs/protocol.md §7): array bytes by shared segment and
    // by ZeroMQ frame, sent and received, over the whole run
    Json traffic = Json::object();
    auto put = [&](const char* k, const wire::Link::Traffic& t) {
      Json o = Json::object();
      o["messages"]      = static_cast<double>(t.messages);
      o["frame_bytes"]   = static_cast<double>(t.frame_bytes);
      o["segment_bytes"] = static_cast<double>(t.segment_bytes);
      if (t.header_bytes) o["header_bytes"] = static_cast<double>(t.header_bytes);
      o["channel_messages"] = static_cast<double>(t.channel_messages);  // §8
      traffic[k] = o;
    };
    put("sent", link_->sent());
    put("received", link_->received());
    traffic["bulk"] = coupling_.bulk;
    Json chan = Json::object();  // per rank: pipe (its direct channel, §8) or zmq
    for (auto& [peer, k] : ranks_) {
      if (k.hello) chan[k.id] = k.channel;
    }
    traffic["channel"] = chan;
    j["traffic"]    = traffic;
  }
  Json coupling = Json::object();
  coupling["method"]  = coupling_.method;
  coupling["scheme"]  = coupling_.scheme;
  coupling["beta"]    = beta_;
  coupling["beta_impedance"]     = beta_z_;   // Z_E = rho c at the body's centre, Pa s/m
  coupling["beta_mass_per_area"] = beta_m_;   // m, kg/m^2
  coupling["beta_dt"]            = beta_dt_;  // s
  coupling["stabilization"]      = coupling_.stabilization;
  if (added_mass_) coupling["added_mass_max_ratio"] = added_mass_max_ratio_;
  coupling["interface_work_euler_J"]    = work_euler_;
  coupling["interface_work_lagrange_J"] = work_lagrange_;
  coupling["rejected_messages"] = rejected_;
  j["coupling"] = coupling;
  if (totals_.size() >= 2) {
    const Totals& a = totals_.front();
    const Totals& b = totals_.back();
    Json c = Json::object();
    c["start_time"] = a.time;
    c["end_time"]   = b.time;
    c["mass_start"] = a.mass();
    c["mass_end"]   = b.mass();
    c["mass_inflow"] = inflow_mass_;
    const double mass_scale = std::max(std::abs(a.mass()), 1e-300);
    c["mass_rel_error"] = (b.mass() - a.mass() - inflow_mass_) / mass_scale;
    Json ps = Json::array(), pe = Json::array(), pin = Json::array();
    double mom_err = 0, mom_scale = 0;
    for (int d = 0; d < 3; ++d) {
      ps.push(a.momentum(d));
      pe.push(b.momentum(d));
      pin.push(inflow_momentum_[d]);
      mom_err = std::max(mom_err, std::abs(b.momentum(d) - a.momentum(d) - inflow_momentum_[d]));
      mom_scale = std::max({mom_scale, std::abs(b.body_momentum[d]) + std::abs(b.bg_momentum[d]),
                            std::abs(inflow_momentum_[d]), std::abs(a.momentum(d))});
    }
    c["momentum_start"]  = ps;
    c["momentum_end"]    = pe;
    c["momentum_inflow"] = pin;
    c["momentum_rel_error"] = mom_scale > 0 ? mom_err / mom_scale : 0.0;
    c["energy_start"]  = a.energy();
    c["energy_end"]    = b.energy();
    c["energy_inflow"] = inflow_energy_;
    const double e_scale = std::max({std::abs(a.energy()), std::abs(b.energy()),
                                     b.body_kinetic + b.body_strain + b.bg_kinetic,
                                     std::abs(inflow_energy_)});
    c["energy_rel_error"] = e_scale > 0 ? (b.energy() - a.energy() - inflow_energy_) / e_scale : 0.0;
    c["body_energy_end"]  = b.body_kinetic + b.body_strain;
    c["background_real_end_coupler"]  = std::vector<double>{b.bg_mass, b.bg_momentum[0],
                                                            b.bg_kinetic + b.bg_internal};
    c["background_real_end_reported"] = std::vector<double>{b.reported_bg_mass,
                                                            b.reported_bg_momentum_x,
                                                            b.reported_bg_energy};
    c["body_strain_energy_counted"] = b.strain_known;
    c["inflow_source"] = "coupler estimate from the open faces between totals samples";
    if (b.ledger_mass != 0 || b.ledger_energy != 0 || b.ledger_momentum[0] != 0) {
      Json l = Json::array();
      l.push(b.ledger_mass - a.ledger_mass);
      for (int d = 0; d < 3; ++d) l.push(b.ledger_momentum[d] - a.ledger_momentum[d]);
      l.push(b.ledger_energy - a.ledger_energy);
      c["euler_ledger_mass_momentum_energy"] = l;
    }
    c["note"] = "physical totals: the body plus the background's real material (1 - fraction); "
                "boundary inflow from the background's own ledger when it sends one, else "
                "integrated by the trapezoid rule between totals samples";
    j["conservation"] = c;
  }
  writeFileAtomic(app::summaryPath(args_, "coupler"), j.dump());
}

void Daemon::abortAll(const std::string& reason) {
  if (!link_) return;
  auto stop = [&](const std::string& id) {
    Message m(Type::Stop);
    m.flags = flag::kAbort;
    m.step  = step_;
    m.time  = time_;
    m.text  = reason;
    link_->send(id, std::move(m));
  };
  for (auto& [id, k] : ranks_) {
    if (!k.hello || k.lost || k.bye) continue;
    stop(id);
  }
  // Ranks that had not registered yet: answer their HELLO (for a short while) with the STOP,
  // so that nobody waits out its connect_timeout for a run that is over.
  if (registered_) return;
  const double until = now() + 1.5;
  while (now() < until) {
    auto ev = link_->receive(50);
    if (ev.kind == wire::Link::Event::Kind::Message && ev.message.type == Type::Hello) {
      stop(ev.peer);
    }
  }
}

// --- the coupled loop ------------------------------------------------------------------------------
void Daemon::coupledLoop() {
  const double t_end = scene_.info.end_time;
  const double every = scene_.output.every > 0 ? scene_.output.every : t_end / 10;
  auto stableDt = [&](const std::vector<std::string>& ids) {
    double dt = INFINITY;
    for (const auto& id : ids) dt = std::min(dt, rank(id).stable_dt);
    return dt;
  };
  auto walls = [&](const std::vector<std::string>& ids) {
    double w = 0;
    for (const auto& id : ids) w = std::max(w, rank(id).wall_solve);
    return w;
  };

  // initial state of both (data requests only)
  const double tc0 = now();
  sendLagrange(0.0, 0.0, flag::kNoStep | flag::kReplyArrays | flag::kTotals, nullptr);
  collect("lagrange", "the initial state");
  assembleLagrange(true);
  body_.markWetted(bg_);
  log::info("%ld of the %zu boundary faces are wetted (the others lie on symmetry planes)",
            static_cast<long>(std::count(body_.wetted.begin(), body_.wetted.end(), 1)),
            body_.wetted.size());
  bg_.setWindow(windowAround());
  sendEuler(0.0, 0.0, flag::kNoStep | flag::kReplyArrays | flag::kTotals, false, bg_.window);
  collect("euler", "the initial state");
  assembleEuler(true);
  {
    MethodStats st;
    method_->backgroundForce(bg_, body_, 1.0, 0.0, st);  // the indicator for the totals
    const double vb = body_.volume();
    log::info("body volume %.6e m^3 (exact hex8), sampled %.6e m^3, artificial volume in the "
              "grid %.6e m^3 (difference %.2e relative)",
              vb, st.body_volume, st.artificial_volume,
              std::abs(st.artificial_volume - vb) / std::max(vb, 1e-300));
  }
  recordTotals(0.0);
  beta_ = beta();
  added_mass_ = coupling_.stabilization == "added-mass";
  if (added_mass_) {
    impedance_ = impedanceModel(scene_, beta_z_);
    log::info("added-mass stabilisation: m_a = %g Z_E A dt on the wetted nodes (beta' = beta / "
              "(1 + beta) = %.3g)",
              coupling_.added_mass_factor, beta_ / (1 + beta_));
  }
  if (h5_) {
    h5_->attribute("/", "beta", beta_);  // also in a run that fails later
    h5_->attribute("/", "beta_impedance", beta_z_);
    h5_->attribute("/", "beta_mass_per_area", beta_m_);
    h5_->attribute("/", "beta_dt", beta_dt_);
  }
  // measured onsets in per-step beta (about 2/3 of this start-up value; docs/stability.md, the
  // lower of the kicked slab's bisection by the energy bound and the shocked slab's last stable /
  // first unstable density): pinned interface css 0.69 (shock; kick 3.80), css-offset 1.19
  // (shock; kick 1.41), css with coupling.stabilization: added-mass none (both families stable
  // down to rho_L / rho_E = 0.001, beta 169 per step, the largest measured); relaxed interface
  // 0.44 (shock; kick 0.47), 0.42 (kick), 1.19 (shock; kick 1.95)
  const bool pin = coupling_.interface_velocity == "pin";
  const double onset = pin ? (added_mass_ ? 169.0 : offset_ ? 1.19 : 0.69)
                           : (added_mass_ ? 1.19 : offset_ ? 0.42 : 0.44);
  if (0.67 * beta_ > onset) {
    log::warn("stability number beta = Z_E dt / m = %.3g: past the measured onset of this scheme "
              "(about %.2g per step, docs/stability.md; DESIGN's estimate is 2): the explicit "
              "staggered exchange is expected to be unstable (added mass); lower "
              "coupling.dt_safety, make the body's surface elements heavier, or set "
              "coupling.stabilization: added-mass",
              beta_, onset);
  } else {
    log::info("stability number beta = Z_E dt / m = %.3g (measured onset about %.2g per step, "
              "docs/stability.md)",
              beta_, onset);
  }
  wall_coupler_ += 0;  // the initial exchange counts as start-up, not as step time
  (void)tc0;

  std::vector<double> f_now, f_prev, f_use;
  MethodStats st;
  double power_prev = 0;
  if (offset_) {
    method_->bodyForce(bg_, body_, f_prev, st);  // t^{-1/2} := t^0
    power_prev = st.power_background;
  }
  double t = 0, dt_prev = 0, next_output = every;
  // the wall time of the loop's phases (summary: timing.coupler_phases)
  std::fill(std::begin(phase_), std::end(phase_), 0.0);
  auto lap = [&](int i, double& t0) {
    const double t1 = now();
    phase_[i] += t1 - t0;
    t0 = t1;
  };
  // the coupled step from t after a step of dt_prev: the stable steps' least (the body's
  // subcycled k times), growing by at most 10 %, landing on the output times and the end
  auto chooseDt = [&](double t, double dt_prev, double next_output, double dte, double dtl,
                      int& k, int& limiter) {
    k = coupling_.subcycles > 0 ? coupling_.subcycles
                                : std::max(1, static_cast<int>(std::ceil(dte / dtl)));
    double dt = coupling_.dt_safety * std::min(dte, k * dtl);
    limiter = dte <= k * dtl ? 0 : 1;
    if (dt_prev > 0 && dt > 1.1 * dt_prev) {
      dt      = 1.1 * dt_prev;  // the coupled step grows by at most 10 % a step
      limiter = 2;
    }
    // land on the output times (and the end) exactly: two even steps rather than a sliver
    const double to = std::min(t_end, next_output);
    if (t + dt >= to * (1 - 1e-12)) {
      dt = to - t;
    } else if (t + 2 * dt > to) {
      dt = 0.5 * (to - t);
    }
    return dt;
  };
  // the body's kinematics early (docs/protocol.md §4.4): asked of every lagrange rank when each
  // offered them and the method has work for them
  bool early_ok = !lagrange_.empty();
  for (const std::string& r : lagrange_) early_ok = early_ok && rank(r).early;
  {
    // CELERIS_EARLY=always asks even when the method has no use for them (tests of the path)
    const char* env    = std::getenv("CELERIS_EARLY");
    const bool always  = env && std::strcmp(env, "always") == 0;
    const bool useful  = method_->earlyUseful(bg_);
    if (early_ok && !useful && !always) {
      log::info("the lagrange ranks offer their kinematics early; %s has no use for them here "
                "(it has with coupling.interface_velocity: pin and a background that imposes "
                "it): not asked",
                coupling_.method.c_str());
    }
    early_ok = early_ok && (useful || always);
  }
  const PhaseTimes method0 = method_->phaseTimes();
  const double loop_start = now();
  while (t < t_end * (1 - 1e-12)) {
    if (step_ >= scene_.info.max_steps) {
      fail(strf("scene.max_steps = %ld reached at t = %.3g s before scene.end_time = %.3g s",
                scene_.info.max_steps, t, t_end));
    }
    const double step_start = now();
    const double pack_start = wall_pack_, unpack_start = wall_unpack_;
    double t_comp = 0, w_e = 0, w_l = 0;
    st = MethodStats{};
    int k = 1, limiter = 0;
    const double dt = chooseDt(t, dt_prev, next_output, stableDt(euler_), stableDt(lagrange_), k,
                               limiter);
    const bool final  = true && (t + dt >= t_end * (1 - 1e-12));
    const bool totals = final || t + dt >= next_output * (1 - 1e-12);
    time_ = t;
    log::setStep(step_);
    const uint32_t fin = final ? flag::kFinal : 0u, tot = totals ? flag::kTotals : 0u;
    x_old_.assign(body_.x.begin(), body_.x.end());  // no allocation after the first step
    const std::vector<double>& x_old = x_old_;
    double work_e = 0;

    // the v_shift of the backgroundForce() after this step's body step, as foreseen now (the
    // method checks it: a wrong guess costs the early pin, never a result); NaN: no early work
    auto nextShift = [&]() -> double {
      if (!early_ok || totals || final) return NAN;  // (the totals' indicator is the old one's)
      if (!offset_) return 0.0;
      int k1 = 1, l1 = 0;
      const double dt1 = chooseDt(t + dt, dt, next_output, stableDt(euler_), stableDt(lagrange_),
                                  k1, l1);
      return 0.5 * (dt + dt1);
    };
    auto stepLagrange = [&](const std::vector<double>& fa, double ta, const std::vector<double>& fb,
                            double tb) {
      f_use.assign(fa.size(), 0.0);
      bool early = false;
      for (int j = 0; j < k; ++j) {
        const double tj = t + j * dt / k;
        const double s  = tb > ta ? (tj - ta) / (tb - ta) : 0.0;
        for (size_t i = 0; i < fa.size(); ++i) f_use[i] = fa[i] + s * (fb[i] - fa[i]);
        const bool last = j == k - 1;
        const double shift = last ? nextShift() : NAN;
        early = std::isfinite(shift);
        sendLagrange(dt / k, tj,
                     (last ? flag::kReplyArrays | fin | tot : 0u) |
                         (early ? flag::kEarlyKinematics : 0u),
                     &f_use);
        testEulerData();  // the background's last DATA, while the body runs its step
        if (early) earlyWork(shift, t_comp);
        collect("lagrange", strf("step %ld", step_));
        w_l += walls(lagrange_);
      }
      const double tc = now();
      method_->prepare();  // backgroundForce() follows
      assembleLagrange(totals, early);
      double wl = 0;
      for (size_t i = 0; i < body_.nodes(); ++i)
        for (int d = 0; d < 3; ++d) wl += f_use[3 * i + d] * (body_.x[3 * i + d] - x_old[3 * i + d]);
      work_lagrange_ += wl;
      const double te = now();
      phase_[kPhAssembleLagrange] += te - tc;
      t_comp += te - tc;
      return wl;
    };

    double wl = 0;
    if (!offset_) {
      // css: traction at t^n -> body n -> n+1 -> force from the new body -> background n -> n+1
      double tc = now();
      method_->bodyForce(bg_, body_, f_now, st);
      tractionFinite(f_now, st.power_background);
      work_e = st.power_background * dt;
      t_comp += now() - tc;
      wl = stepLagrange(f_now, t, f_now, t);
      tc = now();
      const Box3 next = windowAround();
      prepareEuler();
      testEulerData();  // (done beside the body already)
      method_->backgroundForce(bg_, body_, dt, 0.0, st);
      mirrorSymmetryPlanes();
      t_comp += now() - tc;
      sendEuler(dt, t, flag::kReplyArrays | fin | tot, true, next);
      collect("euler", strf("step %ld", step_));
      w_e += walls(euler_);
      tc = now();
      bg_.setWindow(next);
      assembleEuler(totals, test_beside_);
      t_comp += now() - tc;
    } else {
      // css-offset: force from the body at t^n -> background t^{n-1/2} -> t^{n+1/2} -> traction
      // at t^{n+1/2} -> body n -> n+1 loaded by the traction interpolated to t^n
      const double dte_step = step_ == 0 ? 0.5 * dt : 0.5 * (dt_prev + dt);
      double tc = now();
      const Box3 next = windowAround();
      // the body's velocity moved to the end of this background step, t^{n+1/2}: from
      // v^{n-1/2} by (dt_prev + dt) / 2 a^{n-1} (second order; t^n would lag by dt/2)
      double tp = tc;
      prepareEuler();
      testEulerData();  // (done beside the body already)
      method_->backgroundForce(bg_, body_, dte_step, dte_step, st);
      method_->prepare();  // sendEuler()'s gathers follow
      lap(kPhBackground, tp);
      mirrorSymmetryPlanes();
      lap(kPhMirror, tp);
      t_comp += now() - tc;
      double pk = wall_pack_;
      sendEuler(dte_step, t - 0.5 * dt_prev, flag::kReplyArrays | (final ? 0u : tot), true, next);
      phase_[kPhPackEuler] += wall_pack_ - pk;
      collect("euler", strf("step %ld", step_));
      w_e += walls(euler_);
      tc = now();
      tp = tc;
      method_->prepare();  // bodyForce() follows
      bg_.setWindow(next);
      assembleEuler(totals && !final, test_beside_);
      lap(kPhAssembleEuler, tp);
      method_->bodyForce(bg_, body_, f_now, st);
      tractionFinite(f_now, st.power_background);
      lap(kPhBody, tp);
      work_e = 0.5 * (power_prev + st.power_background) * dt;
      power_prev = st.power_background;
      t_comp += now() - tc;
      wl = stepLagrange(f_prev, t - 0.5 * dt_prev, f_now, t + 0.5 * dt);
      f_prev.swap(f_now);
      if (final) {
        // the background's last half step brings it to t_end, driven by the body at t_end
        tc = now();
        const Box3 last = windowAround();
        method_->backgroundForce(bg_, body_, 0.5 * dt, 0.5 * dt, st);  // v at t_end
        mirrorSymmetryPlanes();
        t_comp += now() - tc;
        sendEuler(0.5 * dt, t + 0.5 * dt, flag::kReplyArrays | fin | tot, true, last);
        collect("euler", strf("step %ld", step_));
        w_e += walls(euler_);
        tc = now();
        bg_.setWindow(last);
        assembleEuler(true);
        t_comp += now() - tc;
      }
    }
    work_euler_ += work_e;
    if (st.counts.bad_volume) {
      fail(strf("the body has an inverted element (%ld sub-cells of non-positive volume, first in "
                "element %ld) %s",
                st.counts.bad_volume, st.counts.first_bad, when().c_str()));
    }
    if (st.counts.outside_window || st.counts.outside_grid) {
      if (warnings_counts_++ < 5) {
        log::warn("%ld sample points outside the grid and %ld outside the data window were "
                  "skipped %s",
                  st.counts.outside_grid, st.counts.outside_window, when().c_str());
      }
    }
    t += dt;
    dt_prev = dt;
    ++step_;
    time_ = t;
    if (totals) {
      const double tc = now();
      // the indicator of the body where it is now, for the real-material totals
      if (!offset_ || final) {
        MethodStats s2;
        method_->backgroundForce(bg_, body_, dt, 0.0, s2);
      }
      recordTotals(t);
      energyGuard();
      t_comp += now() - tc;
      while (next_output <= t * (1 + 1e-12)) next_output += every;
    }
    // building the STEP messages is the coupler's compute too (the unpacking is inside t_comp)
    t_comp += wall_pack_ - pack_start;
    loop_pack_ += wall_pack_ - pack_start;
    loop_unpack_ += wall_unpack_ - unpack_start;
    const double wall = now() - step_start;
    const double wait = std::max(0.0, wall - w_e - w_l - t_comp);
    wall_euler_ += w_e;
    wall_lagrange_ += w_l;
    wall_coupler_ += t_comp;
    // stability diagnostics (docs/stability.md): beta of this step's dt, the body's kinetic
    // energy 1/2 sum m |v^{n+1/2}|^2 and the largest speed of a wetted node
    double body_ke = 0, wetted_speed2 = 0;
    for (size_t i = 0; i < body_.nodes(); ++i) {
      double v2 = 0;
      for (int d = 0; d < 3; ++d) v2 += body_.v[3 * i + d] * body_.v[3 * i + d];
      body_ke += 0.5 * body_.mass[i] * v2;
    }
    for (size_t f = 0; f < body_.wetted.size(); ++f) {
      if (!body_.wetted[f]) continue;
      for (int c = 0; c < 4; ++c) {
        const double* v = &body_.v[3 * body_.faces[4 * f + c]];
        wetted_speed2 = std::max(wetted_speed2, v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      }
    }
    const double wetted_speed = std::sqrt(wetted_speed2);
    const double row[Series::kCount] = {t, dt, static_cast<double>(limiter), work_e, wl, w_e,
                                        w_l, t_comp, wait, st.body_volume, st.artificial_volume,
                                        static_cast<double>(k), beta_dt_ > 0 ? beta_ * dt / beta_dt_ : 0.0,
                                        body_ke, wetted_speed};
    series_.add(row);
    if (now() - last_flush_ > 1.0) flushSeries();
    log::progress(step_, t, t_end, dt);
  }
  wall_loop_ = now() - loop_start;
  finished_  = true;
  {
    // per coupled step, in ms: the daemon's phases, the method's (wall, of it in the pool's
    // runs and the caller's wait there) and the whole loop's steps
    const double per = step_ > 0 ? 1e3 / static_cast<double>(step_) : 0.0;
    Json ph = Json::object();
    static const char* kNames[kPhCount] = {"assemble_lagrange", "background_force", "mirror",
                                           "pack_euler", "assemble_euler", "body_force"};
    for (int i = 0; i < kPhCount; ++i) ph[kNames[i]] = per * phase_[i];
    const PhaseTimes m1 = method_->phaseTimes();
    for (int i = 0; i < PhaseTimes::kCount; ++i) {
      Json o = Json::object();
      o["wall"]     = per * (m1.wall[i] - method0.wall[i]);
      o["parallel"] = per * (m1.parallel[i] - method0.parallel[i]);
      o["wait"]     = per * (m1.wait[i] - method0.wait[i]);
      ph[std::string("method_") + PhaseTimes::kNames[i]] = o;
    }
    Json pool = Json::object();
    pool["runs_per_step"] = per * 1e-3 * static_cast<double>(m1.runs - method0.runs);
    pool["extra_parts"]   = static_cast<double>(m1.extra_parts - method0.extra_parts);
    const long wakes = m1.wakes - method0.wakes;
    pool["wake_us_mean"] = wakes > 0 ? 1e6 * (m1.wake_s - method0.wake_s) / wakes : 0.0;
    ph["pool"] = pool;
    // the body's kinematics early (docs/protocol.md §4.4): the steps that had them, the
    // daemon's work beside the body and after its DATA came, per coupled step, and how many
    // early pins backgroundForce() used or redid
    Json early = Json::object();
    early["steps"]                  = static_cast<double>(early_steps_);
    early["overlapped_ms_per_step"] = per * early_overlap_s_;
    early["after_ms_per_step"]      = per * early_after_s_;
    early["method_runs"]            = static_cast<double>(m1.early_runs - method0.early_runs);
    early["pin_used"]   = static_cast<double>(m1.early_pin_used - method0.early_pin_used);
    early["pin_redone"] = static_cast<double>(m1.early_pin_redone - method0.early_pin_redone);
    early["surfaces_deferred"] = static_cast<double>(early_deferred_);
    ph["early"] = early;
    // the background's STEPs composed ahead, the method writing into them (prepareEuler()):
    // sent without a gather, and dropped (the method's outputs moved on before a send)
    Json ahead = Json::object();
    ahead["sent"]    = static_cast<double>(prepared_sent_);
    ahead["dropped"] = static_cast<double>(prepared_dropped_);
    ph["euler_step_ahead"] = ahead;
    // the background DATA's finiteness test, done while the body ran its step (testEulerData())
    ph["euler_data_tested_beside"] = per * tested_beside_s_;
    phase_timing_ = ph;
  }
  // the run is complete: tell everyone, collect the BYEs
  for (auto& [id, k] : ranks_) {
    Message m(Type::Stop);
    m.step = step_;
    m.time = time_;
    m.text = "the run is complete";
    link_->send(id, std::move(m));
  }
  auto byes = [&] {
    for (auto& [id, k] : ranks_) {
      if (!k.bye) return false;
    }
    return true;
  };
  const double deadline = now() + 10.0;
  try {
    pump([&] { return byes() || now() > deadline; }, 11.0,
         [] { return std::string("no BYE after the end"); });
  } catch (const Failure& f) {
    log::warn("after the end: %s", f.reason.c_str());
  }
}

int Daemon::run() {
  log::setIdentity("coupler", 0);
  const double t0 = now();
  int code = 0;
  std::string status = "ok", reason;
  try {
    wire::Link::Options opt{coupling_.heartbeat_interval, coupling_.heartbeat_liveness};
    link_ = std::make_unique<wire::Link>(wire::Link::Kind::Router, endpoint_, "", opt);
    log::info("listening on %s for %zu euler and %zu lagrange rank(s); %s with %s, dt_safety %g, "
              "subcycles %d",
              link_->endpoint().c_str(), euler_.size(), lagrange_.size(), coupling_.method.c_str(),
              coupling_.scheme.c_str(), coupling_.dt_safety, coupling_.subcycles);
    h5_ = std::make_unique<h5::File>(h5_path_, h5::File::Mode::Create);
    h5_->createGroup("/steps");
    h5_->createGroup("/totals");
    for (const char* n : Series::kNames) h5_->createSeries(std::string("/steps/") + n);
    for (const char* n : kTotalsNames) h5_->createSeries(std::string("/totals/") + n, 64);
    h5_->attribute("/", "method", coupling_.method);
    h5_->attribute("/", "scheme", coupling_.scheme);
    h5_->attribute("/steps", "limiter_codes", std::string("0 euler, 1 lagrange, 2 growth limit"));
    registration();
    coupledLoop();
    h5_->attribute("/", "beta", beta_);
  } catch (const Failure& f) {
    status = "failed";
    reason = f.reason;
    code   = 1;
    log::error("%s", reason.c_str());
    abortAll(reason);
  } catch (const std::exception& e) {
    status = "failed";
    reason = strf("coupler error %s: %s", when().c_str(), e.what());
    code   = 1;
    log::error("%s", reason.c_str());
    abortAll(reason);
  }
  try {
    flushSeries();
    if (h5_) h5_->close();
  } catch (const Error& e) {
    log::error("%s", e.what());
  }
  const double wall = now() - t0;
  writeSummary(status, reason, wall);
  if (code == 0) {
    const double wait = std::max(0.0, wall_loop_ - wall_euler_ - wall_lagrange_ - wall_coupler_);
    log::info("done: %ld steps to t = %.4g s in %.2f s (euler %.2f s, lagrange %.2f s, coupler "
              "%.2f s, waiting %.2f s: overhead %.1f%%)",
              step_, time_, wall, wall_euler_, wall_lagrange_, wall_coupler_, wait,
              wall_loop_ > 0 ? 100 * (wall_coupler_ + wait) / wall_loop_ : 0.0);
  }
  link_.reset();  // delivers the STOP messages (linger), then closes
  return code;
}

}  // namespace

int runDaemon(const scene::Scene& scene, const app::Args& args) {
  if (!scene.coupling || !scene.euler || !scene.lagrange) {
    throw SceneError(scene.file + ": celeris-coupler needs a scene with euler:, lagrange: and "
                                  "coupling: sections");
  }
  Daemon d(scene, args);
  return d.run();
}

}  // namespace celeris::coupler
