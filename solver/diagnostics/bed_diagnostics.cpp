#include "diagnostics/bed_diagnostics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "common/number_format.hpp"

namespace drumcal {
namespace {

constexpr double kRadToDeg = 180.0 / kPi;

std::string fmt(double v) { return format_significant(v, 4); }

double sign_of(double omega) { return omega < 0 ? -1.0 : 1.0; }

/// A point strictly inside the wall polygon on the ray through x (interpolate() is NaN outside).
Eigen::Vector2d inside_wall(const DrumMesh& mesh, const Eigen::Vector2d& x) {
  const double r_in = mesh.radius() * std::cos(0.5 * mesh.dtheta()) * (1.0 - 1e-9);
  const double r = x.norm();
  return r > r_in ? Eigen::Vector2d(x * (r_in / r)) : x;
}

/// Field with NaN replaced by 0 where alpha is 0 (empty cells of a PEPT or DEM field), times alpha.
Eigen::VectorXd alpha_weighted(const Eigen::VectorXd& alpha, const Eigen::VectorXd& u) {
  Eigen::VectorXd w(alpha.size());
  for (Eigen::Index c = 0; c < alpha.size(); ++c) {
    const double a = alpha[c];
    w[c] = (a > 0 && std::isfinite(u[c])) ? a * u[c] : 0.0;
  }
  return w;
}

/// Samples alpha and the alpha-weighted velocity on the profile line at distance r.
struct LineSampler {
  const DrumMesh& mesh;
  const Eigen::VectorXd& alpha;
  Eigen::VectorXd aux, auy;
  Eigen::Vector2d e, t;
  LineSampler(const DrumMesh& m, const Eigen::VectorXd& a, const Eigen::VectorXd& ux,
              const Eigen::VectorXd& uy, const Eigen::Vector2d& e_in, const Eigen::Vector2d& t_in)
      : mesh(m), alpha(a), aux(alpha_weighted(a, ux)), auy(alpha_weighted(a, uy)), e(e_in), t(t_in) {}
  Eigen::Vector2d point(double r) const { return inside_wall(mesh, r * e); }
  double alpha_at(double r) const { return mesh.interpolate(alpha, point(r)); }
  /// u_t, or NaN where there are no solids to carry a velocity.
  double ut_at(double r) const {
    const Eigen::Vector2d p = point(r);
    const double a = mesh.interpolate(alpha, p);
    if (!(a > 1e-12)) return std::numeric_limits<double>::quiet_NaN();
    const double vx = mesh.interpolate(aux, p) / a, vy = mesh.interpolate(auy, p) / a;
    return vx * t.x() + vy * t.y();
  }
};

std::string check_fields(const DrumMesh& mesh, const Eigen::VectorXd& alpha) {
  if (alpha.size() != mesh.num_cells())
    return "alpha_s has " + std::to_string(alpha.size()) + " values for " +
           std::to_string(mesh.num_cells()) + " cells";
  for (Eigen::Index c = 0; c < alpha.size(); ++c)
    if (!std::isfinite(alpha[c])) return "alpha_s is not finite in cell " + std::to_string(c);
  return "";
}

double polyline_length(const std::vector<Eigen::Vector2d>& p) {
  double L = 0;
  for (size_t i = 1; i < p.size(); ++i) L += (p[i] - p[i - 1]).norm();
  return L;
}

}  // namespace

void profile_axes(double omega, double a, Eigen::Vector2d& e, Eigen::Vector2d& t) {
  const double s = sign_of(omega);
  e = Eigen::Vector2d(s * std::sin(a), -std::cos(a));
  t = Eigen::Vector2d(s * std::cos(a), std::sin(a));
}

LatticeField resample_on_lattice(const DrumMesh& mesh, const Eigen::VectorXd& field, double h,
                                 double r_max) {
  LatticeField f;
  f.h = h;
  const int n = static_cast<int>(std::ceil(2.0 * r_max / h)) + 3;
  f.nx = f.ny = n;
  f.x0 = f.y0 = -0.5 * (n - 1) * h;
  f.v.assign(static_cast<size_t>(n) * n, std::numeric_limits<double>::quiet_NaN());
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d x(f.x0 + i * h, f.y0 + j * h);
      if (x.norm() <= r_max) f.v[static_cast<size_t>(j) * n + i] = mesh.interpolate(field, x);
    }
  return f;
}

double lattice_spacing(double radius, const DiagnosticsOptions& opt) {
  return opt.resample_spacing_m > 0 ? opt.resample_spacing_m : radius / 160.0;
}

LatticeResampler::LatticeResampler(const DrumMesh& mesh, double h, double r_max) {
  // The same lattice as resample_on_lattice, point for point.
  LatticeField& f = shape_;
  f.h = h;
  const int n = static_cast<int>(std::ceil(2.0 * r_max / h)) + 3;
  f.nx = f.ny = n;
  f.x0 = f.y0 = -0.5 * (n - 1) * h;
  f.v.assign(static_cast<size_t>(n) * n, std::numeric_limits<double>::quiet_NaN());
  start_.push_back(0);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d x(f.x0 + i * h, f.y0 + j * h);
      if (!(x.norm() <= r_max)) continue;
      const auto w = mesh.interpolation_weights(x);
      if (w.empty()) continue;  // outside the wall polygon: NaN, as interpolate()
      point_.push_back(j * n + i);
      weight_.insert(weight_.end(), w.begin(), w.end());
      start_.push_back(static_cast<int>(weight_.size()));
    }
}

LatticeField LatticeResampler::apply(const Eigen::VectorXd& field) const {
  LatticeField f = shape_;
  for (size_t k = 0; k < point_.size(); ++k) {
    double v = 0;
    for (int q = start_[k]; q < start_[k + 1]; ++q) v += weight_[q].second * field[weight_[q].first];
    f.v[static_cast<size_t>(point_[k])] = v;
  }
  return f;
}

std::vector<std::vector<Eigen::Vector2d>> contour_lattice(const LatticeField& f, double level) {
  // Marching squares (Lorensen & Cline's 2-D case). A crossing point lives on a lattice edge;
  // edge ids: horizontal edge (i,j)-(i+1,j) -> 2 (j nx + i), vertical (i,j)-(i,j+1) -> +1.
  // Each edge is shared by at most two squares, so each crossing has at most two segments and
  // the segments chain into polylines by walking edge to edge. Saddles are resolved with the
  // square's centre value (the average of its corners).
  const int nx = f.nx, ny = f.ny;
  auto node = [&](int i, int j) { return f.at(i, j); };
  auto hid = [&](int i, int j) { return 2L * (static_cast<long>(j) * nx + i); };
  auto vid = [&](int i, int j) { return 2L * (static_cast<long>(j) * nx + i) + 1; };
  std::unordered_map<long, Eigen::Vector2d> point;
  std::unordered_map<long, std::vector<int>> edge_segs;
  std::vector<std::pair<long, long>> segs;
  auto crossing = [&](long id, int i0, int j0, int i1, int j1) {
    if (point.count(id)) return;
    const double a = node(i0, j0), b = node(i1, j1);
    const double w = (level - a) / (b - a);
    const Eigen::Vector2d p0(f.x0 + i0 * f.h, f.y0 + j0 * f.h), p1(f.x0 + i1 * f.h, f.y0 + j1 * f.h);
    point[id] = (1 - w) * p0 + w * p1;
  };
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const double v0 = node(i, j), v1 = node(i + 1, j), v2 = node(i + 1, j + 1), v3 = node(i, j + 1);
      if (!std::isfinite(v0) || !std::isfinite(v1) || !std::isfinite(v2) || !std::isfinite(v3))
        continue;
      const bool b0 = v0 >= level, b1 = v1 >= level, b2 = v2 >= level, b3 = v3 >= level;
      const int code = b0 | (b1 << 1) | (b2 << 2) | (b3 << 3);
      if (code == 0 || code == 15) continue;
      const long e0 = hid(i, j), e1 = vid(i + 1, j), e2 = hid(i, j + 1), e3 = vid(i, j);
      if (b0 != b1) crossing(e0, i, j, i + 1, j);
      if (b1 != b2) crossing(e1, i + 1, j, i + 1, j + 1);
      if (b3 != b2) crossing(e2, i, j + 1, i + 1, j + 1);
      if (b0 != b3) crossing(e3, i, j, i, j + 1);
      auto add = [&](long a, long b) {
        const int s = static_cast<int>(segs.size());
        segs.emplace_back(a, b);
        edge_segs[a].push_back(s);
        edge_segs[b].push_back(s);
      };
      std::vector<long> cut;
      if (b0 != b1) cut.push_back(e0);
      if (b1 != b2) cut.push_back(e1);
      if (b3 != b2) cut.push_back(e2);
      if (b0 != b3) cut.push_back(e3);
      if (cut.size() == 2) {
        add(cut[0], cut[1]);
      } else {  // saddle: corners 0,2 on one side, 1,3 on the other
        const bool centre_high = 0.25 * (v0 + v1 + v2 + v3) >= level;
        // Segments cut off the corners that are NOT connected through the centre.
        const bool cut_corners_1_3 = (b0 == centre_high);
        if (cut_corners_1_3) {
          add(e0, e1);  // around corner 1
          add(e2, e3);  // around corner 3
        } else {
          add(e3, e0);  // around corner 0
          add(e1, e2);  // around corner 2
        }
      }
    }
  // Chain segments: open chains first (from an end of degree 1), then closed loops.
  std::vector<char> used(segs.size(), 0);
  std::vector<std::vector<Eigen::Vector2d>> lines;
  auto walk = [&](long start, int first_seg) {
    std::vector<Eigen::Vector2d> line{point[start]};
    long cur = start;
    int s = first_seg;
    while (s >= 0 && !used[s]) {
      used[s] = 1;
      const long next = segs[s].first == cur ? segs[s].second : segs[s].first;
      line.push_back(point[next]);
      cur = next;
      s = -1;
      for (int cand : edge_segs[cur])
        if (!used[cand]) { s = cand; break; }
    }
    lines.push_back(std::move(line));
  };
  // Deterministic order: iterate segments in creation order.
  for (size_t k = 0; k < segs.size(); ++k) {
    if (used[k]) continue;
    for (long end : {segs[k].first, segs[k].second})
      if (edge_segs[end].size() == 1) { walk(end, static_cast<int>(k)); break; }
  }
  for (size_t k = 0; k < segs.size(); ++k)
    if (!used[k]) walk(segs[k].first, static_cast<int>(k));
  return lines;
}

// Over 120 lines: the freeboard region, its iso-line and the straight-line fit are one measurement on one lattice.
SurfaceFit fit_surface(const LatticeField& alpha, double level, double omega, double radius,
                       const DiagnosticsSpec& spec, const DiagnosticsOptions& opt) {
  SurfaceFit fit;
  fit.level = level;
  double vmin = std::numeric_limits<double>::infinity(), vmax = -vmin;
  for (double v : alpha.v)
    if (std::isfinite(v)) { vmin = std::min(vmin, v); vmax = std::max(vmax, v); }
  if (!(vmax >= level)) {
    fit.reason = "no alpha_s = " + fmt(level) + " iso-line: alpha_s < " + fmt(level) +
                 " everywhere (max " + fmt(vmax) + "): the drum is empty";
    return fit;
  }
  if (!(vmin < level)) {
    fit.reason = "no alpha_s = " + fmt(level) + " iso-line: alpha_s >= " + fmt(level) +
                 " everywhere (min " + fmt(vmin) + "): the drum is full";
    return fit;
  }
  // The freeboard: the 4-connected region of lattice nodes with alpha < level that contains
  // the top of the drum (nodes in the top tenth of the disc). Nodes below the level that are NOT
  // connected to it (holes in the bed: an unsampled core of a PEPT occupancy field, noise) are
  // raised to the level, so the contour at `level` is exactly the boundary of the freeboard: the
  // free-surface iso-line itself is unchanged (its crossings lie on edges between a freeboard
  // node and an original bed node) and holes inside the bed produce no contour.
  LatticeField lat = alpha;
  {
    const int nx = lat.nx, ny = lat.ny;
    std::vector<char> free(lat.v.size(), 0);
    std::vector<int> stack;
    double y_top = -1e300;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        if (std::isfinite(lat.at(i, j))) y_top = std::max(y_top, lat.y0 + j * lat.h);
    const double y_seed = y_top - 0.1 * radius;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const double v = lat.at(i, j);
        if (std::isfinite(v) && v < level && lat.y0 + j * lat.h >= y_seed) {
          const int k = j * nx + i;
          free[k] = 1;
          stack.push_back(k);
        }
      }
    if (stack.empty()) {
      fit.reason = "no alpha_s < " + fmt(level) +
                   " at the top of the drum: no freeboard (full drum or centrifuging bed)";
      return fit;
    }
    while (!stack.empty()) {
      const int k = stack.back();
      stack.pop_back();
      const int i = k % nx, j = k / nx;
      const int nb[4][2] = {{i + 1, j}, {i - 1, j}, {i, j + 1}, {i, j - 1}};
      for (const auto& q : nb) {
        if (q[0] < 0 || q[0] >= nx || q[1] < 0 || q[1] >= ny) continue;
        const int kk = q[1] * nx + q[0];
        const double v = lat.v[kk];
        if (!free[kk] && std::isfinite(v) && v < level) {
          free[kk] = 1;
          stack.push_back(kk);
        }
      }
    }
    for (size_t k = 0; k < lat.v.size(); ++k)
      if (std::isfinite(lat.v[k]) && lat.v[k] < level && !free[k]) lat.v[k] = level;
  }
  const auto lines = contour_lattice(lat, level);
  const std::vector<Eigen::Vector2d>* best = nullptr;
  double best_len = 0;
  int n_closed = 0;
  for (const auto& l : lines) {
    const bool closed = l.size() > 2 && (l.front() - l.back()).norm() < 1e-12;
    if (closed) { ++n_closed; continue; }
    const double len = polyline_length(l);
    if (len > best_len) { best_len = len; best = &l; }
  }
  if (!best) {
    fit.reason = "no open alpha_s = " + fmt(level) + " iso-line reaching the wall region (" +
                 std::to_string(n_closed) +
                 " closed contours only): no free surface (centrifuging bed or islands)";
    return fit;
  }
  std::vector<Eigen::Vector2d> iso = *best;
  const double s = sign_of(omega);
  if (s * iso.front().x() > s * iso.back().x()) std::reverse(iso.begin(), iso.end());
  fit.isoline = iso;
  fit.chord_first = iso.front();
  fit.chord_last = iso.back();
  const Eigen::Vector2d chord = fit.chord_last - fit.chord_first;
  fit.chord_length_m = chord.norm();
  if (fit.chord_length_m < opt.min_chord_over_R * radius) {
    fit.reason = "the alpha_s = " + fmt(level) + " iso-line's chord is " +
                 fmt(fit.chord_length_m * 1e3) + " mm, shorter than " +
                 fmt(opt.min_chord_over_R) + " R: no free surface across the drum";
    return fit;
  }
  // The fitted part: the iso-line clipped to the middle fit_fraction of the chord, each piece
  // weighted by its length. Its first and second moments are integrated exactly along the
  // clipped segments, so the line (and the angle) is a continuous, piecewise-smooth function of
  // the field: a sampled polyline would jump whenever a sample crossed the window's ends.
  const Eigen::Vector2d tc = chord / fit.chord_length_m;
  const double lo = 0.5 * (1.0 - spec.fit_fraction), hi = 0.5 * (1.0 + spec.fit_fraction);
  auto chord_coordinate = [&](const Eigen::Vector2d& p) { return (p - fit.chord_first).dot(tc) / fit.chord_length_m; };
  double length = 0;
  Eigen::Vector2d first_moment(0, 0);
  Eigen::Matrix2d second_moment = Eigen::Matrix2d::Zero();
  for (size_t i = 1; i < iso.size(); ++i) {
    const Eigen::Vector2d a = iso[i - 1], b = iso[i];
    const double ua = chord_coordinate(a), ub = chord_coordinate(b);
    // Parameter interval [t0, t1] of a + t (b - a) with lo <= u <= hi.
    double t0 = 0, t1 = 1;
    if (ub != ua) {
      const double tl = (lo - ua) / (ub - ua), th = (hi - ua) / (ub - ua);
      t0 = std::max(0.0, std::min(tl, th));
      t1 = std::min(1.0, std::max(tl, th));
    } else if (ua < lo || ua > hi) {
      continue;
    }
    if (t1 <= t0) continue;
    const Eigen::Vector2d A = a + t0 * (b - a), B = a + t1 * (b - a);
    const double l = (B - A).norm();
    if (l <= 0) continue;
    length += l;
    first_moment += 0.5 * l * (A + B);
    second_moment += l * ((A * A.transpose() + B * B.transpose()) / 3.0 + (A * B.transpose() + B * A.transpose()) / 6.0);
    if (fit.fitted_points.empty() || (fit.fitted_points.back() - A).norm() > 0) fit.fitted_points.push_back(A);
    fit.fitted_points.push_back(B);
  }
  if (!(length > 0) || fit.fitted_points.size() < 3) {
    fit.reason = "fewer than 3 iso-line points in the middle " + fmt(spec.fit_fraction) +
                 " of the chord (the iso-line folds back)";
    return fit;
  }
  const Eigen::Vector2d mean = first_moment / length;
  // Orthogonal (total) least squares: the line through the centroid along the principal axis
  // of the (length-weighted) scatter matrix (Pearson 1901).
  const Eigen::Matrix2d C = second_moment - length * mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(C);
  Eigen::Vector2d d = es.eigenvectors().col(1);  // largest eigenvalue (sorted ascending)
  if (d.x() < 0) d = -d;
  fit.line_point = mean;
  fit.line_direction = d.normalized();
  fit.rms_residual_m = std::sqrt(std::max(0.0, es.eigenvalues()(0)) / length);
  fit.angle_deg = std::atan2(s * fit.line_direction.y(), fit.line_direction.x()) * kRadToDeg;
  fit.ok = true;
  return fit;
}

SurfaceFit angle_of_repose(const DrumMesh& mesh, const Eigen::VectorXd& alpha, double omega,
                           double level, const DiagnosticsSpec& spec,
                           const DiagnosticsOptions& opt) {
  const std::string bad = check_fields(mesh, alpha);
  if (!bad.empty()) {
    SurfaceFit f;
    f.level = level;
    f.reason = bad;
    return f;
  }
  const double r_max = mesh.radius() - opt.wall_margin_m;
  const LatticeField lat =
      resample_on_lattice(mesh, alpha, lattice_spacing(mesh.radius(), opt), r_max);
  return fit_surface(lat, level, omega, mesh.radius(), spec, opt);
}

std::vector<ProfilePoint> velocity_profile(const DrumMesh& mesh, const Eigen::VectorXd& alpha,
                                           const Eigen::VectorXd& ux, const Eigen::VectorXd& uy,
                                           double omega, const DiagnosticsSpec& spec,
                                           const DiagnosticsOptions& opt) {
  Eigen::Vector2d e, t;
  profile_axes(omega, spec.profile_angle_rad, e, t);
  const LineSampler line(mesh, alpha, ux, uy, e, t);
  std::vector<ProfilePoint> out;
  const int n = std::max(2, spec.profile_points);
  const double R = mesh.radius();
  for (int k = 0; k < n; ++k) {
    ProfilePoint p;
    p.r_over_R = static_cast<double>(k) / (n - 1);
    p.r_m = p.r_over_R * R;
    p.x = p.r_m * e;
    p.alpha = line.alpha_at(p.r_m);
    if (!std::isfinite(p.alpha)) p.alpha = 0.0;
    p.in_bed = p.alpha >= spec.iso_level;
    const double u = line.ut_at(p.r_m);
    p.valid = p.alpha >= opt.profile_min_alpha && std::isfinite(u);
    p.u_t = p.valid ? u : 0.0;
    out.push_back(p);
  }
  return out;
}

ActiveLayer active_layer(const DrumMesh& mesh, const Eigen::VectorXd& alpha,
                         const Eigen::VectorXd& ux, const Eigen::VectorXd& uy, double omega,
                         const DiagnosticsSpec& spec, const DiagnosticsOptions& opt) {
  ActiveLayer al;
  const std::string bad = check_fields(mesh, alpha);
  if (!bad.empty()) { al.reason = bad; return al; }
  Eigen::Vector2d e, t;
  profile_axes(omega, spec.profile_angle_rad, e, t);
  const LineSampler line(mesh, alpha, ux, uy, e, t);
  const double R = mesh.radius();
  const double dr = opt.active_layer_step_m > 0 ? opt.active_layer_step_m : R / 2000.0;
  const int n = static_cast<int>(std::ceil(R / dr));
  const double L = spec.iso_level;
  // 1. r_surface: alpha first reaches L going outward (linear root between two steps).
  double a_prev = line.alpha_at(0.0);
  int i_surf = -1;
  if (a_prev >= L) {
    al.r_surface_m = 0.0;
    i_surf = 0;
  } else {
    for (int i = 1; i <= n; ++i) {
      const double r = std::min(R, i * dr);
      const double a = line.alpha_at(r);
      if (a >= L) {
        const double r0 = (i - 1) * dr;
        al.r_surface_m = r0 + (r - r0) * (L - a_prev) / (a - a_prev);
        i_surf = i;
        break;
      }
      a_prev = a;
    }
  }
  if (i_surf < 0) {
    al.reason = "the " + fmt(spec.profile_angle_rad * kRadToDeg) +
                "-degree line never reaches alpha_s = " + fmt(L) + ": no bed on the profile line";
    return al;
  }
  al.surface_found = true;
  const double u_s = line.ut_at(al.r_surface_m);
  al.u_surface_m_s = std::isfinite(u_s) ? u_s : 0.0;
  // 2. r_zero: first negative-to-positive sign change of u_t beyond r_surface.
  double r_prev = al.r_surface_m, u_prev = u_s;
  double u_min = std::isfinite(u_s) ? u_s : 0.0;
  for (int i = i_surf; i <= n; ++i) {
    const double r = std::min(R, i * dr);
    if (r <= r_prev) continue;
    const double u = line.ut_at(r);
    // No solids here (an unsampled region of a PEPT field): keep the last finite value, so a
    // sign change across the gap is found by linear interpolation over it.
    if (!std::isfinite(u)) continue;
    if (std::isfinite(u_prev) && u_prev < 0 && u >= 0) {
      al.r_zero_m = r_prev + (r - r_prev) * (-u_prev) / (u - u_prev);
      al.thickness_m = al.r_zero_m - al.r_surface_m;
      al.u_min_m_s = u_min;
      al.ok = true;
      return al;
    }
    u_min = std::min(u_min, u);
    r_prev = r;
    u_prev = u;
  }
  al.u_min_m_s = u_min;
  al.reason = "u_t has no negative-to-positive sign change between the surface (r = " +
              fmt(al.r_surface_m * 1e3) + " mm) and the wall: no active layer (min u_t " +
              fmt(u_min) + " m/s)";
  return al;
}

BedDiagnostics compute_bed_diagnostics(const DrumMesh& mesh, const Eigen::VectorXd& alpha,
                                       const Eigen::VectorXd& ux, const Eigen::VectorXd& uy,
                                       double omega, const DiagnosticsSpec& spec,
                                       const DiagnosticsOptions& opt) {
  BedDiagnostics d;
  d.omega = omega;
  profile_axes(omega, spec.profile_angle_rad, d.profile_direction, d.profile_tangent);
  std::string bad = check_fields(mesh, alpha);
  if (bad.empty() && (ux.size() != alpha.size() || uy.size() != alpha.size()))
    bad = "velocity fields have " + std::to_string(ux.size()) + "/" + std::to_string(uy.size()) +
          " values for " + std::to_string(alpha.size()) + " cells";
  if (!bad.empty()) {
    d.reason = bad;
    d.surface.reason = bad;
    d.active_layer.reason = bad;
    return d;
  }
  const double r_max = mesh.radius() - opt.wall_margin_m;
  const LatticeField lat =
      resample_on_lattice(mesh, alpha, lattice_spacing(mesh.radius(), opt), r_max);
  d.surface = fit_surface(lat, spec.iso_level, omega, mesh.radius(), spec, opt);
  for (double lv : opt.extra_levels)
    d.extra_levels.push_back(fit_surface(lat, lv, omega, mesh.radius(), spec, opt));
  d.profile = velocity_profile(mesh, alpha, ux, uy, omega, spec, opt);
  d.active_layer = active_layer(mesh, alpha, ux, uy, omega, spec, opt);
  d.ok = d.surface.ok && d.active_layer.ok;
  if (!d.surface.ok) d.reason = "angle of repose: " + d.surface.reason;
  else if (!d.active_layer.ok) d.reason = "active layer: " + d.active_layer.reason;
  return d;
}

RevolutionAngleTracker::RevolutionAngleTracker(const DrumMesh& mesh, double omega,
                                               const DiagnosticsSpec& spec,
                                               const DiagnosticsOptions& opt)
    : mesh_(mesh), omega_(omega),
      period_(omega != 0 ? 2.0 * kPi / std::abs(omega) : std::numeric_limits<double>::infinity()),
      spec_(spec), opt_(opt), sum_(Eigen::VectorXd::Zero(mesh.num_cells())) {}

void RevolutionAngleTracker::add(const Eigen::VectorXd& alpha, double t, double dt) {
  while (dt > 0) {
    const double end = (index_ + 1) * period_;
    if (t + dt >= end - 1e-9 * period_) {
      const double part = std::max(0.0, end - t);
      sum_ += part * alpha;
      weight_ += part;
      close_revolution();
      t = end;
      dt -= part;
      if (dt <= 1e-12 * period_) break;
    } else {
      sum_ += dt * alpha;
      weight_ += dt;
      break;
    }
  }
}

void RevolutionAngleTracker::close_revolution() {
  if (weight_ > 0) {
    fits_.push_back(angle_of_repose(mesh_, sum_ / weight_, omega_, spec_.iso_level, spec_, opt_));
  } else {
    SurfaceFit f;
    f.reason = "no data in revolution " + std::to_string(index_ + 1);
    fits_.push_back(f);
  }
  sum_.setZero();
  weight_ = 0;
  ++index_;
}

std::vector<double> RevolutionAngleTracker::angles_deg() const {
  std::vector<double> a;
  for (const auto& f : fits_) a.push_back(f.ok ? f.angle_deg : 0.0);
  return a;
}

}  // namespace drumcal
