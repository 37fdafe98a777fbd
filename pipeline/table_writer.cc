#include "pipeline/table_writer.h"

#include <fstream>
#include <stdexcept>
#include <system_error>

#include "common/format.h"
#include "common/json_writer.h"

namespace pipeline {
namespace {

class CsvText {
 public:
  explicit CsvText(const char* header) {
    text_ = header;
    text_ += '\n';
  }
  CsvText& operator<<(double x) {
    separate();
    text_ += common::round_trip(x);
    return *this;
  }
  CsvText& operator<<(std::int64_t x) {
    separate();
    text_ += std::to_string(x);
    return *this;
  }
  CsvText& operator<<(int x) { return *this << static_cast<std::int64_t>(x); }
  void end_row() {
    text_ += '\n';
    first_ = true;
  }
  const std::string& str() const { return text_; }

 private:
  void separate() {
    if (!first_) text_ += ',';
    first_ = false;
  }
  std::string text_;
  bool first_ = true;
};

CsvText& key_columns(CsvText& csv, const EnsembleKey& key, bool with_size) {
  csv << key.dimension << key.N;
  if (with_size) csv << linear_size(key);
  csv << key.p_tilde;
  return csv;
}

}  // namespace

void write_file_atomically(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::path temporary = path;
  temporary += ".partial";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw std::runtime_error(temporary.string() + ": cannot write");
  }
  std::error_code error;
  std::filesystem::rename(temporary, path, error);
  if (error) {
    throw std::runtime_error(path.string() +
                             ": cannot rename the written file: " + error.message());
  }
}

std::vector<std::string> write_tables(const std::filesystem::path& dir,
                                      const EnsembleTables& tables) {
  std::vector<std::string> written;
  const auto write = [&](const char* name, const CsvText& csv) {
    write_file_atomically(dir / name, csv.str());
    written.emplace_back(name);
  };

  CsvText f("d,N,L,p_tilde,mu,F,F_se,n_runs,n_states");
  for (const FractionRow& row : tables.fraction) {
    key_columns(f, row.key, true) << row.mu << row.F.mean << row.F.se << row.F.n << row.n_states;
    f.end_row();
  }
  write("F.csv", f);

  CsvText slip("d,N,L,p_tilde,mu,mean,se,n_runs,n_meas");
  for (const StrainRow& row : tables.gamma_slip) {
    key_columns(slip, row.key, true)
        << row.mu << row.strain.mean << row.strain.se << row.strain.n << row.n_meas;
    slip.end_row();
  }
  write("gamma_slip.csv", slip);

  CsvText ms("d,N,L,p_tilde,mu,mean,se,n_runs,n_meas,n_censored");
  for (const StrainRow& row : tables.gamma_ms) {
    key_columns(ms, row.key, true) << row.mu << row.strain.mean << row.strain.se << row.strain.n
                                   << row.n_meas << row.n_censored;
    ms.end_row();
  }
  write("gamma_ms.csv", ms);

  if (!tables.contacts.empty()) {
    CsvText contacts("d,N,p_tilde,dZ_over_Ziso,se,n_runs");
    for (const ContactsRow& row : tables.contacts) {
      key_columns(contacts, row.key, false) << row.excess.mean << row.excess.se << row.excess.n;
      contacts.end_row();
    }
    write("contacts.csv", contacts);

    CsvText profile("d,N,p_tilde,gamma,dZ_over_Ziso,se,n_runs");
    for (const ContactsProfileRow& row : tables.contacts_profile) {
      key_columns(profile, row.key, false)
          << row.gamma << row.excess.mean << row.excess.se << row.excess.n;
      profile.end_row();
    }
    write("contacts_gamma.csv", profile);
  }

  CsvText slips(
      "d,N,L,p_tilde,n_runs,n_slips,rate,rate_se,stress_drop,stress_drop_se,energy_drop,"
      "energy_drop_se,contacts_changed,contacts_changed_se");
  for (const SlipRow& row : tables.slips) {
    key_columns(slips, row.key, true)
        << row.n_runs << row.n_slips << row.rate.mean << row.rate.se << row.stress_drop.mean
        << row.stress_drop.se << row.energy_drop.mean << row.energy_drop.se
        << row.contacts_changed.mean << row.contacts_changed.se;
    slips.end_row();
  }
  write("slips.csv", slips);

  CsvText sizes("d,N,L,p_tilde,stress_drop_lo,stress_drop_hi,count,pdf,pdf_se,n_runs");
  for (const SlipSizeRow& row : tables.slip_sizes) {
    key_columns(sizes, row.key, true)
        << row.low << row.high << row.count << row.density.mean << row.density.se << row.density.n;
    sizes.end_row();
  }
  write("slip_sizes.csv", sizes);
  return written;
}

}  // namespace pipeline
