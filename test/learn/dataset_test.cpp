// Dataset files: what gen's resume and merge rely on.
#include "stride/learn/dataset.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>

namespace stride::learn {
namespace {

DatasetHeader header() {
  DatasetHeader h;
  h.variables = 5;
  h.trace_length = 4;
  h.layout_hash = 0x1234abcdull;
  h.seed = 7;
  h.env = "single_pallet";
  h.init = "heuristic/full";
  return h;
}

Record record(int i) {
  Record r;
  r.index = i;
  r.task = Eigen::Vector3d(-1.0 + 0.1 * i, 0.2, -0.1);
  r.status = i % 3;
  r.iterations = 10 + i;
  r.cost = 3.5 * i;
  r.max_violation = 1e-5;
  r.max_force_n = 400 + i;
  r.solve_ms = 100;
  r.init_ms = 0.01;
  r.trace_violation = {1.0, 0.1, 1e-5};  // shorter than the trace: padded with NaN
  r.trace_cost = {9, 8, 7};
  r.x = Eigen::VectorXd::LinSpaced(5, i, i + 1);
  return r;
}

std::string temp_path(const char* name) {
  return std::string(::testing::TempDir()) + "/" + name + std::to_string(::getpid()) + ".bin";
}

TEST(DatasetTest, RecordsRoundTripAndAppendAcrossOpens) {
  const std::string path = temp_path("roundtrip");
  std::remove(path.c_str());
  {
    DatasetWriter w(path, header());
    w.append(record(0));
    w.append(record(1));
  }
  {
    DatasetWriter w(path, header());  // resume
    w.append(record(2));
  }
  DatasetHeader h;
  const std::vector<Record> recs = read_dataset(path, &h);
  ASSERT_EQ(recs.size(), 3u);
  EXPECT_TRUE(h.same_run(header()));
  for (int i = 0; i < 3; ++i) {
    const Record want = record(i);
    EXPECT_EQ(recs[i].index, i);
    EXPECT_EQ(recs[i].task, want.task);
    EXPECT_EQ(recs[i].status, want.status);
    EXPECT_EQ(recs[i].iterations, want.iterations);
    EXPECT_EQ(recs[i].cost, want.cost);
    EXPECT_EQ(recs[i].x, want.x);
    ASSERT_EQ(recs[i].trace_violation.size(), 4u);
    EXPECT_EQ(recs[i].trace_cost[2], 7);
    EXPECT_TRUE(std::isnan(recs[i].trace_violation[3]));
  }
  std::remove(path.c_str());
}

TEST(DatasetTest, TornLastRecordIsDroppedAndCutBeforeAppending) {
  const std::string path = temp_path("torn");
  std::remove(path.c_str());
  {
    DatasetWriter w(path, header());
    w.append(record(0));
    w.append(record(1));
  }
  // An interrupted write: half a record at the end.
  {
    std::ofstream f(path, std::ios::binary | std::ios::app);
    const std::string junk(37, 'x');
    f << junk;
  }
  EXPECT_EQ(read_dataset(path).size(), 2u);
  {
    DatasetWriter w(path, header());
    w.append(record(5));
  }
  const std::vector<Record> recs = read_dataset(path);
  ASSERT_EQ(recs.size(), 3u);
  EXPECT_EQ(recs[2].index, 5);
  EXPECT_EQ(recs[2].x, record(5).x);
  std::remove(path.c_str());
}

TEST(DatasetTest, AnotherRunInTheSameFileIsRefusedByName) {
  const std::string path = temp_path("other");
  std::remove(path.c_str());
  { DatasetWriter w(path, header()); }
  DatasetHeader other = header();
  other.init = "learned:x.bin/project";
  try {
    DatasetWriter w(path, other);
    FAIL() << "accepted another run";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("init"), std::string::npos) << e.what();
  }
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f << "not a dataset at all, just some text that is long enough to be a header........................"
         "..........................................................";
  }
  EXPECT_THROW(read_dataset(path), std::runtime_error);
  std::remove(path.c_str());
}

TEST(DatasetTest, ASecondWriterIsRefusedWhileTheFirstHoldsTheFile) {
  const std::string path = temp_path("locked");
  std::remove(path.c_str());
  {
    DatasetWriter first(path, header());
    first.append(record(0));
    EXPECT_THROW(DatasetWriter second(path, header()), std::runtime_error);
    first.append(record(1));
  }
  DatasetWriter again(path, header());  // released with the first
  EXPECT_EQ(read_dataset(path).size(), 2u);
  std::remove(path.c_str());
}

TEST(DatasetTest, AnotherConfigurationIsAnotherRun) {
  const std::string path = temp_path("config");
  std::remove(path.c_str());
  DatasetHeader a = header();
  a.config_hash = 11;
  { DatasetWriter w(path, a); }
  DatasetHeader b = a;
  b.config_hash = 12;
  EXPECT_THROW(DatasetWriter w(path, b), std::runtime_error);
  b.config_hash = 11;
  EXPECT_NO_THROW(DatasetWriter w(path, b));
  std::remove(path.c_str());
}

TEST(DatasetTest, TasksArePureFunctionsOfSeedAndIndexInsideTheTaskSpace) {
  for (auto env : {terrain::TerrainKind::kFlat, terrain::TerrainKind::kSinglePallet}) {
    for (int i = 0; i < 2000; ++i) {
      const Eigen::Vector3d t = sample_task(env, 1, i);
      EXPECT_EQ(t, sample_task(env, 1, i));
      EXPECT_NE(t, sample_task(env, 2, i));
      EXPECT_LE(std::abs(t.z()), 0.5235987755982988);
      EXPECT_LE(std::abs(t.y()), 0.75);
      if (env == terrain::TerrainKind::kFlat) {
        EXPECT_LE(std::hypot(t.x(), t.y()), 1.5);
      } else {
        EXPECT_GE(t.x(), -1.5);
        EXPECT_LE(t.x(), -0.5);
      }
    }
  }
  // Spread over the space, not clustered: each half of X gets a fair share.
  int low = 0;
  for (int i = 0; i < 1000; ++i) low += sample_task(terrain::TerrainKind::kSinglePallet, 1, i).x() < -1.0;
  EXPECT_GT(low, 430);
  EXPECT_LT(low, 570);
}

}  // namespace
}  // namespace stride::learn
