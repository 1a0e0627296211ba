// The explicit integrator: velocity Verlet (kick-drift-kick, the central-difference method of
// LS-DYNA with a diagonal mass), second order in dt, with the step order written once, here.
// Reference: Belytschko, Liu & Moran, "Nonlinear Finite Elements for Continua and Structures",
// 2000, Box 6.1.
#pragma once

#include <shard/time/explicit_system.h>

namespace shard::time
{
  /// True if every energy of @p e is finite.
  bool energies_are_finite(const Energies &e);

  class VelocityVerlet
  {
  public:
    explicit VelocityVerlet(ExplicitSystem &system);

    /// Compute the initial accelerations at time t0 (call once before the first step). Throws
    /// NumericalError if the initial state or its energies are not finite.
    void initialise(double t0);

    /// Advance by dt from the current time. Throws NumericalError on a non-finite state, or
    /// when the stored energy (kinetic + strain) exceeds energy_guard_factor times what the
    /// initial state and all loads together could have supplied (an instability that has not
    /// reached Inf yet), or when an energy is not finite.
    void step(double dt);

    static constexpr double        energy_guard_factor = 10.0;
    static constexpr unsigned long energy_guard_delay  = 10; ///< steps before the guard acts

    double        time() const { return current_time; }
    unsigned long n_steps() const { return steps; }
    /// Kinetic + strain energy of the initial state (the blow-up guard's reference) [J].
    double        initial_stored_energy() const { return initial_stored; }

    /// Continue from a checkpoint (instead of initialise): the system's state is already
    /// restored; time, step count and the initial stored energy are the saved ones.
    void restore(double time, unsigned long n_steps, double initial_stored_energy);

  private:
    ExplicitSystem &system;
    double          current_time   = 0;
    double          initial_stored = 0;
    unsigned long   steps        = 0;
  };
} // namespace shard::time
