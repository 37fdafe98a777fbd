#include "study/study_spec.h"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

#include "common/format.h"

namespace study {

namespace {

std::string format_value(const toml::node& node) {
  std::ostringstream out;
  if (const auto* s = node.as_string()) {
    out << toml::value<std::string>(s->get());  // quoted TOML string
  } else if (const auto* a = node.as_array()) {
    out << *a;
  } else if (const auto* i = node.as_integer()) {
    out << i->get();
  } else if (const auto* f = node.as_floating_point()) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.17g", f->get());
    out << buf;
  } else if (const auto* b = node.as_boolean()) {
    out << (b->get() ? "true" : "false");
  } else if (const auto* t = node.as_table()) {
    out << *t;
  } else {
    throw StudyError("unsupported value type (dates and times are not settings)");
  }
  return out.str();
}

// Flattens a table into dotted key=value overrides.
void flatten(const toml::table& table, const std::string& prefix, std::vector<std::string>& out) {
  for (const auto& [k, v] : table) {
    const std::string key =
        prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const auto* sub = v.as_table()) {
      flatten(*sub, key, out);
    } else {
      out.push_back(key + "=" + format_value(v));
    }
  }
}

[[noreturn]] void fail(std::string_view source, const std::string& what) {
  throw StudyError(std::string(source) + ": " + what);
}

}  // namespace

std::string run_relative_path(const sim::io::SceneSpec& scene, std::uint64_t seed,
                              std::string_view variant) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "d%d/p%s/N%d/seed%04llu.h5", scene.dimension,
                common::short_number(scene.p_tilde).c_str(), scene.N,
                static_cast<unsigned long long>(seed));
  return variant.empty() ? "runs/" + std::string(buf)
                         : "runs/" + std::string(variant) + "/" + std::string(buf);
}

namespace {

// Variant names become folder names: letters, digits, '-', '_', '.', not starting with '.'.
bool valid_variant_name(const std::string& name) {
  if (name.empty() || name.size() > 64 || name.front() == '.') return false;
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '-' || c == '_' || c == '.';
    if (!ok) return false;
  }
  return true;
}

std::vector<Variant> parse_variants(const toml::node* node, std::string_view source) {
  std::vector<Variant> out;
  if (node == nullptr) return out;
  const toml::array* list = node->as_array();
  if (list == nullptr || !list->is_array_of_tables() || list->empty()) {
    fail(source, "variant: must be an array of tables ([[variant]] with name = \"...\")");
  }
  std::set<std::string> names;
  for (std::size_t i = 0; i < list->size(); ++i) {
    const toml::table& t = *list->get(i)->as_table();
    const std::string where = "variant[" + std::to_string(i) + "]";
    Variant v;
    const auto name = t["name"].value<std::string>();
    if (!name || !valid_variant_name(*name)) {
      fail(source, where + ".name: required, letters, digits, '-', '_' or '.' (a folder name)");
    }
    v.name = *name;
    if (!names.insert(v.name).second) fail(source, where + ".name: duplicate '" + v.name + "'");
    for (const char* flag : {"reference", "baseline"}) {
      if (const toml::node* f = t.get(flag); f != nullptr && !f->is_boolean()) {
        fail(source, where + "." + flag + ": must be true or false");
      }
    }
    v.reference = t["reference"].value_or(false);
    v.baseline = t["baseline"].value_or(false);
    for (const char* swept : {"N", "p_tilde", "seed", "dimension"}) {
      if (t.contains(swept)) {
        fail(source, where + "." + swept + ": set by the sweep, not by a variant");
      }
    }
    toml::table settings = t;
    settings.erase("name");
    settings.erase("reference");
    settings.erase("baseline");
    flatten(settings, "", v.overrides);
    out.push_back(std::move(v));
  }
  const auto count = [&](bool Variant::*flag) {
    return std::count_if(out.begin(), out.end(), [&](const Variant& v) { return v.*flag; });
  };
  if (count(&Variant::reference) != 1) {
    fail(source,
         "variant: exactly one variant must have reference = true (the tight run the "
         "others are compared with)");
  }
  if (count(&Variant::baseline) > 1) fail(source, "variant: at most one baseline = true");
  // The reference first: its runs are planned (and run) before the others.
  std::stable_partition(out.begin(), out.end(), [](const Variant& v) { return v.reference; });
  return out;
}

}  // namespace

StudySpec parse_study(std::string_view text, std::string_view source) {
  toml::table doc;
  try {
    doc = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    std::ostringstream msg;
    msg << source << ":" << e.source().begin.line << ": " << e.description();
    throw StudyError(msg.str());
  }
  StudySpec spec;
  spec.source_text = std::string(text);
  for (const auto& [k, v] : doc) {
    const std::string key(k.str());
    if (key != "study" && key != "scene" && key != "sweep" && key != "analysis" && key != "fit" &&
        key != "report" && key != "variant") {
      fail(source, "unknown table '" + key +
                       "' (allowed: study, scene, sweep, analysis, fit, report, variant)");
    }
    if (key == "variant") continue;  // an array of tables, checked by parse_variants()
    if (!v.is_table()) fail(source, "'" + key + "' must be a table ([" + key + "])");
  }
  const toml::table* st = doc["study"].as_table();
  if (!st) fail(source, "missing [study] table (name, runs)");
  for (const auto& [k, v] : *st) {
    const std::string key(k.str());
    if (key != "name" && key != "runs" && key != "seed_start") {
      fail(source, "study." + key + ": unknown key (allowed: name, runs, seed_start)");
    }
  }
  spec.name = (*st)["name"].value_or(std::string("study"));
  const auto runs = (*st)["runs"].value<std::int64_t>();
  if (!runs || *runs < 1 || *runs > 1000000) {
    fail(source, "study.runs: must be an integer >= 1 (seeds per sweep point)");
  }
  spec.runs_per_point = static_cast<int>(*runs);
  const auto seed_start = (*st)["seed_start"].value_or(std::int64_t{1});
  if (seed_start < 0) fail(source, "study.seed_start: must be >= 0");
  spec.seed_start = static_cast<std::uint64_t>(seed_start);

  const toml::table* sw = doc["sweep"].as_table();
  if (!sw) fail(source, "missing [sweep] table (N = [...], p_tilde = [...])");
  for (const auto& [k, v] : *sw) {
    const std::string key(k.str());
    if (key != "N" && key != "p_tilde" && key != "dimension") {
      fail(source, "sweep." + key + ": unknown key (the sweep takes N, p_tilde and dimension)");
    }
  }
  if (const toml::node* dims = sw->get("dimension")) {
    const toml::array* a = dims->as_array();
    if (a == nullptr || a->empty()) fail(source, "sweep.dimension: must be a non-empty array");
    for (const auto& d : *a) {
      const auto v = d.value<std::int64_t>();
      if (!d.is_integer() || !v || (*v != 2 && *v != 3)) {
        fail(source, "sweep.dimension: every entry must be 2 or 3");
      }
      spec.dimensions.push_back(static_cast<int>(*v));
    }
    if (std::set<int>(spec.dimensions.begin(), spec.dimensions.end()).size() !=
        spec.dimensions.size()) {
      fail(source, "sweep.dimension: duplicate dimensions");
    }
  }
  spec.variants = parse_variants(doc.get("variant"), source);
  const toml::array* sizes = (*sw)["N"].as_array();
  const toml::array* pressures = (*sw)["p_tilde"].as_array();
  if (!sizes || sizes->empty()) fail(source, "sweep.N: must be a non-empty array of integers");
  if (!pressures || pressures->empty()) {
    fail(source, "sweep.p_tilde: must be a non-empty array of numbers");
  }
  for (const auto& n : *sizes) {
    const auto v = n.value<std::int64_t>();
    if (!v || !n.is_integer()) fail(source, "sweep.N: every entry must be an integer");
    spec.sizes.push_back(static_cast<int>(*v));
  }
  for (const auto& p : *pressures) {
    const auto v = p.value<double>();
    if (!v) fail(source, "sweep.p_tilde: every entry must be a number");
    spec.pressures.push_back(*v);
  }
  if (std::set<int>(spec.sizes.begin(), spec.sizes.end()).size() != spec.sizes.size()) {
    fail(source, "sweep.N: duplicate sizes");
  }
  if (std::set<double>(spec.pressures.begin(), spec.pressures.end()).size() !=
      spec.pressures.size()) {
    fail(source, "sweep.p_tilde: duplicate pressures");
  }

  std::vector<std::string> base;
  if (const toml::table* sc = doc["scene"].as_table()) {
    if (!spec.dimensions.empty() && sc->contains("dimension")) {
      fail(source, "scene.dimension: set by sweep.dimension, not in [scene]");
    }
    for (const char* swept : {"N", "p_tilde", "seed"}) {
      if (sc->contains(swept)) {
        fail(source, std::string("scene.") + swept +
                         ": set by the sweep (sweep.N, sweep.p_tilde, study.runs), not in [scene]");
      }
    }
    flatten(*sc, "", base);
  }
  if (const toml::table* t = doc["analysis"].as_table()) flatten(*t, "analysis", spec.analysis);
  if (const toml::table* t = doc["fit"].as_table()) flatten(*t, "fit", spec.fit);
  if (const toml::table* t = doc["report"].as_table()) flatten(*t, "report", spec.report);

  // Every sweep point (of every variant) is a full scene, validated now.
  std::vector<int> sizes_desc = spec.sizes;
  std::sort(sizes_desc.rbegin(), sizes_desc.rend());
  const std::vector<int> dimensions =
      spec.dimensions.empty() ? std::vector<int>{0} : spec.dimensions;
  const std::vector<Variant> variants =
      spec.variants.empty() ? std::vector<Variant>{Variant{}} : spec.variants;
  for (const Variant& variant : variants) {
    for (int dim : dimensions) {
      for (double p : spec.pressures) {
        for (int n : sizes_desc) {
          std::vector<std::string> overrides = base;
          overrides.insert(overrides.end(), variant.overrides.begin(), variant.overrides.end());
          if (dim != 0) overrides.push_back("dimension=" + std::to_string(dim));
          overrides.push_back("N=" + std::to_string(n));
          overrides.push_back("p_tilde=" + format_value(toml::value<double>(p)));
          sim::io::SceneSpec scene;
          std::string point = std::string(source) + " [scene]";
          if (!variant.name.empty()) point += " with variant '" + variant.name + "'";
          point += " at ";
          if (dim != 0) point += "dimension=" + std::to_string(dim) + ", ";
          point += "N=" + std::to_string(n) + ", p_tilde=" + common::short_number(p);
          try {
            // The dimension is required by a scene: take it from the base or fail there.
            scene = sim::io::parse_scene("", overrides, point);
          } catch (const sim::io::SceneError& e) {
            throw StudyError(point + ": " + e.what());
          }
          for (int r = 0; r < spec.runs_per_point; ++r) {
            PlannedRun run;
            run.seed = spec.seed_start + static_cast<std::uint64_t>(r);
            run.scene = scene;
            run.scene.seed = run.seed;
            run.run_id = sim::io::run_id(run.scene, run.seed);
            run.variant = variant.name;
            run.relative_path = run_relative_path(run.scene, run.seed, run.variant);
            run.index = spec.runs.size();
            spec.runs.push_back(std::move(run));
          }
        }
      }
    }
  }
  // Every variant is compared with the reference at the strains both hold: one strain step must
  // be a whole multiple of the other, checked now rather than after the runs.
  if (const Variant* ref = spec.reference()) {
    double ref_step = 0.0;
    for (const auto& run : spec.runs) {
      if (run.variant == ref->name) {
        ref_step = run.scene.d_gamma;
        break;
      }
    }
    for (const auto& v : spec.variants) {
      const auto run = std::find_if(spec.runs.begin(), spec.runs.end(),
                                    [&](const PlannedRun& r) { return r.variant == v.name; });
      if (run == spec.runs.end()) continue;
      if (!run->scene.records("stress_ratio")) {
        fail(source, "variant '" + v.name +
                         "': record must include stress_ratio (runs are compared by it)");
      }
      if (v.reference) continue;
      const double step = run->scene.d_gamma;
      const double ratio = step >= ref_step ? step / ref_step : ref_step / step;
      if (std::abs(ratio - std::round(ratio)) > 1e-9 * ratio) {
        fail(source, "variant '" + v.name + "': d_gamma " + common::short_number(step) +
                         " and the reference's " + common::short_number(ref_step) +
                         " must be whole multiples of each other (runs are compared at the "
                         "strains both hold)");
      }
    }
  }
  return spec;
}

StudySpec load_study(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw StudyError(path.string() + ": cannot read the study file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_study(text.str(), path.string());
}

}  // namespace study
