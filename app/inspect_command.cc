// `yieldscale inspect` and `yieldscale export`.
#include <boost/program_options.hpp>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app/command.h"
#include "app/snapshot_source.h"
#include "sim/io/convert.h"
#include "sim/io/extxyz.h"
#include "sim/io/lammps_data.h"
#include "sim/observe/describe.h"

namespace po = boost::program_options;

namespace app {

namespace {

struct SnapshotOptions {
  std::string file;
  std::optional<std::int64_t> step;
  std::optional<int> dimension;
};

void add_snapshot_options(po::options_description& opts, SnapshotOptions& o) {
  opts.add_options()("help,h", "show this help")("file", po::value<std::string>(&o.file),
                                                 "input file (positional)")(
      "step", po::value<std::int64_t>(),
      "strain step of the snapshot in a run file (default: the last stored)")(
      "dim", po::value<int>(),
      "dimension (2 or 3) of a LAMMPS data file whose dimension is ambiguous");
}

// Returns false when --help was shown.
bool parse(const std::vector<std::string>& args, const po::options_description& opts,
           const char* usage, SnapshotOptions& o) {
  po::variables_map vm;
  po::positional_options_description pos;
  pos.add("file", 1);
  po::store(po::command_line_parser(args).options(opts).positional(pos).run(), vm);
  if (vm.count("help")) {
    std::cout << usage << "\n" << opts;
    return false;
  }
  po::notify(vm);
  if (!vm.count("file")) throw UsageError("no input file given (see --help)");
  if (vm.count("step")) o.step = vm["step"].as<std::int64_t>();
  if (vm.count("dim")) {
    const int d = vm["dim"].as<int>();
    if (d != 2 && d != 3) throw UsageError("--dim must be 2 or 3, not " + std::to_string(d));
    o.dimension = d;
  }
  return true;
}

template <int D>
std::string describe_json(const LoadedSnapshot& loaded, const std::string& source) {
  const auto& s = loaded.snapshot;
  const auto c = sim::io::to_configuration<D>(s);
  const auto d = sim::describe(c, loaded.stiffness, loaded.min_overlap);
  nlohmann::ordered_json j;
  j["source"] = source;
  j["format"] = loaded.format;
  j["N"] = s.size();
  j["d"] = D;
  j["step"] = s.step;
  j["strain"] = c.box.strain();
  j["box"] = std::vector<double>(c.box.lengths().data(), c.box.lengths().data() + D);
  j["offset"] = c.box.offset();
  j["stiffness"] = loaded.stiffness;
  j["energy"] = d.energy;
  auto& tensor = j["stress_tensor"] = nlohmann::ordered_json::array();
  for (int a = 0; a < D; ++a) {
    std::vector<double> row;
    for (int b = 0; b < D; ++b) row.push_back(d.stress(a, b));
    tensor.push_back(row);
  }
  j["pressure"] = d.pressure;
  j["p_tilde"] = d.p_tilde;
  j["stress_ratio"] = d.stress_ratio;
  j["packing_fraction"] = d.packing_fraction;
  j["max_force"] = d.max_force;
  j["touching_pairs"] = d.touching;
  j["contacts"] = d.contacts;
  j["Z"] = d.contact_number;
  j["Z_iso"] = d.isostatic_contact_number;
  j["N_r"] = d.rattlers;
  return j.dump(2) + "\n";
}

}  // namespace

int inspect_command(const std::vector<std::string>& args) {
  SnapshotOptions o;
  po::options_description opts("options");
  add_snapshot_options(opts, o);
  if (!parse(args, opts,
             "usage: yieldscale inspect FILE [--step K] [--dim D]\n"
             "Prints N, d, box, offset, energy, stress tensor, pressure, p_tilde, stress_ratio,\n"
             "packing fraction, contacts, Z, Z_iso and N_r of one snapshot as JSON. FILE is a run\n"
             "file (.h5), a LAMMPS data file (atom_style sphere or atomic) or extended XYZ.",
             o)) {
    return 0;
  }
  const LoadedSnapshot loaded = load_snapshot(o.file, o.step, o.dimension);
  const std::string out = loaded.snapshot.dimension == 2 ? describe_json<2>(loaded, o.file)
                                                         : describe_json<3>(loaded, o.file);
  std::fputs(out.c_str(), stdout);
  return 0;
}

int export_command(const std::vector<std::string>& args) {
  SnapshotOptions o;
  std::string prefix;
  std::string format;
  po::options_description opts("options");
  add_snapshot_options(opts, o);
  opts.add_options()("out,o", po::value<std::string>(&prefix)->required(),
                     "output prefix: writes PREFIX.xyz and/or PREFIX.data")(
      "format", po::value<std::string>(&format)->default_value("both"),
      "xyz (extended XYZ), lammps (LAMMPS data, atom_style sphere) or both");
  if (!parse(args, opts,
             "usage: yieldscale export FILE [--step K] --out PREFIX [--format xyz|lammps|both]\n"
             "Writes one snapshot as extended XYZ (OVITO, ASE) and as a LAMMPS data file whose\n"
             "xy tilt is the Lees-Edwards offset. Numbers round-trip exactly.",
             o)) {
    return 0;
  }
  if (format != "xyz" && format != "lammps" && format != "both") {
    throw UsageError("--format must be xyz, lammps or both, not '" + format + "'");
  }
  const LoadedSnapshot loaded = load_snapshot(o.file, o.step, o.dimension);
  if (format != "lammps") {
    sim::io::write_extxyz(loaded.snapshot, prefix + ".xyz");
    std::printf("%s.xyz\n", prefix.c_str());
  }
  if (format != "xyz") {
    sim::io::write_lammps_data(loaded.snapshot, prefix + ".data");
    std::printf("%s.data\n", prefix.c_str());
  }
  return 0;
}

}  // namespace app
