// numerics.regularisation.massless_solids_follow_neighbours (MFiX's dilute-cell treatment): a
// massless cell takes its massive neighbours' mean solids velocity, or the gas velocity.
#include <gtest/gtest.h>

#include "core/two_fluid_solver.hpp"
#include "mesh/drum_mesh.hpp"

namespace drumcal {
namespace {

TEST(DiluteCells, MasslessSolidsTakeTheirMassiveNeighboursMeanVelocityOrTheGas) {
  const DrumMesh m = DrumMesh::build(0.05, 5e-3);
  const int n = m.num_cells();
  const double floor = 1e-4;
  FlowField f;
  f.resize(n);
  for (int c = 0; c < n; ++c) {
    f.alpha_s[c] = 0.5;
    f.us_x[c] = 0.01 * c;  // distinct velocities, so the mean is checkable
    f.us_y[c] = -0.02 * c;
    f.ug_x[c] = 3.0;
    f.ug_y[c] = -4.0;
  }
  // Cell a: massless, all its neighbours have mass. Cell b: massless with massless neighbours.
  const int a = n / 2;
  f.alpha_s[a] = 0.5 * floor;
  f.us_y[a] = -16.0;  // a stale free-fall velocity
  const int b = n - 1;  // in the wall ring
  f.alpha_s[b] = 0.0;
  for (int N : m.neighbours(b)) f.alpha_s[N] = 0.0;
  const FlowField before = f;
  massless_solids_follow_neighbours(m, floor, f);

  double sx = 0, sy = 0;
  int k = 0;
  for (int N : m.neighbours(a)) {
    sx += before.us_x[N];
    sy += before.us_y[N];
    ++k;
  }
  ASSERT_GT(k, 2);
  EXPECT_DOUBLE_EQ(f.us_x[a], sx / k);
  EXPECT_DOUBLE_EQ(f.us_y[a], sy / k);
  EXPECT_DOUBLE_EQ(f.us_x[b], 3.0);  // no massive neighbour: the gas velocity
  EXPECT_DOUBLE_EQ(f.us_y[b], -4.0);
  // Cells with mass, and every other field, are unchanged.
  for (int c = 0; c < n; ++c) {
    if (before.alpha_s[c] < floor) continue;
    EXPECT_EQ(f.us_x[c], before.us_x[c]);
    EXPECT_EQ(f.us_y[c], before.us_y[c]);
  }
  EXPECT_EQ(f.alpha_s, before.alpha_s);
  EXPECT_EQ(f.ug_x, before.ug_x);
}

TEST(DiluteCells, ZeroFloorLeavesEveryCellAlone) {
  // The limit floor -> 0: no cell is massless, nothing changes.
  const DrumMesh m = DrumMesh::build(0.05, 1e-2);
  FlowField f;
  f.resize(m.num_cells());
  for (int c = 0; c < m.num_cells(); ++c) {
    f.alpha_s[c] = c % 3 == 0 ? 1e-9 : 0.4;
    f.us_x[c] = 0.1 * c;
    f.us_y[c] = 7.0;
  }
  const FlowField before = f;
  massless_solids_follow_neighbours(m, 0.0, f);
  EXPECT_EQ(f.us_x, before.us_x);
  EXPECT_EQ(f.us_y, before.us_y);
}

}  // namespace
}  // namespace drumcal
