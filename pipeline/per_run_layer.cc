#include "pipeline/per_run_layer.h"

#include <algorithm>
#include <cstdint>
#include <functional>
#include <mutex>
#include <system_error>
#include <vector>

#include "h5/file.h"
#include "pipeline/run_reader.h"
#include "yieldscale/version.h"

namespace pipeline {
namespace {

constexpr std::size_t kChunkRows = 64;

template <typename T>
h5::Type type_of() {
  if constexpr (std::is_same_v<T, double>) {
    return h5::Type::kFloat64;
  } else if constexpr (std::is_same_v<T, std::int64_t>) {
    return h5::Type::kInt64;
  } else {
    static_assert(std::is_same_v<T, std::int32_t>);
    return h5::Type::kInt32;
  }
}

// A 1-D dataset of one value per item.
template <typename T>
void write_column(h5::Group& group, const char* name, const std::vector<T>& values) {
  h5::Dataset d = group.create_fixed_dataset(name, type_of<T>(), {values.size()});
  if (!values.empty()) d.write(std::span<const T>(values));
}

// A [rows][width] dataset, compressed, from row r's values row_of(r) (padded with `fill`).
template <typename T>
void write_matrix(h5::Group& group, const char* name, std::size_t rows, std::size_t width,
                  const std::function<std::span<const T>(std::size_t)>& row_of, T fill) {
  if (width == 0 || rows == 0) {
    group.create_fixed_dataset(name, type_of<T>(), {rows, width});
    return;
  }
  h5::Dataset d =
      group.create_extendible_dataset(name, type_of<T>(), {width}, std::min(kChunkRows, rows));
  std::vector<T> block;
  block.reserve(kChunkRows * width);
  for (std::size_t r = 0; r < rows; ++r) {
    const std::span<const T> values = row_of(r);
    block.insert(block.end(), values.begin(), values.begin() + std::min(values.size(), width));
    block.resize(block.size() + (width - std::min(values.size(), width)), fill);
    if (block.size() == kChunkRows * width || r + 1 == rows) {
      d.append(std::span<const T>(block));
      block.clear();
    }
  }
}

template <typename T, typename Get>
std::vector<T> column(std::span<const RunResult> runs, Get get) {
  std::vector<T> values;
  values.reserve(runs.size());
  for (const RunResult& run : runs) values.push_back(static_cast<T>(get(run)));
  return values;
}

void write_layer(const std::filesystem::path& path, std::span<const RunResult> runs,
                 const MuGrid& grid, const SlipHistogramSpec& histogram,
                 const std::string& settings_json) {
  const std::size_t n_runs = runs.size();
  const std::size_t n_mu = grid.size();
  h5::File file = h5::File::create(path);
  h5::Group root = file.root();
  root.set_string_attribute("format", "yieldscale per-run layer");
  root.set_int64_attribute("format_version", kPerRunLayerVersion);
  root.set_string_attribute("program_version", yieldscale::kProgramVersion);
  root.set_string_attribute("git_revision", yieldscale::kGitRevision);
  root.set_string_attribute("settings", settings_json);
  write_column(root, "mu", std::vector<double>(grid.values().begin(), grid.values().end()));

  // Ensembles: contiguous ranges of the sorted runs.
  std::vector<std::int64_t> ensemble_of(n_runs);
  std::vector<std::int32_t> e_dimension;
  std::vector<std::int64_t> e_n, e_first, e_count;
  std::vector<double> e_p, e_l;
  for (std::size_t r = 0; r < n_runs; ++r) {
    const EnsembleKey& key = runs[r].info.key;
    if (r == 0 || !(key == runs[r - 1].info.key)) {
      e_dimension.push_back(key.dimension);
      e_n.push_back(key.N);
      e_p.push_back(key.p_tilde);
      e_l.push_back(linear_size(key));
      e_first.push_back(static_cast<std::int64_t>(r));
      e_count.push_back(0);
    }
    ++e_count.back();
    ensemble_of[r] = static_cast<std::int64_t>(e_first.size() - 1);
  }
  h5::Group ensembles = root.create_group("ensembles");
  write_column(ensembles, "dimension", e_dimension);
  write_column(ensembles, "N", e_n);
  write_column(ensembles, "p_tilde", e_p);
  write_column(ensembles, "L", e_l);
  write_column(ensembles, "first_run", e_first);
  write_column(ensembles, "n_runs", e_count);

  h5::Group run_group = root.create_group("runs");
  std::vector<std::string> ids;
  std::vector<std::string> paths;
  for (const RunResult& run : runs) {
    ids.push_back(run.info.run_id);
    paths.push_back(run.info.path);
  }
  run_group.set_string_vector_attribute("run_id", ids);
  run_group.set_string_vector_attribute("path", paths);
  write_column(run_group, "ensemble", ensemble_of);
  write_column(run_group, "dimension",
               column<std::int32_t>(runs, [](const RunResult& r) { return r.info.key.dimension; }));
  write_column(run_group, "N",
               column<std::int64_t>(runs, [](const RunResult& r) { return r.info.key.N; }));
  write_column(run_group, "p_tilde",
               column<double>(runs, [](const RunResult& r) { return r.info.key.p_tilde; }));
  write_column(run_group, "seed",
               column<std::int64_t>(runs, [](const RunResult& r) { return r.info.seed; }));
  write_column(run_group, "complete",
               column<std::int32_t>(runs, [](const RunResult& r) { return r.info.complete; }));
  write_column(run_group, "n_states",
               column<std::int64_t>(runs, [](const RunResult& r) { return r.measures.n_states; }));
  write_column(run_group, "gamma_first",
               column<double>(runs, [](const RunResult& r) { return r.measures.gamma_first; }));
  write_column(run_group, "gamma_last",
               column<double>(runs, [](const RunResult& r) { return r.measures.gamma_last; }));
  write_column(run_group, "slip_threshold",
               column<double>(runs, [](const RunResult& r) { return r.info.slip_threshold; }));

  h5::Group f = root.create_group("F");
  write_column(f, "n_states", column<std::int64_t>(runs, [](const RunResult& r) {
                 return r.measures.fraction.n_states;
               }));
  write_matrix<std::int64_t>(
      f, "n_at_or_above", n_runs, n_mu,
      [&](std::size_t r) {
        return std::span<const std::int64_t>(runs[r].measures.fraction.n_at_or_above);
      },
      0);

  h5::Group ms = root.create_group("gamma_ms");
  write_matrix<double>(
      ms, "value", n_runs, n_mu,
      [&](std::size_t r) { return std::span<const double>(runs[r].measures.first_reach.gamma_ms); },
      0.0);
  write_column(ms, "censoring_gamma", column<double>(runs, [](const RunResult& r) {
                 return r.measures.first_reach.censoring_gamma;
               }));

  h5::Group slip = root.create_group("gamma_slip");
  write_matrix<std::int64_t>(
      slip, "count", n_runs, n_mu,
      [&](std::size_t r) {
        return std::span<const std::int64_t>(runs[r].measures.excursions.count);
      },
      0);
  write_matrix<double>(
      slip, "sum", n_runs, n_mu,
      [&](std::size_t r) { return std::span<const double>(runs[r].measures.excursions.sum); }, 0.0);

  h5::Group slips = root.create_group("slips");
  const auto slip_int = [&](const char* name, std::int64_t SlipStatistics::*member) {
    write_column(slips, name, column<std::int64_t>(runs, [&](const RunResult& r) {
                   return r.measures.slips.*member;
                 }));
  };
  const auto slip_double = [&](const char* name, double SlipStatistics::*member) {
    write_column(slips, name, column<double>(runs, [&](const RunResult& r) {
                   return r.measures.slips.*member;
                 }));
  };
  slip_int("n_slips", &SlipStatistics::n_slips);
  slip_int("n_energy", &SlipStatistics::n_energy);
  slip_int("n_contacts", &SlipStatistics::n_contacts);
  slip_int("below_histogram", &SlipStatistics::below_histogram);
  slip_int("above_histogram", &SlipStatistics::above_histogram);
  slip_double("strain_span", &SlipStatistics::strain_span);
  slip_double("sum_stress_drop", &SlipStatistics::sum_stress_drop);
  slip_double("sum_energy_drop", &SlipStatistics::sum_energy_drop);
  slip_double("sum_contacts_changed", &SlipStatistics::sum_contacts_changed);
  const std::size_t n_bins = histogram.bins();
  std::vector<double> edges(n_bins + 1);
  for (std::size_t b = 0; b <= n_bins; ++b) edges[b] = histogram.edge(b);
  write_column(slips, "edges", edges);
  write_matrix<std::int64_t>(
      slips, "histogram", n_runs, n_bins,
      [&](std::size_t r) {
        return std::span<const std::int64_t>(runs[r].measures.slips.histogram);
      },
      0);

  h5::Group contacts = root.create_group("contacts");
  std::size_t n_strain_bins = 0;
  double bin_width = 0.0;
  for (const RunResult& run : runs) {
    n_strain_bins = std::max(n_strain_bins, run.measures.contacts.bin_count.size());
    if (run.measures.has_contacts) bin_width = run.measures.contacts.bin_width;
  }
  contacts.set_double_attribute("bin_width", bin_width);
  write_column(contacts, "recorded", column<std::int32_t>(runs, [](const RunResult& r) {
                 return r.measures.has_contacts;
               }));
  write_column(contacts, "n_states", column<std::int64_t>(runs, [](const RunResult& r) {
                 return r.measures.contacts.n_states;
               }));
  write_column(contacts, "sum",
               column<double>(runs, [](const RunResult& r) { return r.measures.contacts.sum; }));
  write_matrix<std::int64_t>(
      contacts, "bin_count", n_runs, n_strain_bins,
      [&](std::size_t r) {
        return std::span<const std::int64_t>(runs[r].measures.contacts.bin_count);
      },
      0);
  write_matrix<double>(
      contacts, "bin_sum", n_runs, n_strain_bins,
      [&](std::size_t r) { return std::span<const double>(runs[r].measures.contacts.bin_sum); },
      0.0);
  file.close();
}

}  // namespace

void write_per_run_layer(const std::filesystem::path& path, std::span<const RunResult> runs,
                         const MuGrid& grid, const SlipHistogramSpec& histogram,
                         const std::string& settings_json) {
  std::filesystem::path temporary = path;
  temporary += ".partial";
  std::error_code ignored;
  std::filesystem::remove(temporary, ignored);
  {
    const std::lock_guard<std::mutex> lock(hdf5_mutex());
    write_layer(temporary, runs, grid, histogram, settings_json);
  }
  std::filesystem::rename(temporary, path);
}

}  // namespace pipeline
