#include <shard/base/atomic_file.h>
#include <shard/base/errors.h>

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
      throw OutputError("cannot open '" + tmp_path + "' for writing: " + std::strerror(errno));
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
    errno = 0;
    out.flush();
    const int  flush_errno = errno;
    const bool flushed     = static_cast<bool>(out);
    out.close(); // the last buffer reaches the file here; a full disk shows here too
    const int close_errno = errno;
    if (!flushed || out.fail())
      {
        const int cause = flush_errno != 0 ? flush_errno : close_errno;
        throw OutputError("cannot write '" + path + "': " +
                          (cause != 0 ? std::string(std::strerror(cause)) : std::string("write error")) +
                          " (disk full, quota or file size limit?)");
      }
    commit_file(tmp_path, path);
    committed = true;
  }

  void
  commit_file(const std::string &tmp, const std::string &final_path)
  {
    if (std::rename(tmp.c_str(), final_path.c_str()) != 0)
      throw OutputError("cannot rename '" + tmp + "' to '" + final_path + "': " + std::strerror(errno));
  }

  void
  write_file_atomically(const std::string &path, const std::string &content)
  {
    AtomicFile file(path);
    file.stream() << content;
    file.commit();
  }
} // namespace shard
