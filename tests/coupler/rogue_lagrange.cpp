// A lagrange rank that breaks the rules of the early kinematics (docs/protocol.md §4.4), for the
// fault tests: it registers as the adapter does (HELLO, MESH of one hex in the grid, the initial
// DATA), then at the first coupled STEP
//   unasked   (HELLO without early=kinematics) sends an early DATA nobody asked for;
//   missing   (HELLO with early=kinematics) answers a STEP flagged EARLY_KINEMATICS with a whole
//             DATA and no early one first;
//   twice     (HELLO with early=kinematics) sends the early DATA twice.
// It prints the coupler's ERROR and exits 0 when one came, 1 otherwise (no answer in 10 s).
//   coupler_rogue_lagrange MODE --scene S --endpoint E --body lx,ly,lz,ux,uy,uz,... [other
//   dummy options, ignored]
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "adapters/src/link.hpp"
#include "adapters/src/wire.hpp"
#include "core/scene.hpp"

namespace {
using celeris::wire::DType;
using celeris::wire::Link;
using celeris::wire::Message;
using celeris::wire::Type;
namespace flag = celeris::wire::flag;

double seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

/// The one hex (the body's box) and its state: at rest, unstressed.
struct Hex {
  std::vector<int64_t> node_id{0, 1, 2, 3, 4, 5, 6, 7}, hex8{0, 1, 2, 3, 4, 5, 6, 7}, elem_id{0},
      faces{0, 3, 2, 1, 4, 5, 6, 7, 0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6, 3, 0, 4, 7};
  std::vector<uint8_t> owned = std::vector<uint8_t>(8, 1), alive = std::vector<uint8_t>(1, 1);
  std::vector<double> x, zero = std::vector<double>(24, 0.0), stress = std::vector<double>(6, 0.0),
                         rho = std::vector<double>(1, 1000.0), mass;
  explicit Hex(const double b[6]) {
    for (int n = 0; n < 8; ++n) {
      const int c[3] = {(n == 1 || n == 2 || n == 5 || n == 6), (n == 2 || n == 3 || n == 6 || n == 7),
                        n >= 4};
      for (int d = 0; d < 3; ++d) x.push_back(c[d] ? b[3 + d] : b[d]);
    }
    const double v = (b[3] - b[0]) * (b[4] - b[1]) * (b[5] - b[2]);
    mass.assign(8, rho[0] * v / 8);
  }
};

Message data(const Hex& h, const Message& step, bool kinematics, bool rest, bool totals) {
  Message m(Type::Data);
  m.step = step.step, m.time = step.time + step.dt, m.dt = step.dt;
  m.flags = kinematics && !rest ? flag::kEarly : 0;
  if (kinematics) {
    m.add("node_position", DType::F64, {8, 3}, h.x.data());
    m.add("node_velocity", DType::F64, {8, 3}, h.zero.data());
    m.add("node_acceleration", DType::F64, {8, 3}, h.zero.data());
  }
  if (rest) {
    m.add("element_stress", DType::F64, {1, 6}, h.stress.data());
    m.add("element_density", DType::F64, {1}, h.rho.data());
    if (totals) m.add("node_mass", DType::F64, {8}, h.mass.data());
    m.addScalar("stable_dt", 1.0);
    m.addScalar("wall_solve", 0.0);
  }
  return m;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: coupler_rogue_lagrange unasked|missing|twice --scene S "
                         "--endpoint E --body lx,ly,lz,ux,uy,uz,...\n");
    return 2;
  }
  const std::string mode = argv[1];
  std::string scene_file, endpoint;
  double body[6] = {0, 0, 0, 0, 0, 0};
  for (int i = 2; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--scene")) scene_file = argv[++i];
    else if (!std::strcmp(argv[i], "--endpoint")) endpoint = argv[++i];
    else if (!std::strcmp(argv[i], "--body")) {
      char* p = argv[++i];
      for (double& v : body) v = std::strtod(p, &p), p += *p == ',';
    }
  }
  if (mode != "unasked" && mode != "missing" && mode != "twice") {
    std::fprintf(stderr, "coupler_rogue_lagrange: unknown mode '%s'\n", mode.c_str());
    return 2;
  }
  const auto scene = celeris::scene::load(scene_file);
  const Hex h(body);
  Link link(Link::Kind::Dealer, endpoint, "lagrange:0",
            Link::Options{scene.coupling->heartbeat_interval, scene.coupling->heartbeat_liveness});
  Message hello(Type::Hello);
  std::vector<std::pair<std::string, std::string>> kv = {
      {"participant", "lagrange"},  {"rank", "0"},
      {"size", "1"},                {"protocol", std::to_string(celeris::wire::kVersion)},
      {"scene_hash", scene.hash},   {"scene_file", scene.file},
      {"pid", std::to_string(getpid())}, {"host", "rogue"},
      {"role", "mesh"},             {"stable_dt", "1"}};
  if (mode != "unasked") kv.push_back({"early", "kinematics"});
  hello.text = celeris::wire::keyValueText(kv);
  link.send("", std::move(hello));
  bool meshed = false;
  const double deadline = seconds() + 10;
  while (seconds() < deadline) {
    auto ev = link.receive(100);
    if (ev.kind != Link::Event::Kind::Message) continue;
    const Message& in = ev.message;
    if (in.type == Type::Error || in.type == Type::Stop) {
      std::printf("coupler_rogue_lagrange %s: the coupler answered %s: %s\n", mode.c_str(),
                  celeris::wire::typeName(in.type), in.text.c_str());
      return in.type == Type::Error ? 0 : 1;
    }
    if (in.type == Type::Welcome && !meshed) {
      link.watch("");
      Message m(Type::Mesh);
      m.add("node_id", DType::I64, {8}, h.node_id.data());
      m.add("node_owned", DType::U8, {8}, h.owned.data());
      m.add("hex8", DType::I64, {1, 8}, h.hex8.data());
      m.add("element_id", DType::I64, {1}, h.elem_id.data());
      m.add("face", DType::I64, {6, 4}, h.faces.data());
      *m.addI64("faces_version", {1}) = 1;
      m.add("element_alive", DType::U8, {1}, h.alive.data());
      link.send("", std::move(m));
      meshed = true;
    } else if (in.type == Type::Step) {
      const bool totals = in.flags & flag::kTotals;
      const bool asked  = in.flags & flag::kEarlyKinematics;
      const bool first_coupled = !(in.flags & flag::kNoStep) && in.step >= 1;
      if (first_coupled && mode == "unasked") {
        link.send("", data(h, in, true, false, false));
      } else if (asked && mode == "twice") {
        link.send("", data(h, in, true, false, false));
        link.send("", data(h, in, true, false, false));
        continue;
      } else if (asked && mode == "missing") {
        link.send("", data(h, in, true, true, totals));
        continue;
      } else if (asked) {
        link.send("", data(h, in, true, false, false));
      }
      link.send("", data(h, in, !asked, true, totals));
    }
  }
  std::printf("coupler_rogue_lagrange %s: no ERROR from the coupler within 10 s\n", mode.c_str());
  return 1;
}
