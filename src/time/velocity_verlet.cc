#include <shard/base/errors.h>
#include <shard/time/velocity_verlet.h>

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
