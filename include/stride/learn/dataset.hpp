// Training experience on disk: optimization outcomes for sampled tasks, one fixed-size record per
// task appended and flushed as soon as it is solved, so an interrupted `stride train gen` loses at
// most the task in flight and resumes where it stopped (a torn last record is cut off on open).
//
// File layout (little-endian, no padding):
//   header, 144 bytes: magic "STRDDATA", u32 version (1), u32 variables n, u32 trace length L
//     (max iterations + 1), u32 reserved, u64 layout hash, u64 task seed, char env[32],
//     char init[64] (zero padded), u64 config hash (costs, solver settings, pallet pose; 0 in
//     files from before it existed, which then match any);
//   records: i64 task index; f64 task X, Y, YAW; i32 status (nlp::SolveStatus); i32 iterations;
//     f64 cost, max violation, max force, solve ms, init ms; f64 violation trace[L]; f64 cost
//     trace[L] (NaN past the last iteration); f64 x[n] (the result, in the pallet's frame).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "stride/terrain/height_map.hpp"

namespace stride::learn {

struct DatasetHeader {
  int variables = 0;
  int trace_length = 101;
  std::uint64_t layout_hash = 0;
  std::uint64_t seed = 0;
  std::string env;   // terrain name
  std::string init;  // "heuristic" or "learned:<hash of the weights' bytes>", and the solve mode
  std::uint64_t config_hash = 0;  // what else shapes the outcomes: costs, solver, pallet pose
  bool same_run(const DatasetHeader& o) const {
    return variables == o.variables && trace_length == o.trace_length &&
           layout_hash == o.layout_hash && seed == o.seed && env == o.env && init == o.init &&
           (config_hash == 0 || o.config_hash == 0 || config_hash == o.config_hash);
  }
};

struct Record {
  std::int64_t index = 0;
  Eigen::Vector3d task = Eigen::Vector3d::Zero();
  int status = 0;
  int iterations = 0;
  double cost = 0, max_violation = 0, max_force_n = 0, solve_ms = 0, init_ms = 0;
  std::vector<double> trace_violation, trace_cost;  // trace_length each
  Eigen::VectorXd x;
};

// Appends to a dataset file, creating it with the header or checking that an existing file holds
// the same run (throws std::runtime_error naming the file and the field that differs). Holds an
// exclusive lock on the file while open: a second writer (two gens on one directory and shard) is
// refused rather than interleaving records.
class DatasetWriter {
 public:
  DatasetWriter(const std::string& path, const DatasetHeader& header);
  ~DatasetWriter();
  DatasetWriter(const DatasetWriter&) = delete;
  DatasetWriter& operator=(const DatasetWriter&) = delete;
  void append(const Record& record);  // written and flushed

 private:
  std::string path_;
  DatasetHeader header_;
  std::FILE* file_ = nullptr;
  std::vector<char> buffer_;
};

// Reads a dataset file; a torn last record is ignored. Throws naming the file on a bad header.
std::vector<Record> read_dataset(const std::string& path, DatasetHeader* header = nullptr);

// What differs between two runs' headers, in words (env, init, seed, variables, iterations, the
// layout hash or else the configuration hash), for messages.
std::string describe_difference(const DatasetHeader& a, const DatasetHeader& b);
// Every dataset file (*.bin) in a directory, or the file itself, in name order.
std::vector<std::string> dataset_files(const std::string& path);

// Task `index` of the sampled task space of `env` for `seed`: a pure function of the three
// (a shard, a resumed run and another machine draw the same tasks). flat: X, Y uniform over
// [-1.5, 1.5] x [-0.75, 0.75] with |(X, Y)| <= 1.5 m; pallets: X in [-1.5, -0.5] m back from the
// step, Y in +-0.75 m; YAW in +-30 deg everywhere. Held-out tasks are those of another seed.
Eigen::Vector3d sample_task(terrain::TerrainKind env, std::uint64_t seed, std::int64_t index);

// 64-bit FNV-1a of bytes (weights files, configuration signatures).
std::uint64_t fnv1a(const void* data, std::size_t size, std::uint64_t h = 14695981039346656037ull);

}  // namespace stride::learn
