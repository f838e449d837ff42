#include "output/plots.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "common/atomic_file.hpp"
#include "common/gnuplot.hpp"

namespace drumcal {
namespace {

namespace fs = std::filesystem;

std::string quote(const std::string& s) {  // single-quoted gnuplot string
  std::string o = "'";
  for (char c : s) o += (c == '\'') ? std::string("''") : std::string(1, c);
  return o + "'";
}

/// Double-quoted gnuplot string (backslash escapes such as \n are expanded by gnuplot).
std::string dquote(const std::string& s) {
  std::string o = "\"";
  for (char c : s) o += (c == '"') ? std::string("\\\"") : std::string(1, c);
  return o + "\"";
}

std::string fmt(double v, int prec = 3) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(prec) << v;
  return os.str();
}

std::string path_in(const std::string& dir, const std::string& name) {
  return (fs::path(dir) / name).string();
}

/// Preamble: terminal, temporary output (renamed over the PNG after gnuplot succeeds).
std::string preamble(const std::string& png_tmp, int w, int h) {
  std::ostringstream g;
  const std::string term = gnuplot_png_terminal().empty() ? "pngcairo" : gnuplot_png_terminal();
  g << "set terminal " << term << " size " << w << "," << h
    << (term == "pngcairo" ? " enhanced font 'Sans,11'" : " enhanced") << "\n"
    << "set output " << quote(png_tmp) << "\n";
  return g.str();
}

}  // namespace

bool plot_flow_pattern(const std::string& dir, const std::string& stem, const DrumMesh& mesh,
                       const Eigen::VectorXd& alpha, const Eigen::VectorXd& ux,
                       const Eigen::VectorXd& uy, const BedDiagnostics& diag,
                       const FlowPlotOptions& opt) {
  try {
    const double R = mesh.radius();
    // Colour map: a 1 mm lattice (NaN outside the wall polygon is transparent in gnuplot).
    const int n = 101;
    const double h = 2 * R / (n - 1);
    std::ostringstream field;
    field << "# x_m y_m " << opt.field_label << "\n";
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        const Eigen::Vector2d x(-R + i * h, -R + j * h);
        const double v = x.norm() <= R ? mesh.interpolate(alpha, x) : NAN;
        field << x.x() << " " << x.y() << " ";
        if (std::isfinite(v)) field << v; else field << "NaN";
        field << "\n";
      }
      field << "\n";
    }
    write_text_atomically(path_in(dir, stem + "_field.dat"), field.str());

    // Arrows in the bed: solids-weighted velocity (same weighting as the diagnostics).
    std::vector<std::array<double, 4>> arrows;
    double vmax = 0;
    if (opt.arrows && ux.size() == alpha.size() && uy.size() == alpha.size()) {
      Eigen::VectorXd aux(alpha.size()), auy(alpha.size());
      for (Eigen::Index c = 0; c < alpha.size(); ++c) {
        const bool ok = alpha[c] > 0 && std::isfinite(ux[c]) && std::isfinite(uy[c]);
        aux[c] = ok ? alpha[c] * ux[c] : 0.0;
        auy[c] = ok ? alpha[c] * uy[c] : 0.0;
      }
      const double s = opt.arrow_spacing_m;
      const int m = static_cast<int>(std::floor(R / s));
      for (int j = -m; j <= m; ++j)
        for (int i = -m; i <= m; ++i) {
          const Eigen::Vector2d x(i * s, j * s);
          if (x.norm() > R - 0.5 * s) continue;
          const double a = mesh.interpolate(alpha, x);
          if (!(a >= 0.3)) continue;
          const double vx = mesh.interpolate(aux, x) / a, vy = mesh.interpolate(auy, x) / a;
          arrows.push_back({x.x(), x.y(), vx, vy});
          vmax = std::max(vmax, std::hypot(vx, vy));
        }
    }
    const double scale = vmax > 0 ? 0.9 * opt.arrow_spacing_m / vmax : 0.0;
    std::ostringstream arr;
    arr << "# x_m y_m dx dy (arrow = velocity * " << scale << " s)\n";
    for (const auto& a : arrows) arr << a[0] << " " << a[1] << " " << a[2] * scale << " " << a[3] * scale << "\n";
    if (arrows.empty()) arr << "NaN NaN NaN NaN\n";
    write_text_atomically(path_in(dir, stem + "_arrows.dat"), arr.str());

    // Lines: 0 wall, 1 iso-line, 2 fitted line, 3 profile line.
    std::ostringstream lines;
    lines << "# wall\n";
    for (int k = 0; k <= mesh.n_theta(); ++k) {
      const double t = k * mesh.dtheta();
      lines << R * std::cos(t) << " " << R * std::sin(t) << "\n";
    }
    lines << "\n\n# iso-line\n";
    for (const auto& p : diag.surface.isoline) lines << p.x() << " " << p.y() << "\n";
    if (diag.surface.isoline.empty()) lines << "NaN NaN\n";
    lines << "\n\n# fitted line, clipped to the wall\n";
    if (diag.surface.ok) {
      const Eigen::Vector2d p = diag.surface.line_point, d = diag.surface.line_direction;
      const double b = p.dot(d), c = p.squaredNorm() - R * R, disc = b * b - c;
      if (disc > 0) {
        const Eigen::Vector2d a0 = p + (-b - std::sqrt(disc)) * d, a1 = p + (-b + std::sqrt(disc)) * d;
        lines << a0.x() << " " << a0.y() << "\n" << a1.x() << " " << a1.y() << "\n";
      }
    } else {
      lines << "NaN NaN\n";
    }
    lines << "\n\n# profile line\n0 0\n" << R * diag.profile_direction.x() << " "
          << R * diag.profile_direction.y() << "\n";
    write_text_atomically(path_in(dir, stem + "_lines.dat"), lines.str());

    const std::string png = path_in(dir, stem + ".png"), tmp = path_in(dir, "." + stem + ".png.tmp");
    std::ostringstream g;
    g << preamble("." + stem + ".png.tmp", 860, 800)
      << "set size ratio -1\nset xrange [" << -1.04 * R << ":" << 1.04 * R << "]\nset yrange ["
      << -1.04 * R << ":" << 1.04 * R << "]\n"
      << "set xlabel 'x [m]'\nset ylabel 'y [m]'\nset cbrange [0:" << opt.colour_max << "]\n"
      << "set cblabel " << quote(opt.field_label) << " noenhanced\n"
      << "set palette defined (0 '#ffffff', 0.05 '#fff3c4', 0.2 '#f6c65b', 0.35 '#e07b39', "
         "0.5 '#b03a2e', 0.63 '#5b1a18')\n"
      << "set key below horizontal font ',10' noenhanced\n";
    std::string angle = diag.surface.ok ? "angle of repose " + fmt(diag.surface.angle_deg, 2) + " deg"
                                        : "no surface: " + diag.surface.reason;
    std::string layer = diag.active_layer.ok
                            ? "active layer " + fmt(diag.active_layer.thickness_m * 1e3, 1) + " mm"
                            : "no active layer";
    const std::string title_text =
        opt.title + "\\n" + angle + ", " + layer +
        (scale > 0 ? ", arrows: " + fmt(opt.arrow_spacing_m * 1e3, 0) + " mm = " +
                         fmt(opt.arrow_spacing_m / scale, 3) + " m/s"
                   : "");
    g << "set title " << dquote(title_text) << " noenhanced\n";
    const std::string F = quote(stem + "_field.dat");  // names relative to the script's folder
    const std::string A = quote(stem + "_arrows.dat");
    const std::string L = quote(stem + "_lines.dat");
    g << "plot " << F << " u 1:2:3 with image notitle, \\\n  " << A
      << " u 1:2:3:4 with vectors head size screen 0.008,20 filled lc rgb '#202020' lw 1 notitle, \\\n  "
      << L << " index 0 u 1:2 w l lc rgb '#404040' lw 2 notitle, \\\n  " << L
      << " index 1 u 1:2 w l lc rgb '#1f5fbf' lw 2.5 title " << quote("alpha = " + fmt(diag.surface.level, 2) + " iso-line") << ", \\\n  "
      << L << " index 2 u 1:2 w l lc rgb '#00a0ff' lw 2 dt 2 title 'fitted surface line', \\\n  " << L
      << " index 3 u 1:2 w l lc rgb '#108030' lw 2.5 title '30-degree profile line'\n";
    const std::string script = path_in(dir, stem + ".gp");
    const std::string s = g.str();
    write_text_atomically(script, s);
    return finish_png(script, tmp, png);
  } catch (const std::exception& e) {
    std::cerr << "drumcal: warning: flow-pattern picture " << stem << " not made: " << e.what() << "\n";
    return false;
  }
}

bool plot_profiles(const std::string& dir, const std::string& stem,
                   const std::vector<ProfileSeries>& series, double omega, double radius,
                   const std::string& title) {
  try {
    std::ostringstream g;
    const std::string png = path_in(dir, stem + ".png"), tmp = path_in(dir, "." + stem + ".png.tmp");
    g << preamble("." + stem + ".png.tmp", 860, 600) << "set xlabel 'r / R along the 30-degree line'\n"
      << "set ylabel 'u_t [m/s] (positive with the wall)'\nset xrange [0:1]\nset grid\n"
      << "set key top left box opaque font ',10' noenhanced\n"
      << "set title " << dquote(title) << " noenhanced\n"
      << "set xzeroaxis lt -1\n";
    std::vector<std::string> parts;
    const char* colours[] = {"#b03a2e", "#1f5fbf", "#108030", "#8e44ad", "#d35400", "#555555"};
    for (size_t k = 0; k < series.size(); ++k) {
      const auto& s = series[k];
      const std::string name = stem + "_profile_" + std::to_string(k) + ".dat";  // in the script: relative
      const std::string file = path_in(dir, name);
      std::ostringstream d;
      d << "# " << s.label << "\n# r_over_R u_t_m_s" << (s.sigma.empty() ? "" : " sigma_m_s") << "\n";
      for (size_t i = 0; i < s.r_over_R.size(); ++i) {
        d << s.r_over_R[i] << " " << s.u_t[i];
        if (!s.sigma.empty()) d << " " << s.sigma[i];
        d << "\n";
      }
      if (s.r_over_R.empty()) d << (s.sigma.empty() ? "NaN NaN\n" : "NaN NaN NaN\n");
      write_text_atomically(file, d.str());
      const std::string col = colours[k % 6];
      std::string p = quote(name);
      if (!s.sigma.empty())
        p += " u 1:2:3 with yerrorbars pt 7 ps 1.0 lc rgb '" + col + "' title " + quote(s.label);
      else if (s.points_only)
        p += " u 1:2 with points pt 6 ps 1.3 lc rgb '" + col + "' title " + quote(s.label);
      else
        p += " u 1:2 with linespoints pt 7 ps 0.9 lw 2 lc rgb '" + col + "' title " + quote(s.label);
      parts.push_back(p);
      if (!s.sigma.empty() && !s.points_only)
        parts.push_back(quote(name) + " u 1:2 with lines lw 1.5 lc rgb '" + col + "' notitle");
    }
    if (omega != 0)
      parts.push_back(fmt(std::abs(omega) * radius, 6) +
                      "*x with lines dt 3 lw 1.5 lc rgb '#808080' title 'rigid rotation |omega| r'");
    g << "plot ";
    for (size_t k = 0; k < parts.size(); ++k) g << (k ? ", \\\n  " : "") << parts[k];
    g << "\n";
    const std::string script = path_in(dir, stem + ".gp");
    write_text_atomically(script, g.str());
    return finish_png(script, tmp, png);
  } catch (const std::exception& e) {
    std::cerr << "drumcal: warning: profile picture " << stem << " not made: " << e.what() << "\n";
    return false;
  }
}

std::vector<ProfileSeries> profile_series(const BedDiagnostics& diag, const std::string& label) {
  ProfileSeries bed, free;
  bed.label = label;
  free.label = label + " (freeboard: alpha below the iso-level)";
  free.points_only = true;
  for (const auto& p : diag.profile) {
    if (!p.valid) continue;
    ProfileSeries& s = p.in_bed ? bed : free;
    s.r_over_R.push_back(p.r_over_R);
    s.u_t.push_back(p.u_t);
  }
  std::vector<ProfileSeries> out{bed};
  if (!free.r_over_R.empty()) out.push_back(free);
  return out;
}

}  // namespace drumcal
