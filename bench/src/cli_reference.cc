// `ratebench help-reference`: the command reference (docs/cli.md), written
// from the CLI11 definitions themselves, so that a command or a flag cannot
// exist without being documented. The `cli_reference` test compares the
// output with the committed file.

#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "commands.h"

namespace ratebench::cli {

namespace {

// One line, and safe inside a markdown table cell.
std::string cell(const std::string& text) {
  std::string out;
  for (const char c : text) {
    if (c == '\n') {
      out += ' ';
    } else if (c == '|') {
      out += "\\|";
    } else {
      out += c;
    }
  }
  return out;
}

// The root's own name is argv[0] once parsed, so it is written as the command.
std::string path_of(const CLI::App& app) {
  const CLI::App* parent = app.get_parent();
  if (!parent) return "ratebench";
  return path_of(*parent) + " " + app.get_name();
}

bool hidden(const CLI::App& app) { return app.get_group().empty(); }

void write_options(std::ostream& out, const CLI::App& app) {
  const CLI::Option* help = app.get_help_ptr();
  const auto options = app.get_options([help](const CLI::Option* o) { return o != help && !o->get_group().empty(); });
  if (options.empty()) return;
  out << "| option | value | default | description |\n|---|---|---|---|\n";
  for (const CLI::Option* o : options) {
    const std::string name = o->nonpositional() ? o->get_name(false, true) : o->get_name(true);
    const bool flag = o->get_type_size_max() == 0;
    std::string value = flag ? "" : o->get_type_name();
    std::string def = flag ? "" : o->get_default_str();
    if (def == "[]") def.clear();  // an empty list
    if (o->get_items_expected_max() > 1 && !value.empty()) value += " ...";
    std::string note = o->get_description();
    if (o->get_required()) note = "required. " + note;
    out << "| `" << cell(name) << "` | " << cell(value) << " | " << cell(def) << " | " << cell(note) << " |\n";
  }
  out << "\n";
}

void write_command(std::ostream& out, const CLI::App& app) {
  if (hidden(app)) return;
  const auto subs = app.get_subcommands([](const CLI::App* s) { return !s->get_group().empty(); });
  out << "## `" << path_of(app) << "`\n\n" << app.get_description() << "\n\n";
  std::string usage = path_of(app);
  for (const CLI::Option* o : app.get_options([](const CLI::Option* p) { return p->get_positional(); })) {
    usage += " " + o->get_name(true);
  }
  if (!subs.empty()) {
    std::string names;
    for (const CLI::App* s : subs) names += (names.empty() ? "" : "|") + s->get_name();
    usage += " {" + names + "}";
  }
  out << "```\n" << usage << (app.get_options().size() > 1 ? " [OPTIONS]" : "") << "\n```\n\n";
  write_options(out, app);
  for (const CLI::App* s : subs) write_command(out, *s);
}

std::string command_reference(const CLI::App& app) {
  std::ostringstream out;
  out << "# ratebench command reference\n\n"
         "Every command and option of `ratebench`, generated from the command line's own definitions by\n"
         "`ratebench help-reference -o docs/cli.md`; the `cli_reference` test fails when this file is out of\n"
         "date. Exit codes, the CSV log and the JSON output are in docs/contracts.md. Every command also\n"
         "takes `-h,--help`.\n\n";
  write_command(out, app);
  std::string text = out.str();
  while (text.size() > 1 && text[text.size() - 1] == '\n' && text[text.size() - 2] == '\n') text.pop_back();
  return text;
}

}  // namespace

void add_help_reference_command(CLI::App& app, Action& action) {
  CLI::App* cmd = app.add_subcommand("help-reference", "Write the command reference (docs/cli.md) as markdown");
  cmd->group("");  // hidden: a tool for the docs, not for the bench
  auto out_path = std::make_shared<std::string>();
  cmd->add_option("-o,--out", *out_path, "Write to this file instead of stdout");
  cmd->callback([&action, &app, out_path] {
    action = [&app, out_path] {
      const std::string text = command_reference(app);
      if (out_path->empty()) {
        std::cout << text;
        return std::cout.flush() ? 0 : 3;
      }
      std::ofstream f(*out_path);
      f << text;
      f.close();
      if (!f) return report(Error::fault(*out_path + ": cannot write the command reference"));
      return 0;
    };
  });
}

}  // namespace ratebench::cli
