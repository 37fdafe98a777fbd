#include "pipeline/run_result.h"

#include <array>

#include "sim/io/trajectory_schema.h"

namespace pipeline {

bool is_unchecked_setting(std::string_view key) {
  static constexpr std::array<std::string_view, 4> kSwept = {"dimension", "N", "p_tilde",
                                                             schema::kAttrSeed};
  static constexpr std::array<std::string_view, 6> kBookkeeping = {
      schema::kAttrSchemaVersion, schema::kAttrProgramVersion, schema::kAttrGitRevision,
      schema::kAttrRunId,         schema::kAttrScene,          schema::kAttrComplete};
  for (const auto k : kSwept) {
    if (key == k) return true;
  }
  for (const auto k : kBookkeeping) {
    if (key == k) return true;
  }
  // What is written and when does not change the states: record (the contacts tables follow
  // what each run recorded), output.flush_every, snapshots, progress reports. `from` names the
  // configuration a run was sheared from: per run, like the seed.
  return key == "record" || key == "from" || key.substr(0, 7) == "output.";
}

}  // namespace pipeline
