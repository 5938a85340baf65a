#include "adapters/src/link.hpp"

#include <vector>

#include "core/log.hpp"

namespace celeris::wire {

namespace {
using Clock = std::chrono::steady_clock;

double seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

/// Receive one multipart message; false when none is waiting (never blocks).
bool recvAll(zmq::socket_t& s, std::vector<zmq::message_t>& out) {
  out.clear();
  while (true) {
    zmq::message_t m;
    auto r = s.recv(m, out.empty() ? zmq::recv_flags::dontwait : zmq::recv_flags::none);
    if (!r) return false;
    const bool more = m.more();
    out.push_back(std::move(m));
    if (!more) return true;
  }
}

/// Send frames without blocking; false (and nothing more sent) when the first cannot be queued.
bool sendAll(zmq::socket_t& s, std::vector<zmq::message_t>& frames) {
  for (size_t i = 0; i < frames.size(); ++i) {
    zmq::send_flags f = i + 1 < frames.size() ? zmq::send_flags::sndmore : zmq::send_flags::none;
    auto r = s.send(frames[i], f | zmq::send_flags::dontwait);
    if (!r) return false;
  }
  return true;
}

zmq::message_t str(const std::string& s) { return zmq::message_t(s.data(), s.size()); }
}  // namespace

Link::Link(Kind kind, const std::string& endpoint, const std::string& identity, Options options)
    : kind_(kind),
      interval_(options.heartbeat_interval),
      expiry_(options.heartbeat_interval * options.heartbeat_liveness),
      ctx_(1) {
  std::string bound = endpoint;
  try {
    net_ = zmq::socket_t(ctx_, kind == Kind::Router ? zmq::socket_type::router
                                                    : zmq::socket_type::dealer);
    net_.set(zmq::sockopt::linger, 2000);
    net_.set(zmq::sockopt::sndhwm, 100000);
    net_.set(zmq::sockopt::rcvhwm, 100000);
    if (kind == Kind::Router) {
      net_.set(zmq::sockopt::router_mandatory, 1);
      net_.bind(endpoint);
      bound = net_.get(zmq::sockopt::last_endpoint);
    } else {
      net_.set(zmq::sockopt::routing_id, zmq::buffer(identity));
      net_.connect(endpoint);
    }
  } catch (const zmq::error_t& e) {
    throw CommError(strf("cannot %s the coupling socket %s: %s",
                         kind == Kind::Router ? "bind" : "connect to", endpoint.c_str(), e.what()));
  }
  endpoint_  = bound;
  next_beat_ = Clock::now();
  io_        = std::thread(&Link::beat, this);
}

Link::~Link() { close(true); }

void Link::close(bool flush) {
  {
    std::lock_guard<std::mutex> lock(stop_mu_);
    stop_ = true;
  }
  stop_cv_.notify_all();
  if (io_.joinable()) io_.join();
  std::lock_guard<std::mutex> lock(mu_);
  if (closed_) return;
  closed_ = true;
  try {
    // with flush the context's teardown delivers what is queued within the linger (2 s)
    if (!flush) net_.set(zmq::sockopt::linger, 0);
    net_.close();
  } catch (const zmq::error_t&) {
  }
}

bool Link::sendNet(const std::string& peer, std::vector<zmq::message_t>& body) {
  if (closed_) return false;
  std::vector<zmq::message_t> all;
  all.reserve(body.size() + 1);
  if (kind_ == Kind::Router) all.push_back(str(peer));
  for (auto& f : body) all.push_back(std::move(f));
  try {
    return sendAll(net_, all);
  } catch (const zmq::error_t&) {
    return false;  // EHOSTUNREACH: the peer's connection is gone
  }
}

void Link::reportLost(const std::string& peer, const std::string& why) {
  Pending p;
  p.peer = peer;
  p.lost = why;
  pending_.push_back(std::move(p));
  watched_.erase(peer);
}

void Link::drain() {
  if (closed_) return;
  std::vector<zmq::message_t> frames;
  try {
    while (recvAll(net_, frames)) {
      std::string peer;
      size_t first = 0;
      if (kind_ == Kind::Router) {
        peer  = frames[0].to_string();
        first = 1;
      }
      auto w = watched_.find(peer);
      if (w != watched_.end()) w->second = Clock::now();
      if (frames.size() == first + 1 && wire::isHeartbeat(frames[first])) continue;
      Pending p;
      p.peer = std::move(peer);
      p.frames.reserve(frames.size() - first);
      for (size_t i = first; i < frames.size(); ++i) p.frames.push_back(std::move(frames[i]));
      pending_.push_back(std::move(p));
    }
  } catch (const zmq::error_t&) {
    // the context is being terminated: nothing more will arrive
  }
}

void Link::duties(Clock::time_point t) {
  if (closed_ || seconds(next_beat_, t) < 0) return;
  std::vector<std::string> gone;
  std::vector<std::string> closed;
  for (auto& [peer, heard] : watched_) {
    if (seconds(heard, t) > expiry_) {
      gone.push_back(peer);
      continue;
    }
    std::vector<zmq::message_t> hb;
    hb.push_back(headerOnly(Type::Heartbeat));
    if (!sendNet(peer, hb) && kind_ == Kind::Router) closed.push_back(peer);
  }
  if (kind_ == Kind::Dealer && watched_.empty()) {
    std::vector<zmq::message_t> hb;  // before WELCOME: heartbeat anyway (harmless)
    hb.push_back(headerOnly(Type::Heartbeat));
    sendNet("", hb);
  }
  for (const auto& g : gone) reportLost(g, strf("silent for %.1f s", expiry_));
  for (const auto& c : closed) reportLost(c, "its connection closed");
  next_beat_ = t + std::chrono::microseconds(static_cast<long>(interval_ * 1e6));
}

void Link::beat() {
  // Wake every interval; when the user thread holds the socket (inside send() or receive()) it
  // does the duties itself, so a busy socket is skipped, never waited for.
  const auto step = std::chrono::microseconds(static_cast<long>(interval_ * 1e6));
  while (true) {
    {
      std::unique_lock<std::mutex> lock(stop_mu_);
      if (stop_cv_.wait_for(lock, step, [this] { return stop_; })) return;
    }
    std::unique_lock<std::mutex> lock(mu_, std::try_to_lock);
    if (!lock.owns_lock()) continue;
    drain();
    duties(Clock::now());
  }
}

void Link::send(const std::string& peer, Message&& message) {
  size_t seg = 0, fr = 0;
  message.bulkBytes(seg, fr);
  std::vector<zmq::message_t> frames = message.encode();
  ++sent_.messages;
  sent_.header_bytes += frames[0].size();
  sent_.frame_bytes += fr;
  sent_.segment_bytes += seg;
  std::lock_guard<std::mutex> lock(mu_);
  const bool ok = sendNet(peer, frames);
  if (!ok && watched_.count(peer)) reportLost(peer, "its connection closed");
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

void Link::watch(const std::string& peer) {
  std::lock_guard<std::mutex> lock(mu_);
  watched_[peer] = Clock::now();
}

void Link::unwatch(const std::string& peer) {
  std::lock_guard<std::mutex> lock(mu_);
  watched_.erase(peer);
}

Link::Event Link::receive(int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  Pending p;
  {
    std::unique_lock<std::mutex> lock(mu_);
    while (true) {
      drain();
      duties(Clock::now());
      if (!pending_.empty()) {
        p = std::move(pending_.front());
        pending_.pop_front();
        break;
      }
      const auto t = Clock::now();
      if (t >= deadline || closed_) return Event{};
      // wait on the socket until the deadline or the next heartbeat, whichever comes first
      const auto until = std::min(deadline, next_beat_);
      const long wait_ms =
          until <= t ? 0
                     : static_cast<long>(
                           std::chrono::duration_cast<std::chrono::microseconds>(until - t).count() /
                           1000) + 1;
      zmq::pollitem_t item{static_cast<void*>(net_), 0, ZMQ_POLLIN, 0};
      try {
        zmq::poll(&item, 1, std::chrono::milliseconds(wait_ms));
      } catch (const zmq::error_t&) {
        return Event{};  // context terminated
      }
    }
  }
  // decoded on the user thread, outside the lock (the segments are the user thread's)
  Event ev;
  ev.peer = std::move(p.peer);
  if (p.frames.empty()) {
    ev.kind  = Event::Kind::PeerLost;
    ev.error = p.lost.empty() ? "lost" : p.lost;
    return ev;
  }
  try {
    const size_t header = p.frames[0].size();
    auto seg   = segments_.find(ev.peer);
    ev.message = Message::decode(std::move(p.frames),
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

}  // namespace celeris::wire
