// The fidelity ladder's pure parts (fidelity/ladder.hpp): the Pareto front on hand-made
// tables, the profile RMS difference, a row read from result.json, the --rung text and the
// default ladder.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "fidelity/ladder.hpp"
#include "common/input_error.hpp"

using drumcal::ParetoPoint;
using drumcal::ProfileSample;

namespace {
ParetoPoint P(double t, double a, double p) { return {true, t, a, p}; }
}  // namespace

TEST(FidelityLadder, ParetoFrontOfAHandMadeTable) {
  // time [s], angle error [deg], profile RMS [m/s]
  const std::vector<ParetoPoint> table{
      P(3.0, 6.0, 0.018),    // 0 fastest: on the front
      P(6.0, 1.8, 0.016),    // 1 on the front
      P(7.5, 5.9, 0.0156),   // 2 on the front: best profile among the cheap ones (trade-off)
      P(22.0, 0.28, 0.0011), // 3 on the front
      P(26.0, 5.8, 0.0165),  // 4 dominated by 3 (slower, worse in both)
      P(60.0, 1.9, 0.013),   // 5 dominated by 3
      P(70.0, 0.01, 0.0003), // 6 on the front (most accurate short of the reference)
      P(485.0, 0.0, 0.0),    // 7 the reference: zero error, on the front
      P(30.0, 0.28, 0.0011), // 8 equal errors to 3 but slower: dominated
  };
  const std::vector<bool> expect{true, true, true, true, false, false, true, true, false};
  EXPECT_EQ(drumcal::pareto_front(table), expect);
}

TEST(FidelityLadder, ParetoTiesIneligibleRowsAndSingleObjectiveDominance) {
  // Two identical points do not dominate each other; an ineligible row (failed) is never on the
  // front and never dominates, however good its numbers.
  std::vector<ParetoPoint> t{P(1, 1, 1), P(1, 1, 1), {false, 0.1, 0.0, 0.0}, P(1, 1, 1.0001), P(0.5, 2, 2)};
  const std::vector<bool> expect{true, true, false, false, true};
  EXPECT_EQ(drumcal::pareto_front(t), expect);
  // better in time only, equal in the rest: dominates
  EXPECT_EQ(drumcal::pareto_front({P(2, 1, 1), P(1, 1, 1)}), (std::vector<bool>{false, true}));
  EXPECT_TRUE(drumcal::pareto_front({}).empty());
}

TEST(FidelityLadder, ProfileRmsInterpolatesTheRungOnTheReferencePoints) {
  // reference on r/R = 0, 0.25, ..., 0.75; rung on a coarser set where u = 2 r/R exactly (so
  // linear interpolation is exact): reference u = 2 r/R + 0.1 -> RMS 0.1
  std::vector<ProfileSample> ref, rung;
  for (int i = 0; i <= 3; ++i) ref.push_back({0.25 * i, 0.5 * i + 0.1});
  for (int i = 0; i <= 2; ++i) rung.push_back({0.5 * i, 1.0 * i});
  const auto rms = drumcal::profile_rms_difference(rung, ref);
  ASSERT_TRUE(rms.has_value());
  EXPECT_NEAR(*rms, 0.1, 1e-12);
  // against itself: exactly zero
  EXPECT_EQ(*drumcal::profile_rms_difference(ref, ref), 0.0);
  // reference points outside the rung's range are skipped (no extrapolation)
  const std::vector<ProfileSample> short_rung{{0.0, 0.0}, {0.25, 0.5}};
  EXPECT_NEAR(*drumcal::profile_rms_difference(short_rung, ref), 0.1, 1e-12);
  // fewer than two rung points: undefined
  EXPECT_FALSE(drumcal::profile_rms_difference({{0.0, 0.0}}, ref).has_value());
}

TEST(FidelityLadder, ARowReadFromResultJsonHasTheDrumModelsMeaning) {
  // A finished run without an angle of repose: status ok, but CaseResult::ok false with the
  // diagnostics' reason; its active layer kept; invalid profile points left out.
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("drumcal_ladder_row_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "result.json") << R"({"status": "ok", "diagnostics_reason": "angle of repose: none",
    "mode": "steady", "mode_reason": "converged", "rpm": 20, "angle_of_repose_deg": null,
    "active_layer_thickness_m": 0.004, "wall_time_s": 1.5, "cells": 33, "steps": 7,
    "profile": [{"r_over_R": 0.1, "u_t": -0.2, "valid": true}, {"r_over_R": 0.9, "u_t": 0.0, "valid": false}]})";
  const drumcal::LadderRow row = drumcal::read_run_row(dir.string(), "test");
  EXPECT_EQ(row.status, "ok");
  EXPECT_EQ(row.reason, "angle of repose: none");
  EXPECT_FALSE(row.run.ok);
  EXPECT_EQ(row.run.reason, "angle of repose: none");
  EXPECT_FALSE(row.angle_deg().has_value());
  ASSERT_TRUE(row.active_layer_m().has_value());
  EXPECT_EQ(*row.active_layer_m(), 0.004);
  EXPECT_EQ(row.run.mode, "steady");
  EXPECT_EQ(row.run.mode_reason, "converged");
  EXPECT_EQ(row.run.rpm, 20.0);
  EXPECT_EQ(row.run.cells, 33);
  EXPECT_EQ(row.run.steps, 7);
  EXPECT_EQ(row.run.wall_time_s, 1.5);
  ASSERT_EQ(row.run.profile.size(), 1u);
  EXPECT_EQ(row.run.profile[0].r_over_R, 0.1);
  EXPECT_EQ(row.run.profile[0].u_t, -0.2);
  // no angle: not a usable reference
  EXPECT_THROW(drumcal::read_reference_run(dir.string()), drumcal::InputError);
  std::filesystem::remove_all(dir);
}

TEST(FidelityLadder, EvaluateGivesTheReferenceZeroErrorAndLeavesFailedRowsOut) {
  drumcal::LadderRow ref, good, failed;
  ref.name = "reference";
  ref.status = "ok";
  ref.run.ok = true;
  ref.run.wall_time_s = 100;
  ref.run.angle_of_repose_deg = 35.0;
  ref.run.active_layer_thickness_m = 0.01;
  ref.run.profile = {{0, -0.1}, {0.5, 0.0}, {1.0, 0.1}};
  good = ref;
  good.name = "coarse";
  good.run.wall_time_s = 5;
  good.run.angle_of_repose_deg = 33.0;
  good.run.active_layer_thickness_m = 0.012;
  good.run.profile = {{0, -0.1}, {1.0, 0.2}};
  failed.name = "broken";
  failed.status = "failed";
  failed.reason = "t = 0 s: ...";
  failed.run.wall_time_s = 0.01;
  std::vector<drumcal::LadderRow> rows{ref, good, failed};
  drumcal::evaluate_ladder(rows, ref);
  EXPECT_EQ(*rows[0].angle_error_deg, 0.0);
  EXPECT_EQ(*rows[0].profile_rms_m_s, 0.0);
  EXPECT_EQ(*rows[0].active_layer_error_m, 0.0);
  EXPECT_NEAR(*rows[1].angle_error_deg, 2.0, 1e-12);
  EXPECT_NEAR(*rows[1].active_layer_error_m, 0.002, 1e-12);
  // rung at r/R = 0, 0.5, 1: -0.1, 0.05, 0.2 vs -0.1, 0, 0.1 -> sqrt((0 + 0.05^2 + 0.1^2)/3)
  EXPECT_NEAR(*rows[1].profile_rms_m_s, std::sqrt((0.0025 + 0.01) / 3.0), 1e-12);
  EXPECT_FALSE(rows[2].angle_error_deg.has_value());
  EXPECT_TRUE(rows[0].pareto);
  EXPECT_TRUE(rows[1].pareto);
  EXPECT_FALSE(rows[2].pareto);
}

TEST(FidelityLadder, ParsesRungText) {
  const auto r = drumcal::parse_rung("  10mm steady :numerics.cell_size_m=0.01,  numerics.mode = steady ");
  EXPECT_EQ(r.name, "10mm steady");
  EXPECT_EQ(r.overrides, (std::vector<std::string>{"numerics.cell_size_m=0.01", "numerics.mode=steady"}));
  EXPECT_TRUE(drumcal::parse_rung("as is:").overrides.empty());
  // commas inside brackets or quotes do not split
  const auto b = drumcal::parse_rung("x: a.b=[1, 2], c.d=\"p,q\"");
  EXPECT_EQ(b.overrides, (std::vector<std::string>{"a.b=[1, 2]", "c.d=\"p,q\""}));
}

TEST(FidelityLadder, MalformedRungTextNamesTheArgument) {
  for (const std::string bad : {"no colon here", ": a=1", "x: a=1,", "x: a=1,,b=2", "x: novalue", "x: =3",
                                "x: a="}) {
    try {
      drumcal::parse_rung(bad);
      ADD_FAILURE() << "accepted: " << bad;
    } catch (const drumcal::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--rung '" + bad + "'"), std::string::npos) << e.what();
    }
  }
}

TEST(FidelityLadder, DefaultLadderHasTheScriptRungsSteadyAndTheFinerGrid) {
  const auto lad = drumcal::default_ladder();
  auto has = [&](const std::string& name, const std::string& override_) {
    return std::any_of(lad.begin(), lad.end(), [&](const drumcal::RungSpec& r) {
      return r.name == name &&
             std::find(r.overrides.begin(), r.overrides.end(), override_) != r.overrides.end();
    });
  };
  for (const char* n : {"10mm auto-steady 1/4 rev", "10mm auto-steady 1/2 rev", "10mm 6 rev",
                        "10mm 6 rev Theta transport", "7.5mm auto-steady 1/4 rev", "7.5mm 6 rev",
                        "5mm auto-steady 1/4 rev", "5mm 2 rev, last 1 averaged"})
    EXPECT_TRUE(std::any_of(lad.begin(), lad.end(), [&](const auto& r) { return r.name == n; })) << n;
  EXPECT_TRUE(has("10mm steady", "numerics.mode=steady"));
  EXPECT_TRUE(has("10mm steady", "numerics.cell_size_m=0.01"));
  EXPECT_TRUE(has("5mm steady", "numerics.mode=steady"));
  EXPECT_TRUE(has("5mm steady", "numerics.cell_size_m=0.005"));
  EXPECT_TRUE(has("2.5mm 2 rev, last 1 averaged", "numerics.cell_size_m=0.0025"));
}
