// Known-orientation calibration (multiposition.h, part b): labelled static
// positions and turns, weighted least squares per sensor row with each
// equation's own noise, full covariance (docs/estimation.md).
#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>

#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/estimation/multiposition.h"
#include "ratebench/estimation/statistics.h"

namespace ratebench::estimation {

std::optional<PositionSegment> parse_position_label(const std::string& label) {
  PositionSegment seg;
  seg.label = label;
  const auto axis_of = [](char c) -> std::optional<Eigen::Vector3d> {
    switch (c) {
      case 'x':
        return Eigen::Vector3d::UnitX();
      case 'y':
        return Eigen::Vector3d::UnitY();
      case 'z':
        return Eigen::Vector3d::UnitZ();
      default:
        return std::nullopt;
    }
  };
  if (label.rfind("rot:", 0) == 0) {
    // rot:AXIS:ANGLE_DEG
    if (label.size() < 7 || label[5] != ':') return std::nullopt;
    const auto axis = axis_of(label[4]);
    if (!axis) return std::nullopt;
    try {
      size_t used = 0;
      const std::string num = label.substr(6);
      const double deg = std::stod(num, &used);
      if (used != num.size() || !std::isfinite(deg) || deg == 0.0) return std::nullopt;
      seg.kind = PositionSegment::Kind::kTurn;
      seg.turn_axis_b = *axis;
      seg.turn_rad = units::deg_to_rad(deg);
      return seg;
    } catch (const std::exception&) {
      return std::nullopt;
    }
  }
  if (label.size() < 2 || (label[0] != '+' && label[0] != '-')) return std::nullopt;
  const auto axis = axis_of(label[1]);
  if (!axis) return std::nullopt;
  seg.up_b = (label[0] == '+' ? 1.0 : -1.0) * *axis;
  if (label.size() > 2) {
    if (label[2] != '@') return std::nullopt;
    try {
      size_t used = 0;
      const std::string num = label.substr(3);
      seg.table_deg = std::stod(num, &used);
      if (used != num.size() || !std::isfinite(seg.table_deg)) return std::nullopt;
    } catch (const std::exception&) {
      return std::nullopt;
    }
  }
  return seg;
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// One equation of one sensor row: y = a . [K_k0 K_k1 K_k2 b_k] + noise, with
// variance var + extra_coef * s_extra^2 (s_extra: the scatter beyond the
// noise, per row; 1 for a static mean in rate units, T^2 for a turn).
// a = [x0 x1 x2, bias factor, drift factor]; the drift column (the bias's
// linear change over the record, about its middle) is used when the record
// has enough positions to spare it.
struct Row {
  Eigen::Matrix<double, 5, 1> a = Eigen::Matrix<double, 5, 1>::Zero();
  double y = 0.0;
  double var = 0.0;
  double extra_coef = 1.0;
};

struct RowFit {
  Eigen::VectorXd p;
  Eigen::MatrixXd cov;
  double extra_var = 0.0;
  double chi2 = 0.0;
  bool ok = false;
};

RowFit solve_weighted(const std::vector<Row>& rows, double extra_var, int np) {
  RowFit f;
  const auto m = static_cast<Eigen::Index>(rows.size());
  Eigen::MatrixXd A(m, np);
  Eigen::VectorXd y(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const Row& r = rows[static_cast<size_t>(i)];
    const double w = 1.0 / std::sqrt(r.var + r.extra_coef * extra_var);
    A.row(i) = w * r.a.head(np).transpose();
    y[i] = w * r.y;
  }
  // Columns differ by orders of magnitude (rates of 1e-5 rad/s beside 1):
  // scale them before the rank test.
  const Eigen::VectorXd cn = A.colwise().norm().transpose().cwiseMax(1e-300);
  const Eigen::MatrixXd As = A * cn.cwiseInverse().asDiagonal();
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(As);
  qr.setThreshold(1e-10);
  if (m <= np || qr.rank() < np) return f;
  const Eigen::VectorXd ps = qr.solve(y);
  f.p = ps.cwiseQuotient(cn);
  const Eigen::MatrixXd Ninv = (As.transpose() * As).inverse();
  f.cov = cn.cwiseInverse().asDiagonal() * Ninv * cn.cwiseInverse().asDiagonal();
  f.chi2 = (As * ps - y).squaredNorm();
  f.extra_var = extra_var;
  f.ok = std::isfinite(f.chi2) && f.cov.allFinite();
  return f;
}

// Weighted least squares with the weights the noise gives; when the
// residuals scatter more than the noise explains (chi^2 > dof: drift,
// positioning errors), an extra variance common to the rows is found so
// that chi^2 = dof (Paule-Mandel), and the covariance is that of the
// widened weights. It never narrows them.
RowFit fit_row(const std::vector<Row>& rows, int np) {
  RowFit f = solve_weighted(rows, 0.0, np);
  if (!f.ok) return f;
  const double dof = static_cast<double>(rows.size() - static_cast<size_t>(np));
  if (f.chi2 <= dof) return f;
  double hi = 0.0;
  for (const Row& r : rows) hi = std::max(hi, r.var / r.extra_coef);
  hi = std::max(hi, 1e-300);
  for (int i = 0; i < 200 && solve_weighted(rows, hi, np).chi2 > dof; ++i) hi *= 4.0;
  double lo = 0.0;
  for (int i = 0; i < 80; ++i) {
    const double mid = lo > 0.0 ? std::sqrt(lo * hi) : hi / 1024.0;
    if (solve_weighted(rows, mid, np).chi2 > dof)
      lo = mid;
    else
      hi = mid;
    if (hi - lo < 1e-9 * hi) break;
  }
  RowFit g = solve_weighted(rows, hi, np);
  return g.ok ? g : f;
}

// Three row fits into the calibration: K = raw per SI (row k = fits[k].p
// head), T = K^-1, the full covariance of [bias, T row-major] to first order
// (dT = -T dK T) and its marginals.
bool calibration_from_rows(const std::array<RowFit, 3>& fits, TriadCalibration& c) {
  Eigen::Matrix3d K;
  Eigen::Matrix<double, 12, 12> Cq = Eigen::Matrix<double, 12, 12>::Zero();  // [b, K row-major]
  for (int k = 0; k < 3; ++k) {
    const RowFit& f = fits[static_cast<size_t>(k)];
    K.row(k) = f.p.head<3>().transpose();
    c.bias[k] = f.p[3];
    const int idx[4] = {3 + 3 * k, 4 + 3 * k, 5 + 3 * k, k};
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) Cq(idx[i], idx[j]) = f.cov(i, j);
  }
  if (!K.allFinite() || std::abs(K.determinant()) < 1e-300) return false;
  c.matrix = K.inverse();
  const Eigen::Matrix3d& T = c.matrix;
  Eigen::Matrix<double, 12, 12> J = Eigen::Matrix<double, 12, 12>::Zero();
  J.topLeftCorner<3, 3>().setIdentity();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) J(3 + 3 * i + j, 3 + 3 * k + l) = -T(i, k) * T(l, j);
  Eigen::Matrix<double, 12, 12> C = J * Cq * J.transpose();
  C = 0.5 * (C + C.transpose()).eval();
  c.covariance = C;
  for (int i = 0; i < 3; ++i) c.sigma_bias[i] = std::sqrt(std::max(0.0, C(i, i)));
  for (int i = 0; i < 9; ++i) c.sigma_matrix(i / 3, i % 3) = std::sqrt(std::max(0.0, C(3 + i, 3 + i)));
  c.fitted = true;
  return true;
}

void set_rms(TriadCalibration& c) {
  double ss = 0.0;
  for (double v : c.residuals) ss += v * v;
  c.rms_residual = c.residuals.empty() ? 0.0 : std::sqrt(ss / static_cast<double>(c.residuals.size()));
}

Eigen::Matrix3d rot(const Eigen::Vector3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

// The first position's attitude from its up axis and the heading of its
// reference axis (x, or y when x is vertical): C_n_b = N B^T with matching
// triads in body and NED.
Eigen::Matrix3d first_attitude(const Eigen::Vector3d& up_b, double heading_rad) {
  const Eigen::Vector3d ref_b = std::abs(up_b.x()) > 0.5 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d up_n(0, 0, -1), ref_n(std::cos(heading_rad), std::sin(heading_rad), 0);
  Eigen::Matrix3d B, N;
  B << ref_b, up_b, ref_b.cross(up_b);
  N << ref_n, up_n, ref_n.cross(up_n);
  return N * B.transpose();
}

// What one labelled segment gives.
struct SegData {
  const PositionSegment* seg = nullptr;
  size_t b0 = 0;  // first sample of the integration (turns: (t[b0-1], t[end-1]])
  double T_s = 0.0;
  double t_mid_s = 0.0;                                 // the middle of the segment's span
  TriadMean accel, gyro;                                // static
  Eigen::Vector3d theta_raw = Eigen::Vector3d::Zero();  // turn: integrated raw gyro
  double turn_rad = 0.0, sigma_turn_rad = 0.0;          // turn: angle used and its sigma
  std::vector<double> profile_rad;                      // turn: angle turned at each sample
  std::optional<Eigen::Matrix3d> C_n_b;                 // at the start, when known
  Eigen::Vector3d up_before = Eigen::Vector3d::Zero();  // turn: up axis before it (0: unknown)
};

}  // namespace

bool PositionsOptions::IsValid(std::string* why) const {
  if (!(g_mps2 > 9.0 && g_mps2 < 10.5)) {
    if (why) *why = "gravity must be about 9.8 m/s^2";
    return false;
  }
  if (heading_rad && !std::isfinite(*heading_rad)) {
    if (why) *why = "the heading must be finite";
    return false;
  }
  if (!(label_turn_sigma_rad > 0.0) || !(encoder_sigma_rad > 0.0)) {
    if (why) *why = "the turn-angle sigmas must be positive";
    return false;
  }
  return true;
}

Result<PositionsResult> multipos_known_orientations(std::span<const ImuSample> s, std::span<const PositionSegment> segs,
                                                    const PositionsOptions& o, std::span<const double> table_deg) {
  std::string why;
  if (!o.IsValid(&why)) return Error::bad_input(why);
  PositionsResult out;
  const double g = o.g_mps2;
  const double Om = earth::kRate_radps;
  const bool have_lat = o.lat_rad.has_value();
  const double sinL = have_lat ? std::sin(*o.lat_rad) : 0.0, cosL = have_lat ? std::cos(*o.lat_rad) : 0.0;
  const Eigen::Vector3d omega_ie_n(Om * cosL, 0.0, -Om * sinL);  // NED
  if (!have_lat) out.notes.push_back("no latitude: the earth rate is not removed; it widens the gyro sigmas instead");
  const bool encoder = !table_deg.empty() && table_deg.size() == s.size();

  // Pass 1: what each segment gives.
  std::vector<SegData> data;
  for (const PositionSegment& seg : segs) {
    if (seg.end <= seg.begin + 1 || seg.end > s.size()) continue;
    SegData d;
    d.seg = &seg;
    if (seg.kind == PositionSegment::Kind::kStatic) {
      const auto span = s.subspan(seg.begin, seg.end - seg.begin);
      d.accel = triad_mean(span, false);
      d.gyro = triad_mean(span, true);
      d.T_s = s[seg.end - 1].t_s - s[seg.begin].t_s;
      d.T_s *= static_cast<double>(span.size()) / static_cast<double>(span.size() - 1);  // n samples cover n dt
      d.t_mid_s = s[seg.end - 1].t_s - 0.5 * d.T_s;
    } else {
      d.b0 = std::max<size_t>(seg.begin, 1);
      d.T_s = s[seg.end - 1].t_s - s[d.b0 - 1].t_s;
      d.t_mid_s = s[seg.end - 1].t_s - 0.5 * d.T_s;
      std::vector<double> cum;
      double along = 0.0;
      for (size_t k = d.b0; k < seg.end; ++k) {
        const Eigen::Vector3d inc = s[k].omega_b_radps * (s[k].t_s - s[k - 1].t_s);
        d.theta_raw += inc;
        along += inc.dot(seg.turn_axis_b);
        cum.push_back(along);
      }
      d.turn_rad = seg.turn_rad;
      d.sigma_turn_rad = o.label_turn_sigma_rad;
      if (encoder && std::isfinite(table_deg[d.b0 - 1]) && std::isfinite(table_deg[seg.end - 1])) {
        // Unwrapped: the sum of the sample-to-sample changes, each within +-180 deg.
        std::vector<double> enc;
        double turned_deg = 0.0;
        bool finite = true;
        for (size_t k = d.b0; k < seg.end; ++k) {
          const double step = std::remainder(table_deg[k] - table_deg[k - 1], 360.0);
          finite = finite && std::isfinite(step);
          turned_deg += step;
          enc.push_back(turned_deg);
        }
        const double turned = units::deg_to_rad(std::abs(turned_deg));
        if (finite) {
          if (std::abs(turned - std::abs(seg.turn_rad)) >
              std::max(units::deg_to_rad(5.0), 0.05 * std::abs(seg.turn_rad))) {
            return Error::bad_input("turn \"" + seg.label + "\" at t = " + std::to_string(s[seg.begin].t_s) +
                                    " s: the table's encoder turned " + std::to_string(std::abs(turned_deg)) +
                                    " deg, the label says " +
                                    std::to_string(std::abs(units::rad_to_deg(seg.turn_rad))));
          }
          d.turn_rad = std::copysign(turned, seg.turn_rad);
          d.sigma_turn_rad = std::sqrt(2.0) * o.encoder_sigma_rad;
          const double sign = turned_deg * seg.turn_rad < 0.0 ? -1.0 : 1.0;  // table axis against the body axis
          for (double e : enc) d.profile_rad.push_back(sign * units::deg_to_rad(e));
          ++out.turns_from_encoder;
        }
      }
      if (d.profile_rad.empty()) {
        // The gyro's own profile, scaled to the turn angle (only its shape matters).
        for (double c : cum) d.profile_rad.push_back(std::abs(along) > 0.0 ? d.turn_rad * c / along : 0.0);
      }
    }
    data.push_back(std::move(d));
  }

  // The bias drift column, about the record's middle, when the positions
  // can spare a parameter (10 or more): a drift over the record would
  // otherwise pass into the scale factors of positions far apart in time.
  const double t_ref = 0.5 * (s.front().t_s + s.back().t_s);
  size_t statics = 0;
  for (const SegData& d : data) statics += d.seg->kind == PositionSegment::Kind::kStatic;
  const int np = statics >= 10 ? 5 : 4;
  out.drift_fitted = np == 5;
  if (np == 4)
    out.notes.push_back("bias drift not fitted: fewer than 10 positions (its scatter widens the sigmas instead)");

  // The gyro's raw units per rad/s and its rough bias, for the gap test.
  std::vector<double> scales;
  Eigen::Vector3d b_rough = Eigen::Vector3d::Zero();
  size_t n_static = 0;
  for (const SegData& d : data) {
    if (d.seg->kind == PositionSegment::Kind::kTurn) {
      scales.push_back(std::abs(d.theta_raw.dot(d.seg->turn_axis_b) / d.turn_rad));
    } else {
      b_rough += d.gyro.mean;
      ++n_static;
    }
  }
  if (n_static) b_rough /= static_cast<double>(n_static);
  double raw_per_radps = 1.0;
  if (!scales.empty()) {
    std::nth_element(scales.begin(), scales.begin() + static_cast<std::ptrdiff_t>(scales.size() / 2), scales.end());
    raw_per_radps = scales[scales.size() / 2];
  }

  // The orientation chain.
  if (o.heading_rad && have_lat) {
    std::optional<Eigen::Matrix3d> C;
    bool started = false, lost = false;
    size_t prev_end = 0;
    for (SegData& d : data) {
      if (started && C) {
        Eigen::Vector3d gap = Eigen::Vector3d::Zero();
        for (size_t k = std::max<size_t>(prev_end, 1); k < d.seg->begin; ++k)
          gap += (s[k].omega_b_radps - b_rough) * (s[k].t_s - s[k - 1].t_s);
        if (gap.norm() / raw_per_radps > units::deg_to_rad(0.5)) C.reset();
      }
      if (d.seg->kind == PositionSegment::Kind::kStatic) {
        if (!started) {
          C = first_attitude(d.seg->up_b, *o.heading_rad);
          started = true;
        }
        if (C && (C->transpose() * Eigen::Vector3d(0, 0, -1)).dot(d.seg->up_b) < std::cos(units::deg_to_rad(5.0)))
          C.reset();
        d.C_n_b = C;
      } else if (C) {
        d.C_n_b = C;
        C = *C * rot(d.seg->turn_axis_b, d.turn_rad);
      }
      lost = lost || (started && !C);
      out.segments_with_orientation += d.C_n_b.has_value();
      prev_end = d.seg->end;
    }
    if (lost) {
      out.notes.push_back(
          "the orientation chain from the heading broke (an unlabelled motion or a label that disagrees): "
          "later segments use the vertical earth rate only");
    }
  } else if (have_lat) {
    out.notes.push_back(
        "no heading: the horizontal earth rate is unknown and widens the gyro sigmas (give the heading to remove it)");
  }
  {
    Eigen::Vector3d last_up = Eigen::Vector3d::Zero();
    for (SegData& d : data) {
      if (d.seg->kind == PositionSegment::Kind::kStatic) {
        last_up = d.seg->up_b;
      } else {
        d.up_before = last_up;
        if (last_up.norm() > 0.5) last_up = rot(d.seg->turn_axis_b, d.turn_rad).transpose() * last_up;
      }
    }
  }

  // Accelerometers: y_k = K_k . (g up_b) + b_k per static mean.
  std::array<std::vector<Row>, 3> arows;
  std::map<std::string, std::vector<Eigen::Vector3d>> by_face;  // for the six-position closed form
  size_t n_acc = 0;
  for (const SegData& d : data) {
    if (d.seg->kind != PositionSegment::Kind::kStatic) continue;
    ++n_acc;
    by_face[d.seg->label.substr(0, 2)].push_back(d.accel.mean);
    for (int k = 0; k < 3; ++k) {
      Row r;
      r.a << g * d.seg->up_b, 1.0, d.t_mid_s - t_ref;
      r.y = d.accel.mean[k];
      r.var = std::max(1e-300, d.accel.sigma_mean[k] * d.accel.sigma_mean[k]);
      arows[static_cast<size_t>(k)].push_back(r);
    }
  }
  if (n_acc < 5) {
    return Error::bad_input("too few labelled static positions: found " + std::to_string(n_acc) +
                            ", need at least 6 (each axis up and down: +x -x +y -y +z -z)");
  }
  {
    std::array<RowFit, 3> fa;
    bool ok = true;
    for (size_t k = 0; k < 3; ++k) {
      fa[k] = fit_row(arows[k], np);
      ok = ok && fa[k].ok;
      out.accel_extra_sigma_mps2[static_cast<Eigen::Index>(k)] = std::sqrt(fa[k].extra_var);
      if (np == 5 && fa[k].ok) out.accel_drift_mps3[static_cast<Eigen::Index>(k)] = fa[k].p[4];
    }
    if (!ok || !calibration_from_rows(fa, out.accel)) {
      return Error::bad_input(
          "the labelled positions do not determine the accelerometer calibration: record each axis "
          "up and down (+x -x +y -y +z -z)");
    }
  }
  for (const SegData& d : data) {
    if (d.seg->kind != PositionSegment::Kind::kStatic) continue;
    const Eigen::Vector3d r = out.accel.apply(d.accel.mean) - g * d.seg->up_b;
    for (int k = 0; k < 3; ++k) out.accel.residuals.push_back(r[k]);
  }
  set_rms(out.accel);

  // The classic six-position closed form, as a cross-check.
  bool six = true;
  for (const char* f : {"+x", "-x", "+y", "-y", "+z", "-z"}) six = six && by_face.count(f);
  if (six) {
    const auto mean_of = [&](const char* f) {
      Eigen::Vector3d m = Eigen::Vector3d::Zero();
      for (const auto& v : by_face[f]) m += v;
      return Eigen::Vector3d(m / static_cast<double>(by_face[f].size()));
    };
    Eigen::Matrix3d K;
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    const char* up_faces[3] = {"+x", "+y", "+z"};
    const char* down_faces[3] = {"-x", "-y", "-z"};
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d yu = mean_of(up_faces[k]), yd = mean_of(down_faces[k]);
      K.col(k) = (yu - yd) / (2.0 * g);
      b += (yu + yd) / 6.0;
    }
    TriadCalibration c6;
    c6.matrix = K.inverse();
    c6.bias = b;
    c6.fitted = true;
    out.accel_six_position = c6;
  } else {
    out.notes.push_back("six-position closed form skipped: not every face (+x -x +y -y +z -z) is labelled");
  }

  // Gyro white noise per axis from the static means: sigma_mean^2 T = N^2.
  Eigen::Vector3d N2 = Eigen::Vector3d::Zero();
  for (const SegData& d : data) {
    if (d.seg->kind == PositionSegment::Kind::kStatic) N2 += (d.gyro.sigma_mean.array().square() * d.T_s).matrix();
  }
  if (n_static) N2 /= static_cast<double>(n_static);
  out.gyro_arw_radpsqrts = N2.cwiseSqrt() / raw_per_radps;

  // Turn truths: the angle along the axis plus the earth rate integrated
  // over the turn, in body axes (known orientation: exactly; else its
  // vertical part, the rest a variance).
  std::vector<Eigen::Vector3d> theta_true(data.size(), Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector3d> earth_var(data.size(), Eigen::Vector3d::Zero());
  for (size_t i = 0; i < data.size(); ++i) {
    const SegData& d = data[i];
    if (d.seg->kind != PositionSegment::Kind::kTurn) continue;
    const Eigen::Vector3d& axis = d.seg->turn_axis_b;
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    // Unknown heading: the horizontal earth rate is Omega cos L (cos psi h1
    // + sin psi h2) in the start's body axes, h1, h2 spanning its horizontal
    // plane; integrated, u1 and u2; psi uniform gives the covariance
    // (Omega cos L)^2 / 2 (u1 u1^T + u2 u2^T).
    Eigen::Vector3d h1 = Eigen::Vector3d::Zero(), h2 = Eigen::Vector3d::Zero();
    if (d.up_before.norm() > 0.5) {
      h1 = d.up_before.unitOrthogonal();
      h2 = d.up_before.cross(h1);
    }
    Eigen::Vector3d u1 = Eigen::Vector3d::Zero(), u2 = Eigen::Vector3d::Zero();
    double prev = 0.0;
    for (size_t k = d.b0; k < d.seg->end; ++k) {
      const double phi = d.profile_rad[k - d.b0];
      const double dt = s[k].t_s - s[k - 1].t_s;
      const Eigen::Matrix3d R = rot(axis, 0.5 * (phi + prev));  // body(start) <- body(now), mid-sample
      if (d.C_n_b) {
        e += R.transpose() * (d.C_n_b->transpose() * omega_ie_n) * dt;
      } else if (have_lat && d.up_before.norm() > 0.5) {
        e += R.transpose() * (Om * sinL * d.up_before) * dt;
        u1 += R.transpose() * h1 * dt;
        u2 += R.transpose() * h2 * dt;
      }
      prev = phi;
    }
    theta_true[i] = d.turn_rad * axis + e;
    if (!d.C_n_b) {
      if (have_lat && d.up_before.norm() > 0.5) {
        earth_var[i] = Om * Om * cosL * cosL / 2.0 * (u1.cwiseAbs2() + u2.cwiseAbs2());
      } else {  // nothing known: a direction at random, Omega^2 T^2 / 3 per axis (a bound)
        earth_var[i].setConstant(Om * Om * d.T_s * d.T_s / 3.0);
      }
    }
  }

  // The rate-test closed form, as a cross-check of the gyro fit.
  {
    std::array<double, 3> raw_pos{}, raw_neg{}, true_pos{}, true_neg{}, t_pos{}, t_neg{};
    for (size_t i = 0; i < data.size(); ++i) {
      const SegData& d = data[i];
      if (d.seg->kind != PositionSegment::Kind::kTurn) continue;
      Eigen::Index k = 0;
      d.seg->turn_axis_b.cwiseAbs().maxCoeff(&k);
      const auto kk = static_cast<size_t>(k);
      const double theta = theta_true[i][k], raw = d.theta_raw[k];
      if (theta > 0)
        raw_pos[kk] += raw, true_pos[kk] += theta, t_pos[kk] += d.T_s;
      else
        raw_neg[kk] += raw, true_neg[kk] += theta, t_neg[kk] += d.T_s;
    }
    bool both_ways = true;
    for (size_t k = 0; k < 3; ++k) both_ways = both_ways && t_pos[k] > 0 && t_neg[k] > 0;
    if (both_ways) {
      TriadCalibration rt;
      rt.matrix.setZero();
      for (size_t k = 0; k < 3; ++k) {
        const double scale = (raw_pos[k] - raw_neg[k]) / (true_pos[k] - true_neg[k]);  // raw per rad
        rt.matrix(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(k)) = 1.0 / scale;
        rt.bias[static_cast<Eigen::Index>(k)] =
            (raw_pos[k] + raw_neg[k] - scale * (true_pos[k] + true_neg[k])) / (t_pos[k] + t_neg[k]);
      }
      rt.fitted = true;
      out.gyro_rate_test = rt;
    } else {
      out.notes.push_back("rate-test closed form skipped: not every axis is turned both ways");
    }
  }

  // Gyros: per row k, static means (rad/s) and turns (rad), each weighted by
  // its own noise. Two passes: the first weights the turn angle's error and
  // the misalignment's view of the horizontal earth rate with K = scale I,
  // the second with the fitted K.
  size_t turns = 0;
  for (const SegData& d : data) turns += d.seg->kind == PositionSegment::Kind::kTurn;
  if (turns < 3) {
    out.notes.push_back("gyro not fitted: label turns about x, y and z (rot:AXIS:ANGLE_DEG) for the gyro matrix");
  } else {
    Eigen::Matrix3d K = raw_per_radps * Eigen::Matrix3d::Identity();
    std::array<RowFit, 3> fg;
    bool ok = true;
    for (int pass = 0; pass < 2 && ok; ++pass) {
      for (int k = 0; k < 3 && ok; ++k) {
        std::vector<Row> rows;
        for (size_t i = 0; i < data.size(); ++i) {
          const SegData& d = data[i];
          Row r;
          if (d.seg->kind == PositionSegment::Kind::kStatic) {
            r.y = d.gyro.mean[k];
            r.var = d.gyro.sigma_mean[k] * d.gyro.sigma_mean[k];
            if (d.C_n_b) {
              r.a << d.C_n_b->transpose() * omega_ie_n, 1.0, d.t_mid_s - t_ref;
            } else if (have_lat) {
              if (std::abs(d.seg->up_b[k]) < 0.5) continue;  // a horizontal axis: its earth rate is unknown
              r.a << Om * sinL * d.seg->up_b, 1.0, d.t_mid_s - t_ref;
              // The misalignments see the unknown horizontal earth rate.
              double off2 = 0.0;
              for (int j = 0; j < 3; ++j) off2 += j == k ? 0.0 : K(k, j) * K(k, j);
              r.var += off2 * Om * Om * cosL * cosL / 2.0;
            } else {
              r.a << 0.0, 0.0, 0.0, 1.0, d.t_mid_s - t_ref;
              r.var += K.row(k).squaredNorm() * Om * Om / 3.0;
            }
            r.extra_coef = 1.0;
          } else {
            r.y = d.theta_raw[k];
            r.a << theta_true[i], d.T_s, d.T_s * (d.t_mid_s - t_ref);
            const double Kax = K.row(k).dot(d.seg->turn_axis_b);
            r.var = N2[k] * d.T_s + Kax * Kax * d.sigma_turn_rad * d.sigma_turn_rad;
            for (int j = 0; j < 3; ++j) r.var += K(k, j) * K(k, j) * earth_var[i][j];
            r.extra_coef = d.T_s * d.T_s;
          }
          r.var = std::max(r.var, 1e-300);
          rows.push_back(r);
        }
        fg[static_cast<size_t>(k)] = fit_row(rows, np);
        ok = fg[static_cast<size_t>(k)].ok;
      }
      if (ok) {
        for (int k = 0; k < 3; ++k) K.row(k) = fg[static_cast<size_t>(k)].p.head<3>().transpose();
      }
    }
    if (!ok || !calibration_from_rows(fg, out.gyro)) {
      out.gyro = TriadCalibration{};
      out.notes.push_back("gyro not fitted: the turns and positions do not determine it (turn about x, y and z)");
    } else {
      for (int k = 0; k < 3; ++k) {
        out.gyro_extra_sigma_radps[k] = std::sqrt(fg[static_cast<size_t>(k)].extra_var) / raw_per_radps;
        if (np == 5) out.gyro_drift_radps2[k] = fg[static_cast<size_t>(k)].p[4];
      }
      for (size_t i = 0; i < data.size(); ++i) {
        if (data[i].seg->kind != PositionSegment::Kind::kTurn) continue;
        const Eigen::Vector3d r = out.gyro.matrix * (data[i].theta_raw - out.gyro.bias * data[i].T_s) - theta_true[i];
        for (int k = 0; k < 3; ++k) out.gyro.residuals.push_back(r[k]);
      }
      set_rms(out.gyro);
    }
  }

  // Per-segment residuals.
  for (size_t i = 0; i < data.size(); ++i) {
    const SegData& d = data[i];
    SegmentResidual r;
    r.label = d.seg->label;
    r.t_begin_s = s[d.seg->begin].t_s;
    r.t_end_s = s[d.seg->end - 1].t_s;
    if (d.seg->kind == PositionSegment::Kind::kStatic) {
      r.residual = out.accel.apply(d.accel.mean) - g * d.seg->up_b;
    } else if (out.gyro.fitted) {
      r.residual = out.gyro.matrix * (d.theta_raw - out.gyro.bias * d.T_s) - theta_true[i];
    }
    out.segments.push_back(r);
  }
  return out;
}

}  // namespace ratebench::estimation
