// Normal filtering (normal_filter.hpp): the face filter and the vertex fit, Jacobi both, each
// output element a function of the inputs alone (any chunking gives the same bits). Sums run in
// double over each face's or vertex's own neighbours in CSR order.
#include "engine/normal_filter.hpp"

#include "engine/buffer.hpp"
#include "engine/detail/branchless.hpp"
#include "engine/risk.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>

namespace psm {
namespace {

constexpr Index kGrain = 4096;
constexpr Index kChunk = 8192;  // fixed chunks for the one reduction (sigma_c): same sum always

template <class F>
void parallel_range(Index n, F&& f) {
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, kGrain),
                    [&](const tbb::blocked_range<Index>& r) { f(r.begin(), r.end()); });
}

inline bool has_vertex(const Index* t, Index v) { return t[0] == v || t[1] == v || t[2] == v; }

// Fans larger than this are not a path between faces: the rings of a fan's faces would hold the
// whole fan, quadratic in its size (a cone apex, a hub of thousands of faces in a bad file).
constexpr Index kMaxFan = 128;

// Faces around vertex v if they are a path between faces (at most kMaxFan), else 0.
inline Index fan_size(const MeshView& m, Index v) {
  const Index n = m.vf_offsets[v + 1] - m.vf_offsets[v];
  return n <= kMaxFan ? n : 0;
}

// Calls g(face) once for every face != f sharing a vertex with f: all faces around corner 0,
// those around corner 1 without corner 0, those around corner 2 without corners 0 and 1;
// corners with more than kMaxFan faces are skipped (the faces across f's edges are still
// reached through the edges' other ends unless both are such hubs).
template <class G>
inline void for_each_neighbour_face(const MeshView& m, Index f, G&& g) {
  const Index* t = &m.triangles[3 * std::size_t(f)];
  bool used[3];
  for (int c = 0; c < 3; ++c) used[c] = fan_size(m, t[c]) > 0;
  for (int c = 0; c < 3; ++c) {
    if (!used[c]) continue;
    const Index v = t[c];
    for (Index k = m.vf_offsets[v]; k < m.vf_offsets[v + 1]; ++k) {
      const Index h = m.vf[k] / 3;
      if (h == f) continue;
      const Index* u = &m.triangles[3 * std::size_t(h)];
      if (c >= 1 && used[0] && has_vertex(u, t[0])) continue;  // already met around corner 0
      if (c == 2 && used[1] && has_vertex(u, t[1])) continue;  // ... or corner 1
      g(h);
    }
  }
}

}  // namespace

FaceRings face_rings(const MeshView& mesh) {
  detail::check_view("face_rings", mesh);
  const Index nf = mesh.num_faces();
  FaceRings r;
  r.offsets = Buffer<Index>(std::size_t(nf) + 1);
  Index* off = r.offsets.data();
  off[0] = 0;
  // Each ring is enumerated once (the enumeration is the cost: a count pass and a fill pass
  // doubled it), block by block: into a scratch at offsets an upper bound gives (the used
  // corners' fan sizes, f included: off[f + 1] holds it until the count replaces it), then
  // copied into place once the block's counts are summed. The storage is reserved at the bound
  // and written from its start without gaps: pages past the true size are never touched.
  parallel_range(nf, [&](Index b, Index e) {
    for (Index f = b; f < e; ++f) {
      const Index* t = &mesh.triangles[3 * std::size_t(f)];
      off[f + 1] = fan_size(mesh, t[0]) + fan_size(mesh, t[1]) + fan_size(mesh, t[2]);
    }
  });
  constexpr std::uint64_t kMaxEntries = std::numeric_limits<Index>::max();
  std::uint64_t reserve = 0;
  for (Index f = 0; f < nf; ++f) reserve += off[f + 1];
  if (reserve > kMaxEntries) {
    // The bound passes 2^32 (a huge mesh of high valence, or of many duplicate faces): the true
    // total decides, counted first (the rings are then enumerated twice), before anything of
    // that size is allocated.
    reserve = tbb::parallel_reduce(
        tbb::blocked_range<Index>(0, nf, kGrain), std::uint64_t(0),
        [&](const tbb::blocked_range<Index>& br, std::uint64_t acc) {
          for (Index f = br.begin(); f < br.end(); ++f)
            for_each_neighbour_face(mesh, f, [&](Index) { ++acc; });
          return acc;
        },
        [](std::uint64_t a, std::uint64_t b) { return a + b; });  // integers: exact, any order
    if (reserve > kMaxEntries)
      throw InvalidInput("face_rings: the faces sharing a vertex with each face add up to more "
                         "than 2^32 entries (" + std::to_string(nf) + " faces)");
  }
  r.faces = Buffer<Index>(reserve);
  Index* ring = r.faces.data();
  constexpr Index kRingBlock = 1 << 16;  // faces per block: a scratch of a few MB at valence 6
  std::vector<Index> start(std::size_t(std::min<Index>(nf, kRingBlock)) + 1);
  Buffer<Index> scratch;
  for (Index b0 = 0; b0 < nf; b0 += kRingBlock) {
    const Index b1 = std::min<Index>(nf, b0 + kRingBlock), nb = b1 - b0;
    start[0] = 0;
    for (Index j = 0; j < nb; ++j) start[j + 1] = start[j] + off[b0 + j + 1];
    if (scratch.size() < start[nb]) scratch = Buffer<Index>(start[nb]);
    Index* sc = scratch.data();
    parallel_range(nb, [&](Index lo, Index hi) {
      for (Index j = lo; j < hi; ++j) {
        Index k = start[j];
        for_each_neighbour_face(mesh, b0 + j, [&](Index g) { sc[k++] = g; });
        off[b0 + j + 1] = k - start[j];
      }
    });
    // No wrap: the total is at most `reserve`, which fits.
    for (Index f = b0; f < b1; ++f) off[f + 1] += off[f];
    parallel_range(nb, [&](Index lo, Index hi) {
      for (Index j = lo; j < hi; ++j) {
        const Index* from = sc + start[j];
        std::copy(from, from + (off[b0 + j + 1] - off[b0 + j]), ring + off[b0 + j]);
      }
    });
  }
  r.faces.resize(off[nf]);
  return r;
}

namespace detail {
namespace {

// Cloned without a declaration of its own (see PSM_VECTOR_CLONES); filter_normals_range calls it.
PSM_VECTOR_CLONES
void filter_normals_kernel(const FaceRings& rings, const float* centroid, const float* area,
                           const float* in, double sigma_c, double sigma_s, Index fb, Index fe,
                           float* out) {
  // Float throughout, with the engine's branchless exp (about 2e-7 relative): the weights are
  // smooth in their arguments, so nothing here needs double. Three passes over a block of faces
  // whose ring entries are contiguous in the CSR: the exponents (gathers), the exponentials (a
  // straight loop the compiler vectorises), the weighted sums. Each entry is computed alone, so
  // the block boundaries do not change a bit.
  const float ic = float(1.0 / (2.0 * sigma_c * sigma_c));
  const float is = float(1.0 / (2.0 * sigma_s * sigma_s));
  const Index* off = rings.offsets.data();
  const Index* ring = rings.faces.data();
  constexpr Index kBlock = 1024;  // >= 3 x 128: a face's whole ring always fits (kMaxFan)
  alignas(64) float q[kBlock];
  for (Index f = fb; f < fe;) {
    Index f1 = f + 1;
    while (f1 < fe && off[f1 + 1] - off[f] <= kBlock) ++f1;
    const Index base = off[f], count = off[f1] - base;
    for (Index h = f; h < f1; ++h) {
      const float* ch = centroid + 3 * std::size_t(h);
      const float* nh = in + 3 * std::size_t(h);
      for (Index k = off[h]; k < off[h + 1]; ++k) {
        const Index g = ring[k];
        const float* cg = centroid + 3 * std::size_t(g);
        const float* ng = in + 3 * std::size_t(g);
        const float d0 = ch[0] - cg[0], d1 = ch[1] - cg[1], d2 = ch[2] - cg[2];
        const float e0 = nh[0] - ng[0], e1 = nh[1] - ng[1], e2 = nh[2] - ng[2];
        q[k - base] = (d0 * d0 + d1 * d1 + d2 * d2) * ic + (e0 * e0 + e1 * e1 + e2 * e2) * is;
      }
    }
    for (Index k = 0; k < count; ++k) q[k] = exp_neg(q[k]);
    for (Index h = f; h < f1; ++h) {
      const float* nh = in + 3 * std::size_t(h);
      float s0 = area[h] * nh[0], s1 = area[h] * nh[1], s2 = area[h] * nh[2];
      for (Index k = off[h]; k < off[h + 1]; ++k) {
        const Index g = ring[k];
        const float* ng = in + 3 * std::size_t(g);
        const float w = area[g] * q[k - base];
        s0 += w * ng[0], s1 += w * ng[1], s2 += w * ng[2];
      }
      const float l = std::sqrt(s0 * s0 + s1 * s1 + s2 * s2);
      float* o = out + 3 * std::size_t(h);
      if (l > 0 && std::isfinite(l))
        o[0] = s0 / l, o[1] = s1 / l, o[2] = s2 / l;
      else
        o[0] = nh[0], o[1] = nh[1], o[2] = nh[2];
    }
    f = f1;
  }
}

}  // namespace

void filter_normals_range(const FaceRings& rings, const float* centroid, const float* area,
                          const float* in, double sigma_c, double sigma_s, Index fb, Index fe,
                          float* out) {
  filter_normals_kernel(rings, centroid, area, in, sigma_c, sigma_s, fb, fe, out);
}

namespace {
// Faces per block of the fit's face half: the block arrays (15 rows) stay in L1.
constexpr int kFitBlock = 64;

// Cloned without a declaration of its own (see PSM_VECTOR_CLONES); fit_faces_range calls it.
// A block of faces at a time: a scalar gather of the corners' positions and the normal into
// rows, the terms in one branch-free loop the compiler vectorises (a face without a normal is
// selected to 0 rather than skipped), the terms stored. Per face the operations of the fit's
// definition in their order (tests: TheFitIsItsDefinitionToTheBit), so the same values (a NaN's
// payload aside).
PSM_VECTOR_CLONES
void fit_faces_kernel(const MeshView& m, const float* __restrict normal,
                      const float* __restrict p, Index fb, Index fe, float* __restrict h) {
  const Index* tri = m.triangles.data();
  alignas(64) float P[9][kFitBlock];  // corners a, b, c: x, y, z each
  alignas(64) float N[3][kFitBlock];
  alignas(64) float H[3][kFitBlock];
  for (Index f0 = fb; f0 < fe; f0 += kFitBlock) {
    const int n = int(std::min<Index>(kFitBlock, fe - f0));
    for (int j = 0; j < n; ++j) {
      const std::size_t f = std::size_t(f0) + std::size_t(j);
      for (int k = 0; k < 3; ++k) {
        const float* pk = p + 3 * std::size_t(tri[3 * f + k]);
        P[3 * k][j] = pk[0], P[3 * k + 1][j] = pk[1], P[3 * k + 2][j] = pk[2];
      }
      N[0][j] = normal[3 * f], N[1][j] = normal[3 * f + 1], N[2][j] = normal[3 * f + 2];
    }
    for (int j = 0; j < n; ++j) {
      const float n0 = N[0][j], n1 = N[1][j], n2 = N[2][j];
      // For corner v, 3 (c_f - x_v) = (a - v) + (b - v) + (c - v) on differences (small next
      // to the coordinates: little cancellation). One of the three is v - v = 0, and a - b is
      // -(b - a) exactly (round to nearest is symmetric), so the three sums come from the three
      // edge vectors: u + w, t - u and -(w + t). Equal to the sums written out but for the
      // sign of a zero, which the gather's h n cannot carry into its sum (x + -0 = x, and the
      // sum starts at +0).
      float s0[3], s1[3], s2[3];
      for (int d = 0; d < 3; ++d) {
        const float u = P[3 + d][j] - P[d][j], w = P[6 + d][j] - P[d][j],
                    t = P[6 + d][j] - P[3 + d][j];
        s0[d] = u + w, s1[d] = t - u, s2[d] = w + t;
      }
      // No normal (n = 0, either sign): a term of 0 (the gather counts the face out).
      const Mask has = ~(is_zero(n0) & is_zero(n1) & is_zero(n2));
      H[0][j] = sel(has, (n0 * s0[0] + n1 * s0[1] + n2 * s0[2]) * (1.0f / 3.0f), 0.0f);
      H[1][j] = sel(has, (n0 * s1[0] + n1 * s1[1] + n2 * s1[2]) * (1.0f / 3.0f), 0.0f);
      H[2][j] = sel(has, -((n0 * s2[0] + n1 * s2[1] + n2 * s2[2]) * (1.0f / 3.0f)), 0.0f);
    }
    float* hb = h + 3 * std::size_t(f0);
    for (int j = 0; j < n; ++j)
      hb[3 * j] = H[0][j], hb[3 * j + 1] = H[1][j], hb[3 * j + 2] = H[2][j];
  }
}

}  // namespace

void fit_faces_range(const MeshView& m, const float* normal, const float* p, Index fb, Index fe,
                     float* h) {
  fit_faces_kernel(m, normal, p, fb, fe, h);
}

void fit_counts_range(const MeshView& m, const float* normal, Index vb, Index ve, float* inv) {
  for (Index v = vb; v < ve; ++v) {
    int used = 0;
    for (Index k = m.vf_offsets[v]; k < m.vf_offsets[v + 1]; ++k) {
      const float* n = normal + 3 * std::size_t(m.vf[k] / 3);
      used += !(n[0] == 0 && n[1] == 0 && n[2] == 0);
    }
    inv[v] = used > 0 ? 1.0f / float(used) : 0.0f;
  }
}

void fit_vertices_range(const MeshView& m, const float* __restrict normal,
                        const float* __restrict h, const float* __restrict inv,
                        const std::uint8_t* keep, const float* __restrict p, Index vb, Index ve,
                        float* __restrict o) {
  for (Index v = vb; v < ve; ++v) {
    const float px = p[3 * std::size_t(v)], py = p[3 * std::size_t(v) + 1],
                pz = p[3 * std::size_t(v) + 2];
    float* ov = o + 3 * std::size_t(v);
    ov[0] = px, ov[1] = py, ov[2] = pz;
    const float iv = inv[v];
    if ((keep && keep[v]) || iv == 0) continue;
    // A face without a normal adds h n = 0 x 0, which leaves the sum as it was (it starts at +0,
    // so it is never -0): the same bits as skipping it.
    float d0 = 0, d1 = 0, d2 = 0;
    for (Index k = m.vf_offsets[v]; k < m.vf_offsets[v + 1]; ++k) {
      const Index corner = m.vf[k];
      const float* n = normal + 3 * std::size_t(corner / 3);
      const float hc = h[corner];
      d0 += hc * n[0], d1 += hc * n[1], d2 += hc * n[2];
    }
    const float nx = px + d0 * iv, ny = py + d1 * iv, nz = pz + d2 * iv;
    if (std::isfinite(nx) && std::isfinite(ny) && std::isfinite(nz))
      ov[0] = nx, ov[1] = ny, ov[2] = nz;
  }
}

}  // namespace detail

NormalFilter::NormalFilter(const MeshView& mesh, Span<const Real> x, Span<const Real> y,
                           Span<const Real> z, double sigma_s)
    : NormalFilter(mesh, std::make_shared<const FaceRings>(face_rings(mesh)), x, y, z, sigma_s) {}

NormalFilter::NormalFilter(const MeshView& mesh, std::shared_ptr<const FaceRings> rings,
                           Span<const Real> x, Span<const Real> y, Span<const Real> z,
                           double sigma_s)
    : mesh_(mesh), rings_(std::move(rings)), sigma_s_(sigma_s) {
  const char* who = "NormalFilter";
  detail::check_view(who, mesh);
  if (!rings_ || rings_->offsets.size() != std::size_t(mesh.num_faces()) + 1)
    throw InvalidInput(std::string(who) + ": the face rings are not those of this mesh");
  detail::check_positive(who, "sigma_s", sigma_s);
  const Index nv = mesh.num_vertices(), nf = mesh.num_faces();
  if (x.size() != nv || y.size() != nv || z.size() != nv)
    throw InvalidInput(std::string(who) + ": positions have " + std::to_string(x.size()) +
                       " entries, the mesh " + std::to_string(nv) + " vertices");
  centroid_ = Buffer<float>(3 * std::size_t(nf));  // every entry written below
  area_ = Buffer<float>(nf);
  normal_ = Buffer<float>(3 * std::size_t(nf));
  parallel_range(nf, [&](Index b, Index e) {
    for (Index f = b; f < e; ++f) {
      const Index* t = &mesh.triangles[3 * std::size_t(f)];
      const double a[3] = {x[t[0]], y[t[0]], z[t[0]]};
      const double u[3] = {double(x[t[1]]) - a[0], double(y[t[1]]) - a[1], double(z[t[1]]) - a[2]};
      const double w[3] = {double(x[t[2]]) - a[0], double(y[t[2]]) - a[1], double(z[t[2]]) - a[2]};
      const double c[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                           u[0] * w[1] - u[1] * w[0]};
      const double l = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
      float* cf = &centroid_[3 * std::size_t(f)];
      for (int d = 0; d < 3; ++d) cf[d] = float(a[d] + (u[d] + w[d]) / 3.0);
      const bool ok = l > 0 && std::isfinite(l);
      area_[f] = ok ? float(0.5 * l) : 0.0f;
      for (int d = 0; d < 3; ++d) normal_[3 * std::size_t(f) + d] = ok ? float(c[d] / l) : 0.0f;
    }
  });
  // sigma_c: mean centroid distance over neighbouring face pairs, in fixed chunks.
  const Index chunks = (nf + kChunk - 1) / kChunk;
  std::vector<std::array<double, 2>> part(chunks, {0.0, 0.0});
  const Index* off = rings_->offsets.data();
  const Index* ring = rings_->faces.data();
  tbb::parallel_for(Index(0), chunks, [&](Index ch) {
    double s = 0;
    const Index fb = ch * kChunk, fe = std::min(nf, (ch + 1) * kChunk);
    for (Index f = fb; f < fe; ++f) {
      const float* cf = &centroid_[3 * std::size_t(f)];
      for (Index k = off[f]; k < off[f + 1]; ++k) {
        const float* cg = &centroid_[3 * std::size_t(ring[k])];
        const double d0 = double(cf[0]) - cg[0], d1 = double(cf[1]) - cg[1],
                     d2 = double(cf[2]) - cg[2];
        s += std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
      }
    }
    part[ch] = {s, double(off[fe] - off[fb])};
  });
  double s = 0, cnt = 0;
  for (const auto& p : part) s += p[0], cnt += p[1];
  sigma_c_ = cnt > 0 ? s / cnt : 0.0;
}

void NormalFilter::filter(int count) {
  if (count < 0) throw InvalidInput("NormalFilter::filter: count is negative");
  // All centroids coincide (no length): nothing to filter against; the normals are all zero.
  if (!(sigma_c_ > 0)) {
    done_ += count;
    return;
  }
  const Index nf = mesh_.num_faces();
  if (count > 0 && next_.size() != 3 * std::size_t(nf))
    next_ = Buffer<float>(3 * std::size_t(nf));
  for (int k = 0; k < count; ++k) {
    parallel_range(nf, [&](Index b, Index e) {
      detail::filter_normals_range(*rings_, centroid_.data(), area_.data(), normal_.data(),
                                   sigma_c_, sigma_s_, b, e, next_.data());
    });
    normal_.swap(next_);
    ++done_;
  }
}

void NormalFilter::fit(int iterations, Span<const std::uint8_t> keep, Span<const Real> x0,
                       Span<const Real> y0, Span<const Real> z0, Span<Real> ox, Span<Real> oy,
                       Span<Real> oz) {
  const char* who = "NormalFilter::fit";
  const Index nv = mesh_.num_vertices();
  const std::size_t n = nv;
  if (iterations < 0) throw InvalidInput(std::string(who) + ": iterations is negative");
  if (!keep.empty() && keep.size() != n)
    throw InvalidInput(std::string(who) + ": keep has " + std::to_string(keep.size()) +
                       " entries, expected 0 or " + std::to_string(nv));
  detail::check_outputs(who, n, x0, y0, z0, ox, oy, oz);
  if (iterations == 0) {  // the start is the result: no scratch needed
    std::copy(x0.begin(), x0.end(), ox.begin());
    std::copy(y0.begin(), y0.end(), oy.begin());
    std::copy(z0.begin(), z0.end(), oz.begin());
    return;
  }
  const std::uint8_t* kp = keep.empty() ? nullptr : keep.data();
  // Interleaved positions while iterating: a face's three corners are three cache lines, not
  // nine as in SoA. Two buffers (Jacobi) and the vertices' counts, kept for the next call.
  if (work_.size() != 7 * n) work_ = Buffer<float>(7 * n);
  float* a = work_.data();
  float* b = work_.data() + 3 * n;
  parallel_range(nv, [&](Index lo, Index hi) {
    for (Index i = lo; i < hi; ++i)
      a[3 * std::size_t(i)] = x0[i], a[3 * std::size_t(i) + 1] = y0[i],
      a[3 * std::size_t(i) + 2] = z0[i];
  });
  // Each face's corner terms once (not once per corner's vertex), in next_: the filter's
  // scratch, free between filter() calls, and 3 floats per face as the terms need. The normals
  // stay during the fit, and so does each vertex's 1 / (faces with a normal).
  const Index nf = mesh_.num_faces();
  if (next_.size() != 3 * std::size_t(nf)) next_ = Buffer<float>(3 * std::size_t(nf));
  float* h = next_.data();
  float* inv = work_.data() + 6 * n;
  parallel_range(nv, [&](Index lo, Index hi) {
    detail::fit_counts_range(mesh_, normal_.data(), lo, hi, inv);
  });
  for (int k = 0; k < iterations; ++k) {
    parallel_range(nf, [&](Index lo, Index hi) {
      detail::fit_faces_range(mesh_, normal_.data(), a, lo, hi, h);
    });
    parallel_range(nv, [&](Index lo, Index hi) {
      detail::fit_vertices_range(mesh_, normal_.data(), h, inv, kp, a, lo, hi, b);
    });
    std::swap(a, b);
  }
  parallel_range(nv, [&](Index lo, Index hi) {
    for (Index i = lo; i < hi; ++i)
      ox[i] = a[3 * std::size_t(i)], oy[i] = a[3 * std::size_t(i) + 1],
      oz[i] = a[3 * std::size_t(i) + 2];
  });
}

int normal_filter_stage(const MeshView& mesh, const SmoothParams& params, const RiskTracker& risk,
                        double r0, Span<Real> out_x, Span<Real> out_y, Span<Real> out_z) {
  static constexpr int kSchedule[] = {1, 2, 4, 8, 16, 32, 64, 128, 200};
  const Index nv = mesh.num_vertices();
  const std::size_t n = nv;
  const char* who = "normal_filter_stage";
  detail::check_view(who, mesh);
  if (out_x.size() != n || out_y.size() != n || out_z.size() != n || risk.probe().size() != 3 * n)
    throw InvalidInput(std::string(who) + ": the iterate or the tracker does not match the " +
                       std::to_string(nv) + " vertices of the mesh");
  if (!(params.normal_filter_max >= 0 && params.normal_filter_max <= 200))
    throw InvalidInput(std::string(who) + ": normal_filter_max must be in [0, 200], got " +
                       std::to_string(params.normal_filter_max));
  if (!params.pinned.empty() && params.pinned.size() != n)
    throw InvalidInput(std::string(who) + ": pinned has " + std::to_string(params.pinned.size()) +
                       " entries, expected 0 or " + std::to_string(nv));
  // No noise (or no stage asked for, or nothing to filter): the iterate stays.
  if (params.normal_filter_max == 0 || !(risk.sigma() > 0) || mesh.num_faces() == 0) return 0;
  SmootherControl control;  // the vertices smooth() keeps: isolated, fixed boundary, pinned
  control.boundary = params.boundary;
  control.pinned = params.pinned;
  Index fixed = 0;
  const std::vector<std::uint8_t> keep = detail::keep_mask(mesh, control, fixed);
  // Position buffers: the stage's input b and its perturbed copy b2 = b + eps J p, the
  // candidate q and its perturbed twin q2, which then holds their finite difference (its three
  // coordinates are contiguous: the SoA J p that risk() reads).
  Buffer<Real> buf(12 * n);
  const auto part = [&](int k) { return Span<Real>(buf.data() + k * n, n); };
  const Span<Real> bx = part(0), by = part(1), bz = part(2), b2x = part(3), b2y = part(4),
                   b2z = part(5), qx = part(6), qy = part(7), qz = part(8), q2x = part(9),
                   q2y = part(10), q2z = part(11);
  // Perturbation 0.05 sigma along the probe: small enough for the filter's range weights to
  // stay in their linear regime, large enough over float rounding of the coordinates.
  const double eps = 0.05 * risk.sigma();
  const Span<const Real> jp = risk.probe();
  std::copy(out_x.begin(), out_x.end(), bx.begin());
  std::copy(out_y.begin(), out_y.end(), by.begin());
  std::copy(out_z.begin(), out_z.end(), bz.begin());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i < r.end(); ++i) {
                        b2x[i] = Real(bx[i] + eps * jp[i]);
                        b2y[i] = Real(by[i] + eps * jp[n + i]);
                        b2z[i] = Real(bz[i] + eps * jp[2 * n + i]);
                      }
                    });
  const auto rings = std::make_shared<const FaceRings>(face_rings(mesh));
  NormalFilter f1(mesh, rings, bx, by, bz, params.normal_sigma_s);
  NormalFilter f2(mesh, rings, b2x, b2y, b2z, params.normal_sigma_s);
  double best = r0;
  int kept = 0;
  for (const int count : kSchedule) {
    const int target = std::min(count, params.normal_filter_max);
    if (target <= kept || target <= f1.normal_iterations()) break;
    if (params.cancel && params.cancel()) throw Cancelled();  // out holds the best so far
    // One scratch for both filters, passed back and forth: 12 bytes a face and 28 a vertex less
    // at the stage's peak, and no allocation after the first candidate.
    f1.filter(target - f1.normal_iterations());
    f1.fit(kDefaultVertexIterations, keep, bx, by, bz, qx, qy, qz);
    f1.pass_scratch_to(f2);
    f2.filter(target - f2.normal_iterations());
    f2.fit(kDefaultVertexIterations, keep, b2x, b2y, b2z, q2x, q2y, q2z);
    f2.pass_scratch_to(f1);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t i = r.begin(); i < r.end(); ++i) {
                          q2x[i] = Real((double(q2x[i]) - qx[i]) / eps);
                          q2y[i] = Real((double(q2y[i]) - qy[i]) / eps);
                          q2z[i] = Real((double(q2z[i]) - qz[i]) / eps);
                        }
                      });
    const double r = risk.risk(qx, qy, qz, Span<const Real>(q2x.data(), 3 * n));
    if (!(r < best)) break;
    best = r;
    kept = target;
    std::copy(qx.begin(), qx.end(), out_x.begin());
    std::copy(qy.begin(), qy.end(), out_y.begin());
    std::copy(qz.begin(), qz.end(), out_z.begin());
  }
  return kept;
}

BaselineStats normal_filter_smooth(const MeshView& mesh, const NormalFilterParams& params,
                                   Span<Real> out_x, Span<Real> out_y, Span<Real> out_z) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  const char* who = "normal_filter_smooth";
  detail::check_common(who, mesh, params.normal_iterations, params);
  detail::check_range(who, "vertex_iterations", params.vertex_iterations, 0, 1e6);
  detail::check_positive(who, "sigma_s", params.sigma_s);
  detail::check_outputs(who, mesh, out_x, out_y, out_z);
  BaselineStats st;
  st.mean_edge = mean_edge_length(mesh);
  const std::vector<std::uint8_t> keep = detail::keep_mask(mesh, params, st.fixed_vertices);
  NormalFilter nf(mesh, mesh.x, mesh.y, mesh.z, params.sigma_s);
  for (int k = 0; k < params.normal_iterations; ++k) {
    if (params.cancel && params.cancel()) {
      std::copy(mesh.x.begin(), mesh.x.end(), out_x.begin());
      std::copy(mesh.y.begin(), mesh.y.end(), out_y.begin());
      std::copy(mesh.z.begin(), mesh.z.end(), out_z.begin());
      throw Cancelled();
    }
    nf.filter(1);
    st.iterations_run = k + 1;
    if (params.progress)
      params.progress(k + 1, std::chrono::duration<double>(clock::now() - t0).count());
  }
  const int fit_iterations = params.normal_iterations > 0 ? params.vertex_iterations : 0;
  nf.fit(fit_iterations, keep, mesh.x, mesh.y, mesh.z, out_x, out_y, out_z);
  st.max_displacement = detail::max_displacement(mesh, out_x, out_y, out_z);
  st.seconds = std::chrono::duration<double>(clock::now() - t0).count();
  return st;
}

}  // namespace psm
