#include "pept/lagrangian_eulerian.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

namespace drumcal::pept {

int window_half_width(double window_s, double dt) {
  if (!(dt > 0)) return 2;
  // Computed in double and capped before the conversion: a window of more than 2^29 samples
  // is longer than any recording (its segments are then all too short, which is reported).
  const double half = std::round(0.5 * (window_s / dt - 1.0));
  if (!(half < static_cast<double>(1 << 29))) return 1 << 29;
  return std::max(2, static_cast<int>(half));  // at least 5 points for a quadratic with some smoothing
}

std::vector<KinematicSegment> estimate_kinematics(const std::vector<TrackSegment>& segs, int m) {
  std::vector<KinematicSegment> out;
  const int w = 2 * m + 1;
  for (const auto& s : segs) {
    const int n = static_cast<int>(s.t.size());
    if (n < w) continue;
    KinematicSegment k;
    k.file = s.file;
    k.id = s.id;
    k.t = s.t;
    k.x.resize(n);
    k.v.resize(n);
    k.weight.resize(n);
    for (int i = 0; i < n; ++i) {
      const int lo = std::clamp(i - m, 0, n - w);
      // Quadratic fit x(t) = c0 + c1 tau + c2 tau^2, tau = (t - t_i) / s (s scales for
      // conditioning); normal equations 3x3 (tiny and well conditioned, Eigen LDLT).
      const double sc = std::max(1e-12, s.t[lo + w - 1] - s.t[lo]);
      Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
      Eigen::Matrix<double, 3, 2> b = Eigen::Matrix<double, 3, 2>::Zero();
      for (int j = lo; j < lo + w; ++j) {
        const double tau = (s.t[j] - s.t[i]) / sc;
        const Eigen::Vector3d phi(1.0, tau, tau * tau);
        A += phi * phi.transpose();
        b.col(0) += phi * s.xy[j].x();
        b.col(1) += phi * s.xy[j].y();
      }
      const Eigen::Matrix<double, 3, 2> c = A.ldlt().solve(b);
      k.x[i] = Eigen::Vector2d(c(0, 0), c(0, 1));
      k.v[i] = Eigen::Vector2d(c(1, 0), c(1, 1)) / sc;
      const double tl = i > 0 ? s.t[i] - s.t[i - 1] : 0.0;
      const double tr = i + 1 < n ? s.t[i + 1] - s.t[i] : 0.0;
      // End samples get the half interval they have on one side plus the same on the other.
      k.weight[i] = 0.5 * (tl + tr) + ((i == 0 || i == n - 1) ? 0.5 * (tl + tr) : 0.0);
    }
    out.push_back(std::move(k));
  }
  return out;
}

BlockSet bin_blocks(const DrumMesh& mesh, const std::vector<KinematicSegment>& segs,
                    double block_s, double use_fraction) {
  // Recording span per file.
  std::map<std::string, std::pair<double, double>> span;
  for (const auto& s : segs) {
    auto it = span.find(s.file);
    if (it == span.end()) span[s.file] = {s.t.front(), s.t.back()};
    else {
      it->second.first = std::min(it->second.first, s.t.front());
      it->second.second = std::max(it->second.second, s.t.back());
    }
  }
  std::map<std::tuple<std::string, std::string, long>, int> index;
  BlockSet bs;
  const int nc = mesh.num_cells();
  for (const auto& s : segs) {
    const auto [t0, t1] = span[s.file];
    const double t_end = t0 + use_fraction * (t1 - t0);
    for (size_t i = 0; i < s.t.size(); ++i) {
      if (s.t[i] > t_end + 1e-12) break;
      const long b = static_cast<long>(std::floor((s.t[i] - t0) / block_s));
      auto key = std::make_tuple(s.file, s.id, b);
      auto it = index.find(key);
      int k;
      if (it == index.end()) {
        k = static_cast<int>(bs.blocks.size());
        index[key] = k;
        bs.blocks.emplace_back();
        bs.blocks.back().resize(nc);
        std::ostringstream os;
        os << s.file << "#" << s.id << "@" << t0 + b * block_s << "-" << t0 + (b + 1) * block_s;
        bs.labels.push_back(os.str());
      } else {
        k = it->second;
      }
      CellSums& cs = bs.blocks[k];
      const int c = mesh.locate(s.x[i]);
      if (c < 0) { cs.outside += s.weight[i]; continue; }
      cs.time[c] += s.weight[i];
      cs.tvx[c] += s.weight[i] * s.v[i].x();
      cs.tvy[c] += s.weight[i] * s.v[i].y();
    }
  }
  return bs;
}

EulerianField eulerian_field(const DrumMesh& mesh, const CellSums& sums, double alpha_bulk,
                             double iso_level) {
  EulerianField f;
  const int nc = mesh.num_cells();
  f.occupancy.setZero(nc);
  f.ux.setZero(nc);
  f.uy.setZero(nc);
  f.alpha.setZero(nc);
  double total = 0, visited_area = 0;
  for (int c = 0; c < nc; ++c) {
    total += sums.time[c];
    f.occupancy[c] = sums.time[c] / mesh.area(c);
    if (sums.time[c] > 0) {
      f.ux[c] = sums.tvx[c] / sums.time[c];
      f.uy[c] = sums.tvy[c] / sums.time[c];
      visited_area += mesh.area(c);
    }
  }
  f.total_time_s = total;
  if (!(total > 0)) return f;
  // Fixed point kappa = alpha_bulk A_bed(kappa) / sum_{bed(kappa)} o_c A_c: the mean of
  // alpha = kappa o over the bed (cells with alpha >= iso_level) is alpha_bulk. Start from the
  // mean over all visited cells. The map is nondecreasing in kappa and bounded, so the iteration
  // settles; the bed is a finite set of cells, so it stops exactly once the bed repeats.
  double kappa = alpha_bulk * visited_area / total;
  for (int it = 0; it < 200; ++it) {
    double a_bed = 0, t_bed = 0;
    for (int c = 0; c < nc; ++c)
      if (kappa * f.occupancy[c] >= iso_level) {
        a_bed += mesh.area(c);
        t_bed += sums.time[c];
      }
    f.iterations = it + 1;
    f.bed_area_m2 = a_bed;
    if (!(t_bed > 0)) break;  // cannot happen from the start value; guard anyway
    const double next = alpha_bulk * a_bed / t_bed;
    if (std::abs(next - kappa) <= 1e-12 * kappa) {
      kappa = next;
      break;
    }
    kappa = next;
  }
  f.kappa = kappa;
  f.alpha = kappa * f.occupancy;
  return f;
}

}  // namespace drumcal::pept
