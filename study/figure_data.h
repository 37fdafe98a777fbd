// Figure inputs that need single runs (the paper's Fig. 1): stress-ratio traces of one run at
// the smallest and largest size of each pressure, and the final packing of the smallest size
// at the lowest and highest pressure. Written as small CSV tables next to the pipeline's, so
// that the report is built from tables only.
//   traces.csv:    d,N,p_tilde,seed,gamma,mu          (at most max_points states per run)
//   snapshots.csv: d,N,p_tilde,seed,Lx,Ly,offset,x,y,z,diameter
#pragma once

#include <filesystem>
#include <vector>

#include "study/workspace.h"

namespace study {

void write_figure_data(const std::filesystem::path& workspace,
                       const std::vector<ManifestEntry>& entries,
                       const std::filesystem::path& out_dir, std::size_t max_points = 3000);

}  // namespace study
