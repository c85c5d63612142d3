// `ratebench report repeatability`: turn-on repeatability over the store's
// trials, as HTML (self-contained, with plots), Markdown, CSV or JSON.

#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>

#include "commands.h"
#include "ratebench/db/store.h"
#include "ratebench/procedures/repeatability.h"

namespace ratebench::cli {

namespace {

struct ReportArgs {
  std::string db, imu, from, to, format = "html", out;
  double skip_s = 0.0, window_s = 10.0;
};

int run_report(const ReportArgs& a) {
  Result<db::Store> store = db::Store::open(a.db);
  if (!store) return report(store.error());
  procedures::RepeatabilityOptions o;
  o.imu_serial = a.imu;
  o.from_utc = a.from;
  o.to_utc = a.to;
  o.skip_s = a.skip_s;
  o.window_s = a.window_s;
  o.software_version = version();
  o.convergence = a.format == "html";
  Result<procedures::RepeatabilityReport> r = procedures::build_repeatability(*store, o);
  if (!r) return report(r.error());
  std::string text;
  if (a.format == "json")
    text = procedures::render_json(*r);
  else if (a.format == "csv")
    text = procedures::render_csv(*r);
  else if (a.format == "md")
    text = procedures::render_markdown(*r);
  else
    text = procedures::render_html(*r);
  if (a.out.empty() || a.out == "-") {
    std::cout << text;
    return 0;
  }
  std::ofstream f(a.out, std::ios::binary);
  f << text;
  f.close();
  if (!f) return report(Error::fault(a.out + ": cannot write the report"));
  std::fprintf(stderr, "ratebench: wrote %s (%zu trials)\n", a.out.c_str(), r->trials.size());
  return 0;
}

}  // namespace

void add_report_command(CLI::App& app, Action& action) {
  CLI::App* rep = app.add_subcommand("report", "Reports over the trial store");
  rep->require_subcommand(1);
  auto a = std::make_shared<ReportArgs>();
  CLI::App* c = rep->add_subcommand(
      "repeatability",
      "Turn-on repeatability per channel: per-trial means, turn-on std with its 95 % interval, in-run\n"
      "stability, operating/shutdown split (ANOVA F-test), trend; alignment repeatability where trials\n"
      "hold alignment results. HTML has plots (per-trial means, Allan deviation, alignment convergence).");
  c->add_option("--db", a->db, "Store file")->required()->check(CLI::ExistingFile);
  c->add_option("--imu", a->imu, "IMU serial number (default: every trial)");
  c->add_option("--from", a->from, "First power-on time (ISO 8601 UTC, e.g. 2026-12-01)");
  c->add_option("--to", a->to, "Last power-on time (ISO 8601 UTC)");
  c->add_option("--skip", a->skip_s, "Warm-up to leave out of every trial, s")->check(CLI::NonNegativeNumber);
  c->add_option("--window", a->window_s, "Window for in-run stability, s")->check(CLI::PositiveNumber);
  c->add_option("--format", a->format, "html, md, csv or json")->check(CLI::IsMember({"html", "md", "csv", "json"}));
  c->add_option("-o,--output", a->out, "Output file (default: stdout)");
  c->callback([&action, a] { action = [a] { return run_report(*a); }; });
}

}  // namespace ratebench::cli
