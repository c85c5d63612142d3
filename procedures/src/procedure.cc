#include "ratebench/procedures/procedure.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

#include "ratebench/config/quantity.h"
#include "ratebench/config/yaml_fields.h"
#include "ratebench/procedures/method_outputs.h"
#include "text.h"

namespace ratebench::procedures {

using config::Dimension;
using config::Fields;

namespace {

const std::set<std::string> kRoles{"table", "level", "imu", "power"};

// Degrees on [0, 360).
double wrap_deg(double a) {
  a = std::fmod(a, 360.0);
  if (a < 0.0) a += 360.0;
  return a < 360.0 ? a : 0.0;
}

class Parser {
 public:
  Parser(std::string file, std::map<std::string, std::string> vars)
      : f_(std::move(file), YAML::Node()), vars_(std::move(vars)) {}

  std::string where(const YAML::Node& n) const { return f_.where(n); }
  Error error(const YAML::Node& n, const std::string& m) const { return Error::bad_input(where(n) + ": " + m); }

  // The scalar with every $name replaced.
  Result<std::string> scalar(const YAML::Node& n) const {
    if (!n.IsDefined() || !n.IsScalar()) return error(n, "expected a single value");
    std::string s = n.Scalar(), out;
    for (size_t i = 0; i < s.size();) {
      if (s[i] != '$') {
        out += s[i++];
        continue;
      }
      // $name, or ${name} where letters follow ("rot:z:${sign}90").
      const bool braced = i + 1 < s.size() && s[i + 1] == '{';
      size_t j = i + (braced ? 2 : 1);
      while (j < s.size() && (std::isalnum(static_cast<unsigned char>(s[j])) || s[j] == '_')) ++j;
      const std::string name = s.substr(i + (braced ? 2 : 1), j - i - (braced ? 2 : 1));
      if (braced && (j >= s.size() || s[j] != '}')) return error(n, "\"${" + name + "\" is not closed by }");
      const auto v = vars_.find(name);
      if (name.empty() || v == vars_.end()) return error(n, "unknown parameter \"$" + name + "\"");
      out += v->second;
      i = braced ? j + 1 : j;
    }
    return out;
  }
  Result<double> qty(const YAML::Node& n, Dimension d) const {
    RB_TRY(s, scalar(n));
    Result<double> v = config::parse_quantity(s, d);
    if (!v) return error(n, v.error().message);
    return v;
  }
  Result<int> count(const YAML::Node& n) const {
    RB_TRY(s, scalar(n));
    Result<double> v = config::parse_quantity(s, Dimension::kCount);
    if (!v || *v != std::floor(*v) || *v < 0 || *v > 1e6) return error(n, "\"" + s + "\" is not a whole number");
    return static_cast<int>(*v);
  }
  Status keys(const YAML::Node& n, std::initializer_list<const char*> allowed) const {
    return Fields(f_.file(), n).expect_map(allowed);
  }
  Result<std::vector<Step>> steps(const YAML::Node& list);
  Result<Step> step(const YAML::Node& item);
  Result<Step> group(const YAML::Node& body, const YAML::Node& at, bool for_each);
  Result<std::vector<Output>> outputs(const std::string& method, const YAML::Node& list);

  Fields f_;
  std::map<std::string, std::string> vars_;
};

Result<std::vector<Step>> Parser::steps(const YAML::Node& list) {
  if (!list.IsSequence() || list.size() == 0) return error(list, "\"steps\" must be a list of steps");
  std::vector<Step> out;
  for (const YAML::Node& item : list) {
    RB_TRY(s, step(item));
    out.push_back(std::move(s));
  }
  return out;
}

Result<std::vector<Output>> Parser::outputs(const std::string& method, const YAML::Node& list) {
  std::vector<Output> out;
  if (!list.IsDefined()) return out;
  if (!list.IsSequence()) return error(list, "\"outputs\" must be a list");
  for (const YAML::Node& n : list) {
    RB_CHECK(keys(n, {"name", "key", "pass", "marginal"}));
    Output o;
    o.where = where(n);
    RB_TRY(key, scalar(n["key"]));
    o.key = key;
    const MethodOutput* mo = find_method_output(method, key);
    if (!mo) {
      return error(n["key"],
                   "method " + method + " has no result \"" + key + "\" (it has: " + method_keys(method) + ")");
    }
    o.unit = mo->unit;
    o.circular = mo->circular;
    o.name = method + "." + key;
    if (n["name"].IsDefined()) {  // with $variables replaced: "roll@$heading" is one name per for-each value
      RB_TRY(name, scalar(n["name"]));
      o.name = name;
    }
    for (const char* band : {"pass", "marginal"}) {
      const YAML::Node b = n[band];
      if (!b.IsDefined()) continue;
      if (!b.IsSequence() || b.size() != 2) return error(b, std::string("\"") + band + "\" must be [low, high]");
      const Dimension d = mo->dimension;
      RB_TRY(lo, qty(b[0], d));
      RB_TRY(hi, qty(b[1], d));
      if (!(lo <= hi) && !o.circular) return error(b, std::string("\"") + band + "\": low above high");
      // From config's internal unit to the stored one by config's own table: one stored unit's worth.
      RB_TRY(per_unit, config::parse_quantity("1 " + o.unit, d));
      Band v{lo / per_unit, hi / per_unit};
      if (o.circular) {  // kept as [lo in [0, 360), lo + arc]: [350, 10] is 350 .. 370, [0, 360] all round
        const double arc = v.hi - v.lo >= 360.0 ? 360.0 : wrap_deg(v.hi - v.lo);
        v.lo = wrap_deg(v.lo);
        v.hi = v.lo + arc;
      }
      (std::string(band) == "pass" ? o.pass : o.marginal) = v;
    }
    if (o.marginal && !o.pass) return error(n, "a marginal band needs a pass band");
    const bool contains = !o.marginal || !o.pass ||
                          (o.circular ? wrap_deg(o.pass->lo - o.marginal->lo) + (o.pass->hi - o.pass->lo) <=
                                            o.marginal->hi - o.marginal->lo
                                      : o.marginal->lo <= o.pass->lo && o.marginal->hi >= o.pass->hi);
    if (!contains) {
      return error(n["marginal"], "the marginal band must contain the pass band");
    }
    out.push_back(o);
  }
  return out;
}

// Steps a list expands to, through nested groups.
double expanded_steps(const std::vector<Step>& list) {
  double n = 0;
  for (const Step& s : list) {
    n += 1;
    if (const auto* g = std::get_if<GroupStep>(&s.body)) {
      for (const std::vector<Step>& body : g->bodies) n += expanded_steps(body);
    }
  }
  return n;
}

Result<Step> Parser::group(const YAML::Node& body, const YAML::Node& at, bool for_each) {
  Step s;
  s.where = where(at);
  GroupStep g;
  g.for_each = for_each;
  RB_CHECK(keys(body, for_each ? std::initializer_list<const char*>{"values", "as", "retry", "steps"}
                               : std::initializer_list<const char*>{"count", "retry", "steps"}));
  if (body["retry"].IsDefined()) {
    RB_TRY(r, count(body["retry"]));
    if (r > 10) return error(body["retry"], "retry at most 10 times");
    g.retry = r;
  }
  const std::string retry = g.retry ? " (retry " + std::to_string(g.retry) + ")" : "";
  if (!for_each) {
    RB_TRY(n, count(body["count"]));
    if (n < 1) return error(body["count"], "count must be at least 1");
    RB_TRY(inner, steps(body["steps"]));
    // The plan is expanded in memory: nested counts multiply.
    if (static_cast<double>(n) * expanded_steps(inner) > kMaxExpandedSteps) {
      return error(body["count"],
                   "this repeat expands to " +
                       std::to_string(static_cast<long long>(static_cast<double>(n) * expanded_steps(inner))) +
                       " steps (nested repeat counts multiply); the limit is " +
                       std::to_string(static_cast<long long>(kMaxExpandedSteps)));
    }
    g.bodies.assign(static_cast<size_t>(n), inner);
    s.text = "repeat " + std::to_string(n) + "x" + retry;
    s.body = std::move(g);
    return s;
  }
  const YAML::Node values = body["values"];
  if (!values.IsSequence() || values.size() == 0)
    return error(values.IsDefined() ? values : body, "\"values\" must be a list");
  RB_TRY(var, scalar(body["as"]));
  for (const YAML::Node& v : values) {
    RB_TRY(text, scalar(v));
    const auto saved = vars_;
    vars_[var] = text;
    Result<std::vector<Step>> inner = steps(body["steps"]);
    vars_ = saved;
    if (!inner) return inner.error();
    g.bodies.push_back(std::move(*inner));
  }
  s.text = "for each " + var + " in " + std::to_string(values.size()) + " values" + retry;
  s.body = std::move(g);
  return s;
}

Result<Step> Parser::step(const YAML::Node& item) {
  if (!item.IsMap() || item.size() != 1)
    return error(item,
                 "a step is one key: home, move, rate, stop, settle, record, power, prompt, repeat, for-each, estimate "
                 "or report");
  const std::string kind = item.begin()->first.Scalar();
  const YAML::Node b = item.begin()->second;
  const YAML::Node at = item.begin()->first;
  Step s;
  s.where = where(at);
  const auto axis = [&]() -> Result<int> {
    if (!b["axis"].IsDefined()) return 0;
    RB_TRY(a, count(b["axis"]));
    if (a < 1 || a > 3) return error(b["axis"], "axis counts from 1 to 3");
    return a - 1;
  };
  const auto timeout = [&]() -> Result<double> {
    if (!b["timeout"].IsDefined()) return kStepTimeout_s;
    return qty(b["timeout"], Dimension::kTime);
  };
  if (kind == "home") {
    RB_CHECK(keys(b, {"axis", "timeout"}));
    HomeStep h;
    RB_TRY(a, axis());
    h.axis = a;
    RB_TRY(t, timeout());
    h.timeout_s = t;
    s.text = "home axis " + std::to_string(h.axis + 1);
    s.body = h;
  } else if (kind == "move") {
    RB_CHECK(keys(b, {"axis", "to", "by", "rate", "accel", "timeout", "label"}));
    MoveStep m;
    if (b["label"].IsDefined()) {  // the motion is recorded as a segment (a turn of the positions method)
      RB_TRY(l, scalar(b["label"]));
      if (l.empty()) return error(b["label"], "a move's label must not be empty");
      m.label = l;
    }
    RB_TRY(a, axis());
    m.axis = a;
    if (b["to"].IsDefined() == b["by"].IsDefined()) return error(at, "a move needs one of \"to\" or \"by\"");
    if (b["to"].IsDefined()) {
      RB_TRY(v, qty(b["to"], Dimension::kAngle));
      m.to_deg = v;
    } else {
      RB_TRY(v, qty(b["by"], Dimension::kAngle));
      m.by_deg = v;
    }
    RB_TRY(rate, qty(b["rate"], Dimension::kRate));
    RB_TRY(accel, qty(b["accel"], Dimension::kAccel));
    if (rate <= 0 || accel <= 0) return error(at, "rate and accel of a move must be positive");
    m.rate_degps = rate;
    m.accel_degps2 = accel;
    RB_TRY(t, timeout());
    m.timeout_s = t;
    s.text = "move axis " + std::to_string(m.axis + 1) +
             (m.to_deg ? " to " + format_g(*m.to_deg) : " by " + format_g(*m.by_deg)) + " deg at " + format_g(rate) +
             " deg/s" + (m.label.empty() ? "" : ", recorded as " + m.label);
    s.body = m;
  } else if (kind == "rate") {
    RB_CHECK(keys(b, {"axis", "rate", "accel"}));
    RateStep r;
    RB_TRY(a, axis());
    r.axis = a;
    RB_TRY(rate, qty(b["rate"], Dimension::kRate));
    RB_TRY(accel, qty(b["accel"], Dimension::kAccel));
    if (accel <= 0) return error(b["accel"], "accel must be positive");
    r.rate_degps = rate;
    r.accel_degps2 = accel;
    s.text = "turn axis " + std::to_string(r.axis + 1) + " at " + format_g(rate) + " deg/s";
    s.body = r;
  } else if (kind == "stop") {
    if (b.IsDefined() && !b.IsNull()) RB_CHECK(keys(b, {"axis"}));
    StopStep st;
    if (b.IsMap() && b["axis"].IsDefined()) {
      RB_TRY(a, axis());
      st.axis = a;
    }
    s.text = st.axis ? "stop axis " + std::to_string(*st.axis + 1) : "stop every axis";
    s.body = st;
  } else if (kind == "settle") {
    RB_CHECK(keys(b, {"time", "until", "timeout", "tolerance"}));
    SettleStep st;
    if (b["time"].IsDefined()) {
      RB_TRY(t, qty(b["time"], Dimension::kTime));
      if (t < 0) return error(b["time"], "time must not be negative");
      st.time_s = t;
    }
    if (b["until"].IsDefined()) {
      RB_TRY(u, scalar(b["until"]));
      if (u == "in-position") {
        st.until = SettleStep::Until::kInPosition;
      } else if (u == "level-stable") {
        st.until = SettleStep::Until::kLevelStable;
      } else {
        return error(b["until"], "until must be in-position or level-stable");
      }
    }
    if (b["tolerance"].IsDefined()) {
      RB_TRY(t, qty(b["tolerance"], Dimension::kAngle));
      st.level_tolerance_deg = t;
    }
    RB_TRY(t, timeout());
    st.timeout_s = t;
    if (!b["time"].IsDefined() && !b["until"].IsDefined()) return error(at, "settle needs a time, an until, or both");
    s.text = "settle" + (st.time_s > 0 ? " " + format_g(st.time_s) + " s" : "") +
             (st.until == SettleStep::Until::kInPosition    ? " until in position"
              : st.until == SettleStep::Until::kLevelStable ? " until the level is stable"
                                                            : "");
    s.body = st;
  } else if (kind == "record") {
    RB_CHECK(keys(b, {"duration", "label"}));
    RecordStep r;
    RB_TRY(d, qty(b["duration"], Dimension::kTime));
    if (d <= 0) return error(b["duration"], "duration must be positive");
    r.duration_s = d;
    if (b["label"].IsDefined()) {
      RB_TRY(l, scalar(b["label"]));
      r.label = l;
    }
    s.text = "record " + format_g(d) + " s" + (r.label.empty() ? "" : " as " + r.label);
    s.body = std::move(r);
  } else if (kind == "power") {
    RB_CHECK(keys(b, {"action", "off"}));
    PowerStep pw;
    RB_TRY(a, scalar(b["action"]));
    if (a == "on") {
      pw.action = PowerAction::kOn;
    } else if (a == "off") {
      pw.action = PowerAction::kOff;
    } else if (a == "cycle") {
      pw.action = PowerAction::kCycle;
      RB_TRY(off, qty(b["off"], Dimension::kTime));
      if (off < 0) return error(b["off"], "off time must not be negative");
      pw.off_s = off;
    } else {
      return error(b["action"], "action must be on, off or cycle");
    }
    s.text = "power " + a + (pw.action == PowerAction::kCycle ? " (off " + format_g(pw.off_s) + " s)" : "");
    s.body = pw;
  } else if (kind == "prompt") {
    RB_CHECK(keys(b, {"message", "image", "answer", "mount"}));
    PromptStep pr;
    RB_TRY(m, scalar(b["message"]));
    pr.message = m;
    if (b["image"].IsDefined()) {
      RB_TRY(i, scalar(b["image"]));
      pr.image = i;
    }
    if (b["answer"].IsDefined()) {
      RB_TRY(a, scalar(b["answer"]));
      if (a != "confirm" && a != "required") return error(b["answer"], "answer must be confirm or required");
      pr.needs_answer = a == "required";
    }
    if (b["mount"].IsDefined()) {
      RB_TRY(face, scalar(b["mount"]));
      if (face.size() != 2 || (face[0] != '+' && face[0] != '-') || face[1] < 'x' || face[1] > 'z') {
        return error(b["mount"], "mount names the body axis to mount up: +x, -x, +y, -y, +z or -z");
      }
      pr.mount = face;
    }
    s.text = "prompt: " + m;
    s.body = std::move(pr);
  } else if (kind == "repeat" || kind == "for-each") {
    return group(b, at, kind == "for-each");
  } else if (kind == "estimate") {
    RB_CHECK(keys(b, {"method", "outputs", "calibration_file", "heading", "gyro_bias", "base", "gyro_noise"}));
    EstimateStep e;
    RB_TRY(m, scalar(b["method"]));
    const std::vector<std::string_view> methods = method_names();
    if (std::find(methods.begin(), methods.end(), m) == methods.end()) {
      std::string list;
      for (std::string_view x : methods) list += (list.empty() ? "" : ", ") + std::string(x);
      return error(b["method"], "unknown method \"" + m + "\" (" + list + ")");
    }
    e.method = m;
    RB_TRY(o, outputs(m, b["outputs"]));
    e.outputs = std::move(o);
    if (b["calibration_file"].IsDefined()) {
      RB_TRY(c, scalar(b["calibration_file"]));
      e.calibration_file = c;
    }
    if (b["heading"].IsDefined()) {
      if (m != "rate" && m != "positions")
        return error(b["heading"], "heading is an input of the rate and positions methods only");
      RB_TRY(h, scalar(b["heading"]));
      if (h != "unknown") {
        RB_TRY(deg, qty(b["heading"], Dimension::kAngle));
        e.heading_deg = deg;
      }
    }
    if (b["gyro_bias"].IsDefined()) {
      RB_TRY(gb, scalar(b["gyro_bias"]));
      if (m != "align") return error(b["gyro_bias"], "gyro_bias is an option of the align method");
      if (gb != "rotation") {
        return error(b["gyro_bias"], "gyro_bias must be rotation (the rotation estimate earlier in the trial)");
      }
      e.gyro_bias = gb;
    }
    if (b["base"].IsDefined()) {
      RB_TRY(bs, scalar(b["base"]));
      if (m != "align") return error(b["base"], "base is an option of the align method");
      if (bs != "static" && bs != "disturbed" && bs != "auto") {
        return error(b["base"], "base must be static, disturbed or auto");
      }
      e.base = bs;
    }
    if (const YAML::Node gn = b["gyro_noise"]; gn.IsDefined()) {
      if (m != "rotation" && m != "rate")
        return error(gn, "gyro_noise is an input of the rotation and rate methods only");
      // The bench file's reader: the same fields, units and bounds.
      RB_TRY(g, drivers::read_gyro_noise(Fields(f_.file(), gn),
                                         [this](const YAML::Node& n, Dimension d) { return qty(n, d); }));
      e.gyro_noise = g;
    }
    s.text = "estimate " + m + " (" + std::to_string(e.outputs.size()) + " outputs)";
    s.body = std::move(e);
  } else if (kind == "report") {
    RB_CHECK(keys(b, {"kind"}));
    RB_TRY(k, scalar(b["kind"]));
    if (k != "repeatability") return error(b["kind"], "report kind must be repeatability");
    s.text = "report " + k;
    s.body = ReportStep{k};
  } else {
    return error(at, "unknown step \"" + kind + "\"");
  }
  return s;
}

// The names the file uses: one overload per kind, so a new kind without a name does not compile.
const char* kind_name(const HomeStep&) { return "home"; }
const char* kind_name(const MoveStep&) { return "move"; }
const char* kind_name(const RateStep&) { return "rate"; }
const char* kind_name(const StopStep&) { return "stop"; }
const char* kind_name(const SettleStep&) { return "settle"; }
const char* kind_name(const RecordStep&) { return "record"; }
const char* kind_name(const PowerStep&) { return "power"; }
const char* kind_name(const PromptStep&) { return "prompt"; }
const char* kind_name(const GroupStep& g) { return g.for_each ? "for-each" : "repeat"; }
const char* kind_name(const EstimateStep&) { return "estimate"; }
const char* kind_name(const ReportStep&) { return "report"; }

}  // namespace

Result<Procedure> parse_procedure(const std::string& text, const std::string& file,
                                  const std::map<std::string, std::string>& overrides) {
  RB_TRY(root, Fields::load_text(text, file));
  const Fields f(file, root);
  RB_CHECK(f.expect_map({"procedure", "version", "description", "roles", "parameters", "steps"}));
  Procedure p;
  p.file = file;
  p.text = text;
  RB_TRY(name, f.text("procedure"));
  RB_TRY(version, f.text_or("version", "1"));
  RB_TRY(description, f.text_or("description", ""));
  p.name = name;
  p.version = version;
  p.description = description;
  const YAML::Node roles = root["roles"];
  if (!roles.IsSequence()) return f.error(roles.IsDefined() ? roles : root, "\"roles\" must list the roles it needs");
  for (const YAML::Node& r : roles) {
    if (!r.IsScalar() || !kRoles.count(r.Scalar())) return f.error(r, "a role is table, level, imu or power");
    p.roles.push_back(r.Scalar());
  }
  std::map<std::string, std::string> vars;
  const YAML::Node params = root["parameters"];
  if (params.IsDefined()) {
    if (!params.IsMap()) return f.error(params, "\"parameters\" must be a map of name: {type, default, ...}");
    for (const auto& kv : params) {
      const std::string pname = kv.first.Scalar();
      const Fields pf(file, kv.second);
      RB_CHECK(pf.expect_map({"type", "default", "min", "max", "description"}));
      RB_TRY(type, pf.text("type"));
      Dimension d = Dimension::kCount;
      if (type == "time")
        d = Dimension::kTime;
      else if (type == "angle")
        d = Dimension::kAngle;
      else if (type == "rate")
        d = Dimension::kRate;
      else if (type == "accel")
        d = Dimension::kAccel;
      else if (type != "count" && type != "text")
        return pf.error(kv.second["type"], "type must be count, time, angle, rate, accel or text");
      Parameter prm{pname, type, "", ""};
      RB_TRY(desc, pf.text_or("description", ""));
      prm.description = desc;
      const auto o = overrides.find(pname);
      if (o != overrides.end()) {
        prm.value = o->second;
      } else {
        RB_TRY(def, pf.text("default"));
        prm.value = def;
      }
      if (type != "text") {
        const std::string origin = o != overrides.end() ? "--set " + pname : pf.where(kv.second["default"]);
        Result<double> v = config::parse_quantity(prm.value, d);
        if (!v) return Error::bad_input(origin + ": parameter " + pname + ": " + v.error().message);
        for (const char* bound : {"min", "max"}) {
          if (!pf.has(bound)) continue;
          RB_TRY(lim, pf.quantity(bound, d));
          if ((std::string(bound) == "min" && *v < lim) || (std::string(bound) == "max" && *v > lim)) {
            return Error::bad_input(origin + ": parameter " + pname + " = " + prm.value + " is outside its bounds (" +
                                    bound + " " + kv.second[bound].Scalar() + ")");
          }
        }
      }
      vars[pname] = prm.value;
      p.parameters.push_back(prm);
    }
  }
  for (const auto& o : overrides) {
    if (!vars.count(o.first)) return Error::bad_input("--set " + o.first + ": " + file + " has no such parameter");
  }
  Parser parser(file, vars);
  if (!root["steps"].IsDefined()) return f.error("missing \"steps\"");
  RB_TRY(steps, parser.steps(root["steps"]));
  p.steps = std::move(steps);
  return p;
}

const char* step_kind_name(const Step& s) {
  return std::visit([](const auto& b) { return kind_name(b); }, s.body);
}

Result<Procedure> load_procedure(const std::string& path, const std::map<std::string, std::string>& overrides) {
  std::ifstream in(path);
  if (!in) return Error::bad_input(path + ": cannot open the procedure");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_procedure(text.str(), path, overrides);
}

namespace {

struct Walker {
  const Procedure& p;
  const BenchCapabilities& b;
  Plan plan;
  std::vector<double> pos_deg;  // planned positions (travel checks)
  int depth = 0;                // of the group being walked: the plan's indent
  bool powered = false;
  int records_since_estimate = 0;
  double window_start_s = 0.0;  // plan time of the first record since the last estimate
  bool uses(const char* role) const {
    for (const std::string& r : p.roles) {
      if (r == role) return true;
    }
    return false;
  }
  Status need(const Step& s, const char* role) {
    if (!uses(role))
      return Error::bad_input(s.where + ": this step needs the " + std::string(role) + " role; add it to \"roles\"");
    return Status::success();
  }
  // The table role, and an axis the bench's table has.
  Status table_axis(const Step& s, int axis) {
    RB_CHECK(need(s, "table"));
    if (axis >= static_cast<int>(b.limits.size())) {
      return Error::bad_input(s.where + ": axis " + std::to_string(axis + 1) + ": the bench's table has " +
                              std::to_string(b.limits.size()) + " axes");
    }
    return Status::success();
  }
  Status within_limits(const Step& s, int axis, double rate_degps, double accel_degps2) {
    const drivers::AxisLimits& l = b.limits[static_cast<size_t>(axis)];
    if (std::abs(rate_degps) > l.max_rate_degps) {
      return Error::bad_input(s.where + ": rate " + format_g(rate_degps) + " deg/s is above the bench's limit of " +
                              format_g(l.max_rate_degps) + " deg/s for axis " + std::to_string(axis + 1));
    }
    if (accel_degps2 > l.max_accel_degps2) {
      return Error::bad_input(s.where + ": accel " + format_g(accel_degps2) +
                              " deg/s^2 is above the bench's limit of " + format_g(l.max_accel_degps2) +
                              " deg/s^2 for axis " + std::to_string(axis + 1));
    }
    return Status::success();
  }
  static double move_time(double dist, double rate, double accel) {
    dist = std::abs(dist);
    const double ramp = rate / accel;  // to full rate
    if (dist < rate * ramp) return 2.0 * std::sqrt(dist / accel);
    return dist / rate + ramp;
  }

  // One check per kind: what it needs, and what it adds to the plan's time.
  Status check(const Step& s, const HomeStep& h) {
    RB_CHECK(table_axis(s, h.axis));
    const drivers::AxisLimits& l = b.limits[static_cast<size_t>(h.axis)];
    double& pos = pos_deg[static_cast<size_t>(h.axis)];
    plan.duration_s += move_time(pos, l.max_rate_degps * 0.5, l.max_accel_degps2 * 0.5) + 1.0;
    pos = 0.0;
    return Status::success();
  }
  Status check(const Step& s, const MoveStep& m) {
    RB_CHECK(table_axis(s, m.axis));
    if (!m.label.empty()) RB_CHECK(recorded(s, 0.0));  // a recorded move is a record too
    RB_CHECK(within_limits(s, m.axis, m.rate_degps, m.accel_degps2));
    const drivers::AxisLimits& l = b.limits[static_cast<size_t>(m.axis)];
    double& pos = pos_deg[static_cast<size_t>(m.axis)];
    const double target = m.to_deg ? *m.to_deg : pos + *m.by_deg;
    if (target < l.min_position_deg || target > l.max_position_deg) {
      return Error::bad_input(s.where + ": the move ends at " + format_g(target) + " deg, outside axis " +
                              std::to_string(m.axis + 1) + "'s travel " + format_g(l.min_position_deg) + " to " +
                              format_g(l.max_position_deg) + " deg");
    }
    plan.duration_s += move_time(target - pos, m.rate_degps, m.accel_degps2);
    pos = target;
    return Status::success();
  }
  Status check(const Step& s, const RateStep& r) {
    RB_CHECK(table_axis(s, r.axis));
    RB_CHECK(within_limits(s, r.axis, r.rate_degps, r.accel_degps2));
    if (b.limits[static_cast<size_t>(r.axis)].max_position_deg < 1e299) {
      return Error::bad_input(s.where + ": constant rate on axis " + std::to_string(r.axis + 1) +
                              ", whose travel is limited");
    }
    return Status::success();
  }
  Status check(const Step& s, const StopStep& st) {
    if (!st.axis) return need(s, "table");
    RB_CHECK(table_axis(s, *st.axis));
    plan.duration_s += 2.0;
    return Status::success();
  }
  Status check(const Step& s, const SettleStep& st) {
    if (st.until == SettleStep::Until::kInPosition) RB_CHECK(need(s, "table"));
    if (st.until == SettleStep::Until::kLevelStable) RB_CHECK(need(s, "level"));
    plan.duration_s += st.time_s + (st.until == SettleStep::Until::kLevelStable ? 3.0 : 0.0);
    return Status::success();
  }
  Status check(const Step& s, const RecordStep& r) { return recorded(s, r.duration_s); }
  Status recorded(const Step& s, double duration_s) {
    RB_CHECK(need(s, "imu"));
    if (b.has_power && uses("power") && !powered) {
      return Error::bad_input(s.where + ": a record with the IMU's power off (power it on first)");
    }
    if (records_since_estimate++ == 0) window_start_s = plan.duration_s;
    plan.duration_s += duration_s;
    // The estimate's window (every sample from its first record on) is
    // held in memory: bounded, so a long campaign cannot exhaust it.
    if (b.imu_rate_hz > 0 && (plan.duration_s - window_start_s) * b.imu_rate_hz > kMaxWindowSamples) {
      return Error::bad_input(
          s.where + ": the estimate window reaches " +
          std::to_string(static_cast<long long>((plan.duration_s - window_start_s) * b.imu_rate_hz)) +
          " IMU samples in memory; the limit is " + std::to_string(static_cast<long long>(kMaxWindowSamples)) +
          ": estimate more often or record less");
    }
    return Status::success();
  }
  Status check(const Step& s, const PowerStep& pw) {
    RB_CHECK(need(s, "power"));
    if (pw.action != PowerAction::kOff) {
      ++plan.trials;
      plan.duration_s += pw.off_s + b.imu_boot_s;
    }
    powered = pw.action != PowerAction::kOff;
    return Status::success();
  }
  Status check(const Step&, const PromptStep&) {
    ++plan.prompts;
    return Status::success();
  }
  Status check(const Step&, const GroupStep& g) {
    ++depth;  // an error ends the walk, so only success needs it restored
    for (const std::vector<Step>& body : g.bodies) RB_CHECK(walk(body));
    --depth;
    return Status::success();
  }
  Status check(const Step& s, const EstimateStep& e) {
    if (records_since_estimate == 0)
      return Error::bad_input(s.where + ": estimate " + e.method + " has no record before it");
    records_since_estimate = 0;
    return Status::success();
  }
  Status check(const Step&, const ReportStep&) { return Status::success(); }

  Status walk(const std::vector<Step>& steps) {
    const std::string indent(static_cast<size_t>(2 * depth), ' ');
    for (const Step& s : steps) {
      // The line carries the step's start time; a group's line heads its body.
      char at[32];
      std::snprintf(at, sizeof at, "%9.1f s  ", plan.duration_s);
      plan.lines.push_back(std::string(at) + indent + s.text + (std::holds_alternative<GroupStep>(s.body) ? ":" : ""));
      RB_CHECK(std::visit([&](const auto& body) { return check(s, body); }, s.body));
    }
    return Status::success();
  }
};

}  // namespace

Result<Plan> validate(const Procedure& p, const BenchCapabilities& b) {
  for (const std::string& r : p.roles) {
    const bool have = r == "table"   ? !b.limits.empty()
                      : r == "level" ? b.has_level
                      : r == "imu"   ? b.has_imu
                                     : b.has_power;
    if (!have)
      return Error::bad_input(p.file + ": the procedure needs a " + r + ", which the bench file does not have");
  }
  Walker w{p, b, {}, std::vector<double>(std::max<size_t>(b.limits.size(), 1), 0.0)};
  if (!w.uses("power")) ++w.plan.trials;  // one trial for the whole run
  RB_CHECK(w.walk(p.steps));
  return w.plan;
}

bool Output::within(const Band& b, double value) const {
  if (!circular) return value >= b.lo && value <= b.hi;
  return wrap_deg(value - b.lo) <= b.hi - b.lo;
}

}  // namespace ratebench::procedures
