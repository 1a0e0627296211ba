// Output files of a run, each rewritten whole under a temporary name and renamed, so that a
// run stopped at any moment leaves only complete files: the ParaView series (solution.pvd, one
// entry per output time) and CSV tables (history.csv, probes.csv). Rank 0 writes them.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace shard::io
{
  /// The solution.pvd collection: one dataset per output time.
  class PvdSeries
  {
  public:
    explicit PvdSeries(std::string path);
    /// Append an entry (file name relative to the .pvd) and rewrite the .pvd.
    void add(double time, const std::string &file);
    const std::vector<std::pair<double, std::string>> &entries() const { return list; }
    /// Continue a restarted run: the entries it had at its checkpoint (rewrites the .pvd).
    void restore(std::vector<std::pair<double, std::string>> entries);

  private:
    std::string                                 path;
    std::vector<std::pair<double, std::string>> list;
  };

  /// A CSV table kept in memory and flushed to disk atomically.
  class CsvTable
  {
  public:
    CsvTable(std::string path, std::vector<std::string> columns);
    void add_row(const std::vector<double> &values);
    /// Row with a leading text column (e.g. a probe name).
    void add_row(const std::string &label, const std::vector<double> &values);
    void flush() const;
    std::size_t n_rows() const { return rows.size(); }
    /// Continue a restarted run: the first `n` rows of the file on disk, as they were written
    /// (the rows after a checkpoint are dropped). Throws InputError naming the file if it is
    /// missing, has another header or fewer rows.
    void restore(std::size_t n);

  private:
    std::string              path;
    std::vector<std::string> columns;
    std::vector<std::string> rows;
  };

  /// Read a CSV file written by CsvTable: header and numeric rows (non-numeric cells as NaN).
  struct CsvData
  {
    std::vector<std::string>         columns;
    std::vector<std::vector<double>> rows;
    std::vector<std::string>         labels; ///< first cell of each row, as text
    std::size_t column(const std::string &name) const;
  };
  CsvData read_csv(const std::string &path);
} // namespace shard::io
