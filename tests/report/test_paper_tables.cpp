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
  EXPECT_EQ(p.t_verdict, report::Verdict::kNoData);
}

TEST(PaperTables, PairedTVerdictBesideTheRangeRule) {
  const std::map<uint64_t, double> zero{{0, 0}, {1, 0}, {2, 0}};
  // d = 2, 2.5, 3: sd 0.5, t bound 2.920 * 0.5 / sqrt(3) = 0.84 < 2.5: both rules decide.
  auto p = report::paired_difference({{0, 2}, {1, 2.5}, {2, 3}}, zero, 1.0);
  EXPECT_EQ(p.verdict, report::Verdict::kAgrees);
  EXPECT_EQ(p.t_verdict, report::Verdict::kAgrees);
  // d = 1.95, 1.95, 4.95: two equal values give the smallest range for an sd (range 3 = sqrt(3) sd,
  // sd sqrt(3)); the mean 2.95 is inside the range, beyond the t bound 2.920 * sqrt(3) / sqrt(3) = 2.92.
  p = report::paired_difference({{0, 1.95}, {1, 1.95}, {2, 4.95}}, zero, -1.0);
  EXPECT_EQ(p.verdict, report::Verdict::kUndecided);
  EXPECT_EQ(p.t_verdict, report::Verdict::kContradicts);
  // n = 2, d = 1, 2: the mean 1.5 beyond the range 1, but the t bound is 6.314 * 0.707 / sqrt(2) = 3.16.
  p = report::paired_difference({{0, 1}, {1, 2}}, zero, 1.0);
  EXPECT_EQ(p.verdict, report::Verdict::kAgrees);
  EXPECT_EQ(p.t_verdict, report::Verdict::kUndecided);
  // n = 9, five seeds at -1 and four at 7 (mean 2.56, sd 4.22): the range 8 swallows the mean, the t
  // bound 1.860 * 4.22 / 3 = 2.61 just does too; one more seed at 7 (n = 10: mean 3.0, sd 4.22, bound
  // 1.833 * 4.22 / sqrt(10) = 2.44) decides under t while the range still does not.
  std::map<uint64_t, double> d9, zero10;
  for (uint64_t k = 0; k < 10; ++k) zero10[k] = 0;
  for (uint64_t k = 0; k < 9; ++k) d9[k] = k < 5 ? -1 : 7;
  p = report::paired_difference(d9, zero10, 1.0);
  EXPECT_EQ(p.diff.n, 9);
  EXPECT_EQ(p.verdict, report::Verdict::kUndecided);
  EXPECT_EQ(p.t_verdict, report::Verdict::kUndecided);
  d9[9] = 7;
  p = report::paired_difference(d9, zero10, 1.0);
  EXPECT_EQ(p.verdict, report::Verdict::kUndecided);
  EXPECT_EQ(p.t_verdict, report::Verdict::kAgrees);
}

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

json run_report(double bev, double d3, double seconds, const char* stage = "pretrain") {
  return {{"final", {{"stage", stage}, {"ap", {{"Car", {{"bev", bev}, {"3d", d3}}}, {"mean", {{"bev", bev}, {"3d", d3}}}}}}},
          {"compute", {{"total_s", seconds}}}};
}

void write_run(const fs::path& dir, double bev, double d3, double seconds, const char* stage = "pretrain") {
  write(dir / "report.json", run_report(bev, d3, seconds, stage).dump());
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
    write_run(t / "ros" / ("seed" + std::to_string(s)), 50, 14 + 2 * s, 60);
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
                         {"label": "Oracle", "run": "oracle", "paper": [83.29, 73.45]},
                         {"label": "ROS start", "run": "ros"}]}]})");
  const json out = report::collect_paper_tables(spec, root.string());
  const json& rows = out["tables"][0]["rows"];
  ASSERT_EQ(rows.size(), 5u);
  // A row the paper lacks: our figure and its closed gap ((16 - 11) / 30), no paper figure or difference.
  EXPECT_TRUE(rows[4]["paper"].is_null());
  EXPECT_FALSE(rows[4].contains("minus_paper"));
  EXPECT_DOUBLE_EQ(rows[4]["3d"]["mean"].get<double>(), 16);
  EXPECT_NEAR(rows[4]["closed_gap"]["3d"].get<double>(), 5.0 / 30 * 100, 1e-9);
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
  // The paired t verdict beside it: ST's sd 0.58 gives a bound of 2.920 * 0.58 / sqrt(3) = 0.97;
  // STAL3D's 5, 1 one of 6.314 * 2.83 / sqrt(2) = 12.6.
  EXPECT_EQ(rows[1]["vs"]["3d"]["verdict_t90"], "agrees");
  EXPECT_EQ(rows[2]["vs"]["3d"]["verdict_t90"], "undecided");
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
  EXPECT_NE(md.find("| ROS start | - | 50.00 ± 0.00 | 16.00 ± 2.00 | 3 | - | | | | | | | +16.7 % |"), std::string::npos)
      << md;
  EXPECT_NE(md.find("## Not run yet"), std::string::npos);
  EXPECT_NE(md.find("Paired t verdict, shown as \"(t: ...)\" where it differs: decisive when the two-sided 90 %"),
            std::string::npos) << md;
  // Both rules agree on every comparison here, so no cell carries the t verdict ...
  for (const char* t : {"(t: agrees)", "(t: contradicts)", "(t: undecided)"}) EXPECT_EQ(md.find(t), std::string::npos) << md;
  // ... and a cell where they part shows both.
  json parted = out;
  parted["tables"][0]["rows"][2]["vs"]["3d"]["verdict_t90"] = "contradicts";
  EXPECT_NE(report::paper_tables_markdown(parted, "").find("| undecided (t: contradicts) |"), std::string::npos);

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
  // A row without a paper figure compares with nothing, and nothing compares with it.
  bad = spec;
  bad["tables"][0]["rows"][4]["vs"] = "source_only";
  STAL3D_EXPECT_THROWS_WITH(report::collect_paper_tables(bad, root.string()),
                            "rows[4].vs: a row without a paper figure cannot be compared");
  bad = spec;
  bad["tables"][0]["rows"][2]["vs"] = "ros";
  STAL3D_EXPECT_THROWS_WITH(report::collect_paper_tables(bad, root.string()),
                            "row STAL3D: its vs 'ros' has no paper figure");
  fs::remove_all(root);
}

// A Stage-I row trained again on another CPU (for the weights of a Stage-II row still to run)
// keeps its archived figure, and the Stage-II rows trained from the new weights are paired with
// the evaluation of the weights they started from (init_report.json), never with a row that
// started elsewhere. Runs that recorded no start (the archive's first ones) pair as before.
TEST(PaperTables, StageTwoRowsPairWithTheWeightsTheyStartedFrom) {
  const fs::path root = fs::temp_directory_path() / ("stal3d_paper_tables_init_" + std::to_string(::getpid()));
  fs::remove_all(root);
  const fs::path t = root / "task";
  auto seed = [](int s) { return "seed" + std::to_string(s); };
  for (int s = 0; s < 3; ++s) write_run(t / "ros" / seed(s), 50 + s, 30 + s, 60);
  // Seed 2 of the Stage-I row trained again here: 28 now, 32 in the archive.
  write(t / "ros" / seed(2) / "report.archived.json", run_report(52, 32, 60).dump());
  write_run(t / "ros" / seed(2), 47, 28, 60);
  auto started_from = [&](const fs::path& dir, double bev, double d3) {
    write(dir / "init_run.txt", "ros\n");
    write(dir / "init_report.json", run_report(bev, d3, 60).dump());
  };
  // ST: seeds 0, 1 from the archive (no record of their start), seed 2 from the new weights.
  write_run(t / "st" / seed(0), 60, 40, 100, "adapt");
  write_run(t / "st" / seed(1), 61, 42, 100, "adapt");
  write_run(t / "st" / seed(2), 58, 37, 100, "adapt");
  started_from(t / "st" / seed(2), 47, 28);
  // BS-AL: like ST.
  write_run(t / "bsal" / seed(0), 65, 45, 100, "adapt");
  write_run(t / "bsal" / seed(1), 66, 46, 100, "adapt");
  write_run(t / "bsal" / seed(2), 62, 41, 100, "adapt");
  started_from(t / "bsal" / seed(2), 47, 28);
  // Full: seed 1 recorded the archived start (it pairs with ST's seed 1), seed 2 recorded nothing,
  // so it started from the archived seed-2 weights, which ST's seed 2 did not.
  write_run(t / "full" / seed(0), 66, 47, 100, "adapt");
  write_run(t / "full" / seed(1), 67, 49, 100, "adapt");
  started_from(t / "full" / seed(1), 51, 31);
  write_run(t / "full" / seed(2), 60, 44, 100, "adapt");

  const json spec = json::parse(R"({
    "title": "t", "class": "Car", "tasks": {"task": {"title": "a task", "seeds": [0, 1, 2]}},
    "tables": [{"id": "t3", "title": "Table 3", "task": "task",
                "rows": [{"label": "ROS", "run": "ros", "paper": [70, 50]},
                         {"label": "ST", "run": "st", "paper": [75, 60], "vs": "ros"},
                         {"label": "BS-AL", "run": "bsal", "paper": [78, 65], "vs": "st"},
                         {"label": "Full", "run": "full", "paper": [80, 67], "vs": "bsal"}]}]})");
  const json out = report::collect_paper_tables(spec, root.string());
  const json& rows = out["tables"][0]["rows"];
  // The Stage-I row's figure is the archived one: 30, 31, 32.
  EXPECT_DOUBLE_EQ(rows[0]["3d"]["mean"].get<double>(), 31);
  // ST - ROS: 40 - 30, 42 - 31, and 37 - 28 (the weights seed 2 started from), not 37 - 32.
  EXPECT_DOUBLE_EQ(rows[1]["vs"]["3d"]["diff"]["mean"].get<double>(), (10 + 11 + 9) / 3.0);
  EXPECT_DOUBLE_EQ(rows[1]["vs"]["3d"]["diff"]["min"].get<double>(), 9);
  EXPECT_DOUBLE_EQ(rows[1]["vs"]["bev"]["diff"]["max"].get<double>(), 58 - 47);
  EXPECT_EQ(rows[1]["seeds"][2]["init"]["run"], "ros");
  // BS-AL - ST: both seed-2 runs started from the new weights, so all three seeds pair: 5, 4, 4.
  EXPECT_EQ(rows[2]["vs"]["3d"]["seeds"], json({0, 1, 2}));
  EXPECT_DOUBLE_EQ(rows[2]["vs"]["3d"]["diff"]["mean"].get<double>(), 13.0 / 3);
  EXPECT_TRUE(rows[2]["vs"]["unpaired_seeds"].empty());
  // Full - BS-AL: seed 1 recorded the archived start (31, which BS-AL's unrecorded seed 1 had);
  // seed 2 started from the archived weights, BS-AL's from the new ones: left out.
  EXPECT_EQ(rows[3]["vs"]["3d"]["seeds"], json({0, 1}));
  EXPECT_EQ(rows[3]["vs"]["unpaired_seeds"], json({2}));
  EXPECT_DOUBLE_EQ(rows[3]["vs"]["3d"]["diff"]["mean"].get<double>(), 2.5);

  const std::string md = report::paper_tables_markdown(out, "");
  EXPECT_NE(md.find("ST seed 2 is paired with the ROS weights it started from (47.00 / 28.00), not with that row's "
                    "figure (52.00 / 32.00)"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("Full vs BS-AL: seed(s) [2] left out"), std::string::npos) << md;
  // ST's seed 1 pairs with the row's own figure: no note.
  EXPECT_EQ(md.find("ST seed 1"), std::string::npos) << md;

  // A run with half a record of its start is refused with the run's folder named.
  fs::remove(t / "full" / seed(1) / "init_run.txt");
  STAL3D_EXPECT_THROWS_WITH(report::collect_paper_tables(spec, root.string()),
                            "full/seed1: expected init_report.json and init_run.txt together");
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
