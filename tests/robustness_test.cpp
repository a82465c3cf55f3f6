// Bad geometry through the library (issue 5): every method (PSM and each baseline, plus
// add_noise) on empty, degenerate, non-manifold, badly oriented, badly scaled and fragmented
// meshes either smooths to finite positions or refuses with a clear psm::InvalidInput; never a
// crash, a hang (ctest TIMEOUT) or a NaN. Also: non-finite coordinates and indices near 2^32 are
// refused up front, and extreme PSM parameters keep every vertex inside its ring's hull.
#include "robustness_cases.hpp"
#include "robustness_util.hpp"

#include "engine/psm.hpp"
#include "io/mesh_io.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

namespace {

using namespace psm;
using namespace psm::robust;
using shapes::Soup;

TEST(BadGeometry, EmptyMesh) { run_matrix("empty", Soup{}); }

// The view of a default Mesh (every array empty, not even the offsets' one entry) is an empty
// mesh to every method: it runs (writing nothing) or is refused clearly, never read past.
TEST(BadGeometry, ViewOfADefaultMesh) {
  const Mesh none;
  for (const Method& meth : methods())
    for (const Boundary b : {Boundary::fixed, Boundary::free}) {
      Positions out(0);
      try {
        meth.run(view(none), b, out.x, out.y, out.z);
      } catch (const InvalidInput& e) {
        EXPECT_NE(std::string(e.what()).find(": "), std::string::npos) << meth.name;
      }
    }
}
TEST(BadGeometry, VerticesOnly) {
  Soup s;
  s.add(0, 0, 0), s.add(1, 2, 3);
  run_matrix("vertices only", s);
}
TEST(BadGeometry, OneTriangle) { run_matrix("one triangle", one_triangle()); }
TEST(BadGeometry, AllFacesCollinear) { run_matrix("all collinear", all_collinear()); }
TEST(BadGeometry, AllVerticesCoincident) { run_matrix("all coincident", all_coincident()); }
TEST(BadGeometry, CollinearRows) { run_matrix("collinear rows", collinear_rows()); }
TEST(BadGeometry, CoincidentVertexPairs) { run_matrix("coincident pairs", coincident_pairs()); }
TEST(BadGeometry, DuplicateFaces) { run_matrix("duplicate faces", duplicate_faces()); }
TEST(BadGeometry, NonManifoldEdges) {
  run_matrix("book of 3", book(3));
  run_matrix("book of 12", book(12));
}
TEST(BadGeometry, NonManifoldVertices) { run_matrix("bow-ties", bowties()); }
TEST(BadGeometry, HighValenceFans) { run_matrix("fans", big_fans()); }
TEST(BadGeometry, IsolatedVertices) { run_matrix("isolated", with_isolated()); }
TEST(BadGeometry, InconsistentOrientation) {
  run_matrix("inconsistent orientation", inconsistent_orientation());
}
TEST(BadGeometry, HugeCoordinates) { run_matrix("scale 1e30", scaled(1e30)); }
TEST(BadGeometry, TinyCoordinates) { run_matrix("scale 1e-30", scaled(1e-30)); }
TEST(BadGeometry, ThousandsOfTinyComponents) {
  run_matrix("3000 tetrahedra", tetra_dust(3000, 0.3, false));
  run_matrix("3000 triangles", tetra_dust(3000, 0.3, true));
}
TEST(BadGeometry, MixedScaleComponents) { run_matrix("mixed scales", mixed_scales()); }

TEST(BadGeometry, ComponentCountIsReported) {
  const Mesh m = shapes::mesh(tetra_dust(3000, 0.3, false));
  const MeshStats st = mesh_stats(view(m));
  EXPECT_EQ(st.components, 3000u);
  EXPECT_EQ(st.boundary_edges, 0u);
}

// ---- non-finite coordinates and huge indices: refused before any work ----------------------

TEST(BadGeometry, NonFiniteCoordinatesAreAClearError) {
  const Real bad[] = {std::numeric_limits<Real>::quiet_NaN(), std::numeric_limits<Real>::infinity(),
                      -std::numeric_limits<Real>::infinity()};
  for (const Real b : bad)
    for (int axis = 0; axis < 3; ++axis) {
      Soup s = shapes::icosphere(1);
      (axis == 0 ? s.x : axis == 1 ? s.y : s.z)[17] = b;
      try {
        (void)build_mesh(s.x, s.y, s.z, s.tri);
        ADD_FAILURE() << "build_mesh accepted " << b << " on axis " << axis;
      } catch (const InvalidInput& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find("vertex 17"), std::string::npos) << msg;
        EXPECT_NE(msg.find("non-finite"), std::string::npos) << msg;
      }
    }
}

// A view whose positions turn non-finite after build_mesh (Mesh fields are public): every method
// must refuse it rather than propagate NaN.
TEST(BadGeometry, EveryMethodRefusesNonFinitePositionsInTheView) {
  Mesh m = shapes::mesh(shapes::icosphere(2));
  m.y[40] = std::numeric_limits<Real>::quiet_NaN();
  for (const Method& meth : methods()) {
    std::vector<Real> ox(m.num_vertices()), oy(ox.size()), oz(ox.size());
    try {
      meth.run(view(m), Boundary::fixed, ox, oy, oz);
      ADD_FAILURE() << meth.name << " accepted a NaN position";
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("vertex 40"), std::string::npos)
          << meth.name << ": " << e.what();
    }
  }
}

// The same with the NaN on a vertex no face uses: nothing reads it for the geometry, but it must
// still not reach the output (every method copies isolated vertices).
TEST(BadGeometry, EveryMethodRefusesANonFiniteIsolatedVertex) {
  Soup s = shapes::icosphere(2);
  s.add(0, 0, 0);
  Mesh m = shapes::mesh(s);
  const Index iso = m.num_vertices() - 1;
  m.z[iso] = std::numeric_limits<Real>::infinity();
  for (const Method& meth : methods()) {
    Positions out(m.num_vertices());
    try {
      meth.run(view(m), Boundary::fixed, out.x, out.y, out.z);
      ADD_FAILURE() << meth.name << " accepted an infinite isolated vertex; wrote z = "
                    << out.z[iso];
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("vertex " + std::to_string(iso)), std::string::npos)
          << meth.name << ": " << e.what();
    }
  }
}

TEST(BadGeometry, IndicesNear32BitLimitAreRefused) {
  Soup s = one_triangle();
  for (const Index bad : {Index(3), Index(0x7FFFFFFF), Index(0xFFFFFFFE), Index(0xFFFFFFFF)}) {
    std::vector<Index> t = {0, 1, bad};
    try {
      (void)build_mesh(s.x, s.y, s.z, t);
      ADD_FAILURE() << "index " << bad << " accepted";
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("out of range"), std::string::npos) << e.what();
    }
  }
}

// ---- resource limits ----------------------------------------------------------------------

// Resident-set high-water mark of this process in kB after resetting it to the current RSS
// (/proc/self/clear_refs "5"); -1 where that is not possible.
long reset_peak_rss() {
  std::ofstream f("/proc/self/clear_refs");
  f << "5";
  f.close();
  return f ? 0 : -1;
}
long status_kb(const char* key) {
  std::ifstream f("/proc/self/status");
  for (std::string line; std::getline(f, line);)
    if (line.rfind(key, 0) == 0) return std::atol(line.c_str() + std::strlen(key));
  return -1;
}

// Headers declaring ~4e9 faces or ~10 GB of vertices in a 1 kB file fail before allocating:
// the peak RSS grows by less than 4 MB while reading each, and the error is immediate.
TEST(ResourceLimits, HugeHeadersFailBeforeAllocating) {
  using psm::io::Format;
  for (const auto& [name, bytes] : huge_header_files()) {
    const Format f = name.ends_with(".ply") ? Format::ply_binary
                     : name.ends_with(".off") ? Format::off
                                              : Format::stl;
    const bool measured = reset_peak_rss() == 0;
    const long rss0 = status_kb("VmRSS:");
    const auto t0 = std::chrono::steady_clock::now();
    try {
      (void)psm::io::read_mesh_from_memory(std::string_view(bytes), f, name);
      ADD_FAILURE() << name << " was read";
    } catch (const psm::IoError& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind(name, 0), 0u) << msg;
      std::printf("%s: %s\n", name.c_str(), msg.c_str());
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_LT(s, 0.5) << name;
    if (measured) {
      const long grew = status_kb("VmHWM:") - rss0;
      EXPECT_LT(grew, 4096) << name << ": peak RSS grew by " << grew << " kB";
    }
  }
  if (reset_peak_rss() != 0) std::printf("note: /proc/self/clear_refs not writable: RSS unmeasured\n");
}

// The assimp OutOfMemory.off of the shared data (353535235358 vertices declared).
TEST(ResourceLimits, OutOfMemoryOffFromTheSharedData) {
  PSM_REQUIRE_DATA();
  const bool measured = reset_peak_rss() == 0;
  const long rss0 = status_kb("VmRSS:");
  const auto p = psm::test::data_dir() / "invalid" / "OutOfMemory.off";
  EXPECT_THROW((void)psm::io::read_mesh(p.string()), psm::IoError);
  if (measured) {
    EXPECT_LT(status_kb("VmHWM:") - rss0, 4096);
  }
}

// ---- fuzz findings turned into unit tests ---------------------------------------------------

// fuzz_ply found that the PLY reader kept a vertex property named 'qual\xa9ity' that
// write_mesh then refused ("attribute name is not usable"): psm smooth read such a file, smoothed
// it and failed only when writing. Bytes >= 0x80 (UTF-8 names) now round-trip; control bytes
// are refused by the reader with a clear error.
TEST(FuzzFindings, PlyAttributeNamesTheReaderAcceptsCanBeWrittenBack) {
  auto ply = [](const std::string& name) {
    return "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
           "property float z\nproperty uchar " + name +
           "\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
           "0 0 0 1\n1 0 0 2\n0 1 0 3\n3 0 1 2\n";
  };
  using psm::io::Format;
  for (const std::string name : {"qualit\xc3\xa9", "qual\xa9ity", "\xff"}) {
    const psm::io::MeshData d = psm::io::read_mesh_from_memory(ply(name), Format::ply_ascii, "a");
    ASSERT_EQ(d.vertex_attributes.size(), 1u);
    for (const Format f : {Format::ply_ascii, Format::ply_binary}) {
      std::vector<std::byte> b;
      ASSERT_NO_THROW(b = psm::io::write_mesh_to_memory(f, d)) << name;
      const psm::io::MeshData r = psm::io::read_mesh_from_memory(Span<const std::byte>(b), f, "b");
      ASSERT_EQ(r.vertex_attributes.size(), 1u);
      EXPECT_EQ(r.vertex_attributes[0].name, name);
      EXPECT_EQ(r.vertex_attributes[0].data, d.vertex_attributes[0].data);
    }
  }
  for (const std::string& name : {std::string("a\x01" "b"), std::string("del\x7f"), std::string("n\0l", 3)}) {
    try {
      (void)psm::io::read_mesh_from_memory(ply(name), Format::ply_ascii, "c.ply");
      ADD_FAILURE() << "accepted a control byte in a property name";
    } catch (const psm::IoError& e) {
      EXPECT_NE(std::string(e.what()).find("control character"), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).rfind("c.ply: line 7: ", 0), 0u) << e.what();
    }
  }
}

// ---- extreme parameters ------------------------------------------------------------------

const double kExtremes[] = {1e-12, 1e-6, 1e-2, 1.0, 1e2, 1e6, 1e12};

// One PSM iteration with every (tau_rel, lambda_rel) pair in 1e-12..1e12, every kernel,
// conductance and boundary rule: finite, inside each ring's box; on a planar mesh, inside the
// convex polygon of the ring.
TEST(ExtremeParams, EveryVertexStaysInItsRingHull) {
  Soup noisy = shapes::icosphere(2);
  shapes::jitter(noisy, 0.05, 9);
  const Mesh sphere = shapes::mesh(noisy);
  Soup flat = shapes::plane(8);
  for (Index i = 0; i < flat.num_vertices(); ++i) {  // jitter in the plane only: rings stay planar
    flat.x[i] += Real(0.04 * shapes::hash_unit(2, 2ull * i));
    flat.y[i] += Real(0.04 * shapes::hash_unit(2, 2ull * i + 1));
  }
  const Mesh plane = shapes::mesh(flat);
  for (const double tau : kExtremes)
    for (const double lambda : kExtremes)
      for (const Kernel kernel : {Kernel::heat, Kernel::paper})
        for (const Conductance cond : {Conductance::printed, Conductance::continuous})
          for (const Boundary b : {Boundary::fixed, Boundary::free}) {
            SmoothParams p;
            p.iterations = 1;
            p.tau_rel = tau, p.lambda_rel = lambda, p.kernel = kernel, p.conductance = cond;
            p.boundary = b;
            const std::string what = "tau_rel " + std::to_string(tau) + " lambda_rel " +
                                     std::to_string(lambda) + " kernel " +
                                     std::to_string(int(kernel)) + " cond " +
                                     std::to_string(int(cond)) + " boundary " +
                                     std::to_string(int(b));
            for (const Mesh* m : {&sphere, &plane}) {
              Positions out(m->num_vertices());
              smooth(view(*m), p, out.x, out.y, out.z);
              expect_in_ring_boxes(view(*m), out, what);
              if (m == &plane) expect_in_planar_ring_hulls(view(*m), out, what);
            }
          }
}

// 10000 iterations at the corners of the parameter range: every single step stays in its
// rings' hull (checked step by step through psm_step), the result is finite, and smooth()
// computes the same bytes.
TEST(ExtremeParams, TenThousandIterationsStayFiniteAndInsideTheHull) {
  Soup noisy = shapes::cube(2);
  shapes::jitter(noisy, 0.04, 4);
  const Mesh m = shapes::mesh(noisy);
  const MeshView v = view(m);
  const int n = 10000;
  for (const auto& [tau, lambda] : std::vector<std::pair<double, double>>{
           {1e12, 1e12}, {1e12, 1e-12}, {1e-12, 1e12}, {1e-12, 1e-12}, {0.5, 0.2}}) {
    SmoothParams p;
    p.tau_rel = tau, p.lambda_rel = lambda, p.boundary = Boundary::free;
    const StepParams sp = resolve_step_params(p, mean_edge_length(v));
    Positions cur(m.num_vertices()), nxt(m.num_vertices());
    cur.x.assign(m.x.begin(), m.x.end());
    cur.y.assign(m.y.begin(), m.y.end());
    cur.z.assign(m.z.begin(), m.z.end());
    StepWorkspace ws;
    const std::string what = "tau_rel " + std::to_string(tau) + " lambda_rel " +
                             std::to_string(lambda);
    for (int k = 0; k < n; ++k) {
      psm_step(v, sp, {}, cur.x, cur.y, cur.z, nxt.x, nxt.y, nxt.z, ws);
      if (!in_ring_boxes(v, cur, nxt)) {
        ADD_FAILURE() << what << ": step " << k << " left a ring's box";
        break;
      }
      std::swap(cur, nxt);
    }
    EXPECT_TRUE(all_finite(cur)) << what;
    p.iterations = n;
    Positions out(m.num_vertices());
    const SmoothStats st = smooth(v, p, out.x, out.y, out.z);
    EXPECT_EQ(st.iterations_run, n);
    EXPECT_TRUE(std::isfinite(st.max_displacement));
    EXPECT_TRUE(same_bits(out, cur)) << what << ": smooth() differs from n psm_step calls";
  }
}

// The baselines' own length/step parameters over the same range: finite, or the one documented
// refusal (below).
TEST(ExtremeParams, BaselinesStayFinite) {
  Soup noisy = shapes::icosphere(2);
  shapes::jitter(noisy, 0.05, 6);
  const Mesh m = shapes::mesh(noisy);
  for (const double r : kExtremes) {
    for (const Method& meth : extreme_methods(r)) {
      Positions out(m.num_vertices());
      try {
        meth.run(view(m), Boundary::free, out.x, out.y, out.z);
      } catch (const InvalidInput& e) {
        // The one documented limit in this range: bilateral's sigma_c_rel is at most 8 (its
        // neighbourhoods would span the mesh).
        const std::string msg = e.what();
        EXPECT_TRUE(meth.name == "bilateral" && r > 8 &&
                    msg.find("sigma_c_rel must be in (0, 8]") != std::string::npos)
            << meth.name << " at " << r << " refused: " << msg;
        continue;
      }
      EXPECT_TRUE(all_finite(out)) << meth.name << " at " << r;
      // mcf-cg is exempt from the bound beyond dt = 100 e^2: there CG stops at its iteration
      // cap with an iterate that is finite, as documented, but not near the solution.
      if (!(meth.name == "mcf-cg" && r > 1e2))
        expect_no_blow_up(view(m), out, meth.name + " at " + std::to_string(r));
      if (meth.convex) {
        Positions one(m.num_vertices());
        meth.one_step(view(m), Boundary::free, one.x, one.y, one.z);
        expect_in_ring_boxes(view(m), one, meth.name + " " + std::to_string(r));
      }
    }
  }
}

}  // namespace
