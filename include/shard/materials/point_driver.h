// The single-point driver: one material point taken along a prescribed deformation path
// F(t) with the objective update of kinematics.h, as `shard material` does. Paths: uniaxial
// strain, uniaxial stress (lateral stretches iterated until the lateral stresses vanish),
// hydrostatic, simple shear, pure shear, any of these superposed on a rigid rotation growing
// linearly in time, and a table of F(t).
#pragma once

#include <shard/materials/kinematics.h>
#include <shard/materials/material.h>

#include <string>
#include <vector>

namespace shard::materials
{
  enum class PathKind
  {
    uniaxial_strain,
    uniaxial_stress,
    hydrostatic,
    simple_shear,
    pure_shear,
    table
  };

  /// "uniaxial-strain", "uniaxial-stress", "hydrostatic", "simple-shear", "pure-shear", "table".
  PathKind                 path_kind_from_name(const std::string &name);
  std::vector<std::string> path_kind_names();

  struct PathSpec
  {
    PathKind    kind          = PathKind::uniaxial_strain;
    double      final_strain  = -0.01; ///< engineering strain (stretch - 1) or shear gamma at the end
    double      strain_rate   = 1e3;   ///< |d strain / dt| [1/s]; sets the duration
    unsigned    increments    = 1000;
    double      rotation_angle = 0;    ///< superposed rigid rotation at the end [rad]
    Eigen::Vector3d rotation_axis = Eigen::Vector3d(0, 0, 1);
    std::vector<double>  table_time;     ///< kind == table
    std::vector<Matrix3> table_F;        ///< kind == table
    RotationScheme       scheme = default_rotation_scheme;
  };

  /// One output row: time, F, the state after the increment.
  struct PointRecord
  {
    double              time = 0;
    Matrix3             F    = Matrix3::Identity();
    std::vector<double> state;
  };

  /// Drive the law along the path; the first record is the initial state.
  /// Throws std::invalid_argument for an inconsistent path (e.g. an empty table).
  std::vector<PointRecord> drive(const Material &law, const PathSpec &path);

  /// Read a table of F(t): CSV with the columns time,F11,F22,F33,F12,F23,F13,F21,F32,F31.
  void read_deformation_table(const std::string &file, PathSpec &path);

  /// The CSV header of `shard material` output and one row of it: the 23 columns of issue 3
  /// (time, F, stress, pressure, von Mises, eps_p, damage, bulking pressure, mu, yield strength),
  /// then the energy densities elastic_energy and dissipated_energy [J/m^3].
  std::string point_csv_header();
  std::string point_csv_row(const Material &law, const PointRecord &record);
} // namespace shard::materials
