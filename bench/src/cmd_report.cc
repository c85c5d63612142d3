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
  std::string db, imu, bench, from, to, format = "html", out;
  double skip_s = 0.0, window_s = 10.0;
  bool include_simulated = false;
};

// "2026-12-01" or "2026-12-01T08:00:00Z" -> an ISO 8601 UTC bound; a bare
// date as --to means the whole of that day.
Result<std::string> utc_bound(const std::string& s, bool end_of_day, const char* option) {
  if (s.empty()) return s;
  int y, mo, d, h = 0, mi = 0, se = 0;
  char tail = 0;
  if (std::sscanf(s.c_str(), "%4d-%2d-%2d%c", &y, &mo, &d, &tail) == 3 && s.size() == 10) {
    char b[32];
    std::snprintf(b, sizeof b, "%04d-%02d-%02dT%s", y, mo, d, end_of_day ? "23:59:59Z" : "00:00:00Z");
    if (mo >= 1 && mo <= 12 && d >= 1 && d <= 31) return std::string(b);
  } else if (std::sscanf(s.c_str(), "%4d-%2d-%2dT%2d:%2d:%2d", &y, &mo, &d, &h, &mi, &se) == 6) {
    char b[32];
    std::snprintf(b, sizeof b, "%04d-%02d-%02dT%02d:%02d:%02dZ", y, mo, d, h, mi, se);
    return std::string(b);
  }
  return Error::bad_input(std::string(option) + " " + s +
                          ": expected a UTC date (2026-12-01) or time (2026-12-01T08:00:00Z)");
}

int run_report(const ReportArgs& a) {
  Result<std::string> from = utc_bound(a.from, false, "--from");
  if (!from) return report(from.error());
  Result<std::string> to = utc_bound(a.to, true, "--to");
  if (!to) return report(to.error());
  Result<db::Store> store = db::Store::open(a.db);
  if (!store) return report(store.error());
  store->restrict_to_bench(a.bench);
  procedures::RepeatabilityOptions o;
  o.imu_serial = a.imu;
  o.from_utc = *from;
  o.to_utc = *to;
  o.skip_s = a.skip_s;
  o.window_s = a.window_s;
  o.include_simulated = a.include_simulated;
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
  c->add_option("--db", a->db, kStoreHelp)->required()->check(store_location());
  c->add_option("--imu", a->imu, "IMU serial number (default: every trial)");
  c->add_option("--bench", a->bench, "Only the trials run on this bench (default: every bench)");
  c->add_option("--from", a->from, "First power-on time (ISO 8601 UTC, e.g. 2026-12-01)");
  c->add_option("--to", a->to, "Last power-on time (ISO 8601 UTC)");
  c->add_option("--skip", a->skip_s, "Warm-up to leave out of every trial, s")->check(CLI::NonNegativeNumber);
  c->add_option("--window", a->window_s, "Window for in-run stability, s")->check(CLI::PositiveNumber);
  c->add_flag("--include-simulated", a->include_simulated,
              "Include trials recorded on the simulated lab (left out, and counted, by default)");
  c->add_option("--format", a->format, "html, md, csv or json")->check(CLI::IsMember({"html", "md", "csv", "json"}));
  c->add_option("-o,--output", a->out, "Output file (default: stdout)");
  c->callback([&action, a] { action = [a] { return run_report(*a); }; });
}

}  // namespace ratebench::cli
