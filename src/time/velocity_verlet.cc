#include <shard/base/errors.h>
#include <shard/time/velocity_verlet.h>

#include <cmath>
#include <sstream>

namespace shard::time
{
  VelocityVerlet::VelocityVerlet(ExplicitSystem &system_)
    : system(system_)
  {}

  void
  VelocityVerlet::initialise(const double t0)
  {
    current_time = t0;
    steps        = 0;
    system.compute_accelerations(t0);
    system.finish_step(t0, 0.0);
    const Energies e = system.energies();
    initial_stored   = e.kinetic + e.strain;
    // Before anything is written: a state that is not finite at t0 comes from the input
    // (initial velocities, loads at t = 0, material constants), not from the time stepping.
    if (!system.state_is_finite() || !energies_are_finite(e))
      {
        std::ostringstream msg;
        msg << "non-finite initial state at t = " << t0 << " s (kinetic energy " << e.kinetic
            << " J, strain energy " << e.strain << " J, external work " << e.external_work
            << " J, or a NaN or infinite displacement, velocity or acceleration): check the initial "
               "velocities, the loads at t = 0 and the material constants";
        throw NumericalError(msg.str());
      }
  }

  void
  VelocityVerlet::restore(const double time, const unsigned long n_steps, const double initial_stored_energy)
  {
    current_time   = time;
    steps          = n_steps;
    initial_stored = initial_stored_energy;
  }

  bool
  energies_are_finite(const Energies &e)
  {
    return std::isfinite(e.kinetic) && std::isfinite(e.strain) && std::isfinite(e.external_work) &&
           std::isfinite(e.work_magnitude) && std::isfinite(e.dissipated);
  }

  void
  VelocityVerlet::step(const double dt)
  {
    // The step order of Shard. Later subsystems (PD forces, coupling tie, contact, bond
    // breaking) join inside the system's phases, never by reordering these lines.
    const double t = current_time;
    system.kick(0.5 * dt);                      // v_{n+1/2} = v_n + dt/2 a_n
    system.apply_kinematic_conditions(t, dt);   // prescribed v_{n+1/2} on constrained dofs
    system.drift(dt);                           // u_{n+1} = u_n + dt v_{n+1/2}
    system.update_ghosts();                     // halo of u (and v) for the force pass
    system.compute_accelerations(t + dt);       // a_{n+1} = M^-1 f(t_{n+1}, u_{n+1}, v_{n+1/2})
    system.kick(0.5 * dt);                      // v_{n+1} = v_{n+1/2} + dt/2 a_{n+1}
    system.finish_step(t + dt, dt);             // constrained velocities, energy bookkeeping
    current_time = t + dt;
    ++steps;
    if (!system.state_is_finite())
      {
        std::ostringstream msg;
        msg << "numerical blow-up: non-finite displacement or velocity at step " << steps
            << ", t = " << current_time << " s (dt = " << dt
            << " s); reduce 'Time/safety factor' or check the loads";
        throw NumericalError(msg.str());
      }
    // The work of a step is booked once its displacement is known, so the stored energy leads
    // the supply by up to one step's kick; after a few steps that is far inside the factor.
    const Energies e      = system.energies();
    if (!energies_are_finite(e))
      {
        // u and v may be finite while an energy overflows (|v| near 1e154 and above): inf is not
        // caught by the ratio below (inf > 10 inf is false).
        std::ostringstream msg;
        msg << "numerical blow-up: non-finite energy at step " << steps << ", t = " << current_time
            << " s (kinetic " << e.kinetic << " J, strain " << e.strain << " J, external work "
            << e.external_work << " J, dissipated " << e.dissipated
            << " J); reduce 'Time/safety factor' or check the loads";
        throw NumericalError(msg.str());
      }
    const double   stored = e.kinetic + e.strain;
    const double   supply = initial_stored + e.work_magnitude;
    if (steps > energy_guard_delay && stored > energy_guard_factor * supply)
      {
        std::ostringstream msg;
        msg << "numerical blow-up: stored energy " << stored << " J exceeds " << energy_guard_factor
            << " x the energy supplied (" << supply << " J) at step " << steps << ", t = " << current_time
            << " s (dt = " << dt << " s); reduce 'Time/safety factor' or check the loads";
        throw NumericalError(msg.str());
      }
  }
} // namespace shard::time
