#pragma once
/// \file lagrangian_eulerian.hpp
/// From tracer trajectories to Eulerian fields on a DrumMesh.
///
/// Velocities: a local quadratic least-squares fit of x(t) and y(t) over a centred window of
/// 2m+1 samples (Savitzky & Golay 1964, Anal. Chem. 36, 1627), evaluated at the sample's time:
/// the fit's constant term is the smoothed position (used for binning) and its slope the
/// velocity. The fit is done in real time stamps, so an irregular sampling is handled exactly;
/// near a segment end the window is shifted to stay inside it (the fit is still unbiased for a
/// quadratic path); segments shorter than the window are dropped.
///
/// Why the default window (21 ms, i.e. m = 10 at 1 ms): with location noise sigma_x = 0.5 mm at
/// dt = 1 ms, the slope of a (2m+1)-point fit has a standard deviation
/// sigma_x / (dt sqrt(sum k^2)) = sigma_x sqrt(3 / (m (m+1) (2m+1))) / dt, i.e. 0.018 m/s at
/// m = 10 (0.19 m/s at m = 2, 0.05 m/s at m = 5) -- a tenth of the active-layer speeds (0.25-0.5
/// m/s) before any cell averaging. The bias of a quadratic fit is x''' dt^2 (3m^2+3m-1) / 30:
/// for a bed in rigid rotation at 65 rpm (x''' = omega^3 r = 16 m/s^3) it is 2e-4 m/s at m = 10,
/// and the tracer moves at most about 10 mm (two 5 mm cells) through the window in the fastest
/// part of the active layer; the window's velocity is an average along that short path. Longer
/// windows would smear the velocity jump at the bottom of the active layer; shorter ones leave
/// the noise larger than the signal in one sample. At 5 ms sampling (the DEM's tracers40 files)
/// the same 21 ms window gives m = 2.
///
/// Occupancy (residence time): each sample carries the time it represents (half the intervals
/// to its neighbours) into the mesh cell containing its smoothed position. The occupancy
/// density o_c = time in c / area of c is proportional to the local solids fraction (every
/// particle of the bed is equally likely to be anywhere in its solids volume: ergodicity). It is
/// made a solids fraction alpha_c = kappa o_c with kappa fixed so that the mean solids fraction
/// over the bed equals the bed's bulk solids fraction alpha_bulk (from the drum header):
/// sum_{c in bed} alpha_c A_c / A_bed = alpha_bulk, the bed being the cells with
/// alpha_c >= iso_level (the bed as the diagnostics see it). kappa depends on the bed, which
/// depends on kappa: solved by fixed-point iteration. (Normalising the total solids volume by
/// the bed area instead -- the DEM's bulk_solids_fraction -- collapses for patchy single-tracer
/// fields: the bed shrinks at each iteration and kappa goes to zero.)
/// Mean velocity per cell: the time-weighted mean of the sample velocities in it (cells never
/// visited: alpha = 0 and velocity 0; the diagnostics weight velocities by alpha).
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "mesh/drum_mesh.hpp"
#include "pept/tracer_data.hpp"

namespace drumcal::pept {

/// A trajectory segment with smoothed positions and velocities (same length as the input).
struct KinematicSegment {
  std::string file, id;
  std::vector<double> t;
  std::vector<Eigen::Vector2d> x;   ///< smoothed position [m]
  std::vector<Eigen::Vector2d> v;   ///< velocity [m/s]
  std::vector<double> weight;       ///< residence time the sample represents [s]
};

/// Half-width m (samples) of the window for a sampling interval dt and a window duration.
int window_half_width(double window_s, double dt);

/// Savitzky-Golay-type local quadratic fit over 2m+1 samples; drops segments shorter than that.
std::vector<KinematicSegment> estimate_kinematics(const std::vector<TrackSegment>& segs, int m);

/// Per-cell sums of one block (an independent stretch of a recording).
struct CellSums {
  Eigen::VectorXd time;   ///< residence time per cell [s]
  Eigen::VectorXd tvx;    ///< sum of weight * vx
  Eigen::VectorXd tvy;
  double outside = 0.0;   ///< residence time of samples outside the wall polygon [s]
  void resize(int n) { time.setZero(n); tvx.setZero(n); tvy.setZero(n); outside = 0; }
  CellSums& operator+=(const CellSums& o) {
    time += o.time; tvx += o.tvx; tvy += o.tvy; outside += o.outside;
    return *this;
  }
};

struct BlockSet {
  std::vector<CellSums> blocks;
  std::vector<std::string> labels;  ///< "file#id@t0-t1" per block
};

/// Splits every segment into blocks of `block_s` seconds of its file's clock (block k covers
/// [t0 + k block_s, t0 + (k+1) block_s) with t0 the first time of the file), using only times
/// before t0 + use_fraction (t_last - t0), and bins each block's samples into `mesh`'s cells.
BlockSet bin_blocks(const DrumMesh& mesh, const std::vector<KinematicSegment>& segs,
                    double block_s, double use_fraction = 1.0);

struct EulerianField {
  Eigen::VectorXd alpha;        ///< solids fraction from occupancy
  Eigen::VectorXd ux, uy;       ///< mean velocity per cell [m/s] (0 where never visited)
  Eigen::VectorXd occupancy;    ///< residence-time density [s / m^2]
  double kappa = 0.0;           ///< alpha = kappa * occupancy [m^2 / s]
  double bed_area_m2 = 0.0;
  double total_time_s = 0.0;
  int iterations = 0;
};

/// alpha, u from summed blocks (normalisation described in the file comment).
EulerianField eulerian_field(const DrumMesh& mesh, const CellSums& sums, double alpha_bulk,
                             double iso_level);

}  // namespace drumcal::pept
