// The constitutive-law contract (docs/architecture.md, "a material is a const pointwise law"):
// a law receives the rotation-free kinematics of one step at one point (the strain increment
// D dt in the unrotated frame, the volume ratio J = rho_0 / rho, dt) and its old state, and
// returns the unrotated Cauchy stress and the new state. It never rotates anything (the
// objective update in materials/kinematics.h does, Hughes & Winget 1980 or Rubinstein & Atluri
// 1983) and does not know whether it runs at a peridynamic particle, an FE quadrature point or
// in the single-point driver. State is a fixed number of doubles per point, laid out by the
// container that owns it (contiguous per point); the first six are always the stress.
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

namespace shard::materials
{
  using Matrix3 = Eigen::Matrix3d;

  /// Rotation-free kinematics of one increment at one point.
  struct Increment
  {
    Matrix3 strain_increment = Matrix3::Zero(); ///< D dt in the unrotated frame (symmetric) [-]
    double  J_old            = 1.0;              ///< rho_0 / rho at the start of the increment [-]
    double  J                = 1.0;              ///< rho_0 / rho at the end [-]
    double  dt               = 0.0;              ///< [s]
  };

  /// Voigt order of the stress entries of a state: xx, yy, zz, xy, yz, xz (tension positive).
  namespace slot
  {
    inline constexpr unsigned int stress = 0; ///< six entries
    /// Energy densities per unit reference volume, accumulated by every law [J/m^3].
    inline constexpr unsigned int elastic_energy    = 6;
    inline constexpr unsigned int dissipated_energy = 7;
    inline constexpr unsigned int n_common          = 8;
  } // namespace slot

  /// Stress tensor from / to the six Voigt entries of a state.
  Matrix3 stress_of(const double *state);
  void    set_stress(const Matrix3 &sigma, double *state);

  class Material
  {
  public:
    virtual ~Material() = default;

    virtual std::string name() const = 0;

    /// Doubles of state per point (at least slot::n_common) and their names, for output.
    virtual unsigned int             n_state() const = 0;
    virtual std::vector<std::string> state_names() const = 0;

    /// State of a point at rest in the reference configuration.
    virtual void initialise(double *state) const;

    /// Advance one point: read state_old, write state_new (may alias state_old).
    virtual void update(const Increment &increment, const double *state_old, double *state_new) const = 0;

    /// Reference density [kg/m^3].
    virtual double density() const = 0;

    /// Longitudinal wave speed at the current state, for the stable time step [m/s].
    virtual double wave_speed(const double *state) const = 0;

    /// Small-strain bulk and shear moduli of the reference state [Pa] (0 for a rigid law): the
    /// scales of peridynamic micromoduli, stabilisation, contact and critical stretch.
    virtual double reference_bulk_modulus() const  = 0;
    virtual double reference_shear_modulus() const = 0;

    /// Scalar outputs every law defines (NaN where a law has no such quantity).
    virtual double pressure(const double *state) const;          ///< -tr(sigma)/3 [Pa]
    virtual double equivalent_plastic_strain(const double *) const; ///< [-]
    virtual double damage(const double *) const;                    ///< [-]
    virtual double yield_strength(const double *) const;            ///< [Pa]
    virtual double bulking_pressure(const double *) const;          ///< [Pa]

    /// Strengths of the intact material at rest, for the coupled core's growth criterion
    /// (Coupling/adaptivity; NaN where a law has none): the largest hydrostatic tension [Pa],
    /// and the equivalent stress at which it yields at pressure P with the rate term off [Pa].
    virtual double tensile_limit() const;
    virtual double intact_yield_strength(double pressure) const;
  };

  /// von Mises equivalent stress sqrt(3/2 s:s).
  double von_mises(const Matrix3 &sigma);
} // namespace shard::materials
