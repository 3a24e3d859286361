// A log of CAN frames in candump's log format (`candump -l`, read back by canplayer and
// log2asc), one frame a line:
//   (1700000000.123456) can0 123#0011223344556677
// as can-utils writes it: seconds zero-padded to 10 digits, microseconds to 6; standard IDs as 3
// uppercase hex digits, extended IDs as 8, error frames as 8 digits with CAN_ERR_FLAG
// (0x20000000) included; data as uppercase hex without separators; remote frames as `R` plus the
// DLC when it is not 0; a classic frame's raw DLC 9..15 (len8_dlc) as a `_X` suffix.
//
// The writer is split for the real-time path: append() (control thread) formats into a
// preallocated single-producer/single-consumer byte ring without allocating or locking; flush()
// (a logger thread, or the same thread off the hot path) writes whole lines to a file.
#pragma once

#include <linux/can.h>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string_view>

namespace stride::can {

// The longest line: "(" 20-digit seconds "." 6 ") " 15-char name " " 8-digit ID "#" 16 hex
// "_X" "\n".
inline constexpr std::size_t kCandumpMaxLine = 1 + 20 + 1 + 6 + 2 + 15 + 1 + 8 + 1 + 16 + 2 + 1;

// Formats one line (with its '\n', without a terminating NUL) into `buf`. Returns the number of
// bytes written, or 0 if `size` is too small or the interface name is not 1..15 characters
// without spaces. Negative timestamps are written as 0.
std::size_t format_candump_line(const can_frame& frame, std::int64_t timestamp_ns,
                                std::string_view interface, char* buf, std::size_t size);

class CandumpWriter {
 public:
  // The only allocation. Size it for the lines produced between two flushes.
  explicit CandumpWriter(std::size_t capacity_bytes);
  CandumpWriter(const CandumpWriter&) = delete;
  CandumpWriter& operator=(const CandumpWriter&) = delete;

  // Producer side (one thread). Appends one line, or drops it whole (counted) if it does not
  // fit: the log loses frames rather than the control loop waiting for the disk.
  bool append(const can_frame& frame, std::int64_t timestamp_ns, std::string_view interface);

  // Consumer side (one thread). Writes everything appended so far; returns the bytes written, or
  // -1 on a write error (the unwritten bytes stay queued).
  long flush(int fd);
  long flush(std::FILE* file);

  std::uint64_t lines_appended() const { return appended_.load(std::memory_order_relaxed); }
  std::uint64_t lines_dropped() const { return dropped_.load(std::memory_order_relaxed); }
  std::size_t capacity() const { return capacity_; }
  std::size_t pending_bytes() const;

 private:
  // The readable region as up to two contiguous chunks.
  template <typename Write>
  long drain(Write&& write);

  std::unique_ptr<char[]> buffer_;
  std::size_t capacity_;
  // Monotonic byte counters; position in the buffer is the counter modulo capacity_.
  std::atomic<std::uint64_t> write_pos_{0};
  std::atomic<std::uint64_t> read_pos_{0};
  std::atomic<std::uint64_t> appended_{0};
  std::atomic<std::uint64_t> dropped_{0};
};

// One parsed line.
struct CandumpRecord {
  can_frame frame{};
  std::int64_t timestamp_ns = 0;
  char interface[16] = {};  // IFNAMSIZ, NUL-terminated
};

enum class CandumpParseError : std::uint8_t {
  kNone = 0,
  kBadTimestamp,  // not "(seconds.fraction)"
  kBadInterface,  // missing, or longer than 15 characters
  kBadId,         // not 3 or 8 hex digits before '#'
  kBadData,       // odd number of hex digits, non-hex, more than 8 bytes, bad R / _ suffix
  kCanFd,         // "##": CAN FD frames are not used on the drive buses
};

const char* to_string(CandumpParseError error);

// Parses one line (a trailing "\n", "\r\n" and candump -x's " R"/" T" field are accepted).
// Hex may be either case.
CandumpParseError parse_candump_line(std::string_view line, CandumpRecord* out);

}  // namespace stride::can
