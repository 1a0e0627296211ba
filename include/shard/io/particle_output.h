// Output of peridynamic particles for ParaView: one VTK XML PolyData file (.vtp) per rank and
// output time, with one vertex cell per particle and the particle fields as point data; and the
// VTK XML MultiBlock index (.vtm) that shows particles and the FE mesh as one dataset of a .pvd
// series entry. Both files are written under a temporary name and renamed, so a run stopped at
// any moment leaves only complete files. This header carries no VTK include: VTK stays inside
// src/io/particle_output.cc.
#pragma once

#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

namespace shard::io
{
  /// One point-data array of a particle file.
  struct ParticleField
  {
    std::string  name;           ///< array name shown in ParaView; non-empty, unique in a file
    unsigned int components = 1; ///< 1 (scalar), 3 (vector), 6 (symmetric tensor) or 9 (tensor)
    std::vector<double> values;  ///< n_points * components values, point-major
  };

  /// Write particles as VTK XML PolyData (.vtp, binary appended data, zlib-compressed) through
  /// vtkXMLPolyDataWriter: `points` holds 3 * n coordinates (point-major), each point gets one
  /// VTK_VERTEX cell and every field becomes a Float64 point-data array. Symmetric tensors
  /// (6 components, Voigt order xx yy zz xy yz xz) carry the component names XX YY ZZ XY YZ XZ,
  /// the order in which ParaView reads 6-component arrays; vectors are named X Y Z. n = 0 writes
  /// a valid empty file.
  ///
  /// The file is written as "<path>.tmp-<pid>" and renamed onto `path`.
  /// Throws std::invalid_argument if points.size() is not a multiple of 3, or a field has an
  /// unsupported number of components, an empty or repeated name, or not n * components
  /// values; std::runtime_error (naming the path) if the file cannot be written or renamed.
  void write_particles_vtp(const std::string                &path,
                           const std::vector<double>        &points,
                           const std::vector<ParticleField> &fields);

  /// One block of a multiblock index: its name and the data files (relative to the .vtm) that
  /// form it; several files are the pieces written by several MPI ranks.
  struct MultiblockEntry
  {
    std::string              name;
    std::vector<std::string> files;
  };

  /// Write a VTK XML MultiBlock index (.vtm, version 1.0, type vtkMultiBlockDataSet): one
  /// <Block index="i" name="..."> per entry holding one <DataSet index="j" file="..."/> per file,
  /// in the given order, read back by vtkXMLMultiBlockDataReader as a multiblock of
  /// multiblocks. The referenced files are not opened (they may be written later, by other
  /// ranks). Written atomically; throws std::runtime_error on failure.
  void write_multiblock_index(const std::string &path, const std::vector<MultiblockEntry> &blocks);
  /// Particles read back from a .vtp file, or from every .vtp piece a .vtm index names (VTK's
  /// XML readers): positions and point-data arrays, pieces concatenated in index order.
  struct ParticleData
  {
    std::vector<double>        points; ///< 3 n
    std::vector<ParticleField> fields;
    std::size_t                size() const { return points.size() / 3; }
  };
  /// Throws std::runtime_error naming the file if it cannot be read.
  ParticleData read_particles(const std::string &path);

  /// The particles as CSV: x,y,z, then every field (vectors as name_x, name_y, name_z; 6-component
  /// tensors as name_xx ... name_xz), one row per particle.
  void write_particles_csv(std::ostream &out, const ParticleData &data);

} // namespace shard::io
