#include "pipeline/worker_pool.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <map>
#include <set>
#include <string>

namespace pipeline {
namespace {

TEST(WorkerPool, EveryItemIsDoneOnceByTheWorkers) {
  std::map<std::size_t, std::string> results;
  const WorkerRun run = run_in_workers(
      50, 3, [](std::size_t i) { return std::to_string(i * i) + "@" + std::to_string(::getpid()); },
      [&](std::size_t i, std::string&& bytes) { EXPECT_TRUE(results.emplace(i, bytes).second); });
  EXPECT_TRUE(run.forked);
  EXPECT_TRUE(run.failures.empty());
  EXPECT_TRUE(run.not_done.empty());
  ASSERT_EQ(results.size(), 50u);
  std::set<std::string> pids;
  for (const auto& [i, bytes] : results) {
    EXPECT_EQ(bytes.substr(0, bytes.find('@')), std::to_string(i * i));
    pids.insert(bytes.substr(bytes.find('@') + 1));
  }
  EXPECT_EQ(pids.count(std::to_string(::getpid())), 0u);  // all done in workers
}

TEST(WorkerPool, LargeResultsArriveWhole) {
  std::size_t total = 0;
  run_in_workers(
      6, 2, [](std::size_t i) { return std::string(300000 + i, static_cast<char>('a' + i)); },
      [&](std::size_t i, std::string&& bytes) {
        EXPECT_EQ(bytes.size(), 300000 + i);
        EXPECT_EQ(bytes.find_first_not_of(static_cast<char>('a' + i)), std::string::npos);
        total += bytes.size();
      });
  EXPECT_EQ(total, 6u * 300000 + 15);
}

TEST(WorkerPool, ACrashingWorkerFailsOnlyItsItem) {
  std::set<std::size_t> done;
  const WorkerRun run = run_in_workers(
      20, 2,
      [](std::size_t i) {
        if (i == 7) ::raise(SIGKILL);  // as a crash, but sanitizers cannot intercept it
        return std::string("ok");
      },
      [&](std::size_t i, std::string&&) { done.insert(i); });
  ASSERT_EQ(run.failures.size(), 1u);
  EXPECT_EQ(run.failures[0].index, 7u);
  EXPECT_NE(run.failures[0].reason.find("signal 9"), std::string::npos) << run.failures[0].reason;
  EXPECT_EQ(done.size() + run.not_done.size(), 19u);
  EXPECT_EQ(done.count(7), 0u);
}

}  // namespace
}  // namespace pipeline
