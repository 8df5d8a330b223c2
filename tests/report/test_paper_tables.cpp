// The paper-table report: seed statistics, paired differences and verdicts against hand-computed
// values, the closed gap, the diagnostics read from metrics.jsonl, missing runs, bad specs.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "stal3d/report/paper_tables.h"
#include "support.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

TEST(PaperTables, SummaryAndPairedDifferences) {
  const report::Summary s = report::summarize({1, 2, 3});
  EXPECT_EQ(s.n, 3);
  EXPECT_DOUBLE_EQ(s.mean, 2);
  EXPECT_DOUBLE_EQ(s.sd, 1);
  EXPECT_DOUBLE_EQ(s.min, 1);
  EXPECT_DOUBLE_EQ(s.max, 3);
  EXPECT_EQ(report::summarize({4}).sd, 0);
  EXPECT_EQ(report::summarize({}).n, 0);

  // d = 2, 2.5, 3: mean 2.5 beyond the spread 1, the paper's sign -> agrees.
  const std::map<uint64_t, double> ref{{0, 3}, {1, 3.5}, {2, 4.5}};
  auto p = report::paired_difference({{0, 5}, {1, 6}, {2, 7.5}}, ref, 2.85);
  EXPECT_EQ(p.diff.n, 3);
  EXPECT_DOUBLE_EQ(p.diff.mean, 2.5);
  EXPECT_DOUBLE_EQ(p.diff.sd, 0.5);
  EXPECT_EQ(p.verdict, report::Verdict::kAgrees);
  EXPECT_EQ(report::paired_difference({{0, 5}, {1, 6}, {2, 7.5}}, ref, -1.0).verdict, report::Verdict::kContradicts);
  // d = -1, 2, 0.5: mean 0.5 inside the spread 3 -> undecided.
  EXPECT_EQ(report::paired_difference({{0, 2}, {1, 5.5}, {2, 5}}, ref, 1.0).verdict, report::Verdict::kUndecided);
  // Only the seeds both rows have are paired; one pair decides nothing.
  p = report::paired_difference({{0, 5}, {7, 1}}, ref, 1.0);
  EXPECT_EQ(p.seeds, (std::vector<uint64_t>{0}));
  EXPECT_EQ(p.verdict, report::Verdict::kNoData);
}

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

void write_run(const fs::path& dir, double bev, double d3, double seconds) {
  const json r = {{"final", {{"ap", {{"Car", {{"bev", bev}, {"3d", d3}}}, {"mean", {{"bev", bev}, {"3d", d3}}}}}}},
                  {"compute", {{"total_s", seconds}}}};
  write(dir / "report.json", r.dump());
}

TEST(PaperTables, TablesFromRunFolders) {
  const fs::path root = fs::temp_directory_path() / ("stal3d_paper_tables_" + std::to_string(::getpid()));
  fs::remove_all(root);
  const fs::path t = root / "task";
  const double src[3] = {10, 12, 11}, ora[3] = {40, 41, 42}, st[3] = {20, 23, 22};
  for (int s = 0; s < 3; ++s) {
    write_run(t / "source_only" / ("seed" + std::to_string(s)), 30 + s, src[s], 60);
    write_run(t / "oracle" / ("seed" + std::to_string(s)), 60 + s, ora[s], 120);
    write_run(t / "st" / ("seed" + std::to_string(s)), 40 + s, st[s], 180 + 60 * s);
  }
  // Seed 2 of "stal3d" has not run.
  write_run(t / "stal3d" / "seed0", 45, 25, 240);
  write_run(t / "stal3d" / "seed1", 46, 24, 240);
  // A round and an epoch record for the diagnostics.
  write(t / "st" / "seed0" / "metrics.jsonl",
        json({{"kind", "round"}, {"round", 0}, {"pseudo/fresh_positive", 50}, {"pseudo/positive", 40},
              {"pl_quality/bank_precision", 0.5}, {"details", {{"added", 6}, {"replaced", 4}}}})
                .dump() +
            "\n" +
            json({{"kind", "epoch"}, {"stage", "adapt"}, {"epoch", 1}, {"diag/clip_fraction", 0.25},
                  {"diag/src/domain_acc", 0.6}})
                .dump() +
            "\n" +
            json({{"kind", "eval"}, {"boxes", {{"Car", {{"dl", 0.3}, {"dw", 0.1}, {"dh", -0.05}}}}}}).dump() + "\n");

  const json spec = json::parse(R"({
    "title": "test tables", "class": "Car", "setting": ["tiny"],
    "tasks": {"task": {"title": "a task", "seeds": [0, 1, 2]}},
    "tables": [{"id": "t1", "title": "Table 1", "task": "task",
                "closed_gap": {"source_only": "source_only", "oracle": "oracle"},
                "rows": [{"label": "Source only", "run": "source_only", "paper": [67.64, 27.48]},
                         {"label": "ST", "run": "st", "paper": [78.67, 62.60], "vs": "source_only"},
                         {"label": "STAL3D", "run": "stal3d", "paper": [82.26, 69.78], "vs": "st"},
                         {"label": "Oracle", "run": "oracle", "paper": [83.29, 73.45]}]}]})");
  const json out = report::collect_paper_tables(spec, root.string());
  const json& rows = out["tables"][0]["rows"];
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_DOUBLE_EQ(rows[1]["3d"]["mean"].get<double>(), 65.0 / 3);
  EXPECT_NEAR(rows[1]["3d"]["sd"].get<double>(), std::sqrt(((20 - 65.0 / 3) * (20 - 65.0 / 3) +
                                                           (23 - 65.0 / 3) * (23 - 65.0 / 3) +
                                                           (22 - 65.0 / 3) * (22 - 65.0 / 3)) / 2),
              1e-12);
  EXPECT_NEAR(rows[1]["minus_paper"]["3d"].get<double>(), 65.0 / 3 - 62.60, 1e-12);
  // ST - source only per seed: 10, 11, 11 -> mean 32/3 beyond the spread 1.
  EXPECT_NEAR(rows[1]["vs"]["3d"]["diff"]["mean"].get<double>(), 32.0 / 3, 1e-12);
  EXPECT_EQ(rows[1]["vs"]["3d"]["verdict"], "agrees");
  EXPECT_NEAR(rows[1]["vs"]["3d"]["paper_diff"].get<double>(), 62.60 - 27.48, 1e-12);
  // STAL3D - ST over seeds 0 and 1: 5, 1 -> mean 3 inside the spread 4.
  EXPECT_EQ(rows[2]["vs"]["3d"]["seeds"], json({0, 1}));
  EXPECT_EQ(rows[2]["vs"]["3d"]["verdict"], "undecided");
  EXPECT_EQ(rows[2]["3d"]["n"], 2);
  // Closed gap of ST's mean 3-D AP: (65/3 - 11) / (41 - 11).
  EXPECT_NEAR(rows[1]["closed_gap"]["3d"].get<double>(), (65.0 / 3 - 11) / 30 * 100, 1e-9);
  EXPECT_NEAR(out["tables"][0]["oracle_minus_source_only_3d"].get<double>(), 30, 1e-12);
  EXPECT_DOUBLE_EQ(rows[1]["compute_s"]["mean"].get<double>(), 240);
  ASSERT_EQ(out["missing"].size(), 1u);
  EXPECT_NE(out["missing"][0].get<std::string>().find("stal3d/seed2"), std::string::npos);
  const json& d = out["diagnostics"]["task/st"]["seed0"];
  EXPECT_DOUBLE_EQ(d["last_round_refresh"].get<double>(), 10.0 / 40);
  EXPECT_DOUBLE_EQ(d["clip_fraction"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(d["size_error"]["dl"].get<double>(), 0.3);

  const std::string md = report::paper_tables_markdown(out, "## Reading\n\nhand-written\n");
  EXPECT_NE(md.find("## Reading"), std::string::npos);
  EXPECT_NE(md.find("| ST | 78.67 / 62.60 |"), std::string::npos) << md;
  EXPECT_NE(md.find("21.67 ± 1.53"), std::string::npos) << md;
  EXPECT_NE(md.find("Oracle - Source-only: +30.00 AP_3D"), std::string::npos) << md;
  EXPECT_NE(md.find("## Not run yet"), std::string::npos);

  // Bad specs name the key.
  json bad = spec;
  bad["tables"][0]["rows"][1]["vs"] = "nope";
  STAL3D_EXPECT_THROWS_WITH(report::collect_paper_tables(bad, root.string()), "'nope' is not a run of table t1");
  bad = spec;
  bad["tables"][0]["task"] = "other";
  STAL3D_EXPECT_THROWS_WITH(report::collect_paper_tables(bad, root.string()), "'other' is not one of the spec's tasks");
  bad = spec;
  bad["tables"][0]["rows"][0]["paper"] = json::array({1.0});
  STAL3D_EXPECT_THROWS_WITH(report::collect_paper_tables(bad, root.string()), "rows[0].paper: expected [AP_BEV, AP_3D]");
  fs::remove_all(root);
}

// The shipped spec (configs/paper/paper_tables.json) reads without errors against a run root with
// nothing in it: every run it names is listed as missing, the Table 3 rows of both threshold rules
// among them.
TEST(PaperTables, TheShippedSpecListsEveryRunAsMissingOnAnEmptyRoot) {
  const fs::path root = fs::temp_directory_path() / ("stal3d_paper_tables_empty_" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root);
  std::ifstream in(std::string(STAL3D_SOURCE_DIR) + "/configs/paper/paper_tables.json");
  const json spec = json::parse(in);
  const json out = report::collect_paper_tables(spec, root.string());
  std::set<std::string> missing;
  for (const auto& m : out["missing"]) missing.insert(fs::path(m.get<std::string>()).lexically_relative(root).string());
  for (const char* run : {"waymo_to_kitti_rain/st/seed0", "waymo_to_kitti_rain/st_fixed/seed0",
                          "waymo_to_kitti_rain/stal3d_fixed/seed2", "waymo_to_kitti/st3d_pp/seed1"})
    EXPECT_TRUE(missing.count(run)) << run;
  std::set<std::string> ids;
  for (const auto& t : out["tables"]) ids.insert(t["id"].get<std::string>());
  EXPECT_TRUE(ids.count("table3") && ids.count("table3_fixed"));
  fs::remove_all(root);
}

}  // namespace
}  // namespace stal3d::test
