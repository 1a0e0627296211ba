// Johnson-Holmquist II ceramic model (Johnson & Holmquist 1994, "An improved computational
// constitutive model for brittle materials", AIP Conf. Proc. 309, 981; equations as collected in
// ../shared/docs/physics.md section 2, LS-DYNA *MAT_110 / *MAT_JOHNSON_HOLMQUIST_CERAMICS).
// The standard model, no modification: intact and fractured strength with the rate term (only
// above the reference rate), SFMAX cap, damage D = sum d eps_p / eps_p^f with an optional
// failure-strain floor, polynomial EOS in compression and K1 mu in tension cut off at
// -T (1 - D), bulking with beta, radial return on the deviator. By default (option
// implicit_damage) the return is backward Euler in D and dP: the strength of a step is that of
// its own end state, sigma_y(P_{n+1}, D_{n+1}) with P_{n+1} including the step's bulking (a
// scalar equation in d eps_p, safeguarded Newton; issue 12). implicit_damage = false is
// explicit in both (sigma_y(P_trial, D_n) with dP_n, as EPIC and LS-DYNA *MAT_110); see
// src/materials/jh2.cc.
#pragma once

#include <shard/materials/material.h>

#include <string>
#include <vector>

namespace shard::materials
{
  /// JH-2 parameters in SI units. Names follow the shipped CSV keys; the LS-DYNA *MAT_110 field
  /// name is given in brackets.
  struct Jh2Parameters
  {
    double density                = 0;   ///< [RO] rho_0 [kg/m^3]
    double shear_modulus          = 0;   ///< [G] [Pa]
    double A                      = 0;   ///< [A] intact strength coefficient [-]
    double B                      = 0;   ///< [B] fractured strength coefficient [-]
    double C                      = 0;   ///< [C] strain-rate coefficient [-]
    double M                      = 0;   ///< [M] fractured strength exponent [-]
    double N                      = 0;   ///< [N] intact strength exponent [-]
    double reference_strain_rate  = 1.0; ///< [EPSI] eps_dot_0 [1/s]
    double tensile_strength       = 0;   ///< [T] maximum hydrostatic tension T [Pa]
    double max_fractured_strength = 1e20; ///< [SFMAX] cap of sigma_f*, normalised by sigma_HEL [-]
    double hel                    = 0;   ///< [HEL] Hugoniot elastic limit (axial stress) [Pa]
    double pressure_hel           = 0;   ///< [PHEL] pressure at the HEL [Pa]
    double bulking_fraction       = 0;   ///< [BETA] fraction of the deviatoric energy loss turned into pressure, in [0, 1]
    double D1                     = 0;   ///< [D1] failure strain coefficient [-]
    double D2                     = 0;   ///< [D2] failure strain exponent [-]
    double K1                     = 0;   ///< [K1] bulk modulus [Pa]
    double K2                     = 0;   ///< [K2] [Pa]
    double K3                     = 0;   ///< [K3] [Pa]
    /// [EFMIN] lower bound of eps_p^f = D1 (P* + T*)^D2 (guards P* + T* near 0). 0 means no
    /// floor: then eps_p^f -> 0 as P* -> -T* and any plastic strain there fails the point (D = 1).
    double failure_strain_floor = 0;

    /// Option, not a material constant: true (default) evaluates the strength of the radial
    /// return at the step's end state, damage D_{n+1} and pressure P_{n+1} with the bulking
    /// dP_{n+1}(D_{n+1}) of the same step (backward Euler in D and dP, a scalar equation in
    /// d eps_p solved by safeguarded Newton; a snap-back step fails the point, D = 1); false
    /// uses D_n and dP_n (explicit, as LS-DYNA *MAT_110). See src/materials/jh2.cc.
    bool implicit_damage = true;

    /// sigma_HEL = 1.5 (HEL - P_HEL) (Johnson & Holmquist 1994; physics.md section 2).
    double sigma_hel() const { return 1.5 * (hel - pressure_hel); }
  };

  /// Agreement of HEL, P_HEL, G and the EOS (physics.md section 2, "Consistency"):
  /// P_HEL = K1 mu + K2 mu^2 + K3 mu^3 solved for mu_HEL, and the uniaxial-strain elastic
  /// deviator at that compression, sigma_HEL = 2 G mu_HEL / (1 + mu_HEL), against
  /// 1.5 (HEL - P_HEL).
  struct ConsistencyReport
  {
    double      mu_hel                    = 0; ///< [-]
    double      sigma_hel_from_hel_phel   = 0; ///< 1.5 (HEL - PHEL) [Pa]
    double      sigma_hel_uniaxial_strain = 0; ///< 2 G mu_HEL / (1 + mu_HEL) [Pa]
    /// |from_hel_phel - uniaxial_strain| / uniaxial_strain [-]
    double      relative_mismatch = 0;
    bool        consistent        = true; ///< relative_mismatch <= tolerance
    std::string message;                  ///< states both figures and the mismatch
  };

  /// Default tolerance of check_consistency (issue 3: "disagree beyond 2 %").
  inline constexpr double jh2_consistency_tolerance = 0.02;

  ConsistencyReport check_consistency(const Jh2Parameters &p, double tolerance = jh2_consistency_tolerance);

  /// Physically impossible values, one message per problem, each naming the key and its
  /// LS-DYNA name, e.g. "bulking_fraction [BETA] = 1.5 must lie in [0, 1]". Empty if valid.
  std::vector<std::string> validate(const Jh2Parameters &p);

  /// Entries of a JH-2 state after the common eight (slot::n_common).
  namespace jh2_slot
  {
    inline constexpr unsigned int eq_plastic_strain = slot::n_common + 0; ///< eps_p [-]
    inline constexpr unsigned int damage            = slot::n_common + 1; ///< D [-]
    inline constexpr unsigned int bulking_pressure  = slot::n_common + 2; ///< dP [Pa]
    inline constexpr unsigned int mu                = slot::n_common + 3; ///< rho/rho_0 - 1 [-]
    /// sigma_y at (P_{n+1}, D_{n+1}, rate); with implicit_damage = false at (P_trial, D_{n+1}) [Pa]
    inline constexpr unsigned int yield_strength    = slot::n_common + 4;
    inline constexpr unsigned int plastic_work      = slot::n_common + 5; ///< sum of deviatoric plastic work [J/m^3]
    inline constexpr unsigned int bulking_energy    = slot::n_common + 6; ///< energy moved into pressure by bulking [J/m^3]
    inline constexpr unsigned int cutoff_energy     = slot::n_common + 7; ///< stored energy released when D lowers the tension cut-off [J/m^3]
    inline constexpr unsigned int strain_rate       = slot::n_common + 8; ///< equivalent strain rate of the last step [1/s]
    inline constexpr unsigned int n_state           = slot::n_common + 9;
  } // namespace jh2_slot

  class Jh2 : public Material
  {
  public:
    /// Throws std::invalid_argument with the validate() messages if the set is impossible.
    explicit Jh2(const Jh2Parameters &parameters);

    std::string              name() const override { return "jh2"; }
    unsigned int             n_state() const override { return jh2_slot::n_state; }
    std::vector<std::string> state_names() const override;
    /// Zero stress, strains and energies; yield_strength = strength at P = 0, D = 0.
    void   initialise(double *state) const override;
    void   update(const Increment &increment, const double *state_old, double *state_new) const override;
    double density() const override { return p.density; }
    double reference_bulk_modulus() const override { return p.K1; }
    double reference_shear_modulus() const override { return p.shear_modulus; }
    /// sqrt((dP/dmu + 4 G / 3) / rho_0) with the EOS tangent at the current mu (physics.md sec. 1).
    double wave_speed(const double *state) const override;

    double pressure(const double *state) const override;
    double equivalent_plastic_strain(const double *state) const override;
    double damage(const double *state) const override;
    double yield_strength(const double *state) const override;
    double bulking_pressure(const double *state) const override;
    /// T [Pa].
    double tensile_limit() const override { return p.tensile_strength; }
    /// sigma_HEL sigma_i*(P) (JH 1994 eq. 2, rate factor 1) [Pa].
    double intact_yield_strength(double pressure) const override { return sigma_hel_ * intact_strength(pressure); }

    const Jh2Parameters &parameters() const { return p; }

    // Closed forms of the model, public so tests and plots use the same expressions.
    /// Rate factor 1 + C ln(eps_dot / eps_dot_0), 1 at or below the reference rate.
    double rate_factor(double equivalent_strain_rate) const;
    /// sigma_i* = A (P* + T*)^N R, 0 when P* + T* <= 0 (normalised).
    double intact_strength(double pressure, double rate_factor = 1.0) const;
    /// sigma_f* = min(B P*^M R, SFMAX), 0 when P* <= 0 (normalised).
    double fractured_strength(double pressure, double rate_factor = 1.0) const;
    /// sigma_y = sigma_HEL (sigma_i* - D (sigma_i* - sigma_f*)) [Pa].
    double strength(double pressure, double damage, double rate_factor = 1.0) const;
    /// eps_p^f = max(D1 (P* + T*)^D2, EFMIN); 0 (immediate failure) when P* + T* <= 0 and no floor.
    double failure_strain(double pressure) const;
    /// K1 mu + K2 mu^2 + K3 mu^3 (mu >= 0), K1 mu (mu < 0); without dP and the cut-off.
    double eos_pressure(double mu) const;
    /// Stored volumetric energy per unit reference volume, W = -int_1^J P dJ, of
    /// P(mu) = max(eos_pressure(mu) + dP, -T (1 - D)) at fixed dP and D.
    double volumetric_energy(double mu, double bulking_pressure, double damage) const;

  private:
    Jh2Parameters p;
    double        sigma_hel_;
  };
} // namespace shard::materials
