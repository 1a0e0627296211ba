// Particle output through VTK: the .vtp file of one rank's peridynamic particles (vertex cells
// and Float64 point data, written by vtkXMLPolyDataWriter as zlib-compressed appended binary
// under a temporary name, then renamed), and the .vtm index that groups particle and FE mesh
// files into the blocks of one multiblock dataset (plain XML text through AtomicFile).
#include <shard/base/atomic_file.h>
#include <shard/base/errors.h>
#include <shard/io/particle_output.h>

#include <vtkAlgorithm.h>
#include <vtkCallbackCommand.h>
#include <vtkCellArray.h>
#include <vtkCommand.h>
#include <vtkDoubleArray.h>
#include <vtkErrorCode.h>
#include <vtkExecutive.h>
#include <vtkIdTypeArray.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataReader.h>
#include <vtkXMLPolyDataWriter.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <regex>
#include <sstream>
#include <set>
#include <stdexcept>
#include <system_error>
#include <unistd.h>

namespace shard::io
{
  namespace
  {
    void
    check_fields(const std::string &path, const std::size_t n, const std::vector<ParticleField> &fields)
    {
      std::set<std::string> names;
      for (const auto &f : fields)
        {
          const std::string what = "particle field '" + f.name + "' for '" + path + "'";
          if (f.name.empty())
            throw std::invalid_argument("a particle field for '" + path + "' has no name");
          if (!names.insert(f.name).second)
            throw std::invalid_argument(what + " is given twice");
          if (f.components != 1 && f.components != 3 && f.components != 6 && f.components != 9)
            throw std::invalid_argument(what + " has " + std::to_string(f.components) +
                                        " components (1, 3, 6 or 9 are supported)");
          if (f.values.size() != n * f.components)
            throw std::invalid_argument(what + " has " + std::to_string(f.values.size()) +
                                        " values, expected " + std::to_string(n) + " points x " +
                                        std::to_string(f.components) + " components");
        }
    }

    /// The component names ParaView shows; its own convention for 6 and 9 components.
    std::vector<const char *>
    component_names(const unsigned int components)
    {
      switch (components)
        {
          case 3:
            return {"X", "Y", "Z"};
          case 6:
            return {"XX", "YY", "ZZ", "XY", "YZ", "XZ"};
          case 9:
            return {"XX", "XY", "XZ", "YX", "YY", "YZ", "ZX", "ZY", "ZZ"};
          default:
            return {};
        }
    }

    /// A Float64 array that uses `values` in place (the writer only reads it), so that large
    /// particle sets are not copied once more on output.
    vtkNew<vtkDoubleArray>
    wrap(const std::vector<double> &values, const unsigned int components)
    {
      vtkNew<vtkDoubleArray> a;
      a->SetNumberOfComponents(static_cast<int>(components));
      if (!values.empty())
        a->SetArray(const_cast<double *>(values.data()), static_cast<vtkIdType>(values.size()), 1);
      return a;
    }

    /// Collects VTK's error messages instead of letting them go to the terminal, without VTK's
    /// "ERROR: In <source>, line <n>" line and "<class> (<address>): " prefix. A null client
    /// drops them (the executive's report of the failed request repeats the writer's).
    void
    collect_error(vtkObject *, unsigned long, void *client_data, void *call_data)
    {
      if (!client_data || !call_data)
        return;
      std::string message(static_cast<const char *>(call_data));
      if (message.rfind("ERROR: In ", 0) == 0 && message.find('\n') != std::string::npos)
        message.erase(0, message.find('\n') + 1);
      if (const auto colon = message.find("): "); colon != std::string::npos && colon < message.find('\n'))
        message.erase(0, colon + 3);
      message.erase(message.find_last_not_of(" \n") + 1);
      auto &messages = *static_cast<std::string *>(client_data);
      messages += (messages.empty() ? "" : "; ") + message;
    }

    /// Routes an algorithm's error (and, if asked, warning) events into `errors`, and silences
    /// its executive's repetition of them.
    struct ErrorCollector
    {
      std::string                errors;
      vtkNew<vtkCallbackCommand> on_error, silence;

      ErrorCollector(vtkAlgorithm *algorithm, const bool warnings_too)
      {
        on_error->SetCallback(collect_error);
        on_error->SetClientData(&errors);
        silence->SetCallback(collect_error);
        algorithm->AddObserver(vtkCommand::ErrorEvent, on_error);
        if (warnings_too)
          algorithm->AddObserver(vtkCommand::WarningEvent, on_error);
        algorithm->GetExecutive()->AddObserver(vtkCommand::ErrorEvent, silence);
      }
    };

    std::string
    xml_attribute(const std::string &text)
    {
      std::string out;
      for (const char c : text)
        switch (c)
          {
            case '&':
              out += "&amp;";
              break;
            case '<':
              out += "&lt;";
              break;
            case '>':
              out += "&gt;";
              break;
            case '"':
              out += "&quot;";
              break;
            default:
              out += c;
          }
      return out;
    }
  } // namespace

  void
  write_particles_vtp(const std::string                &path,
                      const std::vector<double>        &points,
                      const std::vector<ParticleField> &fields)
  {
    if (points.size() % 3 != 0)
      throw std::invalid_argument("particle coordinates for '" + path + "': " +
                                  std::to_string(points.size()) + " values are not a multiple of 3");
    const std::size_t n = points.size() / 3;
    check_fields(path, n, fields);

    vtkNew<vtkPolyData> poly;
    vtkNew<vtkPoints>   coordinates;
    coordinates->SetData(wrap(points, 3));
    poly->SetPoints(coordinates);

    // One vertex per particle: offsets 0..n, connectivity 0..n-1.
    vtkNew<vtkIdTypeArray> offsets;
    vtkNew<vtkIdTypeArray> connectivity;
    offsets->SetNumberOfValues(static_cast<vtkIdType>(n + 1));
    connectivity->SetNumberOfValues(static_cast<vtkIdType>(n));
    for (vtkIdType i = 0; i <= static_cast<vtkIdType>(n); ++i)
      {
        offsets->SetValue(i, i);
        if (i < static_cast<vtkIdType>(n))
          connectivity->SetValue(i, i);
      }
    vtkNew<vtkCellArray> vertices;
    vertices->SetData(offsets.Get(), connectivity.Get());
    poly->SetVerts(vertices);

    for (const auto &f : fields)
      {
        auto array = wrap(f.values, f.components);
        array->SetName(f.name.c_str());
        const auto names = component_names(f.components);
        for (std::size_t c = 0; c < names.size(); ++c)
          array->SetComponentName(static_cast<vtkIdType>(c), names[c]);
        poly->GetPointData()->AddArray(array);
      }

    const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
    vtkNew<vtkXMLPolyDataWriter> writer;
    ErrorCollector               collector(writer, false);
    const std::string           &errors = collector.errors;
    writer->SetFileName(tmp.c_str());
    writer->SetInputData(poly);
    writer->SetDataModeToAppended();
    writer->EncodeAppendedDataOff();
    writer->SetCompressorTypeToZLib();
    writer->SetHeaderTypeToUInt64();
    const int ok = writer->Write();

    std::error_code ec;
    if (ok != 1 || writer->GetErrorCode() != vtkErrorCode::NoError || !errors.empty())
      {
        std::filesystem::remove(tmp, ec);
        throw OutputError("cannot write particle file '" + path + "'" + (errors.empty() ? "" : ": " + errors));
      }
    std::filesystem::rename(tmp, path, ec);
    if (ec)
      {
        std::error_code ignored;
        std::filesystem::remove(tmp, ignored);
        throw OutputError("cannot rename '" + tmp + "' to '" + path + "': " + ec.message());
      }
  }

  void
  write_multiblock_index(const std::string &path, const std::vector<MultiblockEntry> &blocks)
  {
    AtomicFile out(path);
    auto      &s = out.stream();
    s << "<?xml version=\"1.0\"?>\n"
      << "<VTKFile type=\"vtkMultiBlockDataSet\" version=\"1.0\" byte_order=\"LittleEndian\">\n"
      << "  <vtkMultiBlockDataSet>\n";
    for (std::size_t b = 0; b < blocks.size(); ++b)
      {
        s << "    <Block index=\"" << b << "\" name=\"" << xml_attribute(blocks[b].name) << "\">\n";
        for (std::size_t p = 0; p < blocks[b].files.size(); ++p)
          s << "      <DataSet index=\"" << p << "\" file=\"" << xml_attribute(blocks[b].files[p])
            << "\"/>\n";
        s << "    </Block>\n";
      }
    s << "  </vtkMultiBlockDataSet>\n</VTKFile>\n";
    out.commit();
  }
  namespace
  {
    /// True if the last non-blank text of the file is </VTKFile>.
    bool
    ends_with_closing_tag(const std::string &path)
    {
      std::ifstream in(path, std::ios::binary);
      if (!in)
        return false;
      in.seekg(0, std::ios::end);
      const std::streamoff size = in.tellg();
      const std::streamoff tail = std::min<std::streamoff>(size, 256);
      std::string          text(static_cast<std::size_t>(tail), '\0');
      in.seekg(size - tail);
      in.read(text.data(), tail);
      const auto last = text.find_last_not_of(" \t\r\n");
      const std::string tag = "</VTKFile>";
      return last != std::string::npos && last + 1 >= tag.size() && text.compare(last + 1 - tag.size(), tag.size(), tag) == 0;
    }

    void
    append_piece(const std::string &path, ParticleData &data)
    {
      if (!std::filesystem::is_regular_file(path))
        throw std::runtime_error("cannot read particle file '" + path + "': no such file");
      // A file cut short lacks the closing tag; VTK's reader reports some truncations only
      // through its error events (and returns what it could read): both are refused.
      if (!ends_with_closing_tag(path))
        throw std::runtime_error("particle file '" + path + "' is incomplete (no closing </VTKFile>): truncated?");
      vtkNew<vtkXMLPolyDataReader> reader;
      ErrorCollector               collector(reader, true);
      const std::string           &errors = collector.errors;
      reader->SetFileName(path.c_str());
      reader->Update();
      vtkPolyData *poly = reader->GetOutput();
      if (reader->GetErrorCode() != 0 || poly == nullptr || !errors.empty())
        throw std::runtime_error("cannot read particle file '" + path + "' as VTK PolyData" +
                                 (errors.empty() ? "" : ": " + errors));
      const vtkIdType n = poly->GetNumberOfPoints(); // 0 for a rank that owned no particle
      for (vtkIdType i = 0; i < n; ++i)
        {
          double x[3];
          poly->GetPoint(i, x);
          data.points.insert(data.points.end(), x, x + 3);
        }
      vtkPointData *pd    = poly->GetPointData();
      const bool    first = data.fields.empty();
      for (int a = 0; a < pd->GetNumberOfArrays(); ++a)
        {
          vtkDataArray *array = pd->GetArray(a);
          if (array == nullptr)
            continue;
          const std::string name = array->GetName() ? array->GetName() : "";
          ParticleField    *field = nullptr;
          if (first)
            {
              data.fields.push_back({name, static_cast<unsigned int>(array->GetNumberOfComponents()), {}});
              field = &data.fields.back();
            }
          else
            for (auto &f : data.fields)
              if (f.name == name)
                field = &f;
          if (field == nullptr)
            throw std::runtime_error("particle file '" + path + "' has an array '" + name + "' the first piece lacks");
          if (array->GetNumberOfTuples() != n ||
              array->GetNumberOfComponents() != static_cast<int>(field->components))
            throw std::runtime_error("particle file '" + path + "': array '" + name + "' has " +
                                     std::to_string(array->GetNumberOfTuples()) + " tuples of " +
                                     std::to_string(array->GetNumberOfComponents()) + " components, expected " +
                                     std::to_string(n) + " of " + std::to_string(field->components));
          for (vtkIdType i = 0; i < n; ++i)
            for (unsigned int c = 0; c < field->components; ++c)
              field->values.push_back(array->GetComponent(i, static_cast<int>(c)));
        }
    }
  } // namespace

  ParticleData
  read_particles(const std::string &path)
  {
    ParticleData data;
    if (path.size() > 4 && path.substr(path.size() - 4) == ".vtm")
      {
        // The index written by write_multiblock_index: DataSet file="..." entries.
        std::ifstream in(path);
        if (!in)
          throw std::runtime_error("cannot read multiblock index '" + path + "'");
        std::stringstream text;
        text << in.rdbuf();
        const std::string folder = std::filesystem::path(path).parent_path().string();
        const std::regex  dataset(R"re(<DataSet[^>]*file="([^"]+\.vtp)")re");
        const std::string body = text.str();
        if (body.find("<vtkMultiBlockDataSet") == std::string::npos || !ends_with_closing_tag(path))
          throw std::runtime_error("multiblock index '" + path +
                                   "' is not a complete VTK multiblock file (no <vtkMultiBlockDataSet> or no "
                                   "closing </VTKFile>)");
        std::size_t pieces = 0;
        for (auto it = std::sregex_iterator(body.begin(), body.end(), dataset); it != std::sregex_iterator(); ++it)
          {
            append_piece((folder.empty() ? "" : folder + "/") + (*it)[1].str(), data);
            ++pieces;
          }
        if (pieces == 0)
          throw std::runtime_error("multiblock index '" + path + "' names no particle file (.vtp)");
        return data;
      }
    append_piece(path, data);
    return data;
  }

  void
  write_particles_csv(std::ostream &out, const ParticleData &data)
  {
    static const char *vector_suffix[3] = {"_x", "_y", "_z"};
    static const char *tensor_suffix[6] = {"_xx", "_yy", "_zz", "_xy", "_yz", "_xz"};
    out << "x,y,z";
    for (const auto &f : data.fields)
      for (unsigned int c = 0; c < f.components; ++c)
        out << "," << f.name
            << (f.components == 1 ? "" :
                f.components == 3 ? vector_suffix[c] :
                f.components == 6 ? tensor_suffix[c] :
                                    ("_" + std::to_string(c)).c_str());
    out << "\n";
    out.precision(10);
    for (std::size_t i = 0; i < data.size(); ++i)
      {
        out << data.points[3 * i] << "," << data.points[3 * i + 1] << "," << data.points[3 * i + 2];
        for (const auto &f : data.fields)
          for (unsigned int c = 0; c < f.components; ++c)
            out << "," << f.values[f.components * i + c];
        out << "\n";
      }
  }
} // namespace shard::io
