#include <shard/materials/point_driver.h>

#include <Eigen/Geometry>

#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

namespace shard::materials
{
  namespace
  {
    const std::vector<std::pair<std::string, PathKind>> path_names{{"uniaxial-strain", PathKind::uniaxial_strain},
                                                                   {"uniaxial-stress", PathKind::uniaxial_stress},
                                                                   {"hydrostatic", PathKind::hydrostatic},
                                                                   {"simple-shear", PathKind::simple_shear},
                                                                   {"pure-shear", PathKind::pure_shear},
                                                                   {"table", PathKind::table}};

    // Output order of F: 11 22 33 12 23 13 21 32 31.
    const int F_order[9][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {1, 2}, {0, 2}, {1, 0}, {2, 1}, {2, 0}};

    /// The unrotated F of the path at load fraction s in [0, 1] (lateral stretch for uniaxial stress).
    Matrix3
    path_F(const PathSpec &p, const double s, const double lateral)
    {
      const double e = p.final_strain * s;
      Matrix3      F = Matrix3::Identity();
      switch (p.kind)
        {
          case PathKind::uniaxial_strain:
            F(0, 0) = 1 + e;
            break;
          case PathKind::uniaxial_stress:
            F(0, 0) = 1 + e;
            F(1, 1) = F(2, 2) = lateral;
            break;
          case PathKind::hydrostatic:
            F *= 1 + e;
            break;
          case PathKind::simple_shear:
            F(0, 1) = e;
            break;
          case PathKind::pure_shear:
            F(0, 0) = 1 + e;
            F(1, 1) = 1 / (1 + e);
            break;
          case PathKind::table:
            break;
        }
      return F;
    }

    Matrix3
    rotation(const PathSpec &p, const double s)
    {
      if (p.rotation_angle == 0)
        return Matrix3::Identity();
      return Eigen::AngleAxisd(p.rotation_angle * s, p.rotation_axis.normalized()).toRotationMatrix();
    }

    /// F of a table at time t (linear interpolation).
    Matrix3
    table_F(const PathSpec &p, const double t)
    {
      if (t <= p.table_time.front())
        return p.table_F.front();
      for (std::size_t i = 1; i < p.table_time.size(); ++i)
        if (t <= p.table_time[i])
          {
            const double w = (t - p.table_time[i - 1]) / (p.table_time[i] - p.table_time[i - 1]);
            return (1 - w) * p.table_F[i - 1] + w * p.table_F[i];
          }
      return p.table_F.back();
    }
  } // namespace

  PathKind
  path_kind_from_name(const std::string &name)
  {
    for (const auto &[n, k] : path_names)
      if (n == name)
        return k;
    std::string known;
    for (const auto &n : path_kind_names())
      known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown path '" + name + "'; known paths: " + known);
  }

  std::vector<std::string>
  path_kind_names()
  {
    std::vector<std::string> names;
    for (const auto &entry : path_names)
      names.push_back(entry.first);
    return names;
  }

  std::vector<PointRecord>
  drive(const Material &law, const PathSpec &p)
  {
    if (p.increments == 0)
      throw std::invalid_argument("the path needs at least one increment");
    double duration = 0;
    if (p.kind == PathKind::table)
      {
        if (p.table_time.size() < 2 || p.table_time.size() != p.table_F.size())
          throw std::invalid_argument("a table path needs at least two rows of time and F");
        duration = p.table_time.back() - p.table_time.front();
      }
    else
      {
        if (!(p.strain_rate > 0))
          throw std::invalid_argument("the strain rate must be positive");
        duration = std::abs(p.final_strain) / p.strain_rate;
      }
    const double dt = duration / p.increments;
    const double t0 = p.kind == PathKind::table ? p.table_time.front() : 0.0;

    std::vector<double> state(law.n_state()), scratch(law.n_state()), trial(law.n_state());
    law.initialise(state.data());
    std::vector<PointRecord> records;
    Matrix3                  F_old   = p.kind == PathKind::table ? table_F(p, t0) : Matrix3::Identity();
    double                   lateral = 1.0;
    records.push_back({t0, F_old, state});
    for (unsigned int n = 1; n <= p.increments; ++n)
      {
        const double s = static_cast<double>(n) / p.increments;
        const double t = t0 + s * duration;
        auto         F_at = [&](const double lat) {
          return p.kind == PathKind::table ? table_F(p, t) : Matrix3(rotation(p, s) * path_F(p, s, lat));
        };
        Matrix3 F_new = F_at(lateral);
        if (p.kind == PathKind::uniaxial_stress)
          {
            // Secant iteration on the lateral stretch until sigma_yy (unrotated) vanishes.
            auto lateral_stress = [&](const double lat) {
              objective_update(law, p.scheme, F_old, F_at(lat), dt, state.data(), trial.data(), scratch.data());
              const Matrix3 R = rotation(p, s);
              return (R.transpose() * stress_of(trial.data()) * R)(1, 1);
            };
            const double de = p.final_strain / p.increments;
            double       x0 = lateral, x1 = lateral - 0.3 * de, f0 = lateral_stress(x0), f1 = lateral_stress(x1);
            for (int it = 0; it < 100 && std::abs(f1) > 1e-10 * (1 + std::abs(trial[0])) && f1 != f0; ++it)
              {
                const double x2 = x1 - f1 * (x1 - x0) / (f1 - f0);
                x0 = x1, f0 = f1, x1 = x2, f1 = lateral_stress(x1);
              }
            lateral = x1;
            F_new   = F_at(lateral);
          }
        objective_update(law, p.scheme, F_old, F_new, dt, state.data(), state.data(), scratch.data());
        records.push_back({t, F_new, state});
        F_old = F_new;
      }
    return records;
  }

  void
  read_deformation_table(const std::string &file, PathSpec &path)
  {
    std::ifstream in(file);
    if (!in)
      throw std::invalid_argument(file + ": cannot open the F(t) table");
    std::string line;
    std::getline(in, line); // header
    unsigned int number = 1;
    path.table_time.clear();
    path.table_F.clear();
    while (std::getline(in, line))
      {
        ++number;
        if (line.empty() || line[0] == '#')
          continue;
        std::stringstream   ss(line);
        std::string         cell;
        std::vector<double> v;
        while (std::getline(ss, cell, ','))
          v.push_back(std::stod(cell));
        if (v.size() < 10)
          throw std::invalid_argument(file + ":" + std::to_string(number) +
                                      ": expected time,F11,F22,F33,F12,F23,F13,F21,F32,F31");
        Matrix3 F;
        for (int k = 0; k < 9; ++k)
          F(F_order[k][0], F_order[k][1]) = v[1 + k];
        if (!path.table_time.empty() && !(v[0] > path.table_time.back()))
          throw std::invalid_argument(file + ":" + std::to_string(number) + ": times must increase");
        path.table_time.push_back(v[0]);
        path.table_F.push_back(F);
      }
    path.kind = PathKind::table;
  }

  std::string
  point_csv_header()
  {
    return "time,F11,F22,F33,F12,F23,F13,F21,F32,F31,sxx,syy,szz,sxy,syz,sxz,pressure,von_mises,"
           "eq_plastic_strain,damage,bulking_pressure,mu,yield_strength,elastic_energy,dissipated_energy";
  }

  std::string
  point_csv_row(const Material &law, const PointRecord &r)
  {
    std::ostringstream row;
    row << std::setprecision(12) << r.time;
    for (const auto &ij : F_order)
      row << ',' << r.F(ij[0], ij[1]);
    // "+ 0.0" turns a negative zero into a plain 0 in the text.
    for (int c = 0; c < 6; ++c)
      row << ',' << r.state[c] + 0.0;
    const double *s = r.state.data();
    row << ',' << law.pressure(s) + 0.0 << ',' << von_mises(stress_of(s)) << ',' << law.equivalent_plastic_strain(s)
        << ',' << law.damage(s) << ',' << law.bulking_pressure(s) << ',' << 1.0 / r.F.determinant() - 1.0 << ','
        << law.yield_strength(s) << ',' << s[slot::elastic_energy] << ',' << s[slot::dissipated_energy];
    return row.str();
  }
} // namespace shard::materials
