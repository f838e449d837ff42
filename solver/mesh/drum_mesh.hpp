#pragma once
/// \file drum_mesh.hpp
/// Drum-fitted 2-D finite-volume grid: a polar (r, theta) grid whose outer boundary is the wall,
/// with one central polygon cell so that no cell is singular at the axis.
///
///            wall (chords of the outer ring)
///         ____________
///       /  |   |   |   \        ring n_r-1   (n_theta trapezoids per ring)
///      /---+---+---+----\        ...
///     |    | centre  |   |       ring 0
///     |    | polygon |   |       centre cell: regular n_theta-gon of circumradius r_c
///
/// Every cell is a straight-edged polygon (trapezoids and the central n_theta-gon), so
/// sum_f n_f A_f = 0 holds exactly in each cell (a uniform field has a zero Gauss gradient to
/// round-off). The grid is orthogonal: the line joining two neighbouring centroids is normal to
/// their shared face, so the two-point normal gradient (phi_N - phi_P)/|d| is consistent.
/// The wall is the inscribed n_theta-gon of circumradius R: its area is
/// pi R^2 sin(dtheta)/dtheta (0.16 % below the circle at n_theta = 64); fills are computed on the
/// mesh's own area.
///
/// Cell numbering: 0 = centre cell; ring j (0-based, from the centre), sector i (0-based,
/// counter-clockwise from theta = 0 on +x) is 1 + j n_theta + i.
#include <Eigen/Dense>
#include <utility>
#include <vector>

namespace drumcal {

struct Face {
  int owner = -1;
  int neighbour = -1;        ///< -1: the face lies on the drum wall
  Eigen::Vector2d normal;    ///< unit normal from owner to neighbour (outward at the wall)
  Eigen::Vector2d centre;    ///< face midpoint [m]
  double length = 0.0;       ///< face length (area per unit depth) [m]
  double dist = 0.0;         ///< |x_N - x_P|, or owner centroid to face distance at the wall [m]
  double weight = 0.5;       ///< linear interpolation weight of the owner value at the face
};

class DrumMesh {
 public:
  /// Builds a grid of radius `radius` with cells of about `cell_size`: n_r rings of equal width,
  /// n_theta = 2 pi R / cell_size rounded up to a multiple of 4 (at least 16), and a central cell
  /// of circumradius about cell_size / 2.
  static DrumMesh build(double radius, double cell_size);
  /// Explicit ring and sector counts (tests, convergence studies).
  static DrumMesh build(double radius, int n_r, int n_theta, double centre_radius);

  int num_cells() const { return static_cast<int>(area_.size()); }
  int num_faces() const { return static_cast<int>(faces_.size()); }
  int n_r() const { return n_r_; }
  int n_theta() const { return n_theta_; }
  double radius() const { return radius_; }
  double centre_radius() const { return r_c_; }
  double dtheta() const { return dtheta_; }
  /// Ring boundaries r_c = r_0 < r_1 < ... < r_{n_r} = R.
  const std::vector<double>& ring_radii() const { return ring_r_; }

  const Eigen::Vector2d& centroid(int c) const { return centroid_[c]; }
  double area(int c) const { return area_[c]; }
  const std::vector<Eigen::Vector2d>& centroids() const { return centroid_; }
  const std::vector<double>& areas() const { return area_; }
  double total_area() const;
  /// Ring index of a cell (-1 for the centre cell) and sector index (-1 for the centre cell).
  int ring_of(int c) const { return c == 0 ? -1 : (c - 1) / n_theta_; }
  int sector_of(int c) const { return c == 0 ? -1 : (c - 1) % n_theta_; }
  int cell(int ring, int sector) const;  ///< sector taken modulo n_theta
  /// Polygon vertices of a cell, counter-clockwise.
  std::vector<Eigen::Vector2d> vertices(int c) const;

  const std::vector<Face>& faces() const { return faces_; }
  const Face& face(int f) const { return faces_[f]; }
  const std::vector<int>& cell_faces(int c) const { return cell_faces_[c]; }
  const std::vector<int>& wall_faces() const { return wall_faces_; }
  /// Neighbouring cells of c (through its interior faces).
  std::vector<int> neighbours(int c) const;

  /// Cell containing point x (-1 outside the wall polygon).
  int locate(const Eigen::Vector2d& x) const;
  /// Interpolates a cell field at x: bilinear in (r, theta) between centroids, blended with the
  /// centre cell inside ring 0's centroid radius, constant beyond the outer centroid radius.
  /// Returns NaN outside the drum.
  double interpolate(const Eigen::VectorXd& field, const Eigen::Vector2d& x) const;
  /// The same interpolation as (cell, weight) pairs: interpolate(f, x) = sum w f[cell] (to
  /// rounding); empty outside the drum. The map is linear in the field, so a resampling can be
  /// stored once and applied to many fields (diagnostics/bed_diagnostics.hpp LatticeResampler).
  std::vector<std::pair<int, double>> interpolation_weights(const Eigen::Vector2d& x) const;

 private:
  /// Where x falls for interpolate() and interpolation_weights() (one computation, two uses):
  /// angular weight wt between sectors i0 and i0 + 1; radially, the centre cell blended with ring
  /// 0 by w (kCentre), the outer ring alone (kOuter), or rings j and j + 1 blended by w (kBetween).
  struct InterpolationStencil {
    bool inside = false;
    enum Kind { kCentre, kOuter, kBetween } kind = kBetween;
    int i0 = 0, j = 0;
    double wt = 0, w = 0;
  };
  InterpolationStencil interpolation_stencil(const Eigen::Vector2d& x) const;

  double radius_ = 0, r_c_ = 0, dtheta_ = 0;
  int n_r_ = 0, n_theta_ = 0;
  std::vector<double> ring_r_;
  std::vector<double> ring_centroid_r_;  ///< centroid radius of each ring's trapezoids
  std::vector<Eigen::Vector2d> centroid_;
  std::vector<double> area_;
  std::vector<Face> faces_;
  std::vector<std::vector<int>> cell_faces_;
  std::vector<int> wall_faces_;
};

}  // namespace drumcal
