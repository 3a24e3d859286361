#include "stride/can/candump_log.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace stride::can {
namespace {

constexpr char kHexUpper[] = "0123456789ABCDEF";
constexpr std::int64_t kNsPerSecond = 1'000'000'000;
constexpr std::size_t kMaxInterface = 15;  // IFNAMSIZ - 1

// Writes `value` in hex with exactly `digits` digits.
char* put_hex(char* p, std::uint32_t value, int digits) {
  for (int i = digits - 1; i >= 0; --i) p[digits - 1 - i] = kHexUpper[(value >> (4 * i)) & 0xF];
  return p + digits;
}

// Writes `value` in decimal, zero-padded to at least `min_digits`.
char* put_decimal(char* p, std::uint64_t value, int min_digits) {
  char tmp[20];
  int n = 0;
  do {
    tmp[n++] = static_cast<char>('0' + value % 10);
    value /= 10;
  } while (value != 0);
  while (n < min_digits) tmp[n++] = '0';
  while (n > 0) *p++ = tmp[--n];
  return p;
}

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

bool is_space(char c) { return c == ' ' || c == '\t'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && (is_space(s.front()))) s.remove_prefix(1);
  while (!s.empty() && (is_space(s.back()) || s.back() == '\n' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

// Next whitespace-separated token of `s`, removed from it.
std::string_view next_token(std::string_view* s) {
  std::string_view rest = *s;
  while (!rest.empty() && is_space(rest.front())) rest.remove_prefix(1);
  std::size_t n = 0;
  while (n < rest.size() && !is_space(rest[n])) ++n;
  *s = rest.substr(n);
  return rest.substr(0, n);
}

bool parse_timestamp(std::string_view t, std::int64_t* ns) {
  if (t.size() < 4 || t.front() != '(' || t.back() != ')') return false;
  t = t.substr(1, t.size() - 2);
  const std::size_t dot = t.find('.');
  if (dot == std::string_view::npos || dot == 0 || dot > 10) return false;
  const std::string_view frac = t.substr(dot + 1);
  if (frac.empty() || frac.size() > 9) return false;
  std::int64_t seconds = 0;
  for (std::size_t i = 0; i < dot; ++i) {
    if (t[i] < '0' || t[i] > '9') return false;
    seconds = seconds * 10 + (t[i] - '0');
  }
  if (seconds > INT64_MAX / kNsPerSecond - 1) return false;
  std::int64_t fraction = 0;
  for (const char c : frac) {
    if (c < '0' || c > '9') return false;
    fraction = fraction * 10 + (c - '0');
  }
  for (std::size_t i = frac.size(); i < 9; ++i) fraction *= 10;
  *ns = seconds * kNsPerSecond + fraction;
  return true;
}

}  // namespace

std::size_t format_candump_line(const can_frame& frame, std::int64_t timestamp_ns,
                                std::string_view interface, char* buf, std::size_t size) {
  if (interface.empty() || interface.size() > kMaxInterface) return 0;
  for (const char c : interface) {
    if (c <= ' ') return 0;
  }
  char line[kCandumpMaxLine];
  char* p = line;
  // Microseconds truncated, as the kernel's SO_TIMESTAMP timeval that candump prints.
  const std::uint64_t ns = timestamp_ns > 0 ? static_cast<std::uint64_t>(timestamp_ns) : 0;
  *p++ = '(';
  p = put_decimal(p, ns / kNsPerSecond, 10);
  *p++ = '.';
  p = put_decimal(p, (ns % kNsPerSecond) / 1000, 6);
  *p++ = ')';
  *p++ = ' ';
  std::memcpy(p, interface.data(), interface.size());
  p += interface.size();
  *p++ = ' ';

  const canid_t id = frame.can_id;
  if (id & CAN_ERR_FLAG) {
    p = put_hex(p, id & (CAN_ERR_MASK | CAN_ERR_FLAG), 8);
  } else if (id & CAN_EFF_FLAG) {
    p = put_hex(p, id & CAN_EFF_MASK, 8);
  } else {
    p = put_hex(p, id & CAN_SFF_MASK, 3);
  }
  *p++ = '#';
  const std::uint8_t len = frame.can_dlc > CAN_MAX_DLEN ? CAN_MAX_DLEN : frame.can_dlc;
  if ((id & CAN_RTR_FLAG) && !(id & CAN_ERR_FLAG)) {
    *p++ = 'R';
    if (len > 0) *p++ = kHexUpper[len];
  } else {
    for (std::uint8_t i = 0; i < len; ++i) p = put_hex(p, frame.data[i], 2);
    if (len == CAN_MAX_DLEN && frame.len8_dlc > CAN_MAX_DLEN && frame.len8_dlc <= 15) {
      *p++ = '_';
      *p++ = kHexUpper[frame.len8_dlc];
    }
  }
  *p++ = '\n';
  const std::size_t n = static_cast<std::size_t>(p - line);
  if (n > size) return 0;
  std::memcpy(buf, line, n);
  return n;
}

CandumpWriter::CandumpWriter(std::size_t capacity_bytes)
    : buffer_(std::make_unique<char[]>(capacity_bytes > 0 ? capacity_bytes : 1)),
      capacity_(capacity_bytes > 0 ? capacity_bytes : 1) {}

bool CandumpWriter::append(const can_frame& frame, std::int64_t timestamp_ns,
                           std::string_view interface) {
  char line[kCandumpMaxLine];
  const std::size_t n = format_candump_line(frame, timestamp_ns, interface, line, sizeof(line));
  const std::uint64_t w = write_pos_.load(std::memory_order_relaxed);
  const std::uint64_t r = read_pos_.load(std::memory_order_acquire);
  if (n == 0 || capacity_ - static_cast<std::size_t>(w - r) < n) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  const std::size_t at = static_cast<std::size_t>(w % capacity_);
  const std::size_t first = n < capacity_ - at ? n : capacity_ - at;
  std::memcpy(buffer_.get() + at, line, first);
  std::memcpy(buffer_.get(), line + first, n - first);
  write_pos_.store(w + n, std::memory_order_release);
  appended_.fetch_add(1, std::memory_order_relaxed);
  return true;
}

std::size_t CandumpWriter::pending_bytes() const {
  return static_cast<std::size_t>(write_pos_.load(std::memory_order_acquire) -
                                  read_pos_.load(std::memory_order_acquire));
}

template <typename Write>
long CandumpWriter::drain(Write&& write) {
  const std::uint64_t w = write_pos_.load(std::memory_order_acquire);
  std::uint64_t r = read_pos_.load(std::memory_order_relaxed);
  long total = 0;
  while (r < w) {
    const std::size_t at = static_cast<std::size_t>(r % capacity_);
    std::size_t chunk = static_cast<std::size_t>(w - r);
    if (chunk > capacity_ - at) chunk = capacity_ - at;
    const long written = write(buffer_.get() + at, chunk);
    if (written < 0) {
      read_pos_.store(r, std::memory_order_release);
      return -1;
    }
    r += static_cast<std::uint64_t>(written);
    total += written;
    // Publish progress per chunk so the producer gets room back as early as possible.
    read_pos_.store(r, std::memory_order_release);
  }
  return total;
}

long CandumpWriter::flush(int fd) {
  return drain([fd](const char* data, std::size_t n) -> long {
    for (;;) {
      const ssize_t k = ::write(fd, data, n);
      if (k >= 0) return static_cast<long>(k);
      if (errno != EINTR) return -1;
    }
  });
}

long CandumpWriter::flush(std::FILE* file) {
  const long n = drain([file](const char* data, std::size_t size) -> long {
    const std::size_t k = std::fwrite(data, 1, size, file);
    return k == 0 && size > 0 ? -1 : static_cast<long>(k);
  });
  if (n >= 0 && std::fflush(file) != 0) return -1;
  return n;
}

const char* to_string(CandumpParseError error) {
  switch (error) {
    case CandumpParseError::kNone:
      return "ok";
    case CandumpParseError::kBadTimestamp:
      return "bad timestamp (expected \"(seconds.microseconds)\")";
    case CandumpParseError::kBadInterface:
      return "bad interface name (1 to 15 characters)";
    case CandumpParseError::kBadId:
      return "bad CAN ID (3 or 8 hex digits before '#')";
    case CandumpParseError::kBadData:
      return "bad data (pairs of hex digits, at most 8 bytes)";
    case CandumpParseError::kCanFd:
      return "CAN FD frame (\"##\") not supported";
  }
  return "unknown parse error";
}

CandumpParseError parse_candump_line(std::string_view line, CandumpRecord* out) {
  CandumpRecord rec;
  std::string_view rest = trim(line);
  if (!parse_timestamp(next_token(&rest), &rec.timestamp_ns)) {
    return CandumpParseError::kBadTimestamp;
  }
  const std::string_view iface = next_token(&rest);
  if (iface.empty() || iface.size() > kMaxInterface) return CandumpParseError::kBadInterface;
  std::memcpy(rec.interface, iface.data(), iface.size());
  rec.interface[iface.size()] = '\0';
  const std::string_view body = next_token(&rest);
  // Whatever follows (candump -x's " R" / " T" direction) is not part of the frame.

  const std::size_t hash = body.find('#');
  if (hash != 3 && hash != 8) return CandumpParseError::kBadId;
  std::uint32_t id = 0;
  for (std::size_t i = 0; i < hash; ++i) {
    const int v = hex_value(body[i]);
    if (v < 0) return CandumpParseError::kBadId;
    id = (id << 4) | static_cast<std::uint32_t>(v);
  }
  if (hash == 8) {
    // As can-utils reads it: 8 digits are an extended ID unless the error flag is set. The other
    // flag bits are dropped, as the writer drops them, so a parsed frame formats back the same.
    id = (id & CAN_ERR_FLAG) ? id & (CAN_ERR_FLAG | CAN_ERR_MASK)
                             : (id & CAN_EFF_MASK) | CAN_EFF_FLAG;
  } else if (id > CAN_SFF_MASK) {
    return CandumpParseError::kBadId;
  }
  rec.frame.can_id = id;

  std::string_view data = body.substr(hash + 1);
  if (!data.empty() && data.front() == '#') return CandumpParseError::kCanFd;
  if (!data.empty() && (data.front() == 'R' || data.front() == 'r')) {
    if (id & CAN_ERR_FLAG) return CandumpParseError::kBadData;
    rec.frame.can_id |= CAN_RTR_FLAG;
    if (data.size() > 2) return CandumpParseError::kBadData;
    if (data.size() == 2) {
      const int len = hex_value(data[1]);
      if (len < 0 || len > CAN_MAX_DLEN) return CandumpParseError::kBadData;
      rec.frame.can_dlc = static_cast<std::uint8_t>(len);
    }
    *out = rec;
    return CandumpParseError::kNone;
  }
  std::uint8_t len = 0;
  while (!data.empty() && data.front() != '_') {
    if (data.front() == '.') {  // the optional byte separator of cansend syntax
      data.remove_prefix(1);
      continue;
    }
    if (data.size() < 2 || len == CAN_MAX_DLEN) return CandumpParseError::kBadData;
    const int hi = hex_value(data[0]);
    const int lo = hex_value(data[1]);
    if (hi < 0 || lo < 0) return CandumpParseError::kBadData;
    rec.frame.data[len++] = static_cast<std::uint8_t>((hi << 4) | lo);
    data.remove_prefix(2);
  }
  rec.frame.can_dlc = len;
  if (!data.empty()) {  // "_X": raw DLC 9..15 of an 8-byte classic frame
    if (data.size() != 2 || len != CAN_MAX_DLEN) return CandumpParseError::kBadData;
    const int dlc = hex_value(data[1]);
    if (dlc <= CAN_MAX_DLEN) return CandumpParseError::kBadData;
    rec.frame.len8_dlc = static_cast<std::uint8_t>(dlc);
  }
  *out = rec;
  return CandumpParseError::kNone;
}

}  // namespace stride::can
