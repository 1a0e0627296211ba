// Johnson-Cook plasticity for steel projectiles (Johnson & Cook 1983, 7th Int. Symp.
// Ballistics): J2 flow with sigma_y = (A + B eps_p^N)(1 + C ln eps_dot*)(1 - T*^M),
// eps_dot* = eps_dot / eps_dot_0 (the rate term only above the reference rate, as for JH-2),
// T* = (T - T_room)/(T_melt - T_room). Radial return with a Newton solve for the plastic
// increment (Simo & Hughes 1998, Box 3.1 with nonlinear hardening). Pressure hypoelastic,
// p_{n+1} = p_n - K tr(d eps). Optional adiabatic heating dT = chi sigma_y d eps_p / (rho c_p)
// with the Taylor-Quinney factor chi = 0.9 (Taylor & Quinney 1934), for thermal softening.
// The rigid model (no stress, no wave speed limit) is here too: projectiles that do not deform.
#pragma once

#include <shard/materials/material.h>

namespace shard::materials
{
  struct JohnsonCookParameters
  {
    double density               = 0;    ///< RO [kg/m^3]
    double youngs_modulus        = 0;    ///< E [Pa]
    double poisson_ratio         = 0;    ///< PR [-]
    double A                     = 0;    ///< initial yield stress [Pa]
    double B                     = 0;    ///< hardening modulus [Pa]
    double N                     = 1;    ///< hardening exponent [-]
    double C                     = 0;    ///< strain-rate coefficient [-]
    double M                     = 1;    ///< thermal-softening exponent [-]
    double melting_temperature   = 1793; ///< TM [K]
    double room_temperature      = 294;  ///< TR [K]
    double reference_strain_rate = 1;    ///< EPSO [1/s]
    double specific_heat         = 477;  ///< CP [J/(kg K)]
    bool   adiabatic_heating     = false;
    double taylor_quinney        = 0.9; ///< fraction of plastic work turned into heat [-]

    double bulk_modulus() const { return youngs_modulus / (3 * (1 - 2 * poisson_ratio)); }
    double shear_modulus() const { return youngs_modulus / (2 * (1 + poisson_ratio)); }
  };

  /// Problems of a parameter set, one message per problem naming the key (LS-DYNA name).
  std::vector<std::string> validate(const JohnsonCookParameters &p);

  class JohnsonCook : public Material
  {
  public:
    /// Throws std::invalid_argument with the messages of validate().
    explicit JohnsonCook(const JohnsonCookParameters &parameters);

    /// State after the common slots: equivalent plastic strain, temperature, yield strength.
    static constexpr unsigned int eq_plastic_strain_slot = slot::n_common;
    static constexpr unsigned int temperature_slot       = slot::n_common + 1;
    static constexpr unsigned int yield_slot             = slot::n_common + 2;

    std::string              name() const override { return "johnson-cook"; }
    unsigned int             n_state() const override { return slot::n_common + 3; }
    std::vector<std::string> state_names() const override;
    void   initialise(double *state) const override;
    void   update(const Increment &increment, const double *state_old, double *state_new) const override;
    double density() const override { return p.density; }
    double reference_bulk_modulus() const override { return p.youngs_modulus / (3 * (1 - 2 * p.poisson_ratio)); }
    double reference_shear_modulus() const override { return p.youngs_modulus / (2 * (1 + p.poisson_ratio)); }
    double wave_speed(const double *) const override;
    double equivalent_plastic_strain(const double *state) const override { return state[eq_plastic_strain_slot]; }
    double yield_strength(const double *state) const override { return state[yield_slot]; }
    /// A, the initial yield stress (no strain, rate or thermal terms) [Pa].
    double intact_yield_strength(double) const override { return p.A; }

    /// sigma_y(eps_p, eps_dot, T) of Johnson & Cook 1983 [Pa].
    double flow_stress(double eps_p, double strain_rate, double temperature) const;

  private:
    JohnsonCookParameters p;
  };

  class Rigid : public Material
  {
  public:
    explicit Rigid(double density);
    std::string              name() const override { return "rigid"; }
    unsigned int             n_state() const override { return slot::n_common; }
    std::vector<std::string> state_names() const override;
    void   update(const Increment &, const double *state_old, double *state_new) const override;
    double density() const override { return rho; }
    double reference_bulk_modulus() const override { return 0.0; }
    double reference_shear_modulus() const override { return 0.0; }
    /// A rigid body does not limit the time step.
    double wave_speed(const double *) const override { return 0.0; }

  private:
    double rho;
  };
} // namespace shard::materials
