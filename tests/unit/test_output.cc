// Output files read back by independent readers: the VTU/PVTU series through VTK's own XML
// readers (what ParaView uses), the PVD collection, CSV tables; and the atomic-write rule
// (no temporary file survives, an aborted write leaves the old file intact).
#include <shard/app/simulation.h>
#include <shard/base/atomic_file.h>
#include <shard/io/output.h>

#include <deal.II/base/mpi.h>

#include <gtest/gtest.h>
#include <vtkDataArray.h>
#include <vtkPointData.h>
#include <vtkSmartPointer.h>
#include <vtkUnstructuredGrid.h>
#include <vtkXMLPUnstructuredGridReader.h>
#include <vtkXMLUnstructuredGridReader.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "test_inputs.h"

using namespace shard;
namespace fs = std::filesystem;

namespace
{
  bool
  root()
  {
    return dealii::Utilities::MPI::this_mpi_process(MPI_COMM_WORLD) == 0;
  }

  unsigned int
  n_ranks()
  {
    return dealii::Utilities::MPI::n_mpi_processes(MPI_COMM_WORLD);
  }

  std::vector<std::string>
  pvd_files(const std::string &pvd)
  {
    std::ifstream            in(pvd);
    std::stringstream        text;
    text << in.rdbuf();
    const std::string        s = text.str();
    std::vector<std::string> files;
    const std::regex         entry(R"re(file="([^"]+)")re");
    for (auto it = std::sregex_iterator(s.begin(), s.end(), entry); it != std::sregex_iterator(); ++it)
      files.push_back((*it)[1]);
    return files;
  }
} // namespace

TEST(Output, SeriesOpensInVtkWithEveryField)
{
  const std::string folder = "output/vtk_series_" + std::to_string(n_ranks());
  std::string       text   = shard::testing::box(3, "0.02, 0.01, 0.01", "4, 2, 2", 2e-6) + shard::testing::steel(1, "100 * x; 0; 0");
  // box()'s Output subsection replaced (a subsection may be opened once, a key set once).
  const std::string plain_output = "subsection Output\n  set write vtu = false\nend\n";
  text.replace(text.find(plain_output), plain_output.size(),
               "subsection Output\n set write vtu = true\n set interval = 1e-6\n set folder = " + folder + "\nend\n");
  std::ostringstream log;
  const auto         summary = app::run(io::read_input_from_string(text, "vtk.prm"), MPI_COMM_WORLD, log);
  if (!root())
    return;
  const auto files = pvd_files(folder + "/solution.pvd");
  ASSERT_EQ(files.size(), 3u); // t = 0, 1e-6, 2e-6
  for (const auto &f : files)
    {
      vtkSmartPointer<vtkUnstructuredGrid> grid;
      if (n_ranks() == 1)
        {
          EXPECT_NE(f.find(".vtu"), std::string::npos);
          auto reader = vtkSmartPointer<vtkXMLUnstructuredGridReader>::New();
          reader->SetFileName((folder + "/" + f).c_str());
          reader->Update();
          grid = reader->GetOutput();
        }
      else
        {
          EXPECT_NE(f.find(".pvtu"), std::string::npos);
          auto reader = vtkSmartPointer<vtkXMLPUnstructuredGridReader>::New();
          reader->SetFileName((folder + "/" + f).c_str());
          reader->Update();
          grid = reader->GetOutput();
        }
      ASSERT_NE(grid, nullptr) << f;
      EXPECT_EQ(grid->GetNumberOfCells(), 16) << f; // 4 x 2 x 2 cells, one patch each
      auto *points = grid->GetPointData();
      for (const char *name : {"displacement", "velocity"})
        {
          ASSERT_NE(points->GetArray(name), nullptr) << name;
          EXPECT_EQ(points->GetArray(name)->GetNumberOfComponents(), 3) << name;
        }
      ASSERT_NE(points->GetArray("stress"), nullptr);
      EXPECT_EQ(points->GetArray("stress")->GetNumberOfComponents(), 9);
      EXPECT_NE(points->GetArray("von_mises"), nullptr);
      EXPECT_NE(points->GetArray("pressure"), nullptr);
      // deal.II writes cell-wise data as piecewise-constant point data of each cell's patch.
      EXPECT_NE(points->GetArray("material_id"), nullptr);
      ASSERT_NE(points->GetArray("rank"), nullptr);
      double range[2];
      points->GetArray("rank")->GetRange(range);
      EXPECT_EQ(range[1], n_ranks() - 1.0);
    }
  // The initial velocity field v_x = 100 x reaches 2 m/s at x = 0.02: read it back at t = 0.
  auto reader = vtkSmartPointer<vtkXMLUnstructuredGridReader>::New();
  if (n_ranks() == 1)
    {
      reader->SetFileName((folder + "/" + files[0]).c_str());
      reader->Update();
      double range[2];
      reader->GetOutput()->GetPointData()->GetArray("velocity")->GetRange(range, 0);
      EXPECT_NEAR(range[1], 2.0, 1e-12);
      EXPECT_NEAR(range[0], 0.0, 1e-12);
    }
  for (const auto &entry : fs::directory_iterator(folder))
    EXPECT_EQ(entry.path().string().find(".tmp."), std::string::npos) << entry.path();
  EXPECT_TRUE(fs::exists(folder + "/run.json"));
  EXPECT_TRUE(fs::exists(folder + "/parameters.prm"));
  EXPECT_EQ(summary.steps, io::read_csv(folder + "/history.csv").rows.back()[0]);
}

TEST(Output, AbortedAtomicWriteKeepsTheOldFile)
{
  if (!root())
    return;
  fs::create_directories("output/atomic");
  write_file_atomically("output/atomic/a.txt", "old");
  {
    AtomicFile file("output/atomic/a.txt");
    file.stream() << "half-written";
    // destroyed without commit(): an exception or a crash in the middle of writing
  }
  std::ifstream in("output/atomic/a.txt");
  std::string   content;
  std::getline(in, content);
  EXPECT_EQ(content, "old");
  for (const auto &entry : fs::directory_iterator("output/atomic"))
    EXPECT_EQ(entry.path().filename(), "a.txt");
}

TEST(Output, CsvRoundTrip)
{
  if (!root())
    return;
  fs::create_directories("output/csv");
  io::CsvTable table("output/csv/t.csv", {"probe", "time", "vx"});
  table.add_row("tip", {1.5e-6, -0.25});
  table.add_row("mid", {2.0e-6, 1.0 / 3.0});
  table.flush();
  const auto data = io::read_csv("output/csv/t.csv");
  ASSERT_EQ(data.rows.size(), 2u);
  EXPECT_EQ(data.labels[1], "mid");
  EXPECT_DOUBLE_EQ(data.rows[0][data.column("time")], 1.5e-6);
  EXPECT_DOUBLE_EQ(data.rows[1][data.column("vx")], 1.0 / 3.0); // 16 digits survive
}
