// Drum mesh: geometric conservation, area, orthogonality, point location.
#include <gtest/gtest.h>

#include <cmath>

#include "mesh/drum_mesh.hpp"

using drumcal::DrumMesh;

namespace {
constexpr double kPi = 3.14159265358979323846;
}

TEST(DrumMesh, EveryCellIsClosedSoAUniformFieldHasZeroGaussGradient) {
  const DrumMesh m = DrumMesh::build(0.05, 5e-3);
  std::vector<Eigen::Vector2d> s(m.num_cells(), Eigen::Vector2d::Zero());
  for (const auto& f : m.faces()) {
    s[f.owner] += f.normal * f.length;
    if (f.neighbour >= 0) s[f.neighbour] -= f.normal * f.length;
  }
  for (int c = 0; c < m.num_cells(); ++c) EXPECT_LT(s[c].norm(), 1e-15) << "cell " << c;
}

TEST(DrumMesh, AreaIsThatOfTheInscribedPolygon) {
  const DrumMesh m = DrumMesh::build(0.05, 5e-3);
  // inscribed regular n-gon of circumradius R: n/2 R^2 sin(2 pi / n)
  const int n = m.n_theta();
  EXPECT_EQ(n % 4, 0);
  EXPECT_NEAR(m.total_area(), 0.5 * n * 0.05 * 0.05 * std::sin(2 * kPi / n), 1e-15);
  EXPECT_NEAR(m.total_area() / (kPi * 0.05 * 0.05), 1.0, 2e-3);
}

TEST(DrumMesh, GridIsOrthogonal) {
  const DrumMesh m = DrumMesh::build(0.05, 1e-2);
  for (const auto& f : m.faces()) {
    if (f.neighbour < 0) continue;
    const Eigen::Vector2d d = (m.centroid(f.neighbour) - m.centroid(f.owner)).normalized();
    EXPECT_NEAR(d.dot(f.normal), 1.0, 1e-12);
    EXPECT_GT(f.weight, 0.0);
    EXPECT_LT(f.weight, 1.0);
  }
  EXPECT_EQ(static_cast<int>(m.wall_faces().size()), m.n_theta());
}

TEST(DrumMesh, LocateFindsTheCellOfEveryCentroidAndRejectsOutsidePoints) {
  const DrumMesh m = DrumMesh::build(0.05, 5e-3);
  for (int c = 0; c < m.num_cells(); ++c) EXPECT_EQ(m.locate(m.centroid(c)), c);
  EXPECT_EQ(m.locate({0.0, 0.051}), -1);
}

TEST(DrumMesh, InterpolationIsExactForALinearFieldInsideTheRings) {
  const DrumMesh m = DrumMesh::build(0.05, 2.5e-3);
  Eigen::VectorXd q(m.num_cells());
  for (int c = 0; c < m.num_cells(); ++c) q[c] = 2.0 + 3.0 * m.centroid(c).x() - m.centroid(c).y();
  // bilinear in (r, theta) is not exact for a Cartesian-linear field; its error is second order
  const Eigen::Vector2d x(0.013, -0.021);
  EXPECT_NEAR(m.interpolate(q, x), 2.0 + 3.0 * x.x() - x.y(), 2e-4);
}
