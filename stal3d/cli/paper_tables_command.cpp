// `stal3d paper-tables`: the paper-table report of a benchmark (stal3d/report/paper_tables.h) as
// Markdown + JSON, from a spec (configs/paper/paper_tables.json) and the run folders.

#include <c10/util/Exception.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <memory>

#include "stal3d/cli/commands.h"
#include "stal3d/common/atomic_file.h"
#include "stal3d/io/json_reader.h"
#include "stal3d/report/paper_tables.h"

namespace stal3d::cli {
namespace {

struct PaperTablesOptions {
  std::string spec = "configs/paper/paper_tables.json";
  std::string runs = "output/paper";
  std::string reading;  // hand-written analysis to include
  std::string which = "final";
  std::string out = "results/paper_tables";
};

void run_paper_tables(const PaperTablesOptions& o) {
  const nlohmann::json spec = io::load_json_file(o.spec);
  const nlohmann::json tables = report::collect_paper_tables(spec, o.runs, o.which);
  std::string reading;
  if (!o.reading.empty()) {
    std::ifstream in(o.reading);
    TORCH_CHECK(in.good(), "--reading ", o.reading, ": cannot open the file");
    reading.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  const std::string md = report::paper_tables_markdown(tables, reading);
  const std::filesystem::path p(o.out);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  write_file_atomic(o.out + ".md", md);
  write_file_atomic(o.out + ".json", tables.dump(2) + "\n");
  std::cout << md << "wrote " << o.out << ".md and " << o.out << ".json (" << tables["missing"].size()
            << " runs not there yet)\n";
}

}  // namespace

void register_paper_tables(CLI::App& app, Action* action) {
  auto o = std::make_shared<PaperTablesOptions>();
  CLI::App* sub = app.add_subcommand("paper-tables", "the paper's tables from a benchmark's runs (mean ± std over seeds)");
  sub->add_option("--spec", o->spec, "table spec (rows, runs, the paper's figures)")->capture_default_str();
  sub->add_option("--runs", o->runs, "run root: <runs>/<task>/<run>/seed<k>/report.json")->capture_default_str();
  sub->add_option("--reading", o->reading, "Markdown file with the written reading, included above the tables");
  sub->add_option("--which", o->which, "final (default) or best evaluation of each run")->capture_default_str();
  sub->add_option("--out", o->out, "write <out>.md and <out>.json")->capture_default_str();
  sub->callback([o, action] { *action = [o] { run_paper_tables(*o); }; });
}

}  // namespace stal3d::cli
