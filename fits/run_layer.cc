#include "fits/run_layer.h"

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>

namespace fits {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- HDF5 (C API, RAII) -------------------------------------------------------------------

class Hid {
 public:
  Hid() = default;
  Hid(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  Hid(const Hid&) = delete;
  Hid& operator=(const Hid&) = delete;
  Hid(Hid&& other) noexcept { *this = std::move(other); }
  Hid& operator=(Hid&& other) noexcept {
    std::swap(id_, other.id_);
    std::swap(close_, other.close_);
    return *this;
  }
  ~Hid() {
    if (id_ >= 0 && close_ != nullptr) close_(id_);
  }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }

 private:
  hid_t id_ = -1;
  herr_t (*close_)(hid_t) = nullptr;
};

// Silences HDF5's automatic error printing while alive (we throw with our own message).
class QuietErrors {
 public:
  QuietErrors() {
    H5Eget_auto2(H5E_DEFAULT, &function_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietErrors() { H5Eset_auto2(H5E_DEFAULT, function_, data_); }
  QuietErrors(const QuietErrors&) = delete;
  QuietErrors& operator=(const QuietErrors&) = delete;

 private:
  H5E_auto2_t function_ = nullptr;
  void* data_ = nullptr;
};

struct Read {
  std::vector<hsize_t> shape;
  std::size_t count() const {
    std::size_t n = 1;
    for (const hsize_t s : shape) n *= static_cast<std::size_t>(s);
    return n;
  }
};

template <typename T>
hid_t memory_type() {
  if constexpr (std::is_same_v<T, double>) {
    return H5T_NATIVE_DOUBLE;
  } else {
    static_assert(std::is_same_v<T, std::int64_t>);
    return H5T_NATIVE_INT64;
  }
}

template <typename T>
std::vector<T> read_dataset(hid_t file, const std::string& file_name, const std::string& name,
                            std::vector<hsize_t>* shape_out) {
  const auto fail = [&](const std::string& what) {
    return std::runtime_error(file_name + ": dataset " + name + ": " + what);
  };
  if (H5Lexists(file, name.c_str(), H5P_DEFAULT) <= 0) {
    // H5Lexists needs every intermediate group to exist; check them one by one.
    throw fail("missing (is this a per-run layer written by yieldscale analyze?)");
  }
  Hid dataset(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!dataset.valid()) throw fail("cannot open");
  Hid space(H5Dget_space(dataset.get()), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0 || rank > 2) throw fail("unexpected rank");
  std::vector<hsize_t> shape(static_cast<std::size_t>(rank));
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), shape.data(), nullptr);
  std::size_t n = 1;
  for (const hsize_t s : shape) n *= static_cast<std::size_t>(s);
  std::vector<T> values(n);
  if (n > 0 &&
      H5Dread(dataset.get(), memory_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) < 0) {
    throw fail("cannot read");
  }
  if (shape_out) *shape_out = shape;
  return values;
}

bool has_path(hid_t file, const std::string& path) {
  std::size_t start = 1;
  while (true) {
    const std::size_t slash = path.find('/', start);
    const std::string prefix = path.substr(0, slash);
    if (H5Lexists(file, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    if (slash == std::string::npos) return true;
    start = slash + 1;
  }
}

std::string read_string_attribute(hid_t object, const char* name) {
  if (H5Aexists(object, name) <= 0) return {};
  Hid attribute(H5Aopen(object, name, H5P_DEFAULT), H5Aclose);
  if (!attribute.valid()) return {};
  Hid type(H5Aget_type(attribute.get()), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_STRING) return {};
  // The memory type takes the file's character set: HDF5 does not convert UTF-8 (the h5
  // layer's strings) to ASCII.
  const H5T_cset_t cset = H5Tget_cset(type.get());
  if (H5Tis_variable_str(type.get()) > 0) {
    Hid memory(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(memory.get(), H5T_VARIABLE);
    H5Tset_cset(memory.get(), cset);
    char* text = nullptr;
    if (H5Aread(attribute.get(), memory.get(), &text) < 0 || text == nullptr) return {};
    std::string result(text);
    H5free_memory(text);
    return result;
  }
  const std::size_t size = H5Tget_size(type.get());
  std::string buffer(size, '\0');
  Hid memory(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(memory.get(), size);
  H5Tset_cset(memory.get(), cset);
  if (H5Aread(attribute.get(), memory.get(), buffer.data()) < 0) return {};
  buffer.resize(std::strlen(buffer.c_str()));
  return buffer;
}

std::int64_t read_int_attribute(hid_t object, const char* name, std::int64_t fallback) {
  if (H5Aexists(object, name) <= 0) return fallback;
  Hid attribute(H5Aopen(object, name, H5P_DEFAULT), H5Aclose);
  std::int64_t value = fallback;
  if (H5Aread(attribute.get(), H5T_NATIVE_INT64, &value) < 0) return fallback;
  return value;
}

template <typename T>
void write_dataset(hid_t parent, const char* name, const std::vector<T>& values,
                   std::vector<hsize_t> shape) {
  Hid space(H5Screate_simple(static_cast<int>(shape.size()), shape.data(), nullptr), H5Sclose);
  const hid_t file_type = std::is_same_v<T, double> ? H5T_IEEE_F64LE : H5T_STD_I64LE;
  Hid dataset(
      H5Dcreate2(parent, name, file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
      H5Dclose);
  if (!dataset.valid()) throw std::runtime_error(std::string("cannot create dataset ") + name);
  if (!values.empty() &&
      H5Dwrite(dataset.get(), memory_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) < 0) {
    throw std::runtime_error(std::string("cannot write dataset ") + name);
  }
}

Hid make_group(hid_t parent, const char* name) {
  Hid group(H5Gcreate2(parent, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  if (!group.valid()) throw std::runtime_error(std::string("cannot create group ") + name);
  return group;
}

}  // namespace

void EnsembleRuns::validate() const {
  const std::size_t cells = n_runs * mu.size();
  const auto check = [&](std::size_t size, std::size_t expected, const char* name) {
    if (size != expected) {
      throw std::invalid_argument(std::string("ensemble N=") + std::to_string(N) + ": " + name +
                                  " has " + std::to_string(size) + " entries, expected " +
                                  std::to_string(expected));
    }
  };
  check(f_states.size(), n_runs, "f_states");
  check(f_at_or_above.size(), cells, "f_at_or_above");
  check(slip_count.size(), cells, "slip_count");
  check(slip_sum.size(), cells, "slip_sum");
  check(ms_value.size(), cells, "ms_value");
  if (!seeds.empty()) check(seeds.size(), n_runs, "seeds");
  for (std::size_t j = 1; j < mu.size(); ++j) {
    if (!(mu[j] > mu[j - 1])) throw std::invalid_argument("mu grid is not increasing");
  }
}

std::vector<double> run_fractions(const EnsembleRuns& runs) {
  const std::size_t g = runs.grid_size();
  std::vector<double> fractions(runs.n_runs * g, kNaN);
  for (std::size_t r = 0; r < runs.n_runs; ++r) {
    if (runs.f_states[r] == 0) continue;
    const double n = static_cast<double>(runs.f_states[r]);
    for (std::size_t j = 0; j < g; ++j) {
      fractions[r * g + j] = static_cast<double>(runs.f_at_or_above[r * g + j]) / n;
    }
  }
  return fractions;
}

void aggregate_runs(const EnsembleRuns& runs, std::span<const double> fractions,
                    std::span<const std::uint32_t> picks, std::size_t j_begin, std::size_t j_end,
                    EnsembleEstimates& out) {
  const std::size_t g = runs.grid_size();
  const auto resize = [g](auto& v) { v.resize(g); };
  resize(out.f), resize(out.f_se), resize(out.slip), resize(out.slip_se), resize(out.ms);
  resize(out.ms_se), resize(out.f_runs), resize(out.f_states), resize(out.slip_runs);
  resize(out.slip_meas), resize(out.ms_runs), resize(out.ms_censored);
  j_end = std::min(j_end, g);
  if (j_begin >= j_end) return;
  const std::size_t width = j_end - j_begin;

  // Pass 1: sums, in pick order for every grid point (the pipeline's order when picks is
  // 0..R-1, so the results are bitwise the same).
  std::vector<double> f_sum(width, 0.0), slip_total(width, 0.0), slip_counts(width, 0.0);
  std::vector<double> ms_sum(width, 0.0);
  std::vector<std::int64_t> f_n(width, 0), f_states(width, 0), slip_n(width, 0);
  std::vector<std::int64_t> slip_meas(width, 0), ms_n(width, 0), ms_censored(width, 0);
  for (const std::uint32_t r : picks) {
    const std::size_t row = static_cast<std::size_t>(r) * g + j_begin;
    const bool has_states = runs.f_states[r] > 0;
    for (std::size_t k = 0; k < width; ++k) {
      if (has_states) {
        f_sum[k] += fractions[row + k];
        ++f_n[k];
        f_states[k] += runs.f_states[r];
      }
      const std::int64_t c = runs.slip_count[row + k];
      slip_meas[k] += c;
      if (c > 0) {
        ++slip_n[k];
        slip_total[k] += runs.slip_sum[row + k];
        slip_counts[k] += static_cast<double>(c);
      }
      const double v = runs.ms_value[row + k];
      if (std::isnan(v)) {
        ++ms_censored[k];
      } else {
        ++ms_n[k];
        ms_sum[k] += v;
      }
    }
  }
  std::vector<double> f_mean(width), slip_ratio(width), ms_mean(width);
  for (std::size_t k = 0; k < width; ++k) {
    f_mean[k] = f_n[k] > 0 ? f_sum[k] / static_cast<double>(f_n[k]) : kNaN;
    slip_ratio[k] = slip_n[k] > 0 ? slip_total[k] / slip_counts[k] : kNaN;
    ms_mean[k] = ms_n[k] > 0 ? ms_sum[k] / static_cast<double>(ms_n[k]) : kNaN;
  }
  // Pass 2: squared deviations.
  std::vector<double> f_squares(width, 0.0), slip_residual(width, 0.0), ms_squares(width, 0.0);
  for (const std::uint32_t r : picks) {
    const std::size_t row = static_cast<std::size_t>(r) * g + j_begin;
    const bool has_states = runs.f_states[r] > 0;
    for (std::size_t k = 0; k < width; ++k) {
      if (has_states) {
        const double d = fractions[row + k] - f_mean[k];
        f_squares[k] += d * d;
      }
      const std::int64_t c = runs.slip_count[row + k];
      if (c > 0) {
        const double d = runs.slip_sum[row + k] - slip_ratio[k] * static_cast<double>(c);
        slip_residual[k] += d * d;
      }
      const double v = runs.ms_value[row + k];
      if (!std::isnan(v)) {
        const double d = v - ms_mean[k];
        ms_squares[k] += d * d;
      }
    }
  }
  for (std::size_t k = 0; k < width; ++k) {
    const std::size_t j = j_begin + k;
    const double nf = static_cast<double>(f_n[k]);
    out.f[j] = f_mean[k];
    out.f_se[j] = f_n[k] >= 2 ? std::sqrt(f_squares[k] / (nf - 1.0) / nf) : kNaN;
    out.f_runs[j] = f_n[k];
    out.f_states[j] = f_states[k];
    const double ns = static_cast<double>(slip_n[k]);
    out.slip[j] = slip_ratio[k];
    out.slip_se[j] =
        slip_n[k] >= 2 ? std::sqrt(ns / (ns - 1.0) * slip_residual[k]) / slip_counts[k] : kNaN;
    out.slip_runs[j] = slip_n[k];
    out.slip_meas[j] = slip_meas[k];
    const double nm = static_cast<double>(ms_n[k]);
    out.ms[j] = ms_mean[k];
    out.ms_se[j] = ms_n[k] >= 2 ? std::sqrt(ms_squares[k] / (nm - 1.0) / nm) : kNaN;
    out.ms_runs[j] = ms_n[k];
    out.ms_censored[j] = ms_censored[k];
  }
}

TableSet tables_from_layer(const RunLayer& layer) {
  TableSet set;
  std::array<Table, kNumObservables> tables;
  for (const Observable o : kAllObservables)
    tables[static_cast<std::size_t>(index_of(o))].observable = o;
  std::vector<const EnsembleRuns*> order;
  for (const EnsembleRuns& e : layer.ensembles) order.push_back(&e);
  std::stable_sort(order.begin(), order.end(), [](const EnsembleRuns* a, const EnsembleRuns* b) {
    return std::tie(a->d, a->N, a->p_tilde) < std::tie(b->d, b->N, b->p_tilde);
  });
  for (const EnsembleRuns* e : order) {
    e->validate();
    std::vector<std::uint32_t> picks(e->n_runs);
    for (std::size_t r = 0; r < e->n_runs; ++r) picks[r] = static_cast<std::uint32_t>(r);
    EnsembleEstimates est;
    aggregate_runs(*e, run_fractions(*e), picks, 0, e->grid_size(), est);
    for (std::size_t j = 0; j < e->grid_size(); ++j) {
      TableRow row;
      row.d = e->d;
      row.N = e->N;
      row.L = e->L;
      row.p_tilde = e->p_tilde;
      row.mu = e->mu[j];
      TableRow f = row;
      f.value = est.f[j];
      f.se = est.f_se[j];
      f.n_runs = est.f_runs[j];
      f.n_meas = est.f_states[j];
      tables[0].rows.push_back(f);
      TableRow slip = row;
      slip.value = est.slip[j];
      slip.se = est.slip_se[j];
      slip.n_runs = est.slip_runs[j];
      slip.n_meas = est.slip_meas[j];
      tables[1].rows.push_back(slip);
      TableRow ms = row;
      ms.value = est.ms[j];
      ms.se = est.ms_se[j];
      ms.n_runs = est.ms_runs[j];
      ms.n_meas = est.ms_runs[j];
      ms.n_censored = est.ms_censored[j];
      tables[2].rows.push_back(ms);
    }
  }
  for (std::size_t i = 0; i < tables.size(); ++i) {
    tables[i].source = std::string(observable_name(tables[i].observable)) + " (per-run layer)";
    set.tables[i] = std::move(tables[i]);
  }
  return set;
}

RunLayer read_run_layer(const std::filesystem::path& path) {
  const QuietErrors quiet;
  const std::string name = path.string();
  Hid file(H5Fopen(name.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!file.valid()) throw std::runtime_error(name + ": cannot open as HDF5");
  const std::string format = read_string_attribute(file.get(), "format");
  if (format != "yieldscale per-run layer") {
    throw std::runtime_error(name + ": not a per-run layer (attribute format is '" + format + "')");
  }
  const std::int64_t version = read_int_attribute(file.get(), "format_version", -1);
  if (version != 1) {
    throw std::runtime_error(name + ": per-run layer format_version " + std::to_string(version) +
                             " (this fitter reads version 1)");
  }
  for (const char* required :
       {"/mu", "/ensembles/dimension", "/ensembles/N", "/ensembles/p_tilde", "/ensembles/first_run",
        "/ensembles/n_runs", "/F/n_states", "/F/n_at_or_above", "/gamma_ms/value",
        "/gamma_slip/count", "/gamma_slip/sum"}) {
    if (!has_path(file.get(), required)) {
      throw std::runtime_error(name + ": dataset " + required + " is missing");
    }
  }
  std::vector<hsize_t> shape;
  const std::vector<double> mu = read_dataset<double>(file.get(), name, "/mu", nullptr);
  const auto dimension =
      read_dataset<std::int64_t>(file.get(), name, "/ensembles/dimension", nullptr);
  const auto n_values = read_dataset<std::int64_t>(file.get(), name, "/ensembles/N", nullptr);
  const auto p_tilde = read_dataset<double>(file.get(), name, "/ensembles/p_tilde", nullptr);
  const auto first_run =
      read_dataset<std::int64_t>(file.get(), name, "/ensembles/first_run", nullptr);
  const auto run_counts =
      read_dataset<std::int64_t>(file.get(), name, "/ensembles/n_runs", nullptr);
  const auto f_states = read_dataset<std::int64_t>(file.get(), name, "/F/n_states", nullptr);
  const std::size_t g = mu.size();
  const std::size_t r_total = f_states.size();
  const auto matrix_i = [&](const char* dataset) {
    std::vector<hsize_t> s;
    auto values = read_dataset<std::int64_t>(file.get(), name, dataset, &s);
    if (values.size() != r_total * g) {
      throw std::runtime_error(name + ": dataset " + dataset + " is not [runs][mu points]");
    }
    return values;
  };
  const auto matrix_d = [&](const char* dataset) {
    std::vector<hsize_t> s;
    auto values = read_dataset<double>(file.get(), name, dataset, &s);
    if (values.size() != r_total * g) {
      throw std::runtime_error(name + ": dataset " + dataset + " is not [runs][mu points]");
    }
    return values;
  };
  const auto at_or_above = matrix_i("/F/n_at_or_above");
  const auto slip_count = matrix_i("/gamma_slip/count");
  const auto slip_sum = matrix_d("/gamma_slip/sum");
  const auto ms_value = matrix_d("/gamma_ms/value");
  std::vector<std::int64_t> seeds;
  if (has_path(file.get(), "/runs/seed")) {
    seeds = read_dataset<std::int64_t>(file.get(), name, "/runs/seed", nullptr);
    if (seeds.size() != r_total) {
      throw std::runtime_error(name + ": dataset /runs/seed is not [runs]");
    }
  }
  const std::size_t e_count = dimension.size();
  if (n_values.size() != e_count || p_tilde.size() != e_count || first_run.size() != e_count ||
      run_counts.size() != e_count) {
    throw std::runtime_error(name + ": /ensembles datasets differ in length");
  }
  RunLayer layer;
  for (std::size_t e = 0; e < e_count; ++e) {
    if (first_run[e] < 0 || run_counts[e] < 0 ||
        static_cast<std::size_t>(first_run[e] + run_counts[e]) > r_total) {
      throw std::runtime_error(name + ": ensemble " + std::to_string(e) + " runs out of range");
    }
    EnsembleRuns runs;
    runs.d = static_cast<int>(dimension[e]);
    runs.N = n_values[e];
    runs.L = std::pow(static_cast<double>(runs.N), 1.0 / runs.d);
    runs.p_tilde = p_tilde[e];
    runs.mu = mu;
    runs.n_runs = static_cast<std::size_t>(run_counts[e]);
    const std::size_t begin = static_cast<std::size_t>(first_run[e]);
    runs.f_states.assign(f_states.begin() + static_cast<std::ptrdiff_t>(begin),
                         f_states.begin() + static_cast<std::ptrdiff_t>(begin + runs.n_runs));
    const auto slice = [&](const auto& all) {
      using T = typename std::decay_t<decltype(all)>::value_type;
      return std::vector<T>(all.begin() + static_cast<std::ptrdiff_t>(begin * g),
                            all.begin() + static_cast<std::ptrdiff_t>((begin + runs.n_runs) * g));
    };
    runs.f_at_or_above = slice(at_or_above);
    runs.slip_count = slice(slip_count);
    runs.slip_sum = slice(slip_sum);
    runs.ms_value = slice(ms_value);
    if (!seeds.empty()) {
      runs.seeds.assign(seeds.begin() + static_cast<std::ptrdiff_t>(begin),
                        seeds.begin() + static_cast<std::ptrdiff_t>(begin + runs.n_runs));
    }
    runs.validate();
    layer.ensembles.push_back(std::move(runs));
  }
  return layer;
}

void write_run_layer(const std::filesystem::path& path, const RunLayer& layer) {
  const QuietErrors quiet;
  const std::string name = path.string();
  if (layer.ensembles.empty()) throw std::invalid_argument("write_run_layer: no ensembles");
  const std::vector<double>& mu = layer.ensembles.front().mu;
  for (const EnsembleRuns& e : layer.ensembles) {
    e.validate();
    if (e.mu != mu) throw std::invalid_argument("write_run_layer: ensembles differ in mu grid");
  }
  Hid file(H5Fcreate(name.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
  if (!file.valid()) throw std::runtime_error(name + ": cannot create");
  {
    // A variable-length UTF-8 string, as the pipeline's h5 layer writes it.
    const char* format = "yieldscale per-run layer";
    Hid type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type.get(), H5T_VARIABLE);
    H5Tset_cset(type.get(), H5T_CSET_UTF8);
    Hid space(H5Screate(H5S_SCALAR), H5Sclose);
    Hid attribute(
        H5Acreate2(file.get(), "format", type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
        H5Aclose);
    H5Awrite(attribute.get(), type.get(), &format);
    const std::int64_t version = 1;
    Hid version_attribute(H5Acreate2(file.get(), "format_version", H5T_STD_I64LE, space.get(),
                                     H5P_DEFAULT, H5P_DEFAULT),
                          H5Aclose);
    H5Awrite(version_attribute.get(), H5T_NATIVE_INT64, &version);
  }
  const std::size_t g = mu.size();
  write_dataset(file.get(), "mu", mu, {g});
  std::vector<std::int64_t> dimension, n_values, first_run, run_counts, f_states, at_or_above,
      slip_count;
  std::vector<double> p_tilde, l_values, slip_sum, ms_value;
  std::int64_t next = 0;
  for (const EnsembleRuns& e : layer.ensembles) {
    dimension.push_back(e.d);
    n_values.push_back(e.N);
    p_tilde.push_back(e.p_tilde);
    l_values.push_back(e.L);
    first_run.push_back(next);
    run_counts.push_back(static_cast<std::int64_t>(e.n_runs));
    next += static_cast<std::int64_t>(e.n_runs);
    f_states.insert(f_states.end(), e.f_states.begin(), e.f_states.end());
    at_or_above.insert(at_or_above.end(), e.f_at_or_above.begin(), e.f_at_or_above.end());
    slip_count.insert(slip_count.end(), e.slip_count.begin(), e.slip_count.end());
    slip_sum.insert(slip_sum.end(), e.slip_sum.begin(), e.slip_sum.end());
    ms_value.insert(ms_value.end(), e.ms_value.begin(), e.ms_value.end());
  }
  const hsize_t e_count = layer.ensembles.size();
  const hsize_t runs = static_cast<hsize_t>(next);
  {
    Hid group = make_group(file.get(), "ensembles");
    write_dataset(group.get(), "dimension", dimension, {e_count});
    write_dataset(group.get(), "N", n_values, {e_count});
    write_dataset(group.get(), "p_tilde", p_tilde, {e_count});
    write_dataset(group.get(), "L", l_values, {e_count});
    write_dataset(group.get(), "first_run", first_run, {e_count});
    write_dataset(group.get(), "n_runs", run_counts, {e_count});
  }
  {
    Hid group = make_group(file.get(), "F");
    write_dataset(group.get(), "n_states", f_states, {runs});
    write_dataset(group.get(), "n_at_or_above", at_or_above, {runs, g});
  }
  {
    Hid group = make_group(file.get(), "gamma_ms");
    write_dataset(group.get(), "value", ms_value, {runs, g});
  }
  {
    Hid group = make_group(file.get(), "gamma_slip");
    write_dataset(group.get(), "count", slip_count, {runs, g});
    write_dataset(group.get(), "sum", slip_sum, {runs, g});
  }
  if (H5Fflush(file.get(), H5F_SCOPE_GLOBAL) < 0) throw std::runtime_error(name + ": cannot flush");
}

}  // namespace fits
