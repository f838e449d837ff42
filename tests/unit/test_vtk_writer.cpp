// VTK XML output (solver/output/vtk_writer.hpp): the .vtu parses back as well-formed XML with
// the right counts, shared points and the cell data written.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "mesh/drum_mesh.hpp"
#include "output/vtk_writer.hpp"

namespace drumcal {
namespace {

/// A minimal XML checker: every start tag closed in order, attributes quoted; returns the text
/// content of each element by name (DataArray Name="..." keyed by its Name attribute).
struct XmlCheck {
  bool ok = true;
  std::string error;
  std::map<std::string, std::string> arrays;  ///< DataArray Name -> text
  std::map<std::string, int> tag_count;
  std::map<std::string, std::map<std::string, std::string>> first_attrs;
};

XmlCheck check_xml(const std::string& s) {
  XmlCheck r;
  std::vector<std::string> stack;
  size_t i = 0;
  std::string current_array;
  size_t text_start = 0;
  while (i < s.size()) {
    const size_t lt = s.find('<', i);
    if (lt == std::string::npos) break;
    if (!current_array.empty()) r.arrays[current_array] += s.substr(text_start, lt - text_start);
    const size_t gt = s.find('>', lt);
    if (gt == std::string::npos) { r.ok = false; r.error = "unterminated tag"; return r; }
    std::string tag = s.substr(lt + 1, gt - lt - 1);
    i = gt + 1;
    text_start = i;
    if (tag.rfind("?", 0) == 0) continue;
    if (tag.rfind("/", 0) == 0) {
      const std::string name = tag.substr(1);
      if (stack.empty() || stack.back() != name) {
        r.ok = false;
        r.error = "closing </" + name + "> does not match <" + (stack.empty() ? "" : stack.back()) + ">";
        return r;
      }
      stack.pop_back();
      current_array.clear();
      continue;
    }
    const bool self_close = !tag.empty() && tag.back() == '/';
    if (self_close) tag.pop_back();
    std::istringstream ts(tag);
    std::string name;
    ts >> name;
    ++r.tag_count[name];
    std::map<std::string, std::string> attrs;
    static const std::regex attr_re("([A-Za-z_]+)=\"([^\"]*)\"");
    const std::string rest = tag.substr(name.size());
    for (auto it = std::sregex_iterator(rest.begin(), rest.end(), attr_re); it != std::sregex_iterator(); ++it)
      attrs[(*it)[1]] = (*it)[2];
    // Everything outside attributes must be blank (catches unquoted attributes).
    const std::string stripped = std::regex_replace(rest, attr_re, "");
    if (stripped.find_first_not_of(" \t\n") != std::string::npos) {
      r.ok = false;
      r.error = "bad attribute text in <" + tag + ">";
      return r;
    }
    if (!r.first_attrs.count(name)) r.first_attrs[name] = attrs;
    if (!self_close) {
      stack.push_back(name);
      if (name == "DataArray") current_array = attrs.count("Name") ? attrs["Name"] : "(points)";
    }
  }
  if (!stack.empty()) { r.ok = false; r.error = "unclosed <" + stack.back() + ">"; }
  return r;
}

std::vector<double> numbers(const std::string& text) {
  std::istringstream is(text);
  std::vector<double> v;
  double x;
  while (is >> x) v.push_back(x);
  return v;
}

TEST(VtkWriter, VtuIsWellFormedWithRightCounts) {
  const DrumMesh m = DrumMesh::build(0.05, 10e-3);
  FlowField f;
  f.resize(m.num_cells());
  for (int c = 0; c < m.num_cells(); ++c) {
    f.alpha_s[c] = 0.01 * c;
    f.us_x[c] = -m.centroid(c).y();
    f.us_y[c] = m.centroid(c).x();
    f.p_s[c] = 2.0 * c;
  }
  const auto dir = std::filesystem::temp_directory_path() / "drumcal_test_vtk";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "field.vtu").string();
  Eigen::VectorXd extra = Eigen::VectorXd::Constant(m.num_cells(), 7.0);
  write_vtu(path, m, f, 1.5, {{"occupancy", extra}});
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  const XmlCheck x = check_xml(ss.str());
  ASSERT_TRUE(x.ok) << x.error;
  const int nc = m.num_cells();
  const int np_expected = m.n_theta() * (m.n_r() + 1);  // vertices shared between cells
  EXPECT_EQ(std::stoi(x.first_attrs.at("Piece").at("NumberOfCells")), nc);
  EXPECT_EQ(std::stoi(x.first_attrs.at("Piece").at("NumberOfPoints")), np_expected);
  const auto pts = numbers(x.arrays.at("(points)"));
  EXPECT_EQ(static_cast<int>(pts.size()), 3 * np_expected);
  const auto conn = numbers(x.arrays.at("connectivity"));
  const auto offs = numbers(x.arrays.at("offsets"));
  const auto types = numbers(x.arrays.at("types"));
  ASSERT_EQ(static_cast<int>(offs.size()), nc);
  EXPECT_EQ(static_cast<size_t>(offs.back()), conn.size());
  EXPECT_EQ(conn.size(), static_cast<size_t>(m.n_theta() + 4 * (nc - 1)));
  for (double t : types) EXPECT_EQ(t, 7.0);  // VTK_POLYGON
  for (double c : conn) { EXPECT_GE(c, 0); EXPECT_LT(c, np_expected); }
  const auto alpha = numbers(x.arrays.at("alpha_s"));
  ASSERT_EQ(static_cast<int>(alpha.size()), nc);
  for (int c = 0; c < nc; ++c) EXPECT_NEAR(alpha[c], 0.01 * c, 1e-9);
  const auto us = numbers(x.arrays.at("solids_velocity"));
  ASSERT_EQ(static_cast<int>(us.size()), 3 * nc);
  EXPECT_NEAR(us[3 * 5 + 0], f.us_x[5], 1e-9);
  EXPECT_NEAR(us[3 * 5 + 1], f.us_y[5], 1e-9);
  EXPECT_EQ(us[3 * 5 + 2], 0.0);
  EXPECT_EQ(numbers(x.arrays.at("occupancy")).size(), static_cast<size_t>(nc));
  for (const char* name : {"gas_velocity", "p", "p_s", "theta", "mu_s", "TimeValue"})
    EXPECT_TRUE(x.arrays.count(name)) << name;
  EXPECT_NEAR(numbers(x.arrays.at("TimeValue"))[0], 1.5, 1e-12);
  // The first cell is the central polygon: its vertices are on the circle r = r_c.
  for (int k = 0; k < m.n_theta(); ++k) {
    const int p = static_cast<int>(conn[k]);
    EXPECT_NEAR(std::hypot(pts[3 * p], pts[3 * p + 1]), m.centre_radius(), 1e-9);
  }
}

TEST(VtkWriter, SizeMismatchThrowsAndPvdSeries) {
  const DrumMesh m = DrumMesh::build(0.05, 10e-3);
  FlowField f;
  f.resize(m.num_cells() - 1);
  EXPECT_THROW(vtu_text(m, f), std::invalid_argument);
  f.resize(m.num_cells());
  const auto dir = std::filesystem::temp_directory_path() / "drumcal_test_pvd";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  PvdSeries series((dir / "run.pvd").string());
  series.add(m, f, 0.0);
  series.add(m, f, 0.5);
  std::ifstream in(dir / "run.pvd");
  std::stringstream ss;
  ss << in.rdbuf();
  const XmlCheck x = check_xml(ss.str());
  ASSERT_TRUE(x.ok) << x.error;
  EXPECT_EQ(x.tag_count.at("DataSet"), 2);
  EXPECT_TRUE(std::filesystem::exists(dir / "run_0000.vtu"));
  EXPECT_TRUE(std::filesystem::exists(dir / "run_0001.vtu"));
  EXPECT_NE(ss.str().find("file=\"run_0001.vtu\""), std::string::npos);
  // The checker itself rejects broken XML (so the test above can fail).
  EXPECT_FALSE(check_xml("<a><b></a></b>").ok);
  EXPECT_FALSE(check_xml("<a x=1></a>").ok);
  EXPECT_FALSE(check_xml("<a>").ok);
}

}  // namespace
}  // namespace drumcal
