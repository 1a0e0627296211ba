// Validation of the FE far field against closed forms of 1D wave propagation
// (docs/validation.md): V1 (pulse arrival time and amplitude under uniaxial strain), a traction
// step on a free end (v = t0 / (rho c_p), sigma = t0), and the Lysmer-Kuhlemeyer dashpot
// (reflected amplitude below 5 %, against a free end that reflects fully).
// Each case runs the shard driver on a deck and reads its probes.csv.
#include <shard/app/simulation.h>
#include <shard/io/output.h>

#include <deal.II/base/mpi.h>

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <sstream>

#include "test_inputs.h"

using namespace shard;
using shard::testing::boundary;
using shard::testing::steel;

namespace
{
  const double rho = 7850, E = 200e9, nu = 0.3;
  const double lambda = E * nu / ((1 + nu) * (1 - 2 * nu)), mu = E / (2 * (1 + nu));
  const double c_p    = std::sqrt((lambda + 2 * mu) / rho);
  const double pulse  = 1e-5; // duration of the raised-cosine velocity pulse [s]
  const double v0     = 1.0;  // its peak [m/s]

  bool
  root()
  {
    return dealii::Utilities::MPI::this_mpi_process(MPI_COMM_WORLD) == 0;
  }

  /// A bar along x under uniaxial strain: rollers on every lateral face.
  std::string
  bar(const unsigned int dim, const double length, const unsigned int cells, const unsigned int degree,
      const double end_time, const std::string &name)
  {
    std::ostringstream s;
    const double       w = length / cells * degree; // square cross-section of one cell
    s << "subsection Problem\n set dimension = " << dim << "\n set end time = " << end_time << "\nend\n"
      << "subsection Mesh\n set source = box\n set upper corner = " << length << ", " << w
      << (dim == 3 ? ", " + std::to_string(w) : std::string()) << "\n set subdivisions = " << cells / degree
      << (dim == 3 ? ", 1, 1" : ", 1") << "\nend\n"
      << "subsection Finite elements\n set degree = " << degree << "\nend\n"
      << "subsection Output\n set write vtu = false\n set history interval = 0\n set folder = output/" << name << "\nend\n"
      << steel() << boundary(2, "fixed", "y") << boundary(3, "fixed", "y");
    if (dim == 3)
      s << boundary(4, "fixed", "z") << boundary(5, "fixed", "z");
    return s.str();
  }

  std::string
  probe(const std::string &name, const double x, const unsigned int dim)
  {
    return "subsection Probe " + name + "\n set location = " + std::to_string(x) + (dim == 3 ? ", 0, 0" : ", 0") +
           "\nend\n";
  }

  const std::string raised_cosine = "if(t < 1e-5, 0.5 * (1 - cos(2 * pi * t / 1e-5)), 0)";

  struct Series
  {
    std::vector<double> t, u, v, s;
  };

  /// Time series of one probe: x velocity and sigma_xx.
  Series
  read_probe(const std::string &folder, const std::string &name)
  {
    const auto data = io::read_csv(folder + "/probes.csv");
    Series     out;
    for (std::size_t r = 0; r < data.rows.size(); ++r)
      if (data.labels[r] == name)
        {
          out.t.push_back(data.rows[r][data.column("time")]);
          out.u.push_back(data.rows[r][data.column("ux")]);
          out.v.push_back(data.rows[r][data.column("vx")]);
          out.s.push_back(data.rows[r][data.column("sxx")]);
        }
    return out;
  }

  /// Peak of |values| in [t0, t1] with its time, refined by a parabola through three samples.
  std::pair<double, double>
  peak(const Series &series, const std::vector<double> &values, const double t0, const double t1)
  {
    std::size_t best = 0;
    double      top  = -1;
    for (std::size_t i = 1; i + 1 < values.size(); ++i)
      if (series.t[i] >= t0 && series.t[i] <= t1 && std::abs(values[i]) > top)
        top = std::abs(values[i]), best = i;
    if (best == 0)
      return {std::nan(""), 0.0};
    const double ym = std::abs(values[best - 1]), y0 = std::abs(values[best]), yp = std::abs(values[best + 1]);
    const double h  = series.t[best + 1] - series.t[best];
    const double d  = 0.5 * (ym - yp) / (ym - 2 * y0 + yp);
    return {series.t[best] + d * h, y0 - 0.25 * (ym - yp) * d};
  }

  io::Input
  deck(const std::string &text)
  {
    return io::read_input_from_string(text, "validation.prm");
  }
} // namespace

namespace
{
  /// The V1 bar of 0.2 m (200 cells) under the raised-cosine velocity pulse at x = 0, a
  /// non-reflecting far end, probed at x = 0.1 m: the arrival of the velocity peak (minus half
  /// the pulse), the peak velocity and the peak |sigma_xx|.
  struct PulseFigures
  {
    double arrival, v_peak, s_peak;
  };

  PulseFigures
  run_pulse(const int dim, const int degree, const std::string &name, const bool plane_stress = false)
  {
    std::string text = bar(dim, 0.2, 200, degree, 3.2e-5, name) +
                       boundary(0, "velocity", "x", raised_cosine + (dim == 3 ? "; 0; 0" : "; 0")) +
                       boundary(1, "non-reflecting") + probe("p", 0.1, dim);
    if (plane_stress)
      text.replace(text.find(" set end time"), 0, " set 2D model = plane stress\n");
    std::ostringstream log;
    app::run(deck(text), MPI_COMM_WORLD, log);
    const Series series = read_probe("output/" + name, "p");
    EXPECT_GT(series.t.size(), 100u);
    const auto [t_peak, v_peak] = peak(series, series.v, 0, 3.2e-5);
    const auto [t_speak, s_peak] = peak(series, series.s, 0, 3.2e-5);
    (void)t_speak;
    return {t_peak - pulse / 2, v_peak, s_peak};
  }
} // namespace

class V1 : public ::testing::TestWithParam<std::tuple<int, int>>
{};

TEST_P(V1, PulseArrivalTimeAndAmplitude)
{
  // A raised-cosine velocity pulse v(t) = v0/2 (1 - cos(2 pi t / T)), T = 10 us, enters at
  // x = 0; under uniaxial strain it travels undistorted at c_p, so at x = 0.1 m the velocity
  // peaks at t = T/2 + x / c_p with v0, and sigma_xx = -rho c_p v0 (d'Alembert).
  const auto [dim, degree] = GetParam();
  const double x_probe = 0.1;
  const auto   r = run_pulse(dim, degree, "v1_" + std::to_string(dim) + "d_q" + std::to_string(degree));
  const double arrival_error   = std::abs(r.arrival - x_probe / c_p) / (x_probe / c_p);
  const double amplitude_error = std::abs(r.v_peak - v0) / v0;
  const double stress_error    = std::abs(r.s_peak - rho * c_p * v0) / (rho * c_p * v0);
  if (root())
    std::cout << "  V1 " << dim << "D Q" << degree << ": arrival " << r.arrival << " s vs " << x_probe / c_p
              << " s (error " << arrival_error << "), amplitude " << r.v_peak << " m/s (error "
              << amplitude_error << "), |sigma_xx| " << r.s_peak << " Pa (error " << stress_error << ")\n";
  EXPECT_LT(arrival_error, 0.005);
  EXPECT_LT(amplitude_error, 0.01);
  EXPECT_LT(stress_error, 0.01);
}

TEST(V1PlaneStress, PulseTravelsAtThePlaneStressPWaveSpeed)
{
  // V1 in 2D plane stress (issue 13): with rollers on y = 0 and y = w the strain is uniaxial in the
  // plane (eps_yy = 0) and sigma_zz = 0, so the pulse travels at c = sqrt(E / (rho (1 - nu^2)))
  // (the plane-stress P-wave modulus lambda* + 2 mu, lambda* = 2 lambda mu / (lambda + 2 mu);
  // Timoshenko & Goodier, Sec. 7), 9.6 % slower than the plane-strain c_p at nu = 0.3, with sigma_xx = rho c v0.
  const double c_ps = std::sqrt(E / (rho * (1 - nu * nu)));
  const double x_probe = 0.1;
  const auto   r = run_pulse(2, 2, "v1_2d_plane_stress", true);
  const double arrival_error = std::abs(r.arrival - x_probe / c_ps) / (x_probe / c_ps);
  const double stress_error  = std::abs(r.s_peak - rho * c_ps * v0) / (rho * c_ps * v0);
  if (root())
    std::cout << "  V1 2D plane stress Q2: arrival " << r.arrival << " s vs " << x_probe / c_ps << " s (error "
              << arrival_error << "; plane strain would be " << x_probe / c_p << " s), amplitude " << r.v_peak
              << " m/s, |sigma_xx| " << r.s_peak << " Pa (error " << stress_error << ")\n";
  EXPECT_LT(arrival_error, 0.005);
  EXPECT_LT(std::abs(r.v_peak - v0) / v0, 0.01);
  EXPECT_LT(stress_error, 0.01);
}

INSTANTIATE_TEST_SUITE_P(FarField, V1,
                         ::testing::Values(std::make_tuple(3, 1), std::make_tuple(3, 2), std::make_tuple(2, 1),
                                           std::make_tuple(2, 2)));

TEST(Traction, RampedTractionOnFreeEndGivesClosedFormVelocityAndStress)
{
  // Traction t_x(t) = t0 min(1, t / t_r) on the x = L end (n = +x) of a bar in uniaxial strain:
  // once the ramp has passed, the end region moves at v = t0 / (rho c_p) with sigma_xx = t0,
  // until the wave reflected at the fixed x = 0 end returns (at 2 L / c_p).
  const double t0 = 1e7, ramp = 5e-6, length = 0.1, x_probe = 0.09;
  const std::string name = "traction";
  const std::string text = bar(2, length, 100, 1, 3.3e-5, name) + boundary(0, "fixed", "x") +
                           boundary(1, "traction", "", "1e7 * min(1, t / 5e-6); 0") + probe("p", x_probe, 2);
  std::ostringstream log;
  app::run(deck(text), MPI_COMM_WORLD, log);
  const Series series = read_probe("output/" + name, "p");
  // Plateau: after the ramp front has passed the probe, before the reflection from x = 0.
  const double from = (length - x_probe) / c_p + ramp + 3e-6, to = (length + x_probe) / c_p - 1e-6;
  ASSERT_LT(from, to);
  double worst_v = 0, worst_s = 0;
  int    samples = 0;
  for (std::size_t i = 0; i < series.t.size(); ++i)
    if (series.t[i] > from && series.t[i] < to)
      {
        worst_v = std::max(worst_v, std::abs(series.v[i] - t0 / (rho * c_p)) / (t0 / (rho * c_p)));
        worst_s = std::max(worst_s, std::abs(series.s[i] - t0) / t0);
        ++samples;
      }
  if (root())
    std::cout << "  traction plateau (" << samples << " samples): velocity error " << worst_v
              << ", stress error " << worst_s << "\n";
  EXPECT_GT(samples, 20);
  EXPECT_LT(worst_v, 0.01);
  EXPECT_LT(worst_s, 0.01);
}

TEST(PrescribedDisplacement, PulseTravelsAsDAlembert)
{
  // u(0, t) = d0/2 (1 - cos(2 pi t / T)) on the x = 0 end: u(x, t) = u(0, t - x / c_p), so the
  // probe displacement peaks at d0 at t = T/2 + x / c_p, and the velocity peaks at d0 pi / T.
  const double d0 = 1e-6, x_probe = 0.1;
  const std::string name = "displacement";
  const std::string text = bar(3, 0.2, 200, 1, 3.2e-5, name) +
                           boundary(0, "displacement", "x", "if(t < 1e-5, 0.5e-6 * (1 - cos(2 * pi * t / 1e-5)), 0); 0; 0") +
                           boundary(1, "non-reflecting") + probe("p", x_probe, 3);
  std::ostringstream log;
  app::run(deck(text), MPI_COMM_WORLD, log);
  const Series series           = read_probe("output/" + name, "p");
  const auto [t_peak, u_peak]   = peak(series, series.u, 0, 3.2e-5);
  const double arrival_error    = std::abs(t_peak - pulse / 2 - x_probe / c_p) / (x_probe / c_p);
  const double amplitude_error  = std::abs(u_peak - d0) / d0;
  // Peak velocity of the displacement pulse: d0 pi / T.
  const auto   v_peak           = peak(series, series.v, 0, 3.2e-5).second;
  const double velocity_error   = std::abs(v_peak - d0 * M_PI / pulse) / (d0 * M_PI / pulse);
  if (root())
    std::cout << "  prescribed displacement: arrival error " << arrival_error << ", amplitude error "
              << amplitude_error << ", peak velocity error " << velocity_error << "\n";
  EXPECT_LT(arrival_error, 0.005);
  EXPECT_LT(amplitude_error, 0.01);
  // The velocity d0 pi/T sin(2 pi t/T) has kinks at t = 0 and T (the acceleration jumps), so it
  // carries shorter waves than the displacement and disperses more on the mesh: 2 %.
  EXPECT_LT(velocity_error, 0.02);
}

namespace
{
  /// Largest |v| at the probe after the incident pulse has passed, relative to the incident peak.
  double
  reflected_fraction(const std::string &end_condition, const std::string &name)
  {
    const double length = 0.2, x_probe = 0.1;
    std::string  text = bar(3, length, 200, 1, 7e-5, name) +
                       boundary(0, "velocity", "x", raised_cosine + "; 0; 0") + probe("p", x_probe, 3);
    if (!end_condition.empty())
      text += boundary(1, end_condition);
    std::ostringstream log;
    app::run(deck(text), MPI_COMM_WORLD, log);
    const Series series   = read_probe("output/" + name, "p");
    const auto   incident = peak(series, series.v, 0, x_probe / c_p + pulse + 1e-6);
    // The reflection reaches the probe at (2 L - x) / c_p = 51 us, and lasts one pulse.
    const auto reflected = peak(series, series.v, x_probe / c_p + pulse + 2e-6, 7e-5);
    return reflected.second / incident.second;
  }
} // namespace

TEST(NonReflectingBoundary, AbsorbsANormallyIncidentPulse)
{
  const double absorbed = reflected_fraction("non-reflecting", "dashpot");
  const double free_end = reflected_fraction("", "free_end"); // control: a free end reflects it all
  if (root())
    std::cout << "  reflected amplitude: dashpot " << absorbed << ", free end " << free_end << "\n";
  EXPECT_LT(absorbed, 0.05);
  EXPECT_GT(free_end, 0.95);
}

TEST(LongV1, ArrivalErrorFallsWithTheMesh)
{
  // V1 on 50 ... 800 cells (3D, Q1): the dispersion error of the lumped Q1 / central-difference
  // pair falls with h (label 'long': scripts/test --all).
  std::vector<double> errors;
  for (const unsigned int cells : {50u, 100u, 200u, 400u, 800u})
    {
      const std::string name = "v1_convergence_" + std::to_string(cells);
      const std::string text = bar(3, 0.2, cells, 1, 3.2e-5, name) +
                               boundary(0, "velocity", "x", raised_cosine + "; 0; 0") + boundary(1, "non-reflecting") +
                               probe("p", 0.1, 3);
      std::ostringstream log;
      app::run(deck(text), MPI_COMM_WORLD, log);
      const Series series  = read_probe("output/" + name, "p");
      const auto   result  = peak(series, series.v, 0, 3.2e-5);
      const double arrival = result.first - pulse / 2;
      errors.push_back(std::abs(arrival - 0.1 / c_p) / (0.1 / c_p) + std::abs(result.second - v0) / v0);
      if (root())
        std::cout << "  V1 convergence, " << cells << " cells: arrival + amplitude error " << errors.back() << "\n";
    }
  EXPECT_LT(errors.back(), errors[1]);
  EXPECT_LT(errors.back(), 1e-3);
}
