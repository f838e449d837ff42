/// drumcal closures SCENE --alpha A --theta T [...]: every closure value of the scene's models at
/// one local state, as JSON on stdout (forward/closure_report.hpp). A user's way to see what a
/// model does, and a test hook.
#include <nlohmann/json.hpp>

#include <cmath>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "forward/closure_report.hpp"
#include "scene/scene_io.hpp"

namespace drumcal::app {

namespace {

struct ClosureOptions {
  std::string scene;
  std::vector<std::string> sets;
  double alpha = 0.0;
  double theta = 0.0;
  double i2d = 0.0;
  double div_u = 0.0;
  double slip = 0.0;
  double wall_slip = 0.0;
};

void require(bool ok, const std::string& option, const std::string& what, double v) {
  if (!ok)
    throw InputError("option " + option + " = " + format_double(v) + ": " + what);
}

nlohmann::json report(const ClosureOptions& o) {
  const Scene s = load_scene(o.scene, o.sets);
  require(std::isfinite(o.alpha) && o.alpha >= 0.0 && o.alpha < 1.0, "--alpha",
          "the solids fraction must be in [0, 1)", o.alpha);
  require(std::isfinite(o.theta) && o.theta >= 0.0, "--theta",
          "the granular temperature must be >= 0 m2 s-2", o.theta);
  require(std::isfinite(o.i2d) && o.i2d >= 0.0, "--i2d", "I2D must be >= 0 s-2", o.i2d);
  require(std::isfinite(o.div_u), "--div-u", "must be finite", o.div_u);
  require(std::isfinite(o.slip) && o.slip >= 0.0, "--slip",
          "the gas-solid slip |v_s - v_g| must be >= 0 m/s", o.slip);
  require(std::isfinite(o.wall_slip), "--wall-slip", "must be finite", o.wall_slip);

  ClosureState st;
  st.alpha = o.alpha;
  st.theta = o.theta;
  st.i2d = o.i2d;
  st.div_u = o.div_u;
  st.slip = o.slip;
  st.wall_slip = o.wall_slip;
  return drumcal::closure_report(s, st);
}

}  // namespace

void register_closures(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "closures",
      "Print, as JSON on stdout, every closure value of a scene's models at one local state: "
      "g0, p_s, the KTGF viscosities, conductivity and dissipation, drag K_sg, the frictional "
      "viscosity and pressure (with I, mu(I) for mu_i), and the Johnson-Jackson wall stress (both parts) and energy flux, "
      "with the parameters used. SI units.");
  auto o = std::make_shared<ClosureOptions>();
  cmd->add_option("scene", o->scene, "scene file (TOML)")->required();
  cmd->add_option("--alpha", o->alpha, "solids volume fraction alpha_s [-], in [0, 1)")->required();
  cmd->add_option("--theta", o->theta, "granular temperature Theta_s [m2 s-2] (floored at "
                  "numerics.regularisation.theta_min_m2s2)")->required();
  cmd->add_option("--i2d", o->i2d, "second invariant of the strain-rate deviator I2D [s-2] "
                  "(floored at numerics.regularisation.i2d_floor_s2)")->capture_default_str();
  cmd->add_option("--div-u", o->div_u, "solids velocity divergence [s-1] (Eq. 15)")
      ->capture_default_str();
  cmd->add_option("--slip", o->slip, "gas-solid slip |v_s - v_g| [m/s] for the drag K_sg")
      ->capture_default_str();
  cmd->add_option("--wall-slip", o->wall_slip,
                  "solids tangential velocity relative to the wall U_sw [m/s] (Eq. 26)")
      ->capture_default_str();
  cmd->add_option("--set", o->sets, "override a scene key, KEY=VALUE (repeatable)")
      ->allow_extra_args(false);
  cmd->callback([o] { std::cout << report(*o).dump(2) << "\n"; });
}

}  // namespace drumcal::app
