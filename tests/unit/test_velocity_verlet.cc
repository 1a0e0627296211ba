// The explicit integrator against closed forms: a harmonic oscillator m u'' = -k u, whose exact
// solution is u = cos(omega t). Oracle tests: measured order of accuracy (MFEM style), the step
// order, and detection of a non-finite state.
#include <shard/base/errors.h>
#include <shard/time/velocity_verlet.h>

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace
{
  using shard::time::Energies;

  class Oscillator : public shard::time::ExplicitSystem
  {
  public:
    double u = 1, v = 0, a = 0, k = 4.0, m = 1.0;
    std::vector<std::string> calls;
    bool                     poison = false;

    double stable_time_step() const override { return 2.0 / std::sqrt(k / m); }
    void   kick(double h) override { calls.push_back("kick"), v += h * a; }
    void   apply_kinematic_conditions(double, double) override { calls.push_back("kinematic"); }
    void   drift(double dt) override { calls.push_back("drift"), u += dt * v; }
    void   update_ghosts() override { calls.push_back("ghosts"); }
    void   compute_accelerations(double) override
    {
      calls.push_back("forces");
      a = -k / m * u;
      if (poison)
        a = std::nan("");
    }
    void     finish_step(double, double) override { calls.push_back("finish"); }
    bool     state_is_finite() const override { return std::isfinite(u) && std::isfinite(v); }
    Energies energies() const override { return {0.5 * m * v * v, 0.5 * k * u * u, 0.0}; }
  };

  double
  error_at(const double end_time, const unsigned int n)
  {
    Oscillator                  osc;
    shard::time::VelocityVerlet vv(osc);
    vv.initialise(0.0);
    const double dt = end_time / n;
    for (unsigned int i = 0; i < n; ++i)
      vv.step(dt);
    const double omega = std::sqrt(osc.k / osc.m);
    return std::hypot(osc.u - std::cos(omega * end_time), (osc.v + omega * std::sin(omega * end_time)) / omega);
  }
} // namespace

TEST(VelocityVerlet, MeasuredOrderIsTwo)
{
  // Error halving dt four times; the order log2(e(dt)/e(dt/2)) must approach 2.
  std::vector<double> errors;
  for (const unsigned int n : {50u, 100u, 200u, 400u, 800u})
    errors.push_back(error_at(3.0, n));
  for (std::size_t i = 1; i < errors.size(); ++i)
    {
      const double order = std::log2(errors[i - 1] / errors[i]);
      EXPECT_NEAR(order, 2.0, 0.05) << "refinement " << i;
    }
}

TEST(VelocityVerlet, StepOrderIsKickKinematicDriftGhostsForcesKickFinish)
{
  Oscillator                  osc;
  shard::time::VelocityVerlet vv(osc);
  vv.initialise(0.0);
  osc.calls.clear();
  vv.step(0.1);
  const std::vector<std::string> expected{"kick", "kinematic", "drift", "ghosts", "forces", "kick", "finish"};
  EXPECT_EQ(osc.calls, expected);
  EXPECT_DOUBLE_EQ(vv.time(), 0.1);
  EXPECT_EQ(vv.n_steps(), 1u);
}

TEST(VelocityVerlet, EnergyErrorIsBoundedAndSecondOrder)
{
  // Velocity Verlet is symplectic: the energy error oscillates with amplitude O(dt^2)
  // (Hairer, Lubich & Wanner 2006, Ch. IX) and does not grow over 10^5 steps.
  Oscillator                  osc;
  shard::time::VelocityVerlet vv(osc);
  vv.initialise(0.0);
  const double dt = 0.01, e0 = osc.energies().total();
  double       worst = 0;
  for (int i = 0; i < 100000; ++i)
    {
      vv.step(dt);
      worst = std::max(worst, std::abs(osc.energies().total() - e0) / e0);
    }
  const double omega_dt = std::sqrt(osc.k / osc.m) * dt;
  // For the oscillator the maximum relative error is (omega dt)^2 / 4 exactly (to O(dt^4)):
  // allow 1 % above it.
  EXPECT_LT(worst, 1.01 * omega_dt * omega_dt / 4.0);
  EXPECT_GT(worst, omega_dt * omega_dt / 100.0); // the bound above is not vacuous
}

TEST(VelocityVerlet, NonFiniteStateThrowsNumericalError)
{
  Oscillator                  osc;
  shard::time::VelocityVerlet vv(osc);
  vv.initialise(0.0);
  vv.step(0.01);
  osc.poison = true;
  EXPECT_THROW(vv.step(0.01), shard::NumericalError);
}

TEST(VelocityVerlet, FiniteEnergyGrowthWithoutWorkIsABlowUp)
{
  // A system whose energy grows although nothing works on it (an unstable step, caught before
  // it reaches Inf): the guard must stop it; the stable oscillator must never trip it.
  Oscillator                  osc;
  shard::time::VelocityVerlet vv(osc);
  vv.initialise(0.0);
  const double dt_unstable = 1.05 * osc.stable_time_step();
  bool         thrown      = false;
  for (int i = 0; i < 1000 && !thrown; ++i)
    {
      try
        {
          vv.step(dt_unstable);
        }
      catch (const shard::NumericalError &e)
        {
          thrown = std::string(e.what()).find("stored energy") != std::string::npos;
          EXPECT_TRUE(std::isfinite(osc.u)) << "caught only at Inf";
        }
    }
  EXPECT_TRUE(thrown);
}

TEST(VelocityVerlet, InfiniteEnergyWithFiniteStateIsABlowUp)
{
  // |v| = 1e155 is finite, v^2 is not: the kinetic energy overflows while u and v pass the
  // finiteness check, and the ratio guard cannot see it (inf > 10 inf is false). Issue 12.
  Oscillator                  osc;
  shard::time::VelocityVerlet vv(osc);
  vv.initialise(0.0);
  vv.step(0.01);
  osc.v = 1e155;
  ASSERT_TRUE(osc.state_is_finite());
  ASSERT_FALSE(std::isfinite(osc.energies().kinetic));
  try
    {
      vv.step(1e-160); // keeps v near 1e155
      FAIL() << "no NumericalError for an infinite kinetic energy";
    }
  catch (const shard::NumericalError &e)
    {
      EXPECT_NE(std::string(e.what()).find("non-finite energy"), std::string::npos) << e.what();
    }
}

TEST(VelocityVerlet, NonFiniteInitialStateIsRefusedBeforeTheFirstStep)
{
  // An initial velocity whose energy overflows (issue 12: -1e308 m/s ended "completed"), and a
  // NaN acceleration at t = 0: initialise() refuses both.
  {
    Oscillator osc;
    osc.v = -1e308;
    shard::time::VelocityVerlet vv(osc);
    EXPECT_THROW(vv.initialise(0.0), shard::NumericalError);
  }
  {
    Oscillator osc;
    osc.poison = true;
    osc.u      = std::nan("");
    shard::time::VelocityVerlet vv(osc);
    EXPECT_THROW(vv.initialise(0.0), shard::NumericalError);
  }
  Oscillator                  osc;
  shard::time::VelocityVerlet vv(osc);
  EXPECT_NO_THROW(vv.initialise(0.0));
}
