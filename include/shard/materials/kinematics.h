// Objective (incrementally objective) stress update at finite strain: turns the deformation
// gradients at the two ends of a step into the rotation-free Increment a Material consumes,
// plus the rotation that carries the old Cauchy stress to the orientation of the new
// configuration. Materials never rotate anything (material.h); this component does.
//
// Convention (both schemes): the stored stress sigma_n is the Cauchy stress in the spatial
// frame of configuration n. One step is
//     sigma_{n+1} = law( Q sigma_n Q^T , d eps ),
// where Q maps the orientation of configuration n onto that of n+1 and d eps is a symmetric
// strain increment expressed in the frame of configuration n+1 (so the law adds two tensors
// that live in the same frame). For an isotropic law this equals Q law(sigma_n, Q^T d eps Q) Q^T,
// i.e. integrating in the frame of configuration n and rotating the result.
//
// Schemes:
//  * hughes_winget (Hughes & Winget 1980, IJNME 15:1862; Simo & Hughes 1998, "Computational
//    Inelasticity", Ch. 8, objective integration algorithms; Belytschko, Liu & Moran 2000,
//    "Nonlinear Finite Elements for Continua and Structures", Ch. 5, objective rates and their
//    incrementally objective integration): midpoint velocity gradient
//        L dt = (F_{n+1} - F_n) F_mid^-1,  F_mid = (F_n + F_{n+1}) / 2,
//    D dt = sym(L dt), W dt = skew(L dt), Q = (I - W dt/2)^-1 (I + W dt/2).
//    D lives in the midpoint configuration; it is pushed to configuration n+1 with the
//    half-step Cayley rotation Q_h = (I - W dt/4)^-1 (I + W dt/4):
//        d eps = Q_h (D dt) Q_h^T.
//    Without that push the scheme is still objective but only first order in the coupling of
//    spin and stretch (measured: a loading superposed on a 90-degree rotation differs from the
//    rotated unrotated solution by 4e-4 at 1600 steps, order 1); with it, 2e-7, order 2.
//    For a rigid step F_{n+1} = dR F_n the midpoint L dt is exactly 2 (dR - I)(dR + I)^-1, the
//    Cayley generator of dR, so D = 0 and Q = dR exactly, for any rotation angle below 180
//    degrees per step.
//  * polar (Rubinstein & Atluri 1983, CMAME 36:277; the scheme of the seed paper): polar
//    decomposition of the incremental deformation gradient f = F_{n+1} F_n^-1 = R U (U from the
//    eigen-decomposition of f^T f, Eigen::SelfAdjointEigenSolver), Q = R, and the logarithmic
//    strain increment ln U (a tensor on configuration n) pushed to n+1:
//        d eps = R ln(U) R^T = ln(V),  V = (f f^T)^(1/2).
//    ln U rather than U - I: logarithmic increments add exactly along a path of fixed principal
//    stretch directions (uniaxial strain, hydrostatic), so the unrotated hypoelastic path is
//    integrated without step-size error there; U - I differs by (ln U)^2 / 2 per step, an O(dt)
//    global drift. Exact for rigid steps of any angle (U = I, R = f), and discretely exact under
//    any superposed rotation F = Q(t) F_u(t): f = Q_{n+1} f_u Q_n^T gives R = Q_{n+1} R_u Q_n^T
//    and ln V = Q_{n+1} ln V_u Q_{n+1}^T, so sigma_n = Q_n sigma_u,n Q_n^T to round-off (for an
//    isotropic law). Uses the iterative SelfAdjointEigenSolver::compute: computeDirect is twice as
//    fast but loses ~1e-7 relative on repeated stretches (uniaxial strain).
//
// Default: hughes_winget. Both are exact for rigid rotations of any size and agree with each
// other to O(dt^2) (measured order 2.00). Hughes-Winget needs 3x3 inverses only, no eigen-solve:
// ~130 ns per point against ~650 ns for polar (g++ -O2, one core), which matters next to a law
// update budget of ~200 ns (issue 3: JH-2 at 5e6 updates/s); it is the usual choice of
// explicit codes, and its objectivity error under a superposed rotation during loading is
// second order in the strain per step (~1e-6 relative at 1600 steps of a 30 % shear; explicit
// impact steps are far smaller). Choose "polar" for the seed paper's scheme or where the
// discretely exact objectivity and exact log strain on coaxial paths are worth 5x the cost.
#pragma once

#include <shard/materials/material.h>

#include <string>
#include <vector>

namespace shard::materials
{
  enum class RotationScheme
  {
    hughes_winget,
    polar
  };

  inline constexpr RotationScheme default_rotation_scheme = RotationScheme::hughes_winget;

  /// "hughes-winget" or "polar"; anything else throws std::invalid_argument listing both.
  RotationScheme           rotation_scheme_from_name(const std::string &name);
  std::string              rotation_scheme_name(RotationScheme scheme);
  std::vector<std::string> rotation_scheme_names();

  /// Rotation-free increment for the law and the rotation Q (configuration n -> n+1 frame).
  struct ObjectiveIncrement
  {
    Increment increment;
    Matrix3   rotation = Matrix3::Identity();
  };

  /// Kinematics of one step from F_n (F_old) to F_{n+1} (F_new). Throws std::domain_error if
  /// det F_old or det F_new is not positive, or (Hughes-Winget) the midpoint gradient is
  /// singular (a rigid step of 180 degrees or more).
  ObjectiveIncrement objective_increment(RotationScheme scheme, const Matrix3 &F_old, const Matrix3 &F_new, double dt);

  /// state_out = state_in with its stress (first six doubles) replaced by Q sigma Q^T; the other
  /// n_state - 6 doubles are copied. state_out may alias state_in.
  void rotate_state_stress(const Matrix3 &Q, const double *state_in, double *state_out, unsigned int n_state);

  /// One objective step of a law: scratch (law.n_state() doubles) receives state_old with the
  /// rotated stress, then law.update(increment, scratch, state_new). state_new may alias
  /// state_old; scratch must not alias either.
  void objective_update(const Material &law, const ObjectiveIncrement &kinematics, const double *state_old, double *state_new,
                        double *scratch);

  /// Convenience: objective_increment followed by the update above.
  void objective_update(const Material &law, RotationScheme scheme, const Matrix3 &F_old, const Matrix3 &F_new, double dt,
                        const double *state_old, double *state_new, double *scratch);
} // namespace shard::materials
