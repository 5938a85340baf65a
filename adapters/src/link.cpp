#include "adapters/src/link.hpp"

#include <chrono>
#include <future>
#include <map>
#include <vector>

#include "core/log.hpp"

namespace celeris::wire {

namespace {
using Clock = std::chrono::steady_clock;

double seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

bool recvAll(zmq::socket_t& s, std::vector<zmq::message_t>& out, bool wait) {
  out.clear();
  while (true) {
    zmq::message_t m;
    auto r = s.recv(m, wait || !out.empty() ? zmq::recv_flags::none : zmq::recv_flags::dontwait);
    if (!r) return false;
    const bool more = m.more();
    out.push_back(std::move(m));
    if (!more) return true;
  }
}

/// Send frames; returns false (and sends nothing more) when the first frame cannot be queued.
bool sendAll(zmq::socket_t& s, std::vector<zmq::message_t>& frames, bool dontwait) {
  for (size_t i = 0; i < frames.size(); ++i) {
    zmq::send_flags f = i + 1 < frames.size() ? zmq::send_flags::sndmore : zmq::send_flags::none;
    if (dontwait) f = f | zmq::send_flags::dontwait;
    auto r = s.send(frames[i], f);
    if (!r) return false;
  }
  return true;
}

zmq::message_t str(const std::string& s) { return zmq::message_t(s.data(), s.size()); }
}  // namespace

Link::Link(Kind kind, const std::string& endpoint, const std::string& identity, Options options)
    : ctx_(1), user_(ctx_, zmq::socket_type::pair) {
  inproc_ = strf("inproc://celeris-link-%p", static_cast<void*>(this));
  user_.set(zmq::sockopt::linger, 0);
  user_.bind(inproc_);
  auto ready = std::make_shared<std::promise<std::string>>();
  auto fut   = ready->get_future();
  io_ = std::thread(&Link::run, this, kind, endpoint, identity, options, ready);
  std::string result = fut.get();
  if (result.rfind("ok:", 0) != 0) {
    io_.join();
    throw CommError(result);
  }
  endpoint_ = result.substr(3);
}

Link::~Link() { close(true); }

void Link::close(bool flush) {
  if (io_.joinable()) {
    try {
      control(flush ? "Q" : "X", "");
    } catch (...) {
    }
    io_.join();
  }
}

void Link::control(const std::string& verb, const std::string& peer) {
  std::vector<zmq::message_t> f;
  f.push_back(str(verb + peer));
  sendAll(user_, f, false);
}

void Link::send(const std::string& peer, Message&& message) {
  size_t seg = 0, fr = 0;
  message.bulkBytes(seg, fr);
  std::vector<zmq::message_t> frames = message.encode();
  ++sent_.messages;
  sent_.header_bytes += frames[0].size();
  sent_.frame_bytes += fr;
  sent_.segment_bytes += seg;
  std::vector<zmq::message_t> all;
  all.reserve(frames.size() + 1);
  all.push_back(str("S" + peer));
  for (auto& f : frames) all.push_back(std::move(f));
  sendAll(user_, all, false);
}

Message Link::compose(const std::string& peer, Type type) {
  Message m(type);
  auto it = segments_.find(peer);
  if (it != segments_.end() && it->second.out) m.useSegment(it->second.out);
  return m;
}

void Link::attachSegments(const std::string& peer, std::shared_ptr<SegmentWriter> out,
                          std::shared_ptr<SegmentReader> in) {
  segments_[peer] = {std::move(out), std::move(in)};
}

void Link::detachSegments(const std::string& peer) { segments_.erase(peer); }

void Link::watch(const std::string& peer) { control("W", peer); }
void Link::unwatch(const std::string& peer) { control("U", peer); }

Link::Event Link::receive(int timeout_ms) {
  Event ev;
  zmq::pollitem_t item{static_cast<void*>(user_), 0, ZMQ_POLLIN, 0};
  zmq::poll(&item, 1, std::chrono::milliseconds(timeout_ms));
  if (!(item.revents & ZMQ_POLLIN)) return ev;
  std::vector<zmq::message_t> frames;
  if (!recvAll(user_, frames, false) || frames.empty()) return ev;
  const std::string tag = frames[0].to_string();
  ev.peer = tag.substr(1);
  if (tag[0] == 'L') {
    ev.kind  = Event::Kind::PeerLost;
    ev.error = frames.size() > 1 ? frames[1].to_string() : "lost";
    return ev;
  }
  frames.erase(frames.begin());
  try {
    const size_t header = frames.empty() ? 0 : frames[0].size();
    auto seg   = segments_.find(ev.peer);
    ev.message = Message::decode(std::move(frames),
                                 seg != segments_.end() ? seg->second.in.get() : nullptr);
    ev.kind    = Event::Kind::Message;
    size_t seg_b = 0, fr = 0;
    ev.message.bulkBytes(seg_b, fr);
    ++received_.messages;
    received_.header_bytes += header;
    received_.frame_bytes += fr;
    received_.segment_bytes += seg_b;
  } catch (const ProtocolError& e) {
    ev.kind  = Event::Kind::Malformed;
    ev.error = e.what();
  }
  return ev;
}

void Link::run(Kind kind, std::string endpoint, std::string identity, Options options,
               std::shared_ptr<std::promise<std::string>> ready) {
  zmq::socket_t net;
  zmq::socket_t io;
  try {
    io = zmq::socket_t(ctx_, zmq::socket_type::pair);
    io.set(zmq::sockopt::linger, 0);
    io.connect(inproc_);
    net = zmq::socket_t(ctx_, kind == Kind::Router ? zmq::socket_type::router
                                                   : zmq::socket_type::dealer);
    net.set(zmq::sockopt::linger, 2000);
    net.set(zmq::sockopt::sndhwm, 100000);
    net.set(zmq::sockopt::rcvhwm, 100000);
    if (kind == Kind::Router) {
      net.set(zmq::sockopt::router_mandatory, 1);
      net.bind(endpoint);
      endpoint = net.get(zmq::sockopt::last_endpoint);
    } else {
      net.set(zmq::sockopt::routing_id, zmq::buffer(identity));
      net.connect(endpoint);
    }
  } catch (const zmq::error_t& e) {
    ready->set_value(strf("cannot %s the coupling socket %s: %s",
                          kind == Kind::Router ? "bind" : "connect to", endpoint.c_str(), e.what()));
    return;
  }
  ready->set_value("ok:" + endpoint);

  const double interval = options.heartbeat_interval;
  const double expiry   = options.heartbeat_interval * options.heartbeat_liveness;
  std::map<std::string, Clock::time_point> watched;  // peer -> last heard
  std::map<std::string, bool> lost_reported;
  auto next_beat = Clock::now();
  std::vector<zmq::message_t> frames;

  auto reportLost = [&](const std::string& peer, const std::string& why) {
    std::vector<zmq::message_t> f;
    f.push_back(str("L" + peer));
    f.push_back(str(why));
    sendAll(io, f, false);
    watched.erase(peer);
  };
  auto sendNet = [&](const std::string& peer, std::vector<zmq::message_t>& body) -> bool {
    std::vector<zmq::message_t> all;
    if (kind == Kind::Router) all.push_back(str(peer));
    for (auto& f : body) all.push_back(std::move(f));
    try {
      return sendAll(net, all, true);
    } catch (const zmq::error_t&) {
      return false;  // EHOSTUNREACH: the peer's connection is gone
    }
  };

  bool running = true;
  while (running) {
    const auto now   = Clock::now();
    const double due = seconds(now, next_beat);
    const long wait_ms = due <= 0 ? 0 : static_cast<long>(due * 1000.0) + 1;
    zmq::pollitem_t items[] = {{static_cast<void*>(net), 0, ZMQ_POLLIN, 0},
                               {static_cast<void*>(io), 0, ZMQ_POLLIN, 0}};
    try {
      zmq::poll(items, 2, std::chrono::milliseconds(wait_ms));
    } catch (const zmq::error_t&) {
      break;  // context terminated
    }
    if (items[0].revents & ZMQ_POLLIN) {
      while (recvAll(net, frames, false)) {
        std::string peer;
        size_t first = 0;
        if (kind == Kind::Router) {
          peer  = frames[0].to_string();
          first = 1;
        }
        auto w = watched.find(peer);
        if (w != watched.end()) w->second = Clock::now();
        if (frames.size() == first + 1 && wire::isHeartbeat(frames[first])) continue;
        std::vector<zmq::message_t> fwd;
        fwd.reserve(frames.size() + 1 - first);
        fwd.push_back(str("M" + peer));
        for (size_t i = first; i < frames.size(); ++i) fwd.push_back(std::move(frames[i]));
        sendAll(io, fwd, false);
      }
    }
    if (items[1].revents & ZMQ_POLLIN) {
      while (recvAll(io, frames, false)) {
        const std::string tag  = frames[0].to_string();
        const std::string peer = tag.substr(1);
        if (tag[0] == 'Q' || tag[0] == 'X') {
          if (tag[0] == 'X') net.set(zmq::sockopt::linger, 0);
          running = false;
          break;
        } else if (tag[0] == 'W') {
          watched[peer] = Clock::now();
        } else if (tag[0] == 'U') {
          watched.erase(peer);
        } else if (tag[0] == 'S') {
          frames.erase(frames.begin());
          const bool ok = sendNet(peer, frames);
          if (!ok && watched.count(peer)) reportLost(peer, "its connection closed");
        }
      }
    }
    const auto t = Clock::now();
    if (seconds(next_beat, t) >= 0) {
      std::vector<std::string> gone;
      for (auto& [peer, heard] : watched) {
        if (seconds(heard, t) > expiry) {
          gone.push_back(peer);
          continue;
        }
        std::vector<zmq::message_t> hb;
        hb.push_back(headerOnly(Type::Heartbeat));
        if (!sendNet(peer, hb) && kind == Kind::Router) gone.push_back(peer + "\x01");
      }
      if (kind == Kind::Dealer && watched.empty()) {
        std::vector<zmq::message_t> hb;  // before WELCOME: heartbeat anyway (harmless)
        hb.push_back(headerOnly(Type::Heartbeat));
        sendNet("", hb);
      }
      for (const auto& g : gone) {
        if (!g.empty() && g.back() == '\x01') {
          reportLost(g.substr(0, g.size() - 1), "its connection closed");
        } else {
          reportLost(g, strf("silent for %.1f s", expiry));
        }
      }
      next_beat = t + std::chrono::microseconds(static_cast<long>(interval * 1e6));
    }
  }
  net.close();
  io.close();
}

}  // namespace celeris::wire
