// Particle output read back by VTK's own XML readers (what ParaView uses): the .vtp of
// write_particles_vtp (points, one vertex per particle, scalar/vector/tensor arrays, zero
// particles), its argument checks and the atomic-write rule; and the .vtm index of
// write_multiblock_index through vtkXMLMultiBlockDataReader (blocks, names, pieces, points).
#include <shard/io/particle_output.h>

#include <gtest/gtest.h>
#include <unistd.h>
#include <vtkCallbackCommand.h>
#include <vtkCellArray.h>
#include <vtkCellType.h>
#include <vtkCommand.h>
#include <vtkCompositeDataSet.h>
#include <vtkDataArray.h>
#include <vtkHexahedron.h>
#include <vtkIdList.h>
#include <vtkInformation.h>
#include <vtkMultiBlockDataSet.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <vtkUnstructuredGrid.h>
#include <vtkXMLMultiBlockDataReader.h>
#include <vtkXMLPolyDataReader.h>
#include <vtkXMLUnstructuredGridWriter.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

using namespace shard::io;
namespace fs = std::filesystem;

namespace
{
  /// A fresh folder per test and process (rank-local), removed afterwards.
  class ParticleOutput : public ::testing::Test
  {
  protected:
    void
    SetUp() override
    {
      const auto *info = ::testing::UnitTest::GetInstance()->current_test_info();
      folder           = fs::temp_directory_path() /
               ("shard_particle_output_" + std::to_string(::getpid()) + "_" + info->name());
      fs::remove_all(folder);
      fs::create_directories(folder);
    }

    void
    TearDown() override
    {
      std::error_code ec;
      fs::remove_all(folder, ec);
    }

    std::string
    file(const std::string &name) const
    {
      return (folder / name).string();
    }

    /// Names of everything in the folder (recursively), relative to it.
    std::vector<std::string>
    listing() const
    {
      std::vector<std::string> names;
      for (const auto &e : fs::recursive_directory_iterator(folder))
        if (e.is_regular_file())
          names.push_back(fs::relative(e.path(), folder).string());
      std::sort(names.begin(), names.end());
      return names;
    }

    fs::path folder;
  };

  /// VTK error messages of an algorithm, collected instead of printed.
  struct ErrorLog
  {
    std::string                 text;
    vtkNew<vtkCallbackCommand> command;

    explicit ErrorLog(vtkObject *watched)
    {
      command->SetClientData(&text);
      command->SetCallback([](vtkObject *, unsigned long, void *log, void *message) {
        *static_cast<std::string *>(log) += static_cast<const char *>(message);
      });
      watched->AddObserver(vtkCommand::ErrorEvent, command);
    }
  };

  std::string
  contents(const std::string &path)
  {
    std::ifstream     in(path, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

  /// Five particles with values that are not short decimals, so any rounding would show.
  std::vector<double>
  five_points()
  {
    std::vector<double> x;
    for (int i = 0; i < 5; ++i)
      for (int d = 0; d < 3; ++d)
        x.push_back((i + 1) * 0.1 + d / 3.0 - 1e-7 * i * d);
    return x;
  }

  std::vector<ParticleField>
  five_fields()
  {
    ParticleField damage{"damage", 1, {}};
    ParticleField velocity{"velocity", 3, {}};
    ParticleField stress{"stress", 6, {}};
    for (int i = 0; i < 5; ++i)
      {
        damage.values.push_back(i / 7.0);
        for (int c = 0; c < 3; ++c)
          velocity.values.push_back(-123.456 * i + c / 9.0);
        for (int c = 0; c < 6; ++c)
          stress.values.push_back(1.0e9 / (1 + i) + 1.0e8 * c + 1.0 / 3.0);
      }
    return {damage, velocity, stress};
  }

  vtkSmartPointer<vtkPolyData>
  read_vtp(const std::string &path)
  {
    vtkNew<vtkXMLPolyDataReader> reader;
    ErrorLog                     errors(reader);
    reader->SetFileName(path.c_str());
    reader->Update();
    EXPECT_EQ(errors.text, "") << path;
    EXPECT_EQ(reader->GetErrorCode(), 0) << path;
    return reader->GetOutput();
  }
} // namespace

TEST_F(ParticleOutput, PolyDataReadBackByVtkWithEveryValue)
{
  const auto points = five_points();
  const auto fields = five_fields();
  const auto path   = file("particles.vtp");
  write_particles_vtp(path, points, fields);

  const auto poly = read_vtp(path);
  ASSERT_EQ(poly->GetNumberOfPoints(), 5);
  EXPECT_EQ(poly->GetNumberOfCells(), 5);
  EXPECT_EQ(poly->GetNumberOfVerts(), 5);
  EXPECT_EQ(poly->GetNumberOfLines(), 0);
  EXPECT_EQ(poly->GetNumberOfPolys(), 0);
  EXPECT_EQ(poly->GetPoints()->GetDataType(), VTK_DOUBLE);
  for (vtkIdType i = 0; i < 5; ++i)
    {
      EXPECT_EQ(poly->GetCellType(i), VTK_VERTEX);
      vtkNew<vtkIdList> ids;
      poly->GetCellPoints(i, ids);
      ASSERT_EQ(ids->GetNumberOfIds(), 1);
      EXPECT_EQ(ids->GetId(0), i);
      double x[3];
      poly->GetPoint(i, x);
      for (int d = 0; d < 3; ++d)
        EXPECT_NEAR(x[d], points[3 * i + d], 1e-15) << "point " << i << " coordinate " << d;
    }

  ASSERT_EQ(poly->GetPointData()->GetNumberOfArrays(), 3);
  for (const auto &f : fields)
    {
      vtkDataArray *a = poly->GetPointData()->GetArray(f.name.c_str());
      ASSERT_NE(a, nullptr) << f.name;
      EXPECT_EQ(a->GetDataType(), VTK_DOUBLE) << f.name;
      ASSERT_EQ(a->GetNumberOfComponents(), static_cast<int>(f.components)) << f.name;
      ASSERT_EQ(a->GetNumberOfTuples(), 5) << f.name;
      for (vtkIdType i = 0; i < 5; ++i)
        for (unsigned int c = 0; c < f.components; ++c)
          EXPECT_NEAR(a->GetComponent(i, static_cast<int>(c)), f.values[f.components * i + c], 1e-15)
            << f.name << " point " << i << " component " << c;
    }

  vtkDataArray *stress = poly->GetPointData()->GetArray("stress");
  const std::vector<std::string> voigt{"XX", "YY", "ZZ", "XY", "YZ", "XZ"};
  for (int c = 0; c < 6; ++c)
    {
      ASSERT_NE(stress->GetComponentName(c), nullptr) << c;
      EXPECT_EQ(std::string(stress->GetComponentName(c)), voigt[c]);
    }

  // Binary appended, zlib-compressed, and only the final file is left.
  const std::string text = contents(path);
  EXPECT_NE(text.find("type=\"PolyData\""), std::string::npos);
  EXPECT_NE(text.find("compressor=\"vtkZLibDataCompressor\""), std::string::npos);
  EXPECT_NE(text.find("<AppendedData encoding=\"raw\">"), std::string::npos);
  EXPECT_EQ(listing(), std::vector<std::string>{"particles.vtp"});
}

TEST_F(ParticleOutput, ZeroParticlesGiveAReadableEmptyFile)
{
  const auto path = file("empty.vtp");
  write_particles_vtp(path, {}, {{"damage", 1, {}}, {"stress", 6, {}}});
  const auto poly = read_vtp(path);
  EXPECT_EQ(poly->GetNumberOfPoints(), 0);
  EXPECT_EQ(poly->GetNumberOfCells(), 0);
  vtkDataArray *stress = poly->GetPointData()->GetArray("stress");
  ASSERT_NE(stress, nullptr);
  EXPECT_EQ(stress->GetNumberOfComponents(), 6);
  EXPECT_EQ(stress->GetNumberOfTuples(), 0);
  EXPECT_EQ(listing(), std::vector<std::string>{"empty.vtp"});

  write_particles_vtp(file("no_fields.vtp"), {}, {});
  EXPECT_EQ(read_vtp(file("no_fields.vtp"))->GetNumberOfPoints(), 0);
}

TEST_F(ParticleOutput, RewriteReplacesTheFileWhole)
{
  const auto path = file("particles.vtp");
  write_particles_vtp(path, five_points(), five_fields());
  const std::vector<double> two{1.5, 2.5, 3.5, -1.0, -2.0, -3.0};
  write_particles_vtp(path, two, {{"damage", 1, {0.25, 0.75}}});
  const auto poly = read_vtp(path);
  ASSERT_EQ(poly->GetNumberOfPoints(), 2);
  EXPECT_EQ(poly->GetNumberOfVerts(), 2);
  EXPECT_EQ(poly->GetPointData()->GetNumberOfArrays(), 1);
  EXPECT_NEAR(poly->GetPoint(1)[2], -3.0, 1e-15);
  EXPECT_NEAR(poly->GetPointData()->GetArray("damage")->GetComponent(1, 0), 0.75, 1e-15);
  EXPECT_EQ(listing(), std::vector<std::string>{"particles.vtp"});
}

TEST_F(ParticleOutput, BadArgumentsThrowInvalidArgumentAndWriteNothing)
{
  const auto path   = file("bad.vtp");
  const auto points = five_points();
  auto       fields = five_fields();
  fields[1].values.pop_back(); // velocity: 14 values for 5 points x 3
  EXPECT_THROW(write_particles_vtp(path, points, fields), std::invalid_argument);
  EXPECT_THROW(write_particles_vtp(path, points, {{"d", 1, std::vector<double>(6, 0.0)}}),
               std::invalid_argument);
  EXPECT_THROW(write_particles_vtp(path, std::vector<double>(7, 0.0), {}), std::invalid_argument);
  EXPECT_THROW(write_particles_vtp(path, points, {{"two", 2, std::vector<double>(10, 0.0)}}),
               std::invalid_argument);
  EXPECT_THROW(write_particles_vtp(path, points, {{"", 1, std::vector<double>(5, 0.0)}}),
               std::invalid_argument);
  EXPECT_THROW(write_particles_vtp(path, points,
                                   {{"d", 1, std::vector<double>(5, 0.0)}, {"d", 1, std::vector<double>(5, 1.0)}}),
               std::invalid_argument);
  EXPECT_TRUE(listing().empty());
}

TEST_F(ParticleOutput, UnwritablePathThrowsRuntimeErrorNamingIt)
{
  const auto path = file("missing_folder/particles.vtp");
  try
    {
      write_particles_vtp(path, five_points(), five_fields());
      FAIL() << "no exception";
    }
  catch (const std::runtime_error &e)
    {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  EXPECT_THROW(write_multiblock_index(file("missing_folder/series.vtm"), {{"particles", {"a.vtp"}}}),
               std::runtime_error);
  EXPECT_TRUE(listing().empty());
}

TEST_F(ParticleOutput, MultiblockIndexReadByVtk)
{
  write_particles_vtp(file("a.vtp"), five_points(), five_fields());
  write_particles_vtp(file("b.vtp"), {0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0}, {{"damage", 1, {0.0, 0.5, 1.0}}});
  write_multiblock_index(file("step.vtm"), {{"particles", {"a.vtp"}}, {"fragments", {"b.vtp"}}});

  vtkNew<vtkXMLMultiBlockDataReader> reader;
  ErrorLog                           errors(reader);
  reader->SetFileName(file("step.vtm").c_str());
  reader->Update();
  EXPECT_EQ(errors.text, "");
  auto *mb = vtkMultiBlockDataSet::SafeDownCast(reader->GetOutputDataObject(0));
  ASSERT_NE(mb, nullptr);
  ASSERT_EQ(mb->GetNumberOfBlocks(), 2u);
  ASSERT_TRUE(mb->HasMetaData(0u) && mb->HasMetaData(1u));
  EXPECT_STREQ(mb->GetMetaData(0u)->Get(vtkCompositeDataSet::NAME()), "particles");
  EXPECT_STREQ(mb->GetMetaData(1u)->Get(vtkCompositeDataSet::NAME()), "fragments");
  EXPECT_EQ(mb->GetNumberOfPoints(), 8);
  EXPECT_EQ(mb->GetNumberOfCells(), 8);

  // Each block is a multiblock of its pieces.
  const std::vector<vtkIdType> points_per_block{5, 3};
  for (unsigned int b = 0; b < 2; ++b)
    {
      auto *block = vtkMultiBlockDataSet::SafeDownCast(mb->GetBlock(b));
      ASSERT_NE(block, nullptr) << b;
      ASSERT_EQ(block->GetNumberOfBlocks(), 1u);
      auto *piece = vtkPolyData::SafeDownCast(block->GetBlock(0));
      ASSERT_NE(piece, nullptr) << b;
      EXPECT_EQ(piece->GetNumberOfPoints(), points_per_block[b]);
    }
  EXPECT_EQ(listing(), (std::vector<std::string>{"a.vtp", "b.vtp", "step.vtm"}));
}

TEST_F(ParticleOutput, MultiblockCombinesMeshAndRankPiecesInSubfolder)
{
  // The FE mesh as deal.II would write it (here one hexahedron through VTK), and particle
  // pieces of two ranks, one of them empty, in the output subfolder of the series.
  fs::create_directories(folder / "step_0003");
  {
    vtkNew<vtkPoints> corners;
    for (int k = 0; k < 2; ++k)
      for (int j = 0; j < 2; ++j)
        for (int i = 0; i < 2; ++i)
          corners->InsertNextPoint(i, j, k);
    vtkNew<vtkHexahedron> hex;
    const vtkIdType       order[8] = {0, 1, 3, 2, 4, 5, 7, 6};
    for (int v = 0; v < 8; ++v)
      hex->GetPointIds()->SetId(v, order[v]);
    vtkNew<vtkUnstructuredGrid> grid;
    grid->SetPoints(corners);
    grid->InsertNextCell(hex->GetCellType(), hex->GetPointIds());
    vtkNew<vtkXMLUnstructuredGridWriter> writer;
    writer->SetFileName(file("step_0003/mesh.vtu").c_str());
    writer->SetInputData(grid);
    ASSERT_EQ(writer->Write(), 1);
  }
  write_particles_vtp(file("step_0003/particles.0.vtp"), five_points(), five_fields());
  write_particles_vtp(file("step_0003/particles.1.vtp"), {}, {{"damage", 1, {}}});
  write_multiblock_index(file("step_0003.vtm"),
                         {{"FE mesh", {"step_0003/mesh.vtu"}},
                          {"PD particles <rank pieces> & \"more\"",
                           {"step_0003/particles.0.vtp", "step_0003/particles.1.vtp"}}});

  vtkNew<vtkXMLMultiBlockDataReader> reader;
  ErrorLog                           errors(reader);
  reader->SetFileName(file("step_0003.vtm").c_str());
  reader->Update();
  EXPECT_EQ(errors.text, "");
  auto *mb = vtkMultiBlockDataSet::SafeDownCast(reader->GetOutputDataObject(0));
  ASSERT_NE(mb, nullptr);
  ASSERT_EQ(mb->GetNumberOfBlocks(), 2u);
  EXPECT_STREQ(mb->GetMetaData(0u)->Get(vtkCompositeDataSet::NAME()), "FE mesh");
  EXPECT_STREQ(mb->GetMetaData(1u)->Get(vtkCompositeDataSet::NAME()), "PD particles <rank pieces> & \"more\"");
  EXPECT_EQ(mb->GetNumberOfPoints(), 8 + 5 + 0);
  EXPECT_EQ(mb->GetNumberOfCells(), 1 + 5 + 0);

  auto *mesh = vtkMultiBlockDataSet::SafeDownCast(mb->GetBlock(0));
  ASSERT_NE(mesh, nullptr);
  ASSERT_EQ(mesh->GetNumberOfBlocks(), 1u);
  auto *grid = vtkUnstructuredGrid::SafeDownCast(mesh->GetBlock(0));
  ASSERT_NE(grid, nullptr);
  EXPECT_EQ(grid->GetCellType(0), VTK_HEXAHEDRON);

  auto *particles = vtkMultiBlockDataSet::SafeDownCast(mb->GetBlock(1));
  ASSERT_NE(particles, nullptr);
  ASSERT_EQ(particles->GetNumberOfBlocks(), 2u);
  auto *rank0 = vtkPolyData::SafeDownCast(particles->GetBlock(0));
  auto *rank1 = vtkPolyData::SafeDownCast(particles->GetBlock(1));
  ASSERT_NE(rank0, nullptr);
  ASSERT_NE(rank1, nullptr);
  EXPECT_EQ(rank0->GetNumberOfPoints(), 5);
  EXPECT_EQ(rank1->GetNumberOfPoints(), 0);
  EXPECT_NEAR(rank0->GetPointData()->GetArray("stress")->GetComponent(4, 5), five_fields()[2].values[4 * 6 + 5],
              1e-15);
  EXPECT_EQ(listing(), (std::vector<std::string>{"step_0003.vtm", "step_0003/mesh.vtu", "step_0003/particles.0.vtp",
                                                 "step_0003/particles.1.vtp"}));
}
