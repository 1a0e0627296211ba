// V9 (docs/validation.md): LAMMPS's own examples/peri/in.peri.pmb (Debian lammps-examples) is run
// by LAMMPS in this test, and Shard runs the same problem from examples/lammps_indenter/; the
// broken-bond fraction and the indenter force history must agree within 5 %.
//
// The LAMMPS input is the shipped file, unchanged up to its `run` line, with a block of computes
// and a `fix print` inserted before it that record the indenter force f_2[1..3] and the
// broken-bond fraction every 10 steps. The block only observes (it adds no force); the broken-bond
// fraction is sum_i D_i n_i / sum_i n_i with D_i the LAMMPS damage/atom and n_i the initial bond
// count of atom i (coord/atom within the horizon, frozen at set-up): with equal volumes D_i is
// the broken fraction of i's bonds, and both copies of a bond break in the same step.
//
// LAMMPS forces in this problem are force densities (mass = density, set density 2200); the
// force on the indenter in newtons is f_2 x V, V = 1.25e-10 m^3, which is what Shard writes.
#include <shard/app/simulation.h>
#include <shard/io/input.h>
#include <shard/io/output.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <unistd.h>

namespace
{
  const std::string recording = R"(
# ---- Shard V9 test: observation only (computes and a print) ----
compute         shard_dmg all reduce ave c_1
compute         shard_nb all coord/atom cutoff 0.0015001
fix             shard_nb0 all store/state 0 c_shard_nb
variable        shard_nbrk atom c_1*f_shard_nb0
compute         shard_bsum all reduce sum v_shard_nbrk f_shard_nb0
variable        shard_bfrac equal c_shard_bsum[1]/c_shard_bsum[2]
variable        shard_fy equal f_2[2]
fix             shard_rec all print 10 "$(step) ${shard_fy} ${shard_bfrac}" file lammps_history.txt screen no title "# step f2_2 broken_bond_fraction"
)";

  struct Row
  {
    double force_y = 0, broken_fraction = 0;
  };
} // namespace

TEST(V9, ShardPmbMatchesLammpsOnItsIndenterExample)
{
  const std::string example = SHARD_LAMMPS_EXAMPLES "/in.peri.pmb";
  std::ifstream     in(example);
  ASSERT_TRUE(in) << "LAMMPS's example " << example << " is missing: run scripts/install-deps (lammps-examples)";
  const auto dir = std::filesystem::temp_directory_path() / ("shard_v9_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);

  // LAMMPS: the shipped input with the observation block before `run`.
  std::ostringstream deck;
  std::string        line;
  bool               inserted = false;
  while (std::getline(in, line))
    {
      if (!inserted && line.rfind("run", 0) == 0)
        {
          deck << recording;
          inserted = true;
        }
      deck << line << "\n";
    }
  ASSERT_TRUE(inserted);
  std::ofstream(dir / "in.v9") << deck.str();
  const std::string command = "cd " + dir.string() + " && " SHARD_LAMMPS " -in in.v9 -log log.lammps -screen none";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;

  std::map<long, Row> lammps;
  {
    std::ifstream hist(dir / "lammps_history.txt");
    ASSERT_TRUE(hist);
    while (std::getline(hist, line))
      {
        if (line.empty() || line[0] == '#')
          continue;
        std::istringstream row(line);
        long               step;
        Row                r;
        row >> step >> r.force_y >> r.broken_fraction;
        r.force_y *= 1.25e-10; // force density x particle volume = N
        lammps[step] = r;
      }
  }
  ASSERT_EQ(lammps.size(), 101u);

  // Shard: the example deck, every 10th step recorded.
  auto input = shard::io::read_input(SHARD_SOURCE_DIR "/examples/lammps_indenter/lammps_indenter.prm");
  input.output_folder = (dir / "shard").string();
  input.write_vtu     = false;
  std::ostringstream log;
  const auto         summary = shard::app::run(input, MPI_COMM_WORLD, log);
  ASSERT_EQ(summary.steps, 1000u);
  ASSERT_EQ(summary.particles, 3487u); // LAMMPS: "Created 3487 atoms"
  ASSERT_EQ(summary.bonds, 335966u);   // LAMMPS partner entries (both directions)

  const auto history = shard::io::read_csv(input.output_folder + "/history.csv");
  const auto bodies  = shard::io::read_csv(input.output_folder + "/bodies.csv");
  std::map<long, Row> shard_rows;
  for (const auto &r : history.rows)
    shard_rows[std::lround(r[history.column("step")])].broken_fraction = r[history.column("broken_bond_fraction")];
  long k = 0;
  for (std::size_t i = 0; i < bodies.rows.size(); ++i)
    if (bodies.labels[i] == "indenter")
      shard_rows[10 * k++].force_y = bodies.rows[i][bodies.column("fy")];

  double peak = 0;
  for (const auto &[step, r] : lammps)
    peak = std::max(peak, std::abs(r.force_y));
  double worst_force = 0, rms = 0;
  long   worst_step  = 0;
  for (const auto &[step, r] : lammps)
    {
      ASSERT_EQ(shard_rows.count(step), 1u) << "step " << step;
      const double e = std::abs(shard_rows[step].force_y - r.force_y) / peak;
      rms += e * e;
      if (e > worst_force)
        worst_force = e, worst_step = step;
    }
  rms = std::sqrt(rms / lammps.size());
  std::printf("V9: peak indenter force %.4f N (LAMMPS) vs %.4f N (Shard at the same step)\n", peak,
              std::abs(shard_rows[150].force_y));
  std::printf("V9: force history: max |dF| / peak = %.3e (step %ld), rms %.3e\n", worst_force, worst_step, rms);
  for (const long step : {200L, 400L, 600L, 800L, 1000L})
    std::printf("V9: step %4ld broken-bond fraction LAMMPS %.6f Shard %.6f\n", step, lammps[step].broken_fraction,
                shard_rows[step].broken_fraction);
  const double final_lammps = lammps[1000].broken_fraction, final_shard = shard_rows[1000].broken_fraction;
  const double bond_error   = std::abs(final_shard - final_lammps) / final_lammps;
  std::printf("V9: final broken-bond fraction relative difference %.3e (target 5e-2)\n", bond_error);
  EXPECT_GT(final_lammps, 0.3); // the target did shatter
  EXPECT_LT(bond_error, 0.05);
  EXPECT_LT(worst_force, 0.05);
  std::filesystem::remove_all(dir);
}
