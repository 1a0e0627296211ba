#include <shard/base/format.h>
#include <shard/materials/kinematics.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include <cmath>
#include <stdexcept>

namespace shard::materials
{
  namespace
  {
    /// Cayley transform (I - A)^-1 (I + A) of a skew tensor A: a proper rotation.
    Matrix3
    cayley(const Matrix3 &A)
    {
      return (Matrix3::Identity() - A).inverse() * (Matrix3::Identity() + A);
    }

    void
    check_jacobian(double J, const char *which)
    {
      if (!(J > 0.0) || !std::isfinite(J))
        throw std::domain_error(std::string("objective update: det ") + which + " = " + number_text(J) +
                                " is not positive (inverted or degenerate point)");
    }

    ObjectiveIncrement
    hughes_winget(const Matrix3 &F_old, const Matrix3 &F_new)
    {
      const Matrix3 F_mid = 0.5 * (F_old + F_new);
      const double  J_mid = F_mid.determinant();
      if (!(J_mid > 0.0) || !std::isfinite(J_mid))
        throw std::domain_error("objective update (hughes-winget): midpoint deformation gradient is singular "
                                "(a step rotates by 180 degrees or more; reduce the time step)");
      const Matrix3 Ldt = (F_new - F_old) * F_mid.inverse();
      const Matrix3 Ddt = 0.5 * (Ldt + Ldt.transpose());
      const Matrix3 Wdt = 0.5 * (Ldt - Ldt.transpose());

      ObjectiveIncrement out;
      out.rotation = cayley(0.5 * Wdt);
      // D lives in the midpoint configuration: push it to n+1 with the half-step rotation.
      const Matrix3 Qh               = cayley(0.25 * Wdt);
      const Matrix3 de               = Qh * Ddt * Qh.transpose();
      out.increment.strain_increment = 0.5 * (de + de.transpose());
      return out;
    }

    ObjectiveIncrement
    polar(const Matrix3 &F_old, const Matrix3 &F_new)
    {
      const Matrix3 f = F_new * F_old.inverse();
      // f^T f - I from G = f - I, without the cancellation of forming f^T f first.
      const Matrix3 G = f - Matrix3::Identity();
      Matrix3       E = G + G.transpose() + G.transpose() * G;
      E             = 0.5 * (E + E.transpose());
      const Eigen::SelfAdjointEigenSolver<Matrix3> eig(E);
      if (eig.info() != Eigen::Success)
        throw std::domain_error("objective update (polar): eigen-decomposition of f^T f failed");
      const Matrix3         &N = eig.eigenvectors();
      const Eigen::Vector3d  e = eig.eigenvalues();
      Eigen::Vector3d        inv_stretch, log_stretch;
      for (int i = 0; i < 3; ++i)
      {
        if (!(e[i] > -1.0))
          throw std::domain_error("objective update (polar): incremental deformation gradient is singular");
        inv_stretch[i] = 1.0 / std::sqrt(1.0 + e[i]);
        log_stretch[i] = 0.5 * std::log1p(e[i]);
      }
      const Matrix3 R    = f * N * inv_stretch.asDiagonal() * N.transpose();
      const Matrix3 lnU  = N * log_stretch.asDiagonal() * N.transpose();
      const Matrix3 lnV  = R * lnU * R.transpose();

      ObjectiveIncrement out;
      out.rotation                   = R;
      out.increment.strain_increment = 0.5 * (lnV + lnV.transpose());
      return out;
    }
  } // namespace

  RotationScheme
  rotation_scheme_from_name(const std::string &name)
  {
    if (name == "hughes-winget")
      return RotationScheme::hughes_winget;
    if (name == "polar")
      return RotationScheme::polar;
    std::string known;
    for (const auto &n : rotation_scheme_names())
      known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown rotation scheme '" + name + "'; known: " + known);
  }

  std::string
  rotation_scheme_name(RotationScheme scheme)
  {
    switch (scheme)
    {
      case RotationScheme::hughes_winget:
        return "hughes-winget";
      case RotationScheme::polar:
        return "polar";
    }
    return "unknown";
  }

  std::vector<std::string>
  rotation_scheme_names()
  {
    return {"hughes-winget", "polar"};
  }

  ObjectiveIncrement
  objective_increment(RotationScheme scheme, const Matrix3 &F_old, const Matrix3 &F_new, double dt)
  {
    const double J_old = F_old.determinant();
    const double J_new = F_new.determinant();
    check_jacobian(J_old, "F_old");
    check_jacobian(J_new, "F_new");
    ObjectiveIncrement out = scheme == RotationScheme::polar ? polar(F_old, F_new) : hughes_winget(F_old, F_new);
    out.increment.J_old    = J_old;
    out.increment.J        = J_new;
    out.increment.dt       = dt;
    return out;
  }

  void
  rotate_state_stress(const Matrix3 &Q, const double *state_in, double *state_out, unsigned int n_state)
  {
    const Matrix3 sigma = Q * stress_of(state_in) * Q.transpose();
    if (state_out != state_in)
      for (unsigned int i = 6; i < n_state; ++i)
        state_out[i] = state_in[i];
    set_stress(sigma, state_out);
  }

  void
  objective_update(const Material &law, const ObjectiveIncrement &kinematics, const double *state_old, double *state_new,
                   double *scratch)
  {
    rotate_state_stress(kinematics.rotation, state_old, scratch, law.n_state());
    law.update(kinematics.increment, scratch, state_new);
  }

  void
  objective_update(const Material &law, RotationScheme scheme, const Matrix3 &F_old, const Matrix3 &F_new, double dt,
                   const double *state_old, double *state_new, double *scratch)
  {
    objective_update(law, objective_increment(scheme, F_old, F_new, dt), state_old, state_new, scratch);
  }
} // namespace shard::materials
