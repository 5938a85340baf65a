// celeris::Participant: registration, mesh exchange and the step loop of docs/protocol.md on a
// DEALER socket whose I/O thread keeps the heartbeats going while the solver computes.
#include "celeris/participant.hpp"

#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <map>
#include <optional>

#include "adapters/src/channel.hpp"
#include "adapters/src/link.hpp"
#include "adapters/src/wire.hpp"
#include "core/log.hpp"
#include "core/scene.hpp"

namespace celeris {

namespace {
using Clock = std::chrono::steady_clock;
using wire::DType;
using wire::Message;
using wire::Type;

double now() { return std::chrono::duration<double>(Clock::now().time_since_epoch()).count(); }

/// An environment switch set to off (or 0): CELERIS_CHANNEL, CELERIS_EARLY (for comparisons).
bool envOff(const char* name) {
  const char* env = std::getenv(name);
  return env && (std::strcmp(env, "off") == 0 || std::strcmp(env, "0") == 0);
}

struct Range3 {
  std::array<long, 3> lo{0, 0, 0}, hi{0, 0, 0};
  long count() const {
    long n = 1;
    for (int d = 0; d < 3; ++d) n *= std::max(0L, hi[d] - lo[d]);
    return n;
  }
  std::array<long, 6> flat() const { return {lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]}; }
};

/// Copy the sub-box `sub` of a block `block` (both global half-open ranges, x fastest) between a
/// block-sized array and a compact sub-box array of `comps` components (sendData).
void gatherBox(const Range3& block, const Range3& sub, int comps, const double* full, double* out) {
  const long bx = block.hi[0] - block.lo[0], by = block.hi[1] - block.lo[1];
  const long nx = sub.hi[0] - sub.lo[0];
  for (long k = sub.lo[2]; k < sub.hi[2]; ++k) {
    for (long j = sub.lo[1]; j < sub.hi[1]; ++j) {
      const long src = ((k - block.lo[2]) * by + (j - block.lo[1])) * bx + (sub.lo[0] - block.lo[0]);
      std::memcpy(out, full + src * comps, sizeof(double) * nx * comps);
      out += nx * comps;
    }
  }
}
/// gatherBox() of a (cells, 6) stress keeping its diagonal (xx yy zz): the participant promised a
/// diagonal stress (setDiagonalStress); a shear component that is not 0 breaks the promise and
/// is returned as its flat index into `full`, else SIZE_MAX.
size_t gatherDiagonal(const Range3& block, const Range3& sub, const double* full, double* out) {
  const long bx = block.hi[0] - block.lo[0], by = block.hi[1] - block.lo[1];
  const long nx = sub.hi[0] - sub.lo[0];
  for (long k = sub.lo[2]; k < sub.hi[2]; ++k) {
    for (long j = sub.lo[1]; j < sub.hi[1]; ++j) {
      const long src = ((k - block.lo[2]) * by + (j - block.lo[1])) * bx + (sub.lo[0] - block.lo[0]);
      const double* s = full + 6 * src;
      for (long i = 0; i < nx; ++i, s += 6, out += 3) {
        if (s[3] != 0.0 || s[4] != 0.0 || s[5] != 0.0) {
          return static_cast<size_t>(s - full) + (s[3] != 0.0 ? 3 : s[4] != 0.0 ? 4 : 5);
        }
        out[0] = s[0];
        out[1] = s[1];
        out[2] = s[2];
      }
    }
  }
  return SIZE_MAX;
}

/// What readData() tests the values it copies for: nothing (tested before), finiteness, [0, 1].
enum class Check { None, Finite, Unit };

/// n values copied and tested in one pass: the index of the first bad one, or n.
size_t copyChecked(Check check, const double* src, double* dst, size_t n) {
  if (check == Check::Finite) return wire::copyFinite(src, dst, n);
  if (check == Check::Unit) return wire::copyInUnit(src, dst, n);
  std::memcpy(dst, src, n * sizeof(double));
  return n;
}

/// readData()'s copy: `in`, a compact array over `sub`, into the block-sized `full` with zeros
/// elsewhere, each value of `full` written once, row by row, the copied values tested as `check`
/// says in the same pass. The flat index in `in` of the first bad value (`full` then partly
/// written), or SIZE_MAX.
size_t scatterBoxZeroed(const Range3& block, const Range3& sub, int comps, const double* in,
                        double* full, Check check) {
  const size_t c = static_cast<size_t>(comps);
  const size_t row = c * static_cast<size_t>(block.hi[0] - block.lo[0]);
  const size_t a = c * static_cast<size_t>(sub.lo[0] - block.lo[0]);
  const size_t n = c * static_cast<size_t>(sub.hi[0] - sub.lo[0]);
  size_t q = 0;
  for (long k = block.lo[2]; k < block.hi[2]; ++k) {
    const bool kin = k >= sub.lo[2] && k < sub.hi[2];
    for (long j = block.lo[1]; j < block.hi[1]; ++j, full += row) {
      if (!kin || j < sub.lo[1] || j >= sub.hi[1]) {
        std::fill(full, full + row, 0.0);
        continue;
      }
      std::fill(full, full + a, 0.0);
      const size_t i = copyChecked(check, in + q, full + a, n);
      if (i < n) return q + i;
      std::fill(full + a + n, full + row, 0.0);
      q += n;
    }
  }
  return SIZE_MAX;
}

/// Shape of an array of n items of `comps` components: (n) or (n, comps).
std::vector<uint64_t> shapeOf(uint64_t n, int comps) {
  if (comps == 1) return {n};
  return {n, static_cast<uint64_t>(comps)};
}

struct FieldInfo {
  const char* name;
  bool node;  // node or cell/element
  int comps;
  bool totals_only;
};
constexpr FieldInfo kGridOut[] = {{"cell_stress", false, 6, false},
                                  // in place of cell_stress once diagonal stress is agreed
                                  {"cell_stress_diagonal", false, 3, false},
                                  {"cell_density", false, 1, false},
                                  {"node_velocity", true, 3, false},
                                  {"cell_energy", false, 1, true},
                                  {"node_mass", true, 1, true}};
constexpr FieldInfo kGridIn[] = {{"node_force", true, 3, false},
                                 {"node_mass_increment", true, 1, false},
                                 {"cell_artificial_fraction", false, 1, false},
                                 // coupling.interface_velocity: pin (docs/protocol.md §4.1)
                                 {"node_pin_weight", true, 1, false},
                                 {"node_pin_velocity", true, 3, false}};
constexpr FieldInfo kMeshOut[] = {{"node_position", true, 3, false},
                                  {"node_velocity", true, 3, false},
                                  {"node_acceleration", true, 3, false},
                                  {"element_stress", false, 6, false},
                                  {"element_density", false, 1, false},
                                  {"node_mass", true, 1, true}};
constexpr FieldInfo kMeshIn[] = {{"node_force", true, 3, false},
                                 {"node_added_mass", true, 1, false},  // coupling.stabilization
                                 {"node_normal", true, 3, false}};
/// Optional "totals" arrays (docs/protocol.md §4.3): the participant's own conservation totals.
constexpr size_t kGridTotals = 11, kMeshTotals = 6;
}  // namespace

struct Participant::Impl {
  std::string name;
  int rank = 0, size = 1;
  bool grid = false;  // role: grid (euler) or mesh (lagrange)
  std::string scene_file, scene_hash, endpoint;
  scene::CouplingSpec coupling;
  scene::Grid scene_grid;
  std::unique_ptr<wire::Link> link;
  std::shared_ptr<wire::Segment> seg_up, seg_down;  // coupling.bulk: this rank's segments
  std::string bulk = "zmq";                          // as agreed in WELCOME
  std::unique_ptr<wire::ChannelOffer> channel;       // the direct channel offered in HELLO (§8)

  // geometry
  bool has_geometry = false;
  Range3 block;  // grid: cells of this rank
  std::vector<int64_t> node_id, hex8, element_id, faces;
  std::vector<uint8_t> node_owned, element_alive;
  long faces_version = 0, faces_sent = -1;
  bool alive_changed = false;

  // state
  enum class State { Created, Running, Done, Finalized, Failed } state = State::Created;
  double stable_dt = 0;
  std::map<std::string, std::span<const double>> written;
  std::shared_ptr<Message> current;  // the STEP being executed
  Range3 recv_cells, recv_nodes;
  /// grid: the DATA answering `current` (the boxes it covers; composed by replyData(), its
  /// arrays filled in place by the solver, the names in `reply_filled`)
  Range3 reply_cells, reply_nodes;
  std::optional<Message> reply;
  std::vector<const FieldInfo*> reply_filled;
  /// setDiagonalStress(): offered at HELLO; agreed in WELCOME (stress=diagonal)
  bool diagonal_offer = false, diagonal_stress = false;
  /// setInterfaceVelocityImposed(): said at HELLO (pin=impose)
  bool pin_imposed = false;
  /// setEarlyKinematics(): said at HELLO (early=kinematics); early_sent: the early DATA of the
  /// current STEP has left (sendKinematics(), or sendData() on the solver's behalf)
  bool early_offer = false, early_sent = false;
  double early_send_s = 0;  ///< s in sendKinematics() this step (not the solver's time)
  /// arrays of `current` whose values readData() tests in its copy (or view() on its first
  /// call): acceptStep() checked their sizes only, so the data is read once
  std::vector<const FieldInfo*> unchecked;
  double returned_at = 0;  // when initialize/advance last returned (solver time starts)
  double step_received_at = 0, advanced_at = 0;  // the STEP came off the socket; advance() began
  bool notified = false;   // the coupler was told this rank failed or left

  long nodesLocal() const {
    if (grid) {
      long n = 1;
      for (int d = 0; d < 3; ++d) n *= block.hi[d] - block.lo[d] + 1;
      return n;
    }
    return static_cast<long>(node_id.size());
  }
  long cellsLocal() const { return grid ? block.count() : static_cast<long>(element_id.size()); }
  Range3 nodeBlock() const {
    Range3 r = block;
    for (int d = 0; d < 3; ++d) r.hi[d] += 1;
    return r;
  }
  std::string who() const { return strf("%s rank %d", name.c_str(), rank); }

  void setup(const scene::Scene& s, const std::string& participant, int r, int n,
             const std::string& ep) {
    name = participant;
    rank = r;
    size = n;
    if (name != "euler" && name != "lagrange") {
      throw UsageError(strf("Participant: unknown participant '%s': use \"euler\" (a grid) or "
                            "\"lagrange\" (a mesh)",
                            name.c_str()));
    }
    grid = name == "euler";
    if (!s.coupling) {
      throw UsageError(strf("Participant: scene %s has no coupling: section; a participant needs a "
                            "coupled scene",
                            s.file.c_str()));
    }
    const int scene_ranks = grid ? (s.euler ? s.euler->ranks : 0)
                                 : (s.lagrange ? s.lagrange->ranks : 0);
    if (scene_ranks == 0) {
      throw UsageError(strf("Participant: scene %s has no %s: section", s.file.c_str(),
                            name.c_str()));
    }
    if (size != scene_ranks || rank < 0 || rank >= size) {
      throw UsageError(strf("Participant: %s rank %d of %d, but the scene runs %s on %d rank(s); "
                            "start it with %s.ranks processes",
                            name.c_str(), rank, size, name.c_str(), scene_ranks, name.c_str()));
    }
    if (grid) scene_grid = s.euler->grid;
    coupling   = *s.coupling;
    scene_file = s.file;
    scene_hash = s.hash;
    endpoint   = ep;
    if (endpoint.empty()) {
      const char* env = std::getenv("CELERIS_COUPLER_ENDPOINT");
      if (env) endpoint = env;
    }
    if (endpoint.empty()) {
      throw UsageError("Participant: no coupler endpoint: pass --endpoint (the launcher does) or "
                       "set CELERIS_COUPLER_ENDPOINT");
    }
    // before the Link: its heartbeat thread and ZeroMQ's I/O thread inherit the policy
    if (coupling.scheduling == "batch") scheduleAsBatch();
    wire::Link::Options opt{coupling.heartbeat_interval, coupling.heartbeat_liveness};
    link = std::make_unique<wire::Link>(wire::Link::Kind::Dealer, endpoint,
                                        strf("%s:%d", name.c_str(), rank), opt);
  }

  /// coupling.scheduling: batch (docs/coupling.md, "Waking the ranks"). The coupler sends a
  /// STEP to each rank in turn; a rank woken under the default policy may preempt the coupler
  /// on its core before the next rank's STEP is written (measured on the seed: the second Euler
  /// rank started 0.6-3.4 ms late in 22 of 59 steps). A SCHED_BATCH thread is never woken into
  /// preemption; it runs as soon as a core is free. The calling thread only (Linux applies the
  /// policy per thread; threads created afterwards inherit it); a refusal is logged, not fatal.
  void scheduleAsBatch() {
#ifdef SCHED_BATCH
    sched_param none{};
    none.sched_priority = 0;
    if (sched_setscheduler(0, SCHED_BATCH, &none) != 0) {
      log::warn("%s: coupling.scheduling: batch refused (%s); the policy is left as it is",
                who().c_str(), std::strerror(errno));
    }
#endif
  }

  void requireState(State want, const char* call) const {
    if (state == want) return;
    static const char* names[] = {"before initialize()", "running", "finished (ongoing() is false)",
                                  "finalized", "failed"};
    throw UsageError(strf("Participant::%s: called while %s; see the preconditions in "
                          "celeris/participant.hpp",
                          call, names[static_cast<int>(state)]));
  }

  const FieldInfo* outField(const std::string& n) const {
    if (grid) {
      for (const auto& f : kGridOut) {
        if (n == f.name) return &f;
      }
    } else {
      for (const auto& f : kMeshOut) {
        if (n == f.name) return &f;
      }
    }
    return nullptr;
  }
  const FieldInfo* inField(const std::string& n) const {
    if (grid) {
      for (const auto& f : kGridIn) {
        if (n == f.name) return &f;
      }
    } else {
      for (const auto& f : kMeshIn) {
        if (n == f.name) return &f;
      }
    }
    return nullptr;
  }
  std::string fieldList(bool out) const {
    std::string s;
    auto add = [&](const auto& arr) {
      for (const auto& f : arr) s += std::string(s.empty() ? "" : ", ") + f.name;
    };
    if (grid) {
      out ? add(kGridOut) : add(kGridIn);
    } else {
      out ? add(kMeshOut) : add(kMeshIn);
    }
    return s;
  }

  // --- messages --------------------------------------------------------------------------------
  /// coupling.bulk (docs/protocol.md §7): the two segments of this rank, offered in HELLO and
  /// used once the coupler's WELCOME says bulk=shm. Sized from the geometry (the largest DATA
  /// this rank can send, two STEPs it can receive); they grow if a message needs more.
  void createSegments() {
    const bool want = coupling.bulk == "shm" ||
                      (coupling.bulk == "auto" && endpoint.rfind("ipc://", 0) == 0);
    if (!want) return;
    const size_t nodes = static_cast<size_t>(nodesLocal()), cells = static_cast<size_t>(cellsLocal());
    const size_t slack = 64 * 1024;
    const size_t up   = 8 * (grid ? 8 * cells + 4 * nodes : 10 * nodes + 7 * cells) + slack;
    const size_t down = 2 * 8 * (grid ? 8 * nodes + cells : 7 * nodes) + slack;
    try {
      seg_up   = wire::Segment::create(strf("%s-%d-up", name.c_str(), rank),
                                       wire::Segment::kHeaderBytes + up);
      seg_down = wire::Segment::create(strf("%s-%d-down", name.c_str(), rank),
                                       wire::Segment::kHeaderBytes + down);
    } catch (const CommError& e) {
      seg_up.reset();
      seg_down.reset();
      if (coupling.bulk == "shm") {
        throw CommError(strf("%s: coupling.bulk is shm but no shared-memory segment could be "
                             "created: %s",
                             who().c_str(), e.what()));
      }
      log::info("%s: no shared-memory segment (%s): bulk arrays go by ZeroMQ frames",
                who().c_str(), e.what());
    }
  }

  /// The direct channel (docs/protocol.md §8): offered with the segments on an ipc:// endpoint
  /// (the daemon is on this host) unless CELERIS_CHANNEL=off; without it everything goes by
  /// ZeroMQ as before.
  void createChannel() {
    const bool off = envOff("CELERIS_CHANNEL");
    // with its segments only (§7): the pipe is for header frames, not for bulk arrays
    if (off || endpoint.rfind("ipc://", 0) != 0 || !seg_up || !seg_down) return;
    try {
      channel = wire::ChannelOffer::create();
    } catch (const CommError& e) {
      log::info("%s: no direct channel (%s): messages go by ZeroMQ", who().c_str(), e.what());
    }
  }

  /// WELCOME said whether the coupler opened the channel; from now on it carries everything.
  void useChannel(const Message& welcome) {
    auto kv = welcome.keyValues();
    if (channel && kv["channel"] == "pipe") {
      int r = -1, w = -1;
      channel->take(r, w);
      link->attachChannel("", r, w);
    }
    channel.reset();  // not taken: the pipes are closed (an older coupler ignores the offer)
  }

  void sendHello() {
    Message m(Type::Hello);
    char host[256] = {0};
    gethostname(host, sizeof(host) - 1);
    std::vector<std::pair<std::string, std::string>> kv = {
        {"participant", name},
        {"rank", std::to_string(rank)},
        {"size", std::to_string(size)},
        {"protocol", std::to_string(wire::kVersion)},
        {"scene_hash", scene_hash},
        {"scene_file", scene_file},
        {"pid", std::to_string(getpid())},
        {"host", host},
        {"role", grid ? "grid" : "mesh"},
        {"stable_dt", strf("%.17g", stable_dt)}};
    if (grid && diagonal_offer) kv.push_back({"stress", "diagonal"});
    if (grid && pin_imposed) kv.push_back({"pin", "impose"});
    if (!grid && early_offer && !envOff("CELERIS_EARLY")) kv.push_back({"early", "kinematics"});
    if (seg_up && seg_down) {
      kv.push_back({"shm_up_fd", std::to_string(seg_up->fd())});
      kv.push_back({"shm_up_token", seg_up->token()});
      kv.push_back({"shm_down_fd", std::to_string(seg_down->fd())});
      kv.push_back({"shm_down_token", seg_down->token()});
    }
    if (channel) {
      for (auto& p : channel->helloKeys()) kv.push_back(std::move(p));
    }
    m.text = wire::keyValueText(kv);
    link->send("", std::move(m));
  }

  /// WELCOME said how the bulk arrays travel.
  void useSegments(const Message& welcome) {
    auto kv = welcome.keyValues();
    if (kv["bulk"] == "shm" && seg_up && seg_down) {
      link->attachSegments("", std::make_shared<wire::SegmentWriter>(seg_up),
                           std::make_shared<wire::SegmentReader>(seg_down));
      bulk = "shm";
    } else {
      seg_up.reset();  // the coupler did not map them: freed with the last descriptor
      seg_down.reset();
      bulk = "zmq";
    }
  }

  void sendMesh() {
    Message m(Type::Mesh);
    if (grid) {
      m.add("grid_lower", DType::F64, {3}, scene_grid.lower.data());
      m.add("grid_upper", DType::F64, {3}, scene_grid.upper.data());
      int64_t* c = m.addI64("grid_cells", {3});
      int64_t* lo = m.addI64("cell_lo", {3});
      int64_t* hi = m.addI64("cell_hi", {3});
      for (int d = 0; d < 3; ++d) {
        c[d]  = scene_grid.cells[d];
        lo[d] = block.lo[d];
        hi[d] = block.hi[d];
      }
    } else {
      const uint64_t n = node_id.size(), e = element_id.size(), f = faces.size() / 4;
      m.add("node_id", DType::I64, {n}, node_id.data());
      m.add("node_owned", DType::U8, {n}, node_owned.data());
      m.add("hex8", DType::I64, {e, 8}, hex8.data());
      m.add("element_id", DType::I64, {e}, element_id.data());
      m.add("face", DType::I64, {f, 4}, faces.data());
      *m.addI64("faces_version", {1}) = faces_version;
      m.add("element_alive", DType::U8, {e}, element_alive.data());
      faces_sent    = faces_version;
      alive_changed = false;
    }
    link->send("", std::move(m));
  }

  /// Does the DATA answering a STEP with `flags` carry the grid array `f`? (The stress in the
  /// form agreed at HELLO; the totals arrays with TOTALS only.)
  bool carries(const FieldInfo& f, uint32_t flags) const {
    const bool arrays = flags & wire::flag::kReplyArrays, totals = flags & wire::flag::kTotals;
    if (std::strcmp(f.name, diagonal_stress ? "cell_stress" : "cell_stress_diagonal") == 0) {
      return false;
    }
    return f.totals_only ? totals : arrays || totals;
  }
  /// The boxes a grid DATA answering `request` covers: those asked for, within this block.
  void replyBoxes(const Message& request, Range3& cells, Range3& nodes) const {
    auto lo = request.i64("reply_cells_lo", {3}), hi = request.i64("reply_cells_hi", {3});
    auto nlo = request.i64("reply_nodes_lo", {3}), nhi = request.i64("reply_nodes_hi", {3});
    for (int d = 0; d < 3; ++d) {
      cells.lo[d] = std::clamp<long>(lo[d], block.lo[d], block.hi[d]);
      cells.hi[d] = std::clamp<long>(hi[d], cells.lo[d], block.hi[d]);
      nodes.lo[d] = std::clamp<long>(nlo[d], block.lo[d], block.hi[d] + 1);
      nodes.hi[d] = std::clamp<long>(nhi[d], nodes.lo[d], block.hi[d] + 1);
    }
  }
  static void addReplyBoxes(Message& m, const Range3& cells, const Range3& nodes) {
    m.add("reply_cells_lo", DType::I64, {3}, cells.lo.data());
    m.add("reply_cells_hi", DType::I64, {3}, cells.hi.data());
    m.add("reply_nodes_lo", DType::I64, {3}, nodes.lo.data());
    m.add("reply_nodes_hi", DType::I64, {3}, nodes.hi.data());
  }

  std::span<const double> writtenOrThrow(const FieldInfo& f) const {
    auto it = written.find(f.name);
    if (it == written.end()) {
      throw UsageError(strf("Participant::advance: the coupler asks for '%s' but it was never "
                            "written; call writeData(\"%s\", ...) before initialize() and each "
                            "advance()",
                            f.name, f.name));
    }
    return it->second;
  }

  /// Answer the request of `step` with a DATA message: the arrays it asks for over the ranges it
  /// names, plus stable_dt and the solver's wall time.
  void sendData(const Message& request, double wall_solve, double dt_taken) {
    if (!grid && (faces_sent != faces_version || alive_changed)) sendMesh();
    // the DATA replyData() composed for this very STEP, its arrays already filled
    const bool reply_ready = reply && &request == current.get();
    Message m = reply_ready ? std::move(*reply) : link->compose("", Type::Data);
    if (reply_ready) reply.reset();
    m.step  = request.step;
    m.time  = request.time + dt_taken;
    m.dt    = dt_taken;
    m.flags = 0;
    const bool arrays = request.flags & wire::flag::kReplyArrays;
    const bool totals = request.flags & wire::flag::kTotals;
    if (arrays || totals) {
      if (grid) {
        Range3 cells, nodes;
        replyBoxes(request, cells, nodes);
        if (!reply_ready) addReplyBoxes(m, cells, nodes);
        for (const auto& f : kGridOut) {
          if (!carries(f, request.flags)) continue;
          if (reply_ready && std::find(reply_filled.begin(), reply_filled.end(), &f) !=
                                 reply_filled.end()) {
            continue;  // filled in place by the solver (replyData)
          }
          const Range3& r = f.node ? nodes : cells;
          const Range3 from = f.node ? nodeBlock() : block;
          double* dst = m.addF64(f.name, shapeOf(static_cast<uint64_t>(r.count()), f.comps));
          if (std::strcmp(f.name, "cell_stress_diagonal") == 0 && !written.count(f.name)) {
            // the diagonal of a written 6-component stress, its promise (zero shear) tested
            auto it = written.find("cell_stress");
            if (it == written.end()) writtenOrThrow(f);
            const size_t bad = r.count() > 0 ? gatherDiagonal(from, r, it->second.data(), dst)
                                             : SIZE_MAX;
            if (bad != SIZE_MAX) {
              fail(strf("%s broke its diagonal stress: cell_stress[%zu] = %g", who().c_str(), bad,
                        it->second[bad]));
              throw UsageError(strf("Participant: %s announced a diagonal stress "
                                    "(setDiagonalStress) but cell_stress[%zu] (cell %zu, "
                                    "component %zu) = %g is a non-zero shear component",
                                    who().c_str(), bad, bad / 6, bad % 6, it->second[bad]));
            }
            continue;
          }
          const auto src = writtenOrThrow(f);
          if (r.count() > 0) gatherBox(from, r, f.comps, src.data(), dst);
        }
      } else {
        // asked for the kinematics early and the solver did not send them: they go first now
        const bool early = arrays && (request.flags & wire::flag::kEarlyKinematics);
        if (early && !early_sent) {
          sendEarly(request, writtenOrThrow(kMeshOut[0]), writtenOrThrow(kMeshOut[1]),
                    writtenOrThrow(kMeshOut[2]));
        }
        for (const auto& f : kMeshOut) {
          if (f.totals_only && !totals) continue;
          if (early && f.node && f.comps == 3) continue;  // in the early DATA
          const auto src = writtenOrThrow(f);
          const uint64_t n = f.node ? node_id.size() : element_id.size();
          m.add(f.name, DType::F64, shapeOf(n, f.comps), src.data());
        }
      }
    }
    if (totals) {
      auto it = written.find("totals");
      if (it != written.end()) m.add("totals", DType::F64, {it->second.size()}, it->second.data());
    }
    m.addScalar("stable_dt", stable_dt);
    m.addScalar("wall_solve", wall_solve);
    // the message's legs on this host's steady clock (docs/protocol.md §4.1: the daemon times
    // delivery, acceptance, packing and return of co-located ranks from them)
    const double clocks[4] = {step_received_at, returned_at, advanced_at, now()};
    m.add("clocks", DType::F64, {4}, clocks);
    link->send("", std::move(m));
  }

  /// The early DATA of `request` (flag EARLY): its node kinematics, nothing else.
  void sendEarly(const Message& request, std::span<const double> x, std::span<const double> v,
                 std::span<const double> a) {
    const double t0 = now();
    Message m = link->compose("", Type::Data);
    m.step  = request.step;
    m.time  = request.time + request.dt;
    m.dt    = request.dt;
    m.flags = wire::flag::kEarly;
    const uint64_t n = node_id.size();
    m.add("node_position", DType::F64, {n, 3}, x.data());
    m.add("node_velocity", DType::F64, {n, 3}, v.data());
    m.add("node_acceleration", DType::F64, {n, 3}, a.data());
    link->send("", std::move(m));
    early_sent = true;
    early_send_s += now() - t0;
  }

  /// Wait for the coupler's next message; serve data-only requests; return with `current` set
  /// to the next STEP, or with state Done. Throws on STOP/ERROR/lost coupler/timeout.
  void awaitStep(const char* during, double timeout) {
    const double deadline = now() + timeout;
    while (true) {
      auto ev = link->receive(100);
      step_received_at = now();
      using K = wire::Link::Event::Kind;
      if (ev.kind == K::Timeout) {
        if (now() > deadline) {
          fail();
          throw CommError(strf("%s: no word from the coupler at %s for %.0f s %s", who().c_str(),
                               endpoint.c_str(), timeout, during));
        }
        continue;
      }
      if (ev.kind == K::PeerLost) {
        state    = State::Failed;
        notified = true;
        link->close(false);  // nothing queued can reach a dead coupler
        throw StopRequest(strf("%s: lost contact with the coupler (%s) %s; stopping",
                               who().c_str(), ev.error.c_str(), during));
      }
      if (ev.kind == K::Malformed) {
        // the coupler is this rank's only peer: a message of it that cannot be read (a bad
        // frame or segment descriptor) leaves nothing to step with; answered with ERROR
        fail(strf("rejected a malformed message from the coupler: %s", ev.error.c_str()));
        throw CommError(strf("%s: malformed message from the coupler %s: %s", who().c_str(),
                             during, ev.error.c_str()));
      }
      Message& m = ev.message;
      if (m.type == Type::Stop) {
        if (m.flags & wire::flag::kAbort) {
          state    = State::Failed;
          notified = true;
          throw StopRequest("the coupler stopped the run: " + m.text);
        }
        state = State::Done;
        return;
      }
      if (m.type == Type::Error) {
        fail();
        throw CommError(strf("%s: the coupler rejected this participant: %s", who().c_str(),
                             m.text.c_str()));
      }
      if (m.type != Type::Step) {
        log::warn("%s: unexpected %s from the coupler ignored", who().c_str(),
                  wire::typeName(m.type));
        continue;
      }
      if (m.flags & wire::flag::kNoStep) {
        sendData(m, 0.0, 0.0);
        continue;
      }
      acceptStep(std::make_shared<Message>(std::move(m)));
      return;
    }
  }

  void acceptStep(std::shared_ptr<Message> m) {
    if (!(m->dt > 0)) {
      fail();
      throw CommError(strf("%s: the coupler sent step %lld with dt = %g", who().c_str(),
                           static_cast<long long>(m->step), m->dt));
    }
    if (grid) {
      auto get = [&](const char* n) -> std::array<long, 3> {
        if (!m->has(n)) return {0, 0, 0};
        auto v = m->i64(n, {3});
        return {static_cast<long>(v[0]), static_cast<long>(v[1]), static_cast<long>(v[2])};
      };
      recv_cells.lo = get("cells_lo");
      recv_cells.hi = get("cells_hi");
      recv_nodes.lo = get("nodes_lo");
      recv_nodes.hi = get("nodes_hi");
      reply.reset();
      reply_filled.clear();
      reply_cells = reply_nodes = Range3{};
      if (m->flags & (wire::flag::kReplyArrays | wire::flag::kTotals)) {
        try {
          replyBoxes(*m, reply_cells, reply_nodes);
        } catch (const wire::ProtocolError& e) {
          fail(strf("step %lld: %s", static_cast<long long>(m->step), e.what()));
          throw CommError(strf("%s: the coupler sent a STEP without its reply boxes: %s",
                               who().c_str(), e.what()));
        }
      }
      for (int d = 0; d < 3; ++d) {
        if (recv_cells.lo[d] < block.lo[d] || recv_cells.hi[d] > block.hi[d] ||
            recv_nodes.lo[d] < block.lo[d] || recv_nodes.hi[d] > block.hi[d] + 1) {
          if (recv_cells.count() > 0 || recv_nodes.count() > 0) {
            fail();
            throw CommError(strf("%s: the coupler sent a box outside this rank's block",
                                 who().c_str()));
          }
        }
      }
    }
    early_sent = false;
    unchecked.clear();
    for (const auto& a : m->arrays()) {
      const FieldInfo* f = inField(a.name);
      if (!f) continue;
      const long expect = grid ? (f->node ? recv_nodes.count() : recv_cells.count())
                               : (f->node ? static_cast<long>(node_id.size())
                                          : static_cast<long>(element_id.size()));
      // the sizes here; the values (finite; the fractions and pin weights in [0, 1], which
      // implies finite) in readData()'s copy, or at view()
      m->f64Checked(a.name, shapeOf(static_cast<uint64_t>(expect), f->comps));
      unchecked.push_back(f);
    }
    current = std::move(m);
    state   = State::Running;
  }

  /// Was the STEP's array `f` still to be tested (finite; unitField(): in [0, 1])? It is no
  /// longer: the caller tests it now.
  bool takeUnchecked(const FieldInfo* f) {
    const auto it = std::find(unchecked.begin(), unchecked.end(), f);
    if (it == unchecked.end()) return false;
    unchecked.erase(it);
    return true;
  }
  /// The received array `f` of `current`, as sent (no test).
  std::span<const double> received(const FieldInfo& f) const {
    if (!current) return {};
    const auto* a = current->find(f.name);
    if (!a) return {};
    return {static_cast<const double*>(a->data), a->count()};
  }
  /// Must the values of the STEP's array `f` lie in [0, 1] (fractions, pin weights)?
  static bool unitField(const FieldInfo& f) {
    return std::strcmp(f.name, "node_pin_weight") == 0 ||
           std::strcmp(f.name, "cell_artificial_fraction") == 0;
  }
  /// ERROR to the coupler and CommError: value i of the STEP's array `f` is not finite, or (a
  /// finite value of a unitField()) not in [0, 1].
  [[noreturn]] void badValue(const FieldInfo& f, size_t i, double v) {
    const long long step = current ? static_cast<long long>(current->step) : 0;
    if (std::isfinite(v)) {
      fail(strf("step %lld: %s[%zu] = %g is not in [0, 1]", step, f.name, i, v));
      throw CommError(strf("%s: the coupler sent %s[%zu] = %g at step %lld, outside [0, 1]",
                           who().c_str(), f.name, i, v, step));
    }
    fail(strf("step %lld: %s[%zu] = %g is not finite", step, f.name, i, v));
    throw CommError(strf("%s: the coupler sent a non-finite %s[%zu] = %g (item %zu, component %zu) "
                         "at step %lld",
                         who().c_str(), f.name, i, v, i / static_cast<size_t>(f.comps),
                         i % static_cast<size_t>(f.comps), step));
  }

  /// Tell the coupler this rank failed (once).
  void fail(const std::string& reason = "") noexcept {
    state = State::Failed;
    if (notified || !link) return;
    notified = true;
    try {
      Message m(Type::Error);
      m.step = current ? current->step : 0;
      m.time = current ? current->time : 0;
      m.text = reason.empty() ? "the participant gave up" : reason;
      link->send("", std::move(m));
    } catch (...) {
    }
  }
};

// --- public API --------------------------------------------------------------------------------
Participant::Participant(const std::string& name, const std::string& scene_file, int rank,
                         int size, const std::string& endpoint,
                         const std::vector<std::string>& overrides)
    : impl_(std::make_unique<Impl>()) {
  const scene::Scene s = scene::load(scene_file, overrides);
  impl_->setup(s, name, rank, size, endpoint);
}

Participant::Participant(const std::string& name, const scene::Scene& scene, int rank, int size,
                         const std::string& endpoint)
    : impl_(std::make_unique<Impl>()) {
  impl_->setup(scene, name, rank, size, endpoint);
}

Participant::~Participant() {
  if (!impl_) return;
  if (impl_->state != Impl::State::Finalized && !impl_->notified) {
    impl_->fail(strf("%s was destroyed without finalize() (the solver stopped early)",
                     impl_->who().c_str()));
  }
}

Participant::Participant(Participant&&) noexcept            = default;
Participant& Participant::operator=(Participant&&) noexcept = default;

const std::string& Participant::name() const { return impl_->name; }
int Participant::rank() const { return impl_->rank; }
int Participant::size() const { return impl_->size; }

void Participant::setGrid(const std::array<long, 3>& cell_lo, const std::array<long, 3>& cell_hi) {
  Impl& m = *impl_;
  m.requireState(Impl::State::Created, "setGrid");
  if (!m.grid) throw UsageError("Participant::setGrid: only the euler (grid) participant has a grid");
  for (int d = 0; d < 3; ++d) {
    if (cell_lo[d] < 0 || cell_hi[d] > m.scene_grid.cells[d] || cell_lo[d] >= cell_hi[d]) {
      throw UsageError(strf("Participant::setGrid: block [%ld, %ld) in direction %d is empty or "
                            "outside the grid of %d cells",
                            cell_lo[d], cell_hi[d], d, m.scene_grid.cells[d]));
    }
  }
  m.block.lo       = cell_lo;
  m.block.hi       = cell_hi;
  m.has_geometry   = true;
}

void Participant::setMesh(std::span<const int64_t> node_id, std::span<const uint8_t> node_owned,
                          std::span<const int64_t> hex8, std::span<const int64_t> element_id) {
  Impl& m = *impl_;
  m.requireState(Impl::State::Created, "setMesh");
  if (m.grid) throw UsageError("Participant::setMesh: only the lagrange (mesh) participant has a mesh");
  if (node_owned.size() != node_id.size() || hex8.size() != 8 * element_id.size()) {
    throw UsageError(strf("Participant::setMesh: %zu node ids with %zu ownership flags, %zu "
                          "element ids with %zu connectivity entries (8 per element expected)",
                          node_id.size(), node_owned.size(), element_id.size(), hex8.size()));
  }
  m.node_id.assign(node_id.begin(), node_id.end());
  m.node_owned.assign(node_owned.begin(), node_owned.end());
  m.hex8.assign(hex8.begin(), hex8.end());
  m.element_id.assign(element_id.begin(), element_id.end());
  m.element_alive.assign(element_id.size(), 1);
  m.has_geometry = true;
}

void Participant::setSurface(std::span<const int64_t> faces, long version) {
  Impl& m = *impl_;
  if (m.grid) throw UsageError("Participant::setSurface: only the lagrange participant has a surface");
  if (faces.size() % 4 != 0) {
    throw UsageError(strf("Participant::setSurface: %zu entries is not 4 per quad", faces.size()));
  }
  if (m.faces_sent >= 0 && version <= m.faces_sent) {
    throw UsageError(strf("Participant::setSurface: version %ld must increase past %ld when the "
                          "surface changes",
                          version, m.faces_sent));
  }
  m.faces.assign(faces.begin(), faces.end());
  m.faces_version = version;
}

void Participant::setElementAlive(std::span<const uint8_t> alive) {
  Impl& m = *impl_;
  if (alive.size() != m.element_id.size()) {
    throw UsageError(strf("Participant::setElementAlive: %zu flags for %zu elements", alive.size(),
                          m.element_id.size()));
  }
  m.element_alive.assign(alive.begin(), alive.end());
  m.alive_changed = true;
}

void Participant::setStableTimeStep(double dt) {
  if (!(dt > 0) || !std::isfinite(dt)) {
    throw UsageError(strf("Participant::setStableTimeStep: dt = %g; it must be positive and finite",
                          dt));
  }
  impl_->stable_dt = dt;
}

void Participant::writeData(const std::string& name, std::span<const double> values) {
  Impl& m = *impl_;
  if (name == "totals") {
    const size_t want = m.grid ? kGridTotals : kMeshTotals;
    if (values.size() != want) {
      throw UsageError(strf("Participant::writeData(\"totals\"): %zu values, expected %zu (see "
                            "docs/protocol.md 4.3)",
                            values.size(), want));
    }
    m.written[name] = values;
    return;
  }
  const FieldInfo* f = m.outField(name);
  if (!f) {
    throw UsageError(strf("Participant::writeData: %s does not write '%s' (it writes: %s)",
                          m.name.c_str(), name.c_str(), m.fieldList(true).c_str()));
  }
  if (!m.has_geometry) {
    throw UsageError("Participant::writeData: call setGrid/setMesh first (the sizes come from it)");
  }
  const long n = (f->node ? m.nodesLocal() : m.cellsLocal()) * f->comps;
  if (static_cast<long>(values.size()) != n) {
    throw UsageError(strf("Participant::writeData('%s'): %zu values, expected %ld (%ld %s x %d)",
                          name.c_str(), values.size(), n,
                          f->node ? m.nodesLocal() : m.cellsLocal(),
                          f->node ? "nodes" : (m.grid ? "cells" : "elements"), f->comps));
  }
  m.written[name] = values;
}

void Participant::initialize() {
  Impl& m = *impl_;
  m.requireState(Impl::State::Created, "initialize");
  if (!m.has_geometry) {
    throw UsageError(m.grid ? "Participant::initialize: call setGrid() first"
                            : "Participant::initialize: call setMesh() and setSurface() first");
  }
  if (!(m.stable_dt > 0)) {
    throw UsageError("Participant::initialize: call setStableTimeStep() first");
  }
  if (!m.grid && m.faces_version <= 0 && m.faces.empty()) {
    throw UsageError("Participant::initialize: call setSurface() with the boundary quads first");
  }
  m.createSegments();
  m.createChannel();
  m.sendHello();
  // WELCOME or ERROR, within connect_timeout.
  const double deadline = now() + m.coupling.connect_timeout;
  while (true) {
    auto ev = m.link->receive(100);
    using K = wire::Link::Event::Kind;
    if (ev.kind == K::Timeout) {
      if (now() > deadline) {
        m.state    = Impl::State::Failed;
        m.notified = true;
        throw CommError(strf("%s: no answer from the coupler at %s within %.0f s "
                             "(coupling.connect_timeout): is celeris-coupler running?",
                             m.who().c_str(), m.endpoint.c_str(), m.coupling.connect_timeout));
      }
      continue;
    }
    if (ev.kind != K::Message) continue;
    if (ev.message.type == Type::Error) {
      m.state    = Impl::State::Failed;
      m.notified = true;
      throw CommError(strf("%s: the coupler refused this participant: %s", m.who().c_str(),
                           ev.message.text.c_str()));
    }
    if (ev.message.type == Type::Stop) {
      m.state    = Impl::State::Failed;
      m.notified = true;
      throw StopRequest("the coupler stopped the run: " + ev.message.text);
    }
    if (ev.message.type == Type::Welcome) {
      // stress=diagonal agreed (an older coupler sends no such key: full stress)
      m.diagonal_stress = m.diagonal_offer && ev.message.keyValues()["stress"] == "diagonal";
      m.useSegments(ev.message);
      m.useChannel(ev.message);
      break;
    }
  }
  m.link->watch("");
  m.sendMesh();
  m.awaitStep("while waiting for the first step", m.coupling.connect_timeout + 60.0);
  m.returned_at = now();
}

bool Participant::ongoing() const {
  return impl_->state == Impl::State::Running;
}

double Participant::timeStep() const {
  impl_->requireState(Impl::State::Running, "timeStep");
  return impl_->current->dt;
}

double Participant::time() const { return impl_->current ? impl_->current->time : 0.0; }
long Participant::step() const { return impl_->current ? impl_->current->step : 0; }

bool Participant::needsTotals() const {
  return impl_->current && (impl_->current->flags & wire::flag::kTotals);
}

std::span<const double> Participant::view(const std::string& name) const {
  Impl& m = *impl_;
  const FieldInfo* f = m.inField(name);
  if (!f) {
    throw UsageError(strf("Participant::view: %s does not read '%s' (it reads: %s)",
                          m.name.c_str(), name.c_str(), m.fieldList(false).c_str()));
  }
  const auto v = m.received(*f);
  if (m.takeUnchecked(f)) {
    const bool unit = Impl::unitField(*f);
    if (unit ? !wire::allInUnit(v.data(), v.size()) : !wire::allFinite(v.data(), v.size())) {
      size_t i = 0;
      while (unit ? v[i] >= 0.0 && v[i] <= 1.0 : std::isfinite(v[i])) ++i;
      m.badValue(*f, i, v[i]);
    }
  }
  return v;
}

void Participant::readData(const std::string& name, std::span<double> out) const {
  Impl& m = *impl_;
  m.requireState(Impl::State::Running, "readData");
  const FieldInfo* f = m.inField(name);
  if (!f) {
    throw UsageError(strf("Participant::readData: %s does not read '%s' (it reads: %s)",
                          m.name.c_str(), name.c_str(), m.fieldList(false).c_str()));
  }
  const long n = (f->node ? m.nodesLocal() : m.cellsLocal()) * f->comps;
  if (static_cast<long>(out.size()) != n) {
    throw UsageError(strf("Participant::readData('%s'): room for %zu values, needs %ld",
                          name.c_str(), out.size(), n));
  }
  // the values copied and tested in one pass (acceptStep() checked the sizes)
  const auto v      = m.received(*f);
  const Check check = !m.takeUnchecked(f)   ? Check::None
                      : Impl::unitField(*f) ? Check::Unit
                                            : Check::Finite;
  if (v.empty()) {
    std::fill(out.begin(), out.end(), 0.0);
    return;
  }
  size_t bad = SIZE_MAX;
  if (m.grid) {
    const Range3& r = f->node ? m.recv_nodes : m.recv_cells;
    bad = scatterBoxZeroed(f->node ? m.nodeBlock() : m.block, r, f->comps, v.data(), out.data(),
                           check);
  } else {
    const size_t i = copyChecked(check, v.data(), out.data(), v.size());
    if (i < v.size()) bad = i;
  }
  if (bad != SIZE_MAX) m.badValue(*f, bad, v[bad]);
}

void Participant::setDiagonalStress() {
  Impl& m = *impl_;
  m.requireState(Impl::State::Created, "setDiagonalStress");
  if (!m.grid) {
    throw UsageError("Participant::setDiagonalStress: only the euler (grid) participant sends a "
                     "cell stress");
  }
  m.diagonal_offer = true;
}

bool Participant::diagonalStress() const { return impl_->diagonal_stress; }

void Participant::setInterfaceVelocityImposed() {
  Impl& m = *impl_;
  m.requireState(Impl::State::Created, "setInterfaceVelocityImposed");
  if (!m.grid) {
    throw UsageError("Participant::setInterfaceVelocityImposed: only the euler (grid) "
                     "participant is sent an interface velocity");
  }
  m.pin_imposed = true;
}

void Participant::setEarlyKinematics() {
  Impl& m = *impl_;
  m.requireState(Impl::State::Created, "setEarlyKinematics");
  if (m.grid) {
    throw UsageError("Participant::setEarlyKinematics: only the lagrange (mesh) participant "
                     "sends node kinematics");
  }
  m.early_offer = true;
}

bool Participant::earlyKinematicsRequested() const {
  const Impl& m = *impl_;
  return m.state == Impl::State::Running && m.current && !m.early_sent &&
         (m.current->flags & wire::flag::kEarlyKinematics) &&
         (m.current->flags & wire::flag::kReplyArrays);
}

void Participant::sendKinematics(std::span<const double> position, std::span<const double> velocity,
                                 std::span<const double> acceleration) {
  Impl& m = *impl_;
  m.requireState(Impl::State::Running, "sendKinematics");
  if (m.grid) {
    throw UsageError("Participant::sendKinematics: only the lagrange (mesh) participant sends "
                     "node kinematics");
  }
  const size_t want = 3 * m.node_id.size();
  const std::span<const double>* arrays[3] = {&position, &velocity, &acceleration};
  for (int i = 0; i < 3; ++i) {
    if (arrays[i]->size() != want) {
      throw UsageError(strf("Participant::sendKinematics: %s has %zu values, this rank has %zu "
                            "nodes (3 values each)",
                            kMeshOut[i].name, arrays[i]->size(), m.node_id.size()));
    }
  }
  if (m.early_sent) {
    throw UsageError("Participant::sendKinematics: called twice in one step (the kinematics "
                     "of a step go once; call it after the step's velocity and position update)");
  }
  if (!earlyKinematicsRequested()) return;  // this STEP did not ask: advance() sends them
  m.sendEarly(*m.current, position, velocity, acceleration);
}

std::span<double> Participant::replyData(const std::string& name) {
  Impl& m = *impl_;
  m.requireState(Impl::State::Running, "replyData");
  if (!m.grid) throw UsageError("Participant::replyData: only the euler (grid) participant has it");
  const FieldInfo* f = m.outField(name);
  if (!f) {
    throw UsageError(strf("Participant::replyData: %s does not write '%s' (it writes: %s)",
                          m.name.c_str(), name.c_str(), m.fieldList(true).c_str()));
  }
  const bool diag_name = std::strcmp(f->name, "cell_stress_diagonal") == 0;
  if ((diag_name && !m.diagonal_stress) ||
      (std::strcmp(f->name, "cell_stress") == 0 && m.diagonal_stress)) {
    throw UsageError(strf("Participant::replyData('%s'): the coupler %s a diagonal stress: fill "
                          "'%s'",
                          name.c_str(), m.diagonal_stress ? "agreed to" : "did not agree to",
                          m.diagonal_stress ? "cell_stress_diagonal" : "cell_stress"));
  }
  if (!m.carries(*f, m.current->flags)) return {};
  for (const FieldInfo* g : m.reply_filled) {
    if (g == f) {
      const auto* a = m.reply->find(f->name);
      return {static_cast<double*>(const_cast<void*>(a->data)), a->count()};
    }
  }
  if (!m.reply) {
    m.reply.emplace(m.link->compose("", Type::Data));
    Impl::addReplyBoxes(*m.reply, m.reply_cells, m.reply_nodes);
  }
  const Range3& r = f->node ? m.reply_nodes : m.reply_cells;
  const uint64_t n = static_cast<uint64_t>(r.count());
  double* dst = m.reply->addF64(f->name, shapeOf(n, f->comps));
  m.reply_filled.push_back(f);
  m.written.erase(f->name);  // from now on sent as filled: a stale span is never gathered
  return {dst, n * static_cast<size_t>(f->comps)};
}

std::array<long, 6> Participant::replyCells() const { return impl_->reply_cells.flat(); }
std::array<long, 6> Participant::replyNodes() const { return impl_->reply_nodes.flat(); }

std::array<long, 6> Participant::receivedCells() const { return impl_->recv_cells.flat(); }
std::array<long, 6> Participant::receivedNodes() const { return impl_->recv_nodes.flat(); }
std::shared_ptr<const void> Participant::viewOwner() const { return impl_->current; }

void Participant::advance(double dt) {
  Impl& m = *impl_;
  m.requireState(Impl::State::Running, "advance");
  const double want = m.current->dt;
  if (!(std::abs(dt - want) <= 1e-12 * want)) {
    throw UsageError(strf("Participant::advance: dt = %.17g but the coupler asked for %.17g; "
                          "solve with timeStep()",
                          dt, want));
  }
  m.advanced_at    = now();
  const double wall = m.advanced_at - m.returned_at - m.early_send_s;
  m.early_send_s    = 0;
  m.sendData(*m.current, wall, dt);
  if (m.current->flags & wire::flag::kFinal) {
    // The run is complete once the coupler confirms (STOP without ABORT).
    m.awaitStep("after the final step", m.coupling.step_timeout);
    if (m.state == Impl::State::Running) {
      m.fail();
      throw CommError(strf("%s: the coupler sent another step after the final one", m.who().c_str()));
    }
  } else {
    m.awaitStep(strf("while waiting for step %ld", m.current->step + 1).c_str(),
                m.coupling.step_timeout + 60.0);
  }
  m.returned_at = now();
}

void Participant::finalize() {
  Impl& m = *impl_;
  if (m.state == Impl::State::Finalized) return;
  if (m.state == Impl::State::Done) {
    Message bye(Type::Bye);
    m.link->send("", std::move(bye));
    m.notified = true;
  } else if (!m.notified) {
    m.fail(strf("%s finalized before the run ended", m.who().c_str()));
  }
  m.state = Impl::State::Finalized;
  m.link.reset();  // delivers what is queued (linger), then closes
}

void Participant::abort(const std::string& reason) noexcept {
  impl_->fail(reason);
}

}  // namespace celeris
