// The contract between the explicit integrator and whatever it advances (the FE far field now;
// the peridynamic region, the coupling and contact later, each as an ExplicitSystem, combined
// by a composite). The integrator never sees a mesh or a particle, only these operations, in
// the spirit of MFEM's TimeDependentOperator and deal.II step-48/67.
#pragma once

namespace shard::time
{
  /// Energies of a system at the current state [J].
  struct Energies
  {
    double kinetic       = 0;
    double strain        = 0;
    double external_work = 0; ///< work done on the system by loads, supports and dashpots
    /// Sum of |work increments|: an upper bound on the energy any load could have put in,
    /// used by the blow-up guard.
    double work_magnitude = 0;
    /// Energy taken out of the mechanical balance by plasticity, damage and broken bonds.
    double dissipated = 0;
    /// Conserved: kinetic + strain + dissipated - work of the loads.
    double total() const { return kinetic + strain + dissipated - external_work; }
  };

  class ExplicitSystem
  {
  public:
    virtual ~ExplicitSystem() = default;

    /// Largest stable time step of the system's own discretisation (before the safety factor),
    /// already reduced over MPI ranks [s].
    virtual double stable_time_step() const = 0;

    /// v += h a over all free degrees of freedom (velocity Verlet half kick, h = dt/2).
    virtual void kick(double h) = 0;

    /// Impose the kinematic conditions on the mid-step velocity, consistent with the drift from
    /// time t to t + dt (prescribed velocity at t + dt/2, prescribed displacement at t + dt).
    virtual void apply_kinematic_conditions(double t, double dt) = 0;

    /// u += dt v.
    virtual void drift(double dt) = 0;

    /// Bring ghost values up to date after the drift.
    virtual void update_ghosts() = 0;

    /// Total force f = f_external(t) - f_internal(u) - f_damping(v), then a = M^-1 f.
    virtual void compute_accelerations(double t) = 0;

    /// End of step at time t: velocities of constrained degrees of freedom, energy bookkeeping.
    virtual void finish_step(double t, double dt) = 0;

    /// False if any state value is NaN or infinite (checked on every rank, reduced).
    virtual bool state_is_finite() const = 0;

    virtual Energies energies() const = 0;
  };
} // namespace shard::time
