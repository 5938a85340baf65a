// The wire protocol of docs/protocol.md: the header frame, array descriptors and frames, and the
// decoding with validation of everything a peer sends. Shared by the adapter and the daemon; a
// solver never includes it.
#pragma once

#include <array>
#include <bit>
#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>
#include <zmq.hpp>

#include "adapters/src/shm.hpp"
#include "core/error.hpp"

static_assert(std::endian::native == std::endian::little,
              "the Celeris wire protocol is little-endian; big-endian hosts are not supported");

namespace celeris::wire {

inline constexpr uint16_t kVersion = 1;
inline constexpr size_t kHeaderBytes = 48;
inline constexpr size_t kDescriptorBytes = 64;
inline constexpr uint32_t kMaxArrays = 32;
inline constexpr uint32_t kMaxText = 65536;
inline constexpr size_t kNameBytes = 32;

enum class Type : uint16_t {
  Hello = 1,
  Welcome = 2,
  Mesh = 3,
  Data = 4,
  Step = 5,
  Stop = 6,
  Heartbeat = 7,
  Error = 8,
  Bye = 9,
};
const char* typeName(Type t);

enum class DType : uint8_t { F64 = 1, I64 = 2, I32 = 3, U8 = 4 };
size_t itemSize(DType d);
const char* dtypeName(DType d);

namespace flag {
inline constexpr uint32_t kReplyArrays = 1u << 0;  ///< STEP: send the state arrays back
inline constexpr uint32_t kFinal       = 1u << 1;  ///< STEP: the last step
inline constexpr uint32_t kTotals      = 1u << 2;  ///< STEP: also send conservation arrays
inline constexpr uint32_t kNoStep      = 1u << 3;  ///< STEP: only send data, do not step
/// STEP (to a mesh rank that said early=kinematics): send this step's node kinematics in an
/// early DATA as soon as they are final, before the rest (docs/protocol.md §4.4)
inline constexpr uint32_t kEarlyKinematics = 1u << 4;
inline constexpr uint32_t kMeshChanged = 1u << 0;  ///< DATA: a MESH with a new surface precedes
/// DATA: the early part of the reply (node_position, node_velocity, node_acceleration only); the
/// DATA without it follows and leaves those three out
inline constexpr uint32_t kEarly = 1u << 1;
inline constexpr uint32_t kAbort       = 1u << 0;  ///< STOP: the run failed
}  // namespace flag

/// A malformed or unexpected message. The message says what is wrong with which array.
class ProtocolError : public CommError {
public:
  using CommError::CommError;
};

/// One payload array of a received message: a view into its frame.
struct ArrayView {
  std::string name;
  DType dtype = DType::F64;
  int ndim = 1;
  std::array<uint64_t, 3> shape{1, 1, 1};
  const void* data = nullptr;
  size_t bytes = 0;
  size_t count() const { return static_cast<size_t>(shape[0] * shape[1] * shape[2]); }
  std::string shapeText() const;
};

/// A message: the header fields, a text and the arrays. Built by the sender with add*(), or
/// decoded from received frames (the arrays then view the frames this object owns).
class Message {
public:
  Type type = Type::Heartbeat;
  uint32_t flags = 0;
  int64_t step = 0;
  double time = 0;
  double dt = 0;
  std::string text;

  Message() = default;
  explicit Message(Type t) : type(t) {}
  Message(Message&&) noexcept = default;
  Message& operator=(Message&& other) noexcept;
  ~Message();

  /// Put this message's arrays into a shared-memory segment (docs/protocol.md §7) instead of
  /// frames, as far as they fit (an array that does not goes by frame, and the segment grows for
  /// the next message). Call before adding any array; false (frames) when the writer has no
  /// room for another message now.
  bool useSegment(std::shared_ptr<SegmentWriter> writer);
  /// Arrays of this message in a segment (sent or received).
  size_t segmentArrays() const;
  /// Bytes of this message's arrays in a segment and in frames (before encode(), or received).
  void bulkBytes(size_t& in_segment, size_t& in_frames) const;

  /// Add an array: allocates its frame and returns a pointer to fill it in place (no copy).
  void* addRaw(const std::string& name, DType dtype, std::vector<uint64_t> shape);
  double* addF64(const std::string& name, std::vector<uint64_t> shape) {
    return static_cast<double*>(addRaw(name, DType::F64, std::move(shape)));
  }
  int64_t* addI64(const std::string& name, std::vector<uint64_t> shape) {
    return static_cast<int64_t*>(addRaw(name, DType::I64, std::move(shape)));
  }
  uint8_t* addU8(const std::string& name, std::vector<uint64_t> shape) {
    return static_cast<uint8_t*>(addRaw(name, DType::U8, std::move(shape)));
  }
  /// Add an array copied from `src` (one memcpy into the frame).
  void add(const std::string& name, DType dtype, std::vector<uint64_t> shape, const void* src);
  void addScalar(const std::string& name, double v) { *addF64(name, {1}) = v; }

  /// Encode into frames (the header first); the array frames are moved, not copied.
  std::vector<zmq::message_t> encode();
  /// Decode and validate framing (magic, version, type, sizes, names). Arrays in a segment are
  /// checked against `in` (the segment negotiated with the sender; none: such a message is an
  /// error) and read in place. Throws ProtocolError.
  static Message decode(std::vector<zmq::message_t>&& frames, SegmentReader* in = nullptr);

  const std::vector<ArrayView>& arrays() const { return arrays_; }
  const ArrayView* find(std::string_view name) const;
  bool has(std::string_view name) const { return find(name) != nullptr; }

  /// A required array with the given dtype and shape (0 in `shape` matches any extent), with all
  /// values finite for f64. Throws ProtocolError naming the array and what was expected.
  std::span<const double> f64(std::string_view name, std::vector<uint64_t> shape) const;
  /// f64() without the finiteness test, for a caller that has already tested the array with
  /// allFinite() (the daemon does, to name the offending node or cell).
  std::span<const double> f64Checked(std::string_view name, std::vector<uint64_t> shape) const;
  std::span<const int64_t> i64(std::string_view name, std::vector<uint64_t> shape) const;
  std::span<const uint8_t> u8(std::string_view name, std::vector<uint64_t> shape) const;
  double scalar(std::string_view name) const { return f64(name, {1})[0]; }

  /// `key=value` lines of the text.
  std::map<std::string, std::string> keyValues() const;

private:
  const ArrayView& require(std::string_view name, DType dtype,
                           const std::vector<uint64_t>& shape) const;
  std::vector<ArrayView> arrays_;
  std::vector<zmq::message_t> frames_;  ///< array frames (outgoing or received)
  // shared memory: the writer and placement of an outgoing message, each array's offset in the
  // segment (kInFrame: it has a frame), and the hold that releases a received region
  static constexpr uint64_t kInFrame = ~uint64_t(0);
  std::shared_ptr<SegmentWriter> writer_;
  Placement place_;
  std::vector<uint64_t> seg_offset_;
  std::shared_ptr<SegmentHold> hold_;
};

/// Are all n values finite? (Fast: vectorised, no branch per value.)
bool allFinite(const double* v, size_t n) noexcept;
/// Are all n values in [0, 1] (-0 included)? Implies finite: NaN and +-inf are outside. One
/// vectorised pass, for the arrays that need both tests (STEP fractions and pin weights).
bool allInUnit(const double* v, size_t n) noexcept;
/// Copy n values from src to dst and test them for finiteness in the same pass (the data read
/// once); the index of the first non-finite value, or n when every value is finite (dst then
/// holds all n values; otherwise its contents are unspecified).
size_t copyFinite(const double* src, double* dst, size_t n) noexcept;
/// copyFinite() testing for [0, 1] instead (-0 included; NaN and +-inf are outside): the index
/// of the first value outside, or n.
size_t copyInUnit(const double* src, double* dst, size_t n) noexcept;

/// "key=value\n" text from pairs.
std::string keyValueText(const std::vector<std::pair<std::string, std::string>>& kv);

/// Quick look at a frame: is it a well-formed header of a HEARTBEAT? (I/O threads use it.)
bool isHeartbeat(const zmq::message_t& header);
/// A header frame of type `t` with no arrays and no text, for heartbeats.
zmq::message_t headerOnly(Type t);

}  // namespace celeris::wire
