// metrics.jsonl: append, resume truncation, reading back, torn last lines.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "stal3d/trainers/logging/epoch_summary.h"
#include "stal3d/trainers/logging/metrics_log.h"
#include "support.h"

namespace stal3d::test {
namespace {

namespace fs = std::filesystem;
using trainers::MetricsLog;
using trainers::read_metrics;

std::string fresh_path(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("stal3d_metrics_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  return (dir / "sub" / "metrics.jsonl").string();
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(MetricsLog, AppendsFlushedLinesAndReadsThemBack) {
  const std::string path = fresh_path("append");
  MetricsLog log(path);  // creates the folder
  log.append({{"kind", "step"}, {"step", 1}, {"epoch", 0}, {"lr", 0.001}, {"loss/cls", 0.5}, {"loss/loc", 1.25}});
  // Flushed per line: another reader sees it before the log is closed.
  EXPECT_EQ(slurp(path), "{\"epoch\":0,\"kind\":\"step\",\"loss/cls\":0.5,\"loss/loc\":1.25,\"lr\":0.001,\"step\":1}\n");
  log.append({{"kind", "round"}, {"round", 0}, {"pseudo/positive", 12}});
  const auto records = read_metrics(path);
  ASSERT_EQ(records.size(), 2u);
  EXPECT_EQ(records[0]["kind"], "step");
  EXPECT_DOUBLE_EQ(records[0]["loss/loc"].get<double>(), 1.25);
  EXPECT_EQ(records[1]["pseudo/positive"].get<int64_t>(), 12);
  STAL3D_EXPECT_THROWS_WITH(log.append({{"step", 3}}), "string \"kind\"");
  STAL3D_EXPECT_THROWS_WITH(read_metrics(path + ".none"), "cannot open metrics log");
  fs::remove_all(fs::path(path).parent_path().parent_path());
}

TEST(MetricsLog, TruncateAfterKeepsRecordsUpToTheCheckpoint) {
  const std::string path = fresh_path("truncate");
  {
    MetricsLog log(path);
    log.append({{"kind", "config"}, {"name", "x"}});  // no step: always kept
    for (int64_t step = 1; step <= 6; ++step) {
      log.append({{"kind", "step"}, {"step", step}, {"epoch", step / 3}, {"loss/cls", 1.0 / step}});
      if (step == 3) log.append({{"kind", "round"}, {"round", 1}, {"step", 3}});
      if (step == 5) log.append({{"kind", "eval"}, {"round", 2}, {"step", 5}});
    }
  }
  // A kill in the middle of a write leaves a torn last line.
  std::ofstream(path, std::ios::app) << "{\"kind\":\"step\",\"st";
  EXPECT_EQ(read_metrics(path).size(), 9u);  // the torn line is skipped
  MetricsLog log(path);
  log.truncate_after(4);
  auto records = read_metrics(path);
  std::vector<int64_t> steps;
  for (const auto& r : records)
    if (r["kind"] == "step") steps.push_back(r["step"].get<int64_t>());
  EXPECT_EQ(steps, (std::vector<int64_t>{1, 2, 3, 4}));
  ASSERT_EQ(records.size(), 6u);
  EXPECT_EQ(records[0]["kind"], "config");
  EXPECT_EQ(records[4]["kind"], "round");  // order kept
  // Appending continues after the kept lines.
  log.append({{"kind", "step"}, {"step", 5}, {"epoch", 1}, {"loss/cls", 0.2}});
  records = read_metrics(path);
  ASSERT_EQ(records.size(), 7u);
  EXPECT_EQ(records.back()["step"].get<int64_t>(), 5);
  EXPECT_EQ(slurp(path).back(), '\n');
  fs::remove_all(fs::path(path).parent_path().parent_path());
}

TEST(MetricsLog, OpeningDropsATornTailAndBadLinesAreErrors) {
  const std::string path = fresh_path("torn");
  {
    MetricsLog log(path);
    log.append({{"kind", "step"}, {"step", 1}});
  }
  std::ofstream(path, std::ios::app) << "{\"kind\":";
  {
    MetricsLog log(path);  // the torn tail would glue onto this record
    log.append({{"kind", "step"}, {"step", 2}});
  }
  ASSERT_EQ(read_metrics(path).size(), 2u);
  std::ofstream(path, std::ios::app) << "not json\n{\"kind\":\"step\"}\n";
  STAL3D_EXPECT_THROWS_WITH(read_metrics(path), "metrics.jsonl:3: invalid JSON");
  std::ofstream(path, std::ios::trunc) << "[1, 2]\n";
  STAL3D_EXPECT_THROWS_WITH(read_metrics(path), ":1: expected an object with a string \"kind\"");
  fs::remove_all(fs::path(path).parent_path().parent_path());
}

TEST(EpochSummary, MeansPerTermAndTheShareOfClippedSteps) {
  trainers::EpochSummary e;
  EXPECT_TRUE(e.take("adapt", 1, 0).is_null()) << "no steps, no record";
  e.add({{"src/adv", 0.5}, {"tgt/domain_acc", 0.25}}, true);
  e.add({{"src/adv", 1.5}}, false);
  e.add({{"src/adv", 1.0}, {"tgt/domain_acc", 0.75}}, false);
  EXPECT_EQ(e.steps(), 3);
  const nlohmann::json r = e.take("adapt", 4, 120);
  EXPECT_EQ(r["kind"], "epoch");
  EXPECT_EQ(r["stage"], "adapt");
  EXPECT_EQ(r["epoch"], 4);
  EXPECT_EQ(r["step"], 120);
  EXPECT_EQ(r["steps"], 3);
  EXPECT_DOUBLE_EQ(r["diag/clip_fraction"].get<double>(), 1.0 / 3);
  EXPECT_DOUBLE_EQ(r["diag/src/adv"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(r["diag/tgt/domain_acc"].get<double>(), 0.5) << "a term's mean over the steps that have it";
  EXPECT_EQ(e.steps(), 0) << "take resets";
  EXPECT_TRUE(e.take("adapt", 5, 120).is_null());
}

}  // namespace
}  // namespace stal3d::test
