// bench_fe_operator: the elastic operator f_int = K u of the FE far field, matrix-free
// (deal.II MatrixFree) against assembled (Trilinos), in 3D for Q1 and Q2 on box meshes, and the
// full velocity-Verlet step with each. Both far fields are built on the same triangulation, so
// they have the same dofs; their batches are timed in turn (repeat r: matrix-free K u,
// assembled K u, matrix-free step, assembled step) so that a change of machine load affects
// all alike.
//
// Method (docs/performance.md):
//  - a batch is n back-to-back applications (or steps); n is calibrated so that a batch takes
//    longer than --min-time; each of --repeats batches is timed by MPI_Wtime between barriers
//    and the time of a batch is the maximum over ranks;
//  - the machine may be shared: the CPU time that other processes take on the node during a
//    batch (/proc/stat minus the ranks' own CPU time) is measured, and a batch during which it
//    exceeds --max-others of a core is discarded and redone (at most --retries times; the
//    counts are reported);
//  - the rate is n / batch time: median, min and max over the repeats;
//  - dof-updates per second = n_dofs (global) x rate;
//  - the operator's share of a step = (1 / operator rate) / (1 / step rate), one operator
//    application per step, from the two separately measured medians;
//  - setup = wall time of the ElasticFarField constructor (dofs, MatrixFree, operator, mass,
//    stable step), max over ranks; the matrix memory is an estimate, nnz x 12 bytes (8-byte
//    value and 4-byte column index), nnz counted exactly from the tensor-product structure of
//    the uniform box (--check-nnz compares it with a sparsity pattern); the CSV also has
//    "rss_growth_bytes", the growth of the resident set size over the constructor summed over
//    ranks, a rough figure (memory freed by an earlier case is reused without growth).
//
// The source vector of the operator benchmark carries no ghost values, so every application
// includes its halo exchange (as Trilinos' vmult does by its import); in the time step the far
// field has updated the ghosts of u before it applies the operator.
//
// Usage: bench_fe_operator [--cells 18,40] [--degrees 1,2] [--repeats 5] [--min-time 0.2]
//                          [--max-others 0.2] [--retries 40] [--no-steps] [--check-nnz]
//                          [--csv FILE]
// --cells lists the Q1 subdivisions per direction of the cube; Q2 uses half as many cells per
// direction (the number must be even), which gives the same nodes and so the same n_dofs.
#include "machine_load.h"

#include <shard/fem/elastic_far_field.h>
#include <shard/io/input.h>
#include <shard/io/mesh.h>
#include <shard/time/velocity_verlet.h>

#include <deal.II/base/mpi.h>
#include <deal.II/base/vectorization.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/lac/dynamic_sparsity_pattern.h>
#include <deal.II/lac/sparsity_tools.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <time.h>
#include <unistd.h>

using namespace dealii;
using shard::fem::VectorType;

namespace
{
  constexpr int dim = 3;
  const MPI_Comm comm = MPI_COMM_WORLD;

  struct Options
  {
    std::vector<unsigned int> cells   = {18, 40};
    std::vector<unsigned int> degrees = {1, 2};
    unsigned int              repeats  = 5;
    double                    min_time = 0.2;
    bool                      steps    = true;
    bool                      check_nnz = false;
    double                    max_others = 0.2; // fraction of a core
    unsigned int              retries    = 40;
    std::string               csv;
  };

  std::vector<unsigned int>
  parse_list(const std::string &text)
  {
    std::vector<unsigned int> values;
    std::stringstream         in(text);
    std::string               item;
    while (std::getline(in, item, ','))
      values.push_back(static_cast<unsigned int>(std::stoul(item)));
    if (values.empty())
      throw std::invalid_argument("empty list '" + text + "'");
    return values;
  }

  Options
  parse_options(int argc, char **argv)
  {
    Options o;
    for (int i = 1; i < argc; ++i)
      {
        const std::string arg = argv[i];
        auto              next = [&]() -> std::string {
          if (i + 1 >= argc)
            throw std::invalid_argument(arg + " needs a value");
          return argv[++i];
        };
        if (arg == "--cells")
          o.cells = parse_list(next());
        else if (arg == "--degrees")
          o.degrees = parse_list(next());
        else if (arg == "--repeats")
          o.repeats = static_cast<unsigned int>(std::stoul(next()));
        else if (arg == "--min-time")
          o.min_time = std::stod(next());
        else if (arg == "--no-steps")
          o.steps = false;
        else if (arg == "--check-nnz")
          o.check_nnz = true;
        else if (arg == "--max-others")
          o.max_others = std::stod(next());
        else if (arg == "--retries")
          o.retries = static_cast<unsigned int>(std::stoul(next()));
        else if (arg == "--csv")
          o.csv = next();
        else if (arg == "--help" || arg == "-h")
          throw std::invalid_argument("");
        else
          throw std::invalid_argument("unknown option '" + arg + "'");
      }
    for (const unsigned int n : o.cells)
      if (n < 2 || n % 2 != 0)
        throw std::invalid_argument("--cells: each number must be even and >= 2 (Q2 uses half)");
    for (const unsigned int p : o.degrees)
      if (p != 1 && p != 2)
        throw std::invalid_argument("--degrees: 1 and/or 2");
    if (o.repeats < 1)
      throw std::invalid_argument("--repeats must be >= 1");
    return o;
  }

  std::string
  deck(const unsigned int degree, const unsigned int cells, const std::string &op)
  {
    std::ostringstream s;
    s << "subsection Problem\n  set dimension = 3\n  set end time = 1\nend\n"
      << "subsection Mesh\n  set source = box\n  set lower corner = 0, 0, 0\n"
      << "  set upper corner = 0.1, 0.1, 0.1\n  set subdivisions = " << cells << ", " << cells << ", " << cells
      << "\nend\n"
      << "subsection Finite elements\n  set degree = " << degree << "\n  set operator = " << op << "\nend\n"
      << "subsection Time\n  set safety factor = 0.5\nend\n"
      << "subsection Output\n  set write vtu = false\nend\n"
      << "subsection Material 1\n  set density = 7850\n  set Young's modulus = 200e9\n"
      << "  set Poisson ratio = 0.3\n  set initial velocity = cos(pi * x / 0.1); 0.5 * sin(pi * y / 0.1); 0\n"
      << "end\n";
    return s.str();
  }

  /// Nonzeros of the stiffness matrix of FE_Q(p)^3 on a uniform box of n^3 cells: nodes couple
  /// when they share a cell, which on a tensor-product mesh factorises by direction.
  double
  box_nonzeros(const unsigned int p, const unsigned int n)
  {
    // 1D: interior vertices see 2p+1 nodes, the two end vertices p+1, the p-1 inner nodes of
    // each cell p+1.
    const double c1 = (n - 1.0) * (2 * p + 1) + 2.0 * (p + 1) + n * (p - 1.0) * (p + 1);
    return double(dim) * dim * c1 * c1 * c1;
  }

  std::string
  cpu_model()
  {
    std::ifstream cpuinfo("/proc/cpuinfo");
    std::string   line;
    while (std::getline(cpuinfo, line))
      if (line.rfind("model name", 0) == 0)
        return line.substr(line.find(':') + 2);
    return "unknown";
  }

  double
  max_over_ranks(const double x)
  {
    return Utilities::MPI::max(x, comm);
  }

  using shard::bench::node_busy_seconds;
  using shard::bench::own_cpu_seconds;

  /// Measures the CPU time that processes other than the benchmark's ranks took on the nodes
  /// during an interval, as a fraction of the interval (1 = one core fully busy), max over nodes.
  class OtherLoad
  {
  public:
    OtherLoad()
    {
      MPI_Comm_split_type(comm, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node);
    }
    ~OtherLoad() { MPI_Comm_free(&node); }
    void
    start()
    {
      busy0 = node_busy_seconds();
      own0  = own_cpu_seconds();
      wall0 = MPI_Wtime();
    }
    double
    stop() const
    {
      const double wall = MPI_Wtime() - wall0;
      const double own  = Utilities::MPI::sum(own_cpu_seconds() - own0, node);
      const double busy = node_busy_seconds() - busy0;
      return Utilities::MPI::max(std::max(0.0, busy - own) / wall, comm);
    }

  private:
    MPI_Comm node = MPI_COMM_NULL;
    double   busy0 = 0, own0 = 0, wall0 = 0;
  };

  OtherLoad *other_load = nullptr; // created in main, after MPI_Init

  struct Batch
  {
    double time   = 0; // wall time, max over ranks [s]
    double others = 0; // CPU load of other processes (OtherLoad)
  };

  /// Wall time of n calls, max over ranks, and the load of other processes meanwhile.
  Batch
  time_batch(const std::function<void()> &f, const unsigned int n)
  {
    MPI_Barrier(comm);
    other_load->start();
    const double t0 = MPI_Wtime();
    for (unsigned int i = 0; i < n; ++i)
      f();
    const double t = MPI_Wtime() - t0;
    return {max_over_ranks(t), other_load->stop()};
  }

  /// Smallest power-of-two-ish batch that takes more than 1.2 x min_time (same on all ranks).
  unsigned int
  calibrate(const std::function<void()> &f, const double min_time)
  {
    f(); // warm-up
    unsigned int n = 1;
    while (true)
      {
        const double t = time_batch(f, n).time;
        if (t > 1.2 * min_time)
          return n;
        const double grow = t > 0 ? 1.5 * min_time / t : 10.0;
        n = std::max(2 * n, static_cast<unsigned int>(std::ceil(n * std::min(grow, 100.0))));
      }
  }

  struct Rate
  {
    unsigned int batch = 0;
    double       shortest_batch = 0;           // [s]
    double       median = 0, min = 0, max = 0; // [1/s]
    unsigned int redone    = 0; // batches discarded because other processes were busy
    unsigned int disturbed = 0; // kept batches during which they were (retries exhausted)
  };

  Rate
  summarise(const std::vector<double> &batch_times, const unsigned int n)
  {
    std::vector<double> rates;
    for (const double t : batch_times)
      rates.push_back(n / t);
    std::sort(rates.begin(), rates.end());
    Rate r;
    r.batch          = n;
    r.shortest_batch = *std::min_element(batch_times.begin(), batch_times.end());
    const std::size_t m = rates.size();
    r.median = m % 2 == 1 ? rates[m / 2] : 0.5 * (rates[m / 2 - 1] + rates[m / 2]);
    r.min    = rates.front();
    r.max    = rates.back();
    return r;
  }

  /// Times the functions in turn, each in its own calibrated batch, `repeats` times. A batch
  /// during which other processes used more than --max-others of a core is discarded and
  /// redone, at most --retries times per batch (then it is kept and counted as disturbed).
  std::vector<Rate>
  measure_interleaved(const std::vector<std::function<void()>> &fs, const Options &o)
  {
    std::vector<unsigned int> n;
    for (const auto &f : fs)
      n.push_back(calibrate(f, o.min_time));
    std::vector<std::vector<double>> times(fs.size());
    std::vector<unsigned int>        redone(fs.size(), 0), disturbed(fs.size(), 0);
    for (unsigned int r = 0; r < o.repeats; ++r)
      for (std::size_t k = 0; k < fs.size(); ++k)
        {
          Batch b = time_batch(fs[k], n[k]);
          for (unsigned int attempt = 0; b.others > o.max_others && attempt < o.retries; ++attempt)
            {
              ++redone[k];
              b = time_batch(fs[k], n[k]);
            }
          if (b.others > o.max_others)
            ++disturbed[k];
          times[k].push_back(b.time);
        }
    std::vector<Rate> rates;
    for (std::size_t k = 0; k < fs.size(); ++k)
      {
        rates.push_back(summarise(times[k], n[k]));
        rates.back().redone    = redone[k];
        rates.back().disturbed = disturbed[k];
      }
    return rates;
  }

  struct Row
  {
    unsigned int degree = 0, cells = 0;
    std::size_t  n_cells = 0, n_dofs = 0;
    std::string  op;
    double       setup = 0, setup_others = 0;
    Rate         apply, step;
    double       apply_ratio = 0, step_ratio = 0; // matrix-free rate / assembled rate
    double       operator_fraction = 0;
    double       matrix_bytes = 0, matrix_free_bytes = 0, rss_growth = 0;
    double       max_relative_difference = 0;
  };

  struct Case
  {
    shard::io::Input                                 input;
    std::unique_ptr<shard::fem::ElasticFarField<dim>> field;
    double                                           setup = 0, setup_others = 0, rss_growth = 0;
  };

  std::vector<Row>
  run_case(const unsigned int degree, const unsigned int q1_cells, const Options &o)
  {
    const unsigned int cells = degree == 1 ? q1_cells : q1_cells / 2;
    const std::vector<std::string> ops = {"matrix-free", "assembled"};

    // One triangulation for both far fields (the deck's mesh section is the same).
    const shard::io::Input                      mesh_input = shard::io::read_input_from_string(deck(degree, cells, ops[0]), "bench.prm");
    parallel::distributed::Triangulation<dim> tria(comm);
    shard::io::create_mesh(mesh_input, tria);

    std::vector<Case> cases(ops.size());
    for (std::size_t k = 0; k < ops.size(); ++k)
      {
        cases[k].input = shard::io::read_input_from_string(deck(degree, cells, ops[k]), "bench.prm");
        MPI_Barrier(comm);
        const double rss0 = shard::bench::resident_set_bytes();
        other_load->start();
        const double t0   = MPI_Wtime();
        cases[k].field    = std::make_unique<shard::fem::ElasticFarField<dim>>(cases[k].input, tria);
        cases[k].setup    = max_over_ranks(MPI_Wtime() - t0);
        cases[k].setup_others = other_load->stop();
        cases[k].rss_growth = Utilities::MPI::sum(shard::bench::resident_set_bytes() - rss0, comm);
        AssertThrow(cases[k].field->get_operator().name() == ops[k], ExcMessage("operator not selected"));
      }

    // Same random u for both (the dofs are the same); each operator gets vectors of its own
    // MatrixFree layout. No ghost values in src: each application exchanges its halo.
    std::vector<VectorType> src(ops.size()), dst(ops.size());
    std::mt19937            random(1234 + Utilities::MPI::this_mpi_process(comm));
    std::uniform_real_distribution<double> uniform(-1e-6, 1e-6);
    for (std::size_t k = 0; k < ops.size(); ++k)
      {
        cases[k].field->get_matrix_free().initialize_dof_vector(src[k]);
        cases[k].field->get_matrix_free().initialize_dof_vector(dst[k]);
      }
    for (unsigned int i = 0; i < src[0].locally_owned_size(); ++i)
      src[0].local_element(i) = uniform(random);
    for (std::size_t k = 1; k < ops.size(); ++k)
      for (unsigned int i = 0; i < src[0].locally_owned_size(); ++i)
        src[k].local_element(i) = src[0].local_element(i);

    // Check that both compute the same K u.
    for (std::size_t k = 0; k < ops.size(); ++k)
      cases[k].field->get_operator().apply(dst[k], src[k]);
    double diff = 0;
    for (unsigned int i = 0; i < dst[0].locally_owned_size(); ++i)
      diff = std::max(diff, std::abs(dst[1].local_element(i) - dst[0].local_element(i)));
    const double max_relative_difference = max_over_ranks(diff) / dst[0].linfty_norm();

    // Operator applications and (unless --no-steps) steps of both far fields, timed in turn
    // within each repeat.
    std::vector<std::function<void()>> work;
    for (std::size_t k = 0; k < ops.size(); ++k)
      work.emplace_back([&, k]() { cases[k].field->get_operator().apply(dst[k], src[k]); });
    std::vector<std::unique_ptr<shard::time::VelocityVerlet>> integrators;
    std::vector<double>                                      dt;
    if (o.steps)
      for (std::size_t k = 0; k < ops.size(); ++k)
        {
          integrators.push_back(std::make_unique<shard::time::VelocityVerlet>(*cases[k].field));
          integrators.back()->initialise(0.0);
          dt.push_back(cases[k].input.safety_factor * cases[k].field->stable_time_step());
          work.emplace_back([&, k]() { integrators[k]->step(dt[k]); });
        }
    const std::vector<Rate> rates = measure_interleaved(work, o);
    const std::vector<Rate> apply(rates.begin(), rates.begin() + ops.size());
    const std::vector<Rate> step  = o.steps ? std::vector<Rate>(rates.begin() + ops.size(), rates.end()) :
                                             std::vector<Rate>(ops.size());

    double matrix_free_bytes = 0;
    for (std::size_t k = 0; k < ops.size(); ++k)
      matrix_free_bytes = std::max(matrix_free_bytes, Utilities::MPI::sum(
        static_cast<double>(cases[k].field->get_matrix_free().memory_consumption()), comm));

    const double nnz = box_nonzeros(degree, cells);
    if (o.check_nnz)
      {
        const auto            &dh = cases[0].field->get_dof_handler();
        const IndexSet         relevant = DoFTools::extract_locally_relevant_dofs(dh);
        DynamicSparsityPattern dsp(relevant);
        DoFTools::make_sparsity_pattern(dh, dsp);
        SparsityTools::distribute_sparsity_pattern(dsp, dh.locally_owned_dofs(), comm, relevant);
        double local = 0;
        for (const auto row : dh.locally_owned_dofs())
          local += dsp.row_length(row);
        const double counted = Utilities::MPI::sum(local, comm);
        AssertThrow(counted == nnz, ExcMessage("box_nonzeros " + std::to_string(nnz) + " != sparsity pattern " +
                                               std::to_string(counted)));
      }

    std::vector<Row> rows;
    for (std::size_t k = 0; k < ops.size(); ++k)
      {
        Row r;
        r.degree  = degree;
        r.cells   = cells;
        r.n_cells = tria.n_global_active_cells();
        r.n_dofs  = cases[k].field->n_dofs();
        r.op      = ops[k];
        r.setup   = cases[k].setup;
        r.setup_others = cases[k].setup_others;
        r.apply   = apply[k];
        r.step    = step[k];
        r.apply_ratio = apply[0].median / apply[1].median;
        r.step_ratio  = o.steps ? step[0].median / step[1].median : 0;
        r.operator_fraction = o.steps ? step[k].median / apply[k].median : 0;
        r.matrix_bytes      = ops[k] == "assembled" ? 12.0 * nnz : 0;
        r.matrix_free_bytes = matrix_free_bytes;
        r.rss_growth        = cases[k].rss_growth;
        r.max_relative_difference = max_relative_difference;
        rows.push_back(r);
      }
    return rows;
  }

  std::string
  fixed(const double x, const int digits)
  {
    std::ostringstream s;
    s << std::fixed << std::setprecision(digits) << x;
    return s.str();
  }

  /// Three significant digits.
  std::string
  sig3(const double x)
  {
    if (x == 0)
      return "0";
    const int    magnitude = static_cast<int>(std::floor(std::log10(std::abs(x))));
    const int    digits    = std::max(0, 2 - magnitude);
    return fixed(x, digits);
  }

  /// "redone/disturbed" counts of a rate.
  std::string
  retries(const Rate &r)
  {
    return std::to_string(r.redone) + "/" + std::to_string(r.disturbed);
  }

  void
  print_markdown(std::ostream &out, const std::vector<Row> &rows, const bool steps, const double max_others)
  {
    const auto setup = [&](const Row &r) { return sig3(r.setup) + (r.setup_others > max_others ? "*" : ""); };
    out << "\n### Operator application K u\n\n"
        << "| p | cells | dofs | operator | setup [s] | K u / s: median (min-max) | batch | Mdof-updates / s "
        << "| MF / asm | matrix [MB] (est.) | MatrixFree [MB] | redone/disturbed |\n"
        << "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const auto &r : rows)
      out << "| Q" << r.degree << " | " << r.cells << "^3 | " << r.n_dofs << " | " << r.op << " | " << setup(r)
          << " | " << sig3(r.apply.median) << " (" << sig3(r.apply.min) << "-" << sig3(r.apply.max) << ") | "
          << r.apply.batch << " | " << sig3(r.n_dofs * r.apply.median / 1e6) << " | "
          << (r.op == "matrix-free" ? fixed(r.apply_ratio, 2) : "") << " | "
          << (r.matrix_bytes > 0 ? sig3(r.matrix_bytes / 1e6) : "-") << " | " << sig3(r.matrix_free_bytes / 1e6)
          << " | " << retries(r.apply) << " |\n";
    if (!steps)
      return;
    out << "\n### Velocity-Verlet step (free body)\n\n"
        << "| p | cells | dofs | operator | steps / s: median (min-max) | batch | Mdof-updates / s | MF / asm "
        << "| K u share of step | redone/disturbed |\n"
        << "|---|---|---|---|---|---|---|---|---|---|\n";
    for (const auto &r : rows)
      out << "| Q" << r.degree << " | " << r.cells << "^3 | " << r.n_dofs << " | " << r.op << " | "
          << sig3(r.step.median) << " (" << sig3(r.step.min) << "-" << sig3(r.step.max) << ") | " << r.step.batch
          << " | " << sig3(r.n_dofs * r.step.median / 1e6) << " | "
          << (r.op == "matrix-free" ? fixed(r.step_ratio, 2) : "") << " | "
          << fixed(100 * r.operator_fraction, 0) << " % | " << retries(r.step) << " |\n";
    out << "\nMF / asm: matrix-free rate / assembled rate (> 1: matrix-free faster). K u share of step = "
           "steps per s / K u per s. redone/disturbed: batches discarded because other processes used more "
           "than "
        << max_others << " of a core, and batches kept although they did (retries exhausted). "
        << "* = setup during which other processes were busy. matrix (est.) = nnz x 12 bytes; MatrixFree = "
           "MatrixFree::memory_consumption(), summed over ranks.\n";
  }

  void
  write_csv(const std::string &file, const std::vector<Row> &rows, const unsigned int n_ranks)
  {
    std::ofstream out(file);
    if (!out)
      throw std::runtime_error("cannot write " + file);
    out << std::setprecision(10)
        << "degree,cells_per_direction,n_cells,n_dofs,ranks,operator,setup_s,setup_other_load,"
           "apply_per_s_median,apply_per_s_min,apply_per_s_max,apply_batch,apply_shortest_batch_s,"
           "apply_dof_updates_per_s,apply_ratio_mf_over_assembled,apply_redone,apply_disturbed,"
           "steps_per_s_median,steps_per_s_min,steps_per_s_max,step_batch,step_shortest_batch_s,"
           "step_dof_updates_per_s,step_ratio_mf_over_assembled,step_redone,step_disturbed,"
           "operator_fraction_of_step,matrix_bytes_estimate,matrix_free_bytes,rss_growth_bytes,"
           "max_relative_difference\n";
    for (const auto &r : rows)
      out << r.degree << "," << r.cells << "," << r.n_cells << "," << r.n_dofs << "," << n_ranks << "," << r.op
          << "," << r.setup << "," << r.setup_others << "," << r.apply.median << "," << r.apply.min << ","
          << r.apply.max << "," << r.apply.batch << "," << r.apply.shortest_batch << ","
          << r.n_dofs * r.apply.median << "," << r.apply_ratio << "," << r.apply.redone << "," << r.apply.disturbed
          << "," << r.step.median << "," << r.step.min << "," << r.step.max << "," << r.step.batch << ","
          << r.step.shortest_batch << "," << r.n_dofs * r.step.median << "," << r.step_ratio << ","
          << r.step.redone << "," << r.step.disturbed << "," << r.operator_fraction << "," << r.matrix_bytes << ","
          << r.matrix_free_bytes << "," << r.rss_growth << "," << r.max_relative_difference << "\n";
  }
} // namespace

int
main(int argc, char **argv)
{
  Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
  const bool         root    = Utilities::MPI::this_mpi_process(comm) == 0;
  const unsigned int n_ranks = Utilities::MPI::n_mpi_processes(comm);
  Options            o;
  try
    {
      o = parse_options(argc, argv);
    }
  catch (const std::exception &e)
    {
      if (root)
        {
          if (*e.what())
            std::cerr << "bench_fe_operator: " << e.what() << "\n";
          std::cerr << "usage: bench_fe_operator [--cells 18,40] [--degrees 1,2] [--repeats 5] [--min-time 0.2]\n"
                       "                         [--max-others 0.2] [--retries 40] [--no-steps] [--check-nnz]\n"
                       "                         [--csv FILE]\n";
        }
      return *e.what() ? 1 : 0;
    }

  try
    {
      OtherLoad load;
      other_load = &load;
      const std::time_t now = std::time(nullptr);
      char              date[64];
      std::strftime(date, sizeof(date), "%Y-%m-%d %H:%M:%S %Z", std::localtime(&now));
      if (root)
        std::cout << "# bench_fe_operator (3D linear elasticity, cube 0.1 m, steel, free body)\n\n"
                  << "- date: " << date << "\n- ranks: " << n_ranks << " (1 thread each)\n- cpu: " << cpu_model()
                  << "\n- deal.II " << DEAL_II_PACKAGE_VERSION << ", VectorizedArray<double>::size() = "
                  << VectorizedArray<double>::size() << "\n- repeats: " << o.repeats
                  << ", each batch > " << o.min_time << " s; times are max over ranks; a batch is redone"
                  << " (up to " << o.retries << " times) while other processes use > " << o.max_others
                  << " of a core\n"
                  << std::flush;

      std::vector<Row> rows;
      for (const unsigned int p : o.degrees)
        for (const unsigned int n : o.cells)
          {
            if (root)
              std::cout << "- measuring Q" << p << " on " << (p == 1 ? n : n / 2) << "^3 cells ...\n" << std::flush;
            const auto r = run_case(p, n, o);
            rows.insert(rows.end(), r.begin(), r.end());
            if (root)
              std::cout << "  n_dofs = " << r[0].n_dofs << ", max |K u (asm) - K u (MF)| / max |K u| = "
                        << std::scientific << std::setprecision(1) << r[0].max_relative_difference
                        << std::defaultfloat << std::setprecision(6) << "\n"
                        << std::flush;
          }
      if (root)
        {
          print_markdown(std::cout, rows, o.steps, o.max_others);
          if (!o.csv.empty())
            write_csv(o.csv, rows, n_ranks);
        }
    }
  catch (const std::exception &e)
    {
      std::cerr << "bench_fe_operator: " << e.what() << std::endl;
      MPI_Abort(comm, 1);
    }
  return 0;
}
