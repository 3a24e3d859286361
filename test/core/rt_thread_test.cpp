// setup_realtime: trivial requests succeed, impossible ones degrade with a warning instead of
// failing, and what it reports matches what the kernel says the thread now has. Run on threads
// of their own so that the test runner's main thread keeps its scheduling.
#include "stride/core/rt_thread.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <thread>

namespace stride::core {
namespace {

template <class F>
void on_new_thread(F f) {
  std::thread t(f);
  t.join();
}

TEST(RtThreadTest, NormalSchedulingSucceeds) {
  on_new_thread([] {
    const RtResult r = setup_realtime(RtConfig{.priority = 0, .cpu = -1, .lock_memory = false});
    EXPECT_TRUE(r.all_granted) << r.message;
    EXPECT_FALSE(r.fifo);
    EXPECT_FALSE(r.pinned);
    EXPECT_FALSE(r.locked);
    EXPECT_NE(r.message.find("normal scheduling"), std::string::npos) << r.message;
    int policy = -1;
    sched_param param{};
    ASSERT_EQ(pthread_getschedparam(pthread_self(), &policy, &param), 0);
    EXPECT_EQ(policy, SCHED_OTHER);
  });
}

TEST(RtThreadTest, ImpossibleCpuWarnsAndDoesNotPin) {
  on_new_thread([] {
    cpu_set_t before;
    ASSERT_EQ(pthread_getaffinity_np(pthread_self(), sizeof(before), &before), 0);
    const RtResult r = setup_realtime(
        RtConfig{.priority = 0, .cpu = 100000, .lock_memory = false, .print_warnings = false});
    EXPECT_FALSE(r.pinned);
    EXPECT_FALSE(r.all_granted);
    EXPECT_NE(r.message.find("warning"), std::string::npos) << r.message;
    EXPECT_NE(r.message.find("100000"), std::string::npos) << r.message;
    cpu_set_t after;
    ASSERT_EQ(pthread_getaffinity_np(pthread_self(), sizeof(after), &after), 0);
    EXPECT_TRUE(CPU_EQUAL(&before, &after));
  });
}

TEST(RtThreadTest, NonexistentCpuWithinSetSizeWarns) {
  // Below CPU_SETSIZE, so the kernel itself is asked and refuses (EINVAL).
  on_new_thread([] {
    const RtResult r = setup_realtime(RtConfig{
        .priority = 0, .cpu = CPU_SETSIZE - 1, .lock_memory = false, .print_warnings = false});
    EXPECT_FALSE(r.pinned);
    EXPECT_FALSE(r.all_granted);
    EXPECT_NE(r.message.find("pthread_setaffinity_np"), std::string::npos) << r.message;
  });
}

TEST(RtThreadTest, PinsToCpuItMayRunOn) {
  on_new_thread([] {
    cpu_set_t allowed;
    ASSERT_EQ(pthread_getaffinity_np(pthread_self(), sizeof(allowed), &allowed), 0);
    int cpu = 0;
    while (cpu < CPU_SETSIZE && !CPU_ISSET(cpu, &allowed)) ++cpu;
    ASSERT_LT(cpu, CPU_SETSIZE);
    const RtResult r = setup_realtime(RtConfig{.priority = 0, .cpu = cpu, .lock_memory = false});
    EXPECT_TRUE(r.pinned) << r.message;
    cpu_set_t now;
    ASSERT_EQ(pthread_getaffinity_np(pthread_self(), sizeof(now), &now), 0);
    EXPECT_EQ(CPU_COUNT(&now), 1);
    EXPECT_TRUE(CPU_ISSET(cpu, &now));
  });
}

TEST(RtThreadTest, FifoResultMatchesKernel) {
  // Granted or not depends on the machine; either way the result must tell the truth and the
  // call must not fail.
  on_new_thread([] {
    const RtResult r = setup_realtime(
        RtConfig{.priority = 10, .cpu = -1, .lock_memory = false, .print_warnings = false});
    int policy = -1;
    sched_param param{};
    ASSERT_EQ(pthread_getschedparam(pthread_self(), &policy, &param), 0);
    EXPECT_EQ(r.fifo, policy == SCHED_FIFO) << r.message;
    if (r.fifo) {
      EXPECT_EQ(param.sched_priority, 10);
    } else {
      EXPECT_NE(r.message.find("falling back to normal scheduling"), std::string::npos)
          << r.message;
    }
    // Priority 0 brings the thread back to normal scheduling.
    const RtResult back = setup_realtime(RtConfig{.priority = 0});
    ASSERT_EQ(pthread_getschedparam(pthread_self(), &policy, &param), 0);
    EXPECT_EQ(policy, SCHED_OTHER) << back.message;
  });
}

TEST(RtThreadTest, OutOfRangePriorityWarns) {
  on_new_thread([] {
    const RtResult r = setup_realtime(RtConfig{.priority = 150, .print_warnings = false});
    EXPECT_FALSE(r.fifo);
    EXPECT_FALSE(r.all_granted);
    EXPECT_NE(r.message.find("150"), std::string::npos) << r.message;
  });
}

TEST(RtThreadTest, LockMemoryReportsTruthfully) {
  // mlockall affects the whole process; undo it so that other tests are not constrained.
  on_new_thread([] {
    const RtResult r = setup_realtime(RtConfig{.lock_memory = true, .print_warnings = false});
    if (r.locked) {
      EXPECT_TRUE(r.all_granted) << r.message;
      munlockall();
    } else {
      EXPECT_NE(r.message.find("mlockall"), std::string::npos) << r.message;
    }
  });
}

}  // namespace
}  // namespace stride::core
