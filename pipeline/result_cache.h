// ResultCache: per-run results kept in the output directory, keyed by the run file's identity,
// so that re-analysing an archive only reads the runs that are new or changed.
//
// Identity: the canonical path, the size and the modification time (ns) of the file. An entry
// also holds the fingerprint of the analysis settings and the program version it was made with;
// an entry whose identity, fingerprint or version differs is a miss, as is any entry that cannot
// be read back completely (a truncated or foreign file in the cache is never trusted). One file
// per run under <dir>/, written to a temporary name and renamed, so that parallel workers and a
// killed analysis leave only whole entries.
//
// Not here: deciding what to analyse; entries for runs no longer in the archive are left alone.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "pipeline/run_result.h"

namespace pipeline {

struct FileIdentity {
  std::string path;  // canonical
  std::uintmax_t size = 0;
  std::int64_t mtime_ns = 0;

  bool operator==(const FileIdentity&) const = default;
};

// Throws std::filesystem::filesystem_error if the file cannot be inspected.
FileIdentity identify(const std::filesystem::path& path);

class ResultCache {
 public:
  // `version` names the code that made the entries (program version and revision).
  ResultCache(std::filesystem::path dir, std::string settings_fingerprint, std::string version);

  std::optional<RunResult> load(const FileIdentity& identity) const;
  // Best effort: a failure to write leaves the entry missing and returns false.
  bool store(const FileIdentity& identity, const RunResult& result) const;

  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path entry_path(const FileIdentity& identity) const;

  std::filesystem::path dir_;
  std::string fingerprint_;
  std::string version_;
};

// Serialisation of a RunResult (exposed for tests): encode, and decode (nullopt on any defect).
std::string encode(const RunResult& result);
std::optional<RunResult> decode(const std::string& bytes);

}  // namespace pipeline
