// Crash-safe file writing: content goes to "<name>.tmp.<pid>" and is renamed over the final
// name only by commit(), so an interrupted run never leaves a half-written output file and an
// earlier complete version stays readable until the new one is whole (rename(2) is atomic
// within a file system).
#pragma once

#include <fstream>
#include <string>

namespace shard
{
  class AtomicFile
  {
  public:
    explicit AtomicFile(const std::string &final_path);
    ~AtomicFile(); // removes the temporary file if commit() was not reached

    AtomicFile(const AtomicFile &) = delete;
    AtomicFile &operator=(const AtomicFile &) = delete;

    std::ostream &stream() { return out; }
    const std::string &temporary_path() const { return tmp_path; }

    /// Flush, close and rename onto the final path. Throws std::runtime_error on failure.
    void commit();

  private:
    std::string   path;
    std::string   tmp_path;
    std::ofstream out;
    bool          committed = false;
  };

  /// Write a whole string atomically.
  void write_file_atomically(const std::string &path, const std::string &content);

  /// Rename a finished temporary file onto its final name (throws on failure).
  void commit_file(const std::string &tmp_path, const std::string &final_path);
} // namespace shard
