#pragma once
/// \file flow_field.hpp
/// Cell-centred fields of the two-fluid model on a DrumMesh, SI units. Velocities are Cartesian
/// components in the lab frame (x horizontal, y up; the drum turns at omega about +z).
#include <Eigen/Dense>

namespace drumcal {

struct FlowField {
  Eigen::VectorXd alpha_s;  ///< solids volume fraction [-]
  Eigen::VectorXd us_x, us_y;  ///< solids velocity [m/s]
  Eigen::VectorXd ug_x, ug_y;  ///< gas velocity [m/s]
  Eigen::VectorXd p;        ///< shared pressure, relative [Pa]
  Eigen::VectorXd p_s;      ///< solids (granular + frictional) pressure [Pa]
  Eigen::VectorXd theta;    ///< granular temperature [m2/s2]
  Eigen::VectorXd mu_s;     ///< solids shear viscosity mu_col + mu_kin + mu_fr [Pa s]

  void resize(int n) {
    for (Eigen::VectorXd* v : {&alpha_s, &us_x, &us_y, &ug_x, &ug_y, &p, &p_s, &theta, &mu_s})
      v->setZero(n);
  }
  int size() const { return static_cast<int>(alpha_s.size()); }
};

}  // namespace drumcal
