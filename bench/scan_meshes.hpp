#pragma once
// Scan-scale inputs for the benchmarks: a real scan (igea from ../shared/data, or a generated
// torus of the same size when the data folder is absent) split k-fold to about 1M, 4M and 16M
// vertices, with a little noise, in the vertex order a scanner writes (scan lines), cached as
// binary PLY so a benchmark run pays for the generation once per machine.
#include "engine/mesh.hpp"
#include "shapes.hpp"

#include <filesystem>
#include <string>

namespace psm::bench {

/// The nominal sizes of the scan-scale inputs (vertices).
inline constexpr long kScanSizes[] = {1'000'000, 4'000'000, 16'000'000};

/// Where generated inputs are kept: $PSM_BENCH_CACHE, else <build>/bench-cache.
std::filesystem::path cache_dir();

/// What the scan-scale inputs are made from: "igea" or "torus (generated: ../shared/data absent)".
std::string scan_source();

/// Splits every triangle of `s` into k^2 (each edge into k equal parts; new vertices on the flat
/// faces, edges shared by faces get one set of vertices). Faces keep their orientation.
shapes::Soup subdivide(const shapes::Soup& s, int k);

/// Renumbers vertices in scan-line order: rows of height `row` across the second-longest bounding
/// box axis, each row along the longest axis (what a range scanner writes); faces sorted by their
/// lowest vertex. The connectivity is unchanged.
void scanner_order(shapes::Soup& s, double row);

/// The cached binary PLY of the input of about `nominal` vertices (made on first use).
std::filesystem::path scan_mesh_file(long nominal);

/// The input of about `nominal` vertices, read once per process (kept for the process' life).
const shapes::Soup& scan_soup(long nominal);
const Mesh& scan_mesh(long nominal);

}  // namespace psm::bench
