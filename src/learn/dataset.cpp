// Dataset files: fixed-size records, append-and-flush writer, tolerant reader, task sampler.
#include "stride/learn/dataset.hpp"

#include <dirent.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace stride::learn {
namespace {

constexpr char kMagic[8] = {'S', 'T', 'R', 'D', 'D', 'A', 'T', 'A'};
constexpr std::uint32_t kVersion = 1;
constexpr std::size_t kHeaderSize = 144;

std::size_t record_size(const DatasetHeader& h) {
  return 8 + 3 * 8 + 4 + 4 + 5 * 8 + 2 * 8 * static_cast<std::size_t>(h.trace_length) +
         8 * static_cast<std::size_t>(h.variables);
}

template <typename T>
void put(std::vector<char>& b, std::size_t& at, T v) {
  std::memcpy(b.data() + at, &v, sizeof v);
  at += sizeof v;
}
template <typename T>
T get(const std::vector<char>& b, std::size_t& at) {
  T v;
  std::memcpy(&v, b.data() + at, sizeof v);
  at += sizeof v;
  return v;
}

std::vector<char> encode_header(const DatasetHeader& h) {
  std::vector<char> b(kHeaderSize, 0);
  std::size_t at = 0;
  std::memcpy(b.data(), kMagic, 8);
  at = 8;
  put<std::uint32_t>(b, at, kVersion);
  put<std::uint32_t>(b, at, static_cast<std::uint32_t>(h.variables));
  put<std::uint32_t>(b, at, static_cast<std::uint32_t>(h.trace_length));
  put<std::uint32_t>(b, at, 0);
  put<std::uint64_t>(b, at, h.layout_hash);
  put<std::uint64_t>(b, at, h.seed);
  std::strncpy(b.data() + at, h.env.c_str(), 31);
  at += 32;
  std::strncpy(b.data() + at, h.init.c_str(), 63);
  at += 64;
  put<std::uint64_t>(b, at, h.config_hash);
  return b;
}

DatasetHeader decode_header(const std::vector<char>& b, const std::string& path) {
  if (b.size() < kHeaderSize || std::memcmp(b.data(), kMagic, 8) != 0) {
    throw std::runtime_error(path + ": not a stride dataset (no STRDDATA magic at byte 0)");
  }
  std::size_t at = 8;
  const auto version = get<std::uint32_t>(b, at);
  if (version != kVersion) {
    throw std::runtime_error(path + ": dataset version " + std::to_string(version) + ", expected " +
                             std::to_string(kVersion));
  }
  DatasetHeader h;
  h.variables = static_cast<int>(get<std::uint32_t>(b, at));
  h.trace_length = static_cast<int>(get<std::uint32_t>(b, at));
  at += 4;
  h.layout_hash = get<std::uint64_t>(b, at);
  h.seed = get<std::uint64_t>(b, at);
  h.env.assign(b.data() + at, strnlen(b.data() + at, 32));
  at += 32;
  h.init.assign(b.data() + at, strnlen(b.data() + at, 64));
  at += 64;
  h.config_hash = get<std::uint64_t>(b, at);
  if (h.variables <= 0 || h.variables > 100000 || h.trace_length <= 0 || h.trace_length > 100001) {
    throw std::runtime_error(path + ": dataset header has " + std::to_string(h.variables) +
                             " variables and trace length " + std::to_string(h.trace_length) +
                             " (allowed 1..100000, 1..100001)");
  }
  return h;
}


std::uint64_t splitmix(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

double uniform(std::uint64_t& s, double lo, double hi) {
  return lo + (hi - lo) * (static_cast<double>(splitmix(s) >> 11) * 0x1.0p-53);
}

}  // namespace

std::string describe_difference(const DatasetHeader& a, const DatasetHeader& b) {
  if (a.env != b.env) return "env '" + a.env + "' vs '" + b.env + "'";
  if (a.init != b.init) return "init '" + a.init + "' vs '" + b.init + "'";
  if (a.seed != b.seed) return "seed " + std::to_string(a.seed) + " vs " + std::to_string(b.seed);
  if (a.variables != b.variables) {
    return "variables " + std::to_string(a.variables) + " vs " + std::to_string(b.variables);
  }
  if (a.trace_length != b.trace_length) {
    return "iterations " + std::to_string(a.trace_length - 1) + " vs " +
           std::to_string(b.trace_length - 1);
  }
  if (a.layout_hash != b.layout_hash) return "layout hash (another NLP layout)";
  return "configuration (costs, solver settings or pallet pose)";
}

DatasetWriter::DatasetWriter(const std::string& path, const DatasetHeader& header)
    : path_(path), header_(header), buffer_(record_size(header)) {
  if (header.init.size() > 63) {
    throw std::invalid_argument(path + ": init tag '" + header.init + "' longer than 63 characters");
  }
  // Lock first, then look: a second writer cannot cut or extend the file under the first.
  file_ = std::fopen(path.c_str(), "ab");
  if (!file_) throw std::runtime_error(path + ": cannot open for writing: " + std::strerror(errno));
  if (::flock(::fileno(file_), LOCK_EX | LOCK_NB) != 0) {
    std::fclose(file_);
    file_ = nullptr;
    throw std::runtime_error(path + ": another process is writing it (two gens on one directory and shard?)");
  }
  struct stat st {};
  ::fstat(::fileno(file_), &st);
  if (st.st_size > 0) {
    DatasetHeader old;
    try {
      read_dataset(path, &old);
    } catch (...) {
      std::fclose(file_);
      file_ = nullptr;
      throw;
    }
    if (!old.same_run(header)) {
      std::fclose(file_);
      file_ = nullptr;
      throw std::runtime_error(path + ": holds another run (" + describe_difference(old, header) +
                               "); use another --out directory");
    }
    // Cut a torn last record (an interrupted write) before appending.
    const std::size_t size = static_cast<std::size_t>(st.st_size);
    const std::size_t whole = kHeaderSize + (size - kHeaderSize) / buffer_.size() * buffer_.size();
    if (size != whole && ::ftruncate(::fileno(file_), static_cast<off_t>(whole)) != 0) {
      std::fclose(file_);
      file_ = nullptr;
      throw std::runtime_error(path + ": cannot cut the torn last record: " + std::strerror(errno));
    }
  } else {
    const std::vector<char> h = encode_header(header);
    if (std::fwrite(h.data(), 1, h.size(), file_) != h.size() || std::fflush(file_) != 0) {
      std::fclose(file_);
      file_ = nullptr;
      throw std::runtime_error(path + ": cannot write the header: " + std::strerror(errno));
    }
  }
}

DatasetWriter::~DatasetWriter() {
  if (file_) std::fclose(file_);
}

void DatasetWriter::append(const Record& r) {
  if (r.x.size() != header_.variables) {
    throw std::invalid_argument(path_ + ": record has " + std::to_string(r.x.size()) +
                                " variables, the dataset " + std::to_string(header_.variables));
  }
  std::size_t at = 0;
  put<std::int64_t>(buffer_, at, r.index);
  for (int i = 0; i < 3; ++i) put<double>(buffer_, at, r.task[i]);
  put<std::int32_t>(buffer_, at, r.status);
  put<std::int32_t>(buffer_, at, r.iterations);
  for (double v : {r.cost, r.max_violation, r.max_force_n, r.solve_ms, r.init_ms}) put<double>(buffer_, at, v);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const std::vector<double>* t : {&r.trace_violation, &r.trace_cost}) {
    for (int k = 0; k < header_.trace_length; ++k) {
      put<double>(buffer_, at, k < static_cast<int>(t->size()) ? (*t)[k] : nan);
    }
  }
  std::memcpy(buffer_.data() + at, r.x.data(), 8 * r.x.size());
  if (std::fwrite(buffer_.data(), 1, buffer_.size(), file_) != buffer_.size() || std::fflush(file_) != 0) {
    throw std::runtime_error(path_ + ": write failed: " + std::strerror(errno));
  }
}

std::vector<Record> read_dataset(const std::string& path, DatasetHeader* header_out) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw std::runtime_error(path + ": cannot open: " + std::strerror(errno));
  std::vector<char> hb(kHeaderSize);
  const std::size_t got = std::fread(hb.data(), 1, hb.size(), f);
  hb.resize(got);
  DatasetHeader h;
  try {
    h = decode_header(hb, path);
  } catch (...) {
    std::fclose(f);
    throw;
  }
  std::vector<Record> out;
  std::vector<char> b(record_size(h));
  while (std::fread(b.data(), 1, b.size(), f) == b.size()) {
    Record r;
    std::size_t at = 0;
    r.index = get<std::int64_t>(b, at);
    for (int i = 0; i < 3; ++i) r.task[i] = get<double>(b, at);
    r.status = get<std::int32_t>(b, at);
    r.iterations = get<std::int32_t>(b, at);
    r.cost = get<double>(b, at);
    r.max_violation = get<double>(b, at);
    r.max_force_n = get<double>(b, at);
    r.solve_ms = get<double>(b, at);
    r.init_ms = get<double>(b, at);
    for (std::vector<double>* t : {&r.trace_violation, &r.trace_cost}) {
      t->resize(h.trace_length);
      for (int k = 0; k < h.trace_length; ++k) (*t)[k] = get<double>(b, at);
    }
    r.x.resize(h.variables);
    std::memcpy(r.x.data(), b.data() + at, 8 * static_cast<std::size_t>(h.variables));
    out.push_back(std::move(r));
  }
  std::fclose(f);
  if (header_out) *header_out = h;
  return out;
}

std::vector<std::string> dataset_files(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw std::runtime_error(path + ": no such file or directory");
  if (!S_ISDIR(st.st_mode)) return {path};
  std::vector<std::string> files;
  if (DIR* d = ::opendir(path.c_str())) {
    while (const dirent* e = ::readdir(d)) {
      const std::string name = e->d_name;
      if (name.size() > 4 && name.compare(name.size() - 4, 4, ".bin") == 0) files.push_back(path + "/" + name);
    }
    ::closedir(d);
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::uint64_t fnv1a(const void* data, std::size_t size, std::uint64_t h) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < size; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

Eigen::Vector3d sample_task(terrain::TerrainKind env, std::uint64_t seed, std::int64_t index) {
  std::uint64_t s = seed * 0x2545f4914f6cdd1dull ^ static_cast<std::uint64_t>(index);
  splitmix(s);
  constexpr double kYaw = 0.5235987755982988;
  if (env == terrain::TerrainKind::kFlat) {
    while (true) {
      const double x = uniform(s, -1.5, 1.5), y = uniform(s, -0.75, 0.75);
      const double yaw = uniform(s, -kYaw, kYaw);
      if (std::hypot(x, y) <= 1.5) return {x, y, yaw};
    }
  }
  const double x = uniform(s, -1.5, -0.5), y = uniform(s, -0.75, 0.75);
  return {x, y, uniform(s, -kYaw, kYaw)};
}

}  // namespace stride::learn
