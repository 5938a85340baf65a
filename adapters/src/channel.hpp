// The direct channel between a participant rank and the daemon on one host (docs/protocol.md
// §8): a pair of pipes that carry every message but heartbeats, read by the receiving user thread
// itself (one wake-up per message, against ZeroMQ's three: the sender's I/O thread, the
// receiver's, then the receiving thread). The participant creates the pipes at initialize() and
// offers them in HELLO (descriptor numbers and inodes); the daemon opens its ends through
// /proc/<pid>/fd/<fd>, as it opens the shared segments (§7), and says channel=pipe in WELCOME.
//
// On the pipe a message is one record: "CLCH", uint32 n (frames, 1 … 33), n uint64 frame
// lengths, then the frames' bytes (the ZeroMQ message's frames, header first). Writes never
// block (O_NONBLOCK; what does not fit waits in the Link's queue); a reader buffers partial
// records. EOF on a channel means every writer closed it: the peer exited.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>
#include <zmq.hpp>

#include "adapters/src/wire.hpp"

namespace celeris::wire {

namespace channel {
inline constexpr char kMagic[4]        = {'C', 'L', 'C', 'H'};
inline constexpr uint32_t kMaxFrames   = kMaxArrays + 1;       ///< the header and the arrays
inline constexpr uint64_t kMaxFrame    = uint64_t(1) << 32;    ///< bytes of one frame, at most
inline constexpr size_t kPipeBytes     = size_t(1) << 20;      ///< F_SETPIPE_SZ asked for
inline constexpr size_t kMaxPrefix     = 8 + 8 * kMaxFrames;   ///< bytes of a record's prefix

/// The record's prefix for `frames` (magic, count, lengths): 8 + 8 n bytes.
std::vector<uint8_t> prefix(const std::vector<zmq::message_t>& frames);
/// The same prefix written to `out` (room for kMaxPrefix bytes; at most kMaxFrames frames):
/// its length.
size_t prefixInto(const std::vector<zmq::message_t>& frames, uint8_t* out);
/// A whole record (prefix and frames): for tests and tools.
std::vector<uint8_t> record(const std::vector<zmq::message_t>& frames);

/// Parse one record from [p, p + n). Returns the bytes it spans and fills `frames`, or 0 when
/// the record is not complete yet. Throws ProtocolError on bytes that are no record.
size_t parse(const uint8_t* p, size_t n, std::vector<zmq::message_t>& frames);
}  // namespace channel

/// A participant rank's two pipes while they are offered: `up` (the rank writes, the daemon
/// reads) and `down` (the daemon writes). Until take(), all four ends stay open here, so that
/// the daemon can open its ends through /proc.
class ChannelOffer {
public:
  /// Throws CommError when the pipes cannot be made.
  static std::unique_ptr<ChannelOffer> create();
  ~ChannelOffer();
  ChannelOffer(const ChannelOffer&)            = delete;
  ChannelOffer& operator=(const ChannelOffer&) = delete;
  /// chan_up_fd, chan_up_ino, chan_down_fd, chan_down_ino for HELLO.
  std::vector<std::pair<std::string, std::string>> helloKeys() const;
  /// The rank's ends (read end of down, write end of up), both O_NONBLOCK; the other two are
  /// closed (so that the daemon's exit reads as EOF here). The offer owns nothing after it.
  void take(int& read_fd, int& write_fd);

private:
  ChannelOffer() = default;
  int up_[2]{-1, -1}, down_[2]{-1, -1};
};

/// Whether a HELLO offers a channel.
bool channelOffered(const std::map<std::string, std::string>& hello);
/// The daemon's ends of the pipes a HELLO offers: the read end of up, the write end of down
/// (O_NONBLOCK), opened through /proc/<pid>/fd/<fd> and checked (a pipe of the announced inode).
/// Throws CommError saying why it cannot.
void openChannel(const std::map<std::string, std::string>& hello, int& read_fd, int& write_fd);

}  // namespace celeris::wire
