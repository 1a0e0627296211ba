#include <shard/base/atomic_file.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <unistd.h>

namespace shard
{
  AtomicFile::AtomicFile(const std::string &final_path)
    : path(final_path)
    , tmp_path(final_path + ".tmp." + std::to_string(::getpid()))
    , out(tmp_path)
  {
    if (!out)
      throw std::runtime_error("cannot open '" + tmp_path + "' for writing: " + std::strerror(errno));
    out.precision(17);
  }

  AtomicFile::~AtomicFile()
  {
    if (!committed)
      {
        out.close();
        std::remove(tmp_path.c_str());
      }
  }

  void
  AtomicFile::commit()
  {
    out.flush();
    const bool good = static_cast<bool>(out);
    out.close();
    if (!good)
      throw std::runtime_error("error while writing '" + tmp_path + "'");
    commit_file(tmp_path, path);
    committed = true;
  }

  void
  commit_file(const std::string &tmp, const std::string &final_path)
  {
    if (std::rename(tmp.c_str(), final_path.c_str()) != 0)
      throw std::runtime_error("cannot rename '" + tmp + "' to '" + final_path +
                               "': " + std::strerror(errno));
  }

  void
  write_file_atomically(const std::string &path, const std::string &content)
  {
    AtomicFile file(path);
    file.stream() << content;
    file.commit();
  }
} // namespace shard
