#pragma once
// The results the quality experiment renders (psm_quality --save-best, render.py): for one
// (mesh, level), the noisy input, PSM with its defaults at its default iteration count, and the
// best other method at its best iteration by normal error, written as meshes so that `psm render`
// can show them next to the clean reference.

#include "bench/quality/experiment.hpp"
#include "bench/quality/methods.hpp"

#include <string>
#include <vector>

namespace psm::quality {

/// One mesh of the strip. role: "noisy", "psm" (PSM default at its default n) or "other" (the
/// best non-PSM variant at its best iteration by mean normal error, the earliest on ties).
struct Pick {
  std::string role;
  const Variant* variant = nullptr;  ///< null for "noisy"
  int iteration = 0;                 ///< 0 for "noisy"
  double ev_rel = 0, normal_error_deg = 0;  ///< the curve's values at `iteration`
};

/// The picks of one (mesh, level) from its curves (curves[i] belongs to variants[i]): noisy,
/// then psm (if the table has psm/default; its default n clamped to the curve's length), then
/// other (if any non-PSM variant ran).
/// \throws std::invalid_argument if the sizes differ.
std::vector<Pick> pick_best(const std::vector<Variant>& variants, const std::vector<Curve>& curves);

/// Written by save_best: the mesh file and its errors, recomputed from the file as read back.
struct Saved {
  Pick pick;
  std::string file;                          ///< the PLY path
  double file_ev_rel = 0, file_normal_deg = 0;  ///< of the mesh read back from `file`
};

/// Recomputes each pick's positions with its variant's direct call (bitwise what the curve
/// measured, tests/quality_test.cpp), writes <dir>/<stem>_noisy.ply or <dir>/<stem>_<method>-<variant>_<iteration>.ply
/// (binary PLY, float positions) and evaluates the file as read back.
Saved save_pick(const Pick& pick, const Evaluator& clean, const MeshView& noisy,
                const std::string& dir, const std::string& stem);

/// A file-name-safe form of a variant name ("dt=0.05" stays, commas and spaces become '_').
std::string file_token(const std::string& s);

}  // namespace psm::quality
