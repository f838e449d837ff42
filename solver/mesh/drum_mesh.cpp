#include "mesh/drum_mesh.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace drumcal {
namespace {
constexpr double kTwoPi = 6.28318530717958647692;

Eigen::Vector2d polar(double r, double th) { return {r * std::cos(th), r * std::sin(th)}; }

/// Area and centroid of a simple polygon (shoelace).
void polygon_area_centroid(const std::vector<Eigen::Vector2d>& v, double& area, Eigen::Vector2d& c) {
  double a = 0;
  Eigen::Vector2d s(0, 0);
  for (size_t i = 0; i < v.size(); ++i) {
    const auto& p = v[i];
    const auto& q = v[(i + 1) % v.size()];
    const double cr = p.x() * q.y() - q.x() * p.y();
    a += cr;
    s += (p + q) * cr;
  }
  area = 0.5 * a;
  c = s / (3.0 * a);
}
}  // namespace

DrumMesh DrumMesh::build(double radius, double cell_size) {
  if (!(radius > 0) || !(cell_size > 0) || cell_size > radius)
    throw std::invalid_argument("DrumMesh: need 0 < cell_size <= radius");
  int n_theta = static_cast<int>(std::ceil(kTwoPi * radius / cell_size / 4.0)) * 4;
  n_theta = std::max(n_theta, 16);
  const double r_c = 0.5 * cell_size;
  const int n_r = std::max(2, static_cast<int>(std::lround((radius - r_c) / cell_size)));
  return build(radius, n_r, n_theta, r_c);
}

DrumMesh DrumMesh::build(double radius, int n_r, int n_theta, double centre_radius) {
  if (n_r < 1 || n_theta < 8 || !(centre_radius > 0) || centre_radius >= radius)
    throw std::invalid_argument("DrumMesh: need n_r >= 1, n_theta >= 8, 0 < r_c < R");
  DrumMesh m;
  m.radius_ = radius;
  m.n_r_ = n_r;
  m.n_theta_ = n_theta;
  m.r_c_ = centre_radius;
  m.dtheta_ = kTwoPi / n_theta;
  m.ring_r_.resize(n_r + 1);
  for (int j = 0; j <= n_r; ++j) m.ring_r_[j] = centre_radius + (radius - centre_radius) * j / n_r;

  const int nc = 1 + n_r * n_theta;
  m.centroid_.resize(nc);
  m.area_.resize(nc);
  m.cell_faces_.assign(nc, {});
  m.ring_centroid_r_.resize(n_r);
  for (int c = 0; c < nc; ++c) polygon_area_centroid(m.vertices(c), m.area_[c], m.centroid_[c]);
  m.centroid_[0] = Eigen::Vector2d::Zero();  // exact by symmetry (removes round-off)
  for (int j = 0; j < n_r; ++j) m.ring_centroid_r_[j] = m.centroid_[m.cell(j, 0)].norm();
  // Put every centroid exactly on its sector bisector at the ring's centroid radius.
  for (int j = 0; j < n_r; ++j)
    for (int i = 0; i < n_theta; ++i)
      m.centroid_[m.cell(j, i)] = polar(m.ring_centroid_r_[j], (i + 0.5) * m.dtheta_);

  auto add_face = [&](int owner, int nb, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    Face f;
    f.owner = owner;
    f.neighbour = nb;
    f.centre = 0.5 * (a + b);
    f.length = (b - a).norm();
    Eigen::Vector2d t = (b - a) / f.length;
    f.normal = Eigen::Vector2d(t.y(), -t.x());
    const Eigen::Vector2d& xo = m.centroid_[owner];
    if (nb >= 0) {
      if (f.normal.dot(m.centroid_[nb] - xo) < 0) f.normal = -f.normal;
      f.dist = (m.centroid_[nb] - xo).norm();
      // Weight of the owner: distance of the face from the neighbour along the normal.
      const double dn = (m.centroid_[nb] - f.centre).dot(f.normal);
      const double dp = (f.centre - xo).dot(f.normal);
      f.weight = dn / (dn + dp);
    } else {
      if (f.normal.dot(f.centre - xo) < 0) f.normal = -f.normal;
      f.dist = (f.centre - xo).dot(f.normal);
      f.weight = 1.0;
    }
    const int id = static_cast<int>(m.faces_.size());
    m.faces_.push_back(f);
    m.cell_faces_[owner].push_back(id);
    if (nb >= 0) m.cell_faces_[nb].push_back(id);
    else m.wall_faces_.push_back(id);
  };

  for (int j = 0; j < n_r; ++j) {
    const double r0 = m.ring_r_[j], r1 = m.ring_r_[j + 1];
    for (int i = 0; i < n_theta; ++i) {
      const double t0 = i * m.dtheta_, t1 = (i + 1) * m.dtheta_;
      const int c = m.cell(j, i);
      // inner face (towards the centre cell or the previous ring)
      const int inner = (j == 0) ? 0 : m.cell(j - 1, i);
      add_face(inner, c, polar(r0, t0), polar(r0, t1));
      // face with the next sector (counter-clockwise)
      add_face(c, m.cell(j, i + 1), polar(r0, t1), polar(r1, t1));
      if (j == n_r - 1) add_face(c, -1, polar(r1, t0), polar(r1, t1));
    }
  }
  return m;
}

double DrumMesh::total_area() const {
  double a = 0;
  for (double x : area_) a += x;
  return a;
}

int DrumMesh::cell(int ring, int sector) const {
  const int s = ((sector % n_theta_) + n_theta_) % n_theta_;
  return 1 + ring * n_theta_ + s;
}

std::vector<Eigen::Vector2d> DrumMesh::vertices(int c) const {
  std::vector<Eigen::Vector2d> v;
  if (c == 0) {
    for (int i = 0; i < n_theta_; ++i) v.push_back(polar(r_c_, i * dtheta_));
    return v;
  }
  const int j = ring_of(c), i = sector_of(c);
  const double r0 = ring_r_[j], r1 = ring_r_[j + 1], t0 = i * dtheta_, t1 = (i + 1) * dtheta_;
  return {polar(r0, t0), polar(r1, t0), polar(r1, t1), polar(r0, t1)};
}

std::vector<int> DrumMesh::neighbours(int c) const {
  std::vector<int> n;
  for (int f : cell_faces_[c]) {
    const Face& fc = faces_[f];
    if (fc.neighbour < 0) continue;
    n.push_back(fc.owner == c ? fc.neighbour : fc.owner);
  }
  return n;
}

int DrumMesh::locate(const Eigen::Vector2d& x) const {
  const double r = x.norm();
  double th = std::atan2(x.y(), x.x());
  if (th < 0) th += kTwoPi;
  int i = std::min(n_theta_ - 1, static_cast<int>(th / dtheta_));
  const double tm = (i + 0.5) * dtheta_;
  // Radial position projected on the sector bisector (cells are trapezoids, not annular sectors).
  const double rp = r * std::cos(th - tm) / std::cos(0.5 * dtheta_);
  const double rb = r * std::cos(th - tm);  // distance along the bisector
  if (rb > ring_r_[n_r_] * std::cos(0.5 * dtheta_) + 1e-15) return -1;
  (void)rp;
  // Ring boundaries are chords at distance r_j cos(dtheta/2) from the centre along the bisector.
  const double ch = std::cos(0.5 * dtheta_);
  if (rb < ring_r_[0] * ch) return 0;
  for (int j = 0; j < n_r_; ++j)
    if (rb < ring_r_[j + 1] * ch) return cell(j, i);
  return cell(n_r_ - 1, i);
}

DrumMesh::InterpolationStencil DrumMesh::interpolation_stencil(const Eigen::Vector2d& x) const {
  InterpolationStencil st;
  if (locate(x) < 0) return st;
  st.inside = true;
  const double r = x.norm();
  double th = std::atan2(x.y(), x.x());
  if (th < 0) th += kTwoPi;
  // Angular interpolation between sector bisectors.
  const double s = th / dtheta_ - 0.5;
  st.i0 = static_cast<int>(std::floor(s));
  st.wt = s - st.i0;
  if (r <= ring_centroid_r_[0]) {
    st.kind = InterpolationStencil::kCentre;
    st.w = r / ring_centroid_r_[0];
    return st;
  }
  if (r >= ring_centroid_r_[n_r_ - 1]) {
    st.kind = InterpolationStencil::kOuter;
    st.j = n_r_ - 1;
    return st;
  }
  st.kind = InterpolationStencil::kBetween;
  while (st.j + 1 < n_r_ && ring_centroid_r_[st.j + 1] < r) ++st.j;
  st.w = (r - ring_centroid_r_[st.j]) / (ring_centroid_r_[st.j + 1] - ring_centroid_r_[st.j]);
  return st;
}

double DrumMesh::interpolate(const Eigen::VectorXd& field, const Eigen::Vector2d& x) const {
  const InterpolationStencil st = interpolation_stencil(x);
  if (!st.inside) return std::numeric_limits<double>::quiet_NaN();
  auto ring_value = [&](int j) {
    return (1 - st.wt) * field[cell(j, st.i0)] + st.wt * field[cell(j, st.i0 + 1)];
  };
  switch (st.kind) {
    case InterpolationStencil::kCentre: return (1 - st.w) * field[0] + st.w * ring_value(0);
    case InterpolationStencil::kOuter: return ring_value(st.j);
    case InterpolationStencil::kBetween: break;
  }
  return (1 - st.w) * ring_value(st.j) + st.w * ring_value(st.j + 1);
}

std::vector<std::pair<int, double>> DrumMesh::interpolation_weights(const Eigen::Vector2d& x) const {
  std::vector<std::pair<int, double>> w;
  const InterpolationStencil st = interpolation_stencil(x);
  if (!st.inside) return w;
  auto ring = [&](int j, double f) {
    w.emplace_back(cell(j, st.i0), f * (1 - st.wt));
    w.emplace_back(cell(j, st.i0 + 1), f * st.wt);
  };
  switch (st.kind) {
    case InterpolationStencil::kCentre:
      w.emplace_back(0, 1 - st.w);
      ring(0, st.w);
      return w;
    case InterpolationStencil::kOuter: ring(st.j, 1.0); return w;
    case InterpolationStencil::kBetween: break;
  }
  ring(st.j, 1 - st.w);
  ring(st.j + 1, st.w);
  return w;
}

}  // namespace drumcal
