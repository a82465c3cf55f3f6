// psm eval REFERENCE CANDIDATE: the quality metrics of SPEC 3 (Ev, normal error, Hausdorff...).
#include "cli/common.hpp"
#include "engine/metrics.hpp"

#include <iostream>
#include <memory>

namespace psm::cli {

nlohmann::json report_json(const QualityReport& r) {
  return {{"ev", r.ev},
          {"ev_rel", r.ev_rel},
          {"normal_error_deg", r.normal_error_deg},
          {"hausdorff", r.hausdorff},
          {"hausdorff_cand_to_ref", r.hausdorff_cand_to_ref},
          {"hausdorff_ref_to_cand", r.hausdorff_ref_to_cand},
          {"hausdorff_spacing", r.hausdorff_spacing},
          {"volume_change", r.volume_change},
          {"volume_ref", r.volume_ref},
          {"volume_cand", r.volume_cand},
          {"closed", r.closed},
          {"normal_faces", r.normal_faces},
          {"normal_skipped_faces", r.normal_skipped_faces},
          {"normal_faces_unmatched", r.normal_faces_unmatched},
          {"max_displacement", r.max_displacement},
          {"mean_edge_ref", r.mean_edge_ref}};
}

void add_eval(CLI::App& app) {
  struct Opts {
    std::string reference, candidate;
    bool json = false;
    std::string hausdorff = "surface";
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand("eval", "Compare a smoothed mesh with a clean reference");
  sub->add_option("REFERENCE", o->reference, "Clean mesh")->required();
  sub->add_option("CANDIDATE", o->candidate, "Smoothed (or noisy) mesh")->required();
  sub->add_option("--hausdorff", o->hausdorff,
                  "Hausdorff samples: surface (vertices, edges and faces, at most about one mean "
                  "edge of the finer mesh apart) or vertices (faster, blind inside faces)")
      ->check(CLI::IsMember({"surface", "vertices"}))
      ->capture_default_str();
  sub->add_flag("--json", o->json, "Print one JSON object on stdout");
  sub->callback([o] {
    const Loaded ref = load(o->reference);
    const Loaded cand = load(o->candidate);
    EvalOptions opt;
    if (o->hausdorff == "vertices") opt.hausdorff_sampling = HausdorffSampling::vertices;
    QualityReport r;
    try {
      r = evaluate(view(ref.mesh), view(cand.mesh), opt);
    } catch (const InvalidInput& e) {  // "evaluate: reference ..." or "... candidate ...": its file
      const std::string m = e.what();
      const bool is_ref = m.starts_with("evaluate: reference"),
                 is_cand = m.starts_with("evaluate: candidate");
      throw InvalidInput((is_ref    ? o->reference
                          : is_cand ? o->candidate
                                    : o->reference + " and " + o->candidate) +
                         ": " + m);
    }
    if (r.normal_faces_unmatched > 0)
      std::cerr << "psm: warning: " << r.normal_faces_unmatched << " of " << cand.mesh.num_faces()
                << " faces of " << o->candidate << " have other vertices than the same face of "
                << o->reference << ": normal_error_deg compares faces by index and is null\n";
    else if (ref.mesh.num_faces() != cand.mesh.num_faces())
      std::cerr << "psm: warning: " << o->candidate << " has " << cand.mesh.num_faces()
                << " faces, " << o->reference << " " << ref.mesh.num_faces()
                << ": normal_error_deg compares faces by index and is null\n";
    if (!r.closed)
      std::cerr << "psm: warning: " << o->reference << " and " << o->candidate
                << " are not both closed: volume_change compares the volumes of the cones from "
                   "the reference's bounding-box centre over the surfaces, not enclosed "
                   "volumes\n";
    nlohmann::json j = report_json(r);
    if (o->json) {
      std::cout << json_text(j) << "\n";
      return;
    }
    std::cout << o->candidate << " against " << o->reference << "\n";
    for (auto it = j.begin(); it != j.end(); ++it)
      std::cout << "  " << it.key() << ": " << json_text(it.value()) << "\n";
  });
}

}  // namespace psm::cli
