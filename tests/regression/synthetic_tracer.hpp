#pragma once
/// \file synthetic_tracer.hpp
/// A tracer file with a known answer for the `drumcal targets` tests: rigid rotation of a flat
/// bed, so the angle of repose is the bed's surface angle and the tangential velocity on the
/// profile line is |omega| r (as tests/unit/test_pept.cpp's synthetic paths).
#include <Eigen/Dense>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

namespace drumcal_test {

/// Rigid rotation of a flat bed (surface at `surface_deg`, rising toward the rising wall) seen
/// by one tracer on passive arcs, 1 ms samples, 0.5 mm noise, written in mm in the laboratory
/// frame of a drum whose axis is `axis` and whose vertical is `up` (the cross-section frame of
/// pept/tracer_data.hpp: ey = up, ex = ey x axis). `omega` is the signed speed in that
/// frame (< 0: "cw" seen from the +axis side).
inline void write_rigid_bed_tracer(const std::filesystem::path& file, double omega, double seconds, const Eigen::Vector3d& axis,
                            const Eigen::Vector3d& up, double surface_deg = 30.0, unsigned seed = 3) {
  const double kPi = std::acos(-1.0);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 5e-4);
  const double s = omega < 0 ? -1.0 : 1.0, w = std::abs(omega);
  const double a = surface_deg * kPi / 180.0, h0 = 0.012, r_max = 0.0475, dt = 1e-3;
  const Eigen::Vector2d n(-s * std::sin(a), std::cos(a));  // surface normal out of the bed
  const double phi_bed = std::atan2(-n.y(), -n.x());
  const Eigen::Vector3d ey = up.normalized(), ex = ey.cross(axis.normalized());
  std::ofstream csv(file);
  csv << "t_s,x_mm,y_mm,z_mm\n";
  double t = 0;
  while (t < seconds) {
    const double r = std::sqrt(h0 * h0 + uni(rng) * (r_max * r_max - h0 * h0));
    const double beta = std::acos(h0 / r);
    for (double th = -beta; th <= beta; th += w * dt) {
      const double ang = phi_bed + s * th;
      const Eigen::Vector3d p = (r * std::cos(ang) + noise(rng)) * ex + (r * std::sin(ang) + noise(rng)) * ey +
                                0.01 * axis.normalized();
      csv << t << "," << 1e3 * p.x() << "," << 1e3 * p.y() << "," << 1e3 * p.z() << "\n";
      t += dt;
    }
    t += 0.01;  // a gap: the next arc is a new segment
  }
}

}  // namespace drumcal_test
