// The psm program as a user runs it: exit statuses, `psm: error:` lines, JSON output, files.
#include "engine/mesh.hpp"
#include "engine/shapes.hpp"
#include "io/mesh_io.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>
#include <string>
#include <thread>

namespace {

namespace fs = std::filesystem;

struct CliRun {
  int status = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Runs `psm ARGS` through the shell, capturing stdout and stderr.
CliRun psm_run(const std::string& args) {
  const char* env = std::getenv("PSM_BINARY");
  const char* bin = env ? env : PSM_BINARY_PATH;
  const fs::path dir = fs::temp_directory_path();
  const std::string tag = std::to_string(::getpid());
  const fs::path out = dir / ("psm_cli_out_" + tag), err = dir / ("psm_cli_err_" + tag);
  const std::string cmd = std::string(bin) + " " + args + " > " + out.string() +
                          " 2> " + err.string() + " < /dev/null";
  CliRun r;
  const int raw = std::system(cmd.c_str());
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

void write_cube(const fs::path& p) {
  const auto s = psm::shapes::cube(3);
  psm::io::write_mesh(p.string(), s.x, s.y, s.z, s.tri);
}

// The one-line summaries on stderr (without --json): what ran, on what, and where it went;
// -q drops the progress lines, not the summary.
TEST(Cli, SummaryLines) {
  const fs::path dir = psm::test::scratch_dir("cli_summary");
  const fs::path in = dir / "cube.ply", noisy = dir / "noisy.ply", out = dir / "out.ply";
  write_cube(in);  // 56 vertices
  CliRun r = psm_run("noise " + in.string() + " -o " + noisy.string() + " --sigma 0.25");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_NE(r.err.find("psm: noise sigma "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("(0.25 mean edges) on 56 vertices; wrote " + noisy.string()),
            std::string::npos) << r.err;
  r = psm_run("smooth " + noisy.string() + " -o " + out.string() + " --stop none -n 3 -q");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_EQ(r.err.rfind("psm: method psm, 3 iterations on 56 vertices in ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("; wrote " + out.string() + "\n"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;  // no progress lines
  r = psm_run("smooth " + noisy.string() + " -o " + out.string() + " --method laplacian -n 2");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("psm: method laplacian, 2 iterations on 56 vertices"), std::string::npos)
      << r.err;
  // A result some of whose vertices could not move says so (an MCF time step far too large:
  // its solves are not finite); --json gives the count.
  r = psm_run("smooth " + noisy.string() + " -o " + out.string() + " --method mcf --dt-rel 1e30");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err.rfind("psm: warning: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("vertex-iteration(s) kept a vertex in place"), std::string::npos) << r.err;
  r = psm_run("smooth " + noisy.string() + " -o " + out.string() +
              " --method mcf --dt-rel 1e30 -q");
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  // The normal-filtering stage's iterations are in the summary when it ran.
  const auto c6 = psm::shapes::cube(6);
  psm::io::write_mesh((dir / "clean6.ply").string(), c6.x, c6.y, c6.z, c6.tri);
  r = psm_run("noise " + (dir / "clean6.ply").string() + " -o " + (dir / "cube6.ply").string() +
              " --sigma 0.25");
  ASSERT_EQ(r.status, 0) << r.err;
  r = psm_run("smooth " + (dir / "cube6.ply").string() + " -o " + out.string() + " -q --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const int normal = nlohmann::json::parse(r.out)["normal_iterations"].get<int>();
  EXPECT_GT(normal, 0);  // a noisy cube: the stage runs
  r = psm_run("smooth " + (dir / "cube6.ply").string() + " -o " + out.string() + " -q");
  EXPECT_EQ(r.err.find(" normal-filter iterations") != std::string::npos, normal > 0) << r.err;
  EXPECT_EQ(r.err.find("smoothed nothing"), std::string::npos) << r.err;
  // A clean CAD mesh reads as noiseless, so the default smooths nothing: said, unless -q.
  r = psm_run("smooth " + (dir / "clean6.ply").string() + " -o " + out.string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("the estimated noise level is 0 (a clean mesh, or a clean tessellation of "
                       "planes such as a CAD export), so the risk-based stop smoothed nothing"),
            std::string::npos) << r.err;
  EXPECT_NE(r.err.find("psm: method psm, 0 iterations"), std::string::npos) << r.err;
  r = psm_run("smooth " + (dir / "cube6.ply").string() + " -o " + out.string() +
              " --noise-sigma 0");
  EXPECT_NE(r.err.find("--noise-sigma is 0, so the risk-based stop smoothed nothing"),
            std::string::npos) << r.err;
  r = psm_run("smooth " + (dir / "clean6.ply").string() + " -o " + out.string() + " -q");
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

// What an output cannot hold, and options the run does not read, are warned about: --ascii
// outside PLY, a PLY's other vertex properties outside PLY, render's --fov without
// --perspective and --range without a colour field; eval gives its counts and says when the
// volume change is not of enclosed volumes.
TEST(Cli, WarningsForWhatTheOutputCannotHold) {
  const fs::path dir = psm::test::scratch_dir("cli_cannot_hold");
  const std::string in = (dir / "col.ply").string();
  std::ofstream(in) << "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\n"
                       "property float y\nproperty float z\nproperty uchar red\n"
                       "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
                       "0 0 0 1\n1 0 0 2\n0 1 0 3\n1 1 0 4\n3 0 1 2\n3 1 3 2\n";
  CliRun r = psm_run("convert " + in + " -o " + (dir / "c.obj").string() + " --ascii");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("psm: warning: --ascii changes only PLY output"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("only PLY holds the input's other vertex properties (red); not written"),
            std::string::npos) << r.err;
  r = psm_run("convert " + in + " -o " + (dir / "c.ply").string() + " --ascii");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  r = psm_run("render " + in + " -o " + (dir / "c.png").string() + " --fov 90 --range 0,1");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("--fov is read only with --perspective"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--range is read only with --color"), std::string::npos) << r.err;
  r = psm_run("render " + in + " -o " + (dir / "c.png").string() +
              " --fov 90 --perspective --range 0,1 --color curvature");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  r = psm_run("eval " + in + " " + (dir / "c.ply").string() + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["closed"].get<bool>());
  EXPECT_EQ(j["normal_faces"].get<int>(), 2);
  EXPECT_EQ(j["normal_faces_unmatched"].get<int>(), 0);
  EXPECT_NE(r.err.find("volume_change compares the volumes of the cones"), std::string::npos)
      << r.err;
}

// A file name that is not UTF-8 is named in --json (its bad bytes replaced), not a failure.
TEST(Cli, JsonOfANonUtf8FileName) {
  const fs::path dir = psm::test::scratch_dir("cli_utf8");
  const fs::path in = dir / "cube\xff.ply";
  write_cube(in);
  const CliRun r = psm_run("info '" + in.string() + "' --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(nlohmann::json::parse(r.out)["file"].get<std::string>().find("cube\xEF\xBF\xBD.ply"),
            std::string::npos) << r.out;
}

// An option the chosen method does not read is named in a warning (the run still succeeds);
// options it reads give none.
TEST(Cli, OptionsTheMethodIgnoresAreWarnedAbout) {
  const fs::path dir = psm::test::scratch_dir("cli_unused");
  const fs::path in = dir / "cube.ply", out = dir / "out.ply";
  write_cube(in);
  const std::string base = "smooth " + in.string() + " -o " + out.string() + " -n 2 -q ";
  CliRun r = psm_run(base + "--method laplacian --tau-rel 0.3 --step 0.4");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("psm: warning: --tau-rel is ignored: only --method psm reads it"),
            std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("--step is ignored"), std::string::npos) << r.err;
  r = psm_run(base + "--variant paper --back-step 0.5 --tau-rel 0.3");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("warning: --back-step is ignored: only --method psm --variant robust"),
            std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("--tau-rel is ignored"), std::string::npos) << r.err;
  r = psm_run(base + "--stop none --stop-ratio 0.5 --noise-sigma 0.01");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("warning: --stop-ratio is ignored"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("warning: --noise-sigma is ignored"), std::string::npos) << r.err;
  r = psm_run(base + "--normal-filter 0 --normal-sigma-s 0.5 --back-step 0 --stop ratio "
                     "--stop-ratio 0.5");  // the stage off; no back step to take a ratio of
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("warning: --normal-sigma-s is ignored"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("warning: --stop-ratio is ignored"), std::string::npos) << r.err;
  r = psm_run(base + "--lambda-rel 0.3");  // robust: the data-driven lambda
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("warning: --lambda-rel is ignored: only --variant paper, or robust with "
                       "--lambda-factor 0, reads it"),
            std::string::npos) << r.err;
  r = psm_run(base + "--back-step 0.5 --stop ratio --stop-ratio 0.5 --mollify 1 "
                     "--lambda-factor 0 --lambda-rel 0.3");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
}

TEST(Cli, HelpForEverySubcommand) {
  for (const char* sub :
       {"", "info", "convert", "demo", "smooth", "noise", "eval", "render"}) {
    const CliRun r = psm_run(std::string(sub) + " --help");
    EXPECT_EQ(r.status, 0) << sub;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << sub;
  }
}

TEST(Cli, InfoJsonOnFandisk) {
  PSM_REQUIRE_DATA();
  const CliRun r = psm_run("info " + (psm::test::data_dir() / "fandisk.ply").string() + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["vertices"], 6475);
  EXPECT_EQ(j["faces"], 12946);
  EXPECT_EQ(j["boundary_edges"], 0);
  EXPECT_EQ(j["nonmanifold_edges"], 0);
  EXPECT_GT(j["mean_edge"].get<double>(), 0.0);
  EXPECT_GT(j["bbox_diagonal"].get<double>(), 0.0);
}

TEST(Cli, InfoOnGeneratedCube) {
  const fs::path dir = psm::test::scratch_dir("cli_info");
  write_cube(dir / "cube.off");
  const CliRun r = psm_run("info " + (dir / "cube.off").string() + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["vertices"], 6 * 9 + 2);
  EXPECT_EQ(j["faces"], 12 * 9);
  EXPECT_EQ(j["components"], 1);
  EXPECT_NEAR(j["bbox_diagonal"].get<double>(), std::sqrt(3.0), 1e-6);
}

TEST(Cli, ErrorsAreOneLineWithStatus) {
  const fs::path dir = psm::test::scratch_dir("cli_err");
  CliRun r = psm_run("info " + (dir / "missing.ply").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("missing.ply"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());

  r = psm_run("info");  // missing argument
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << r.err;

  r = psm_run("frobnicate");
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.err, "psm: error: unknown subcommand 'frobnicate' (expected one of smooth, noise, "
                   "eval, render, info, convert, demo; run psm --help)\n");
  r = psm_run("--version");
  EXPECT_EQ(r.status, 0);
  EXPECT_EQ(r.out.rfind("psm ", 0), 0u) << r.out;

  std::ofstream(dir / "bad.off") << "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n";
  r = psm_run("info " + (dir / "bad.off").string());
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("bad.off"), std::string::npos) << r.err;
}

TEST(Cli, OptionRangesReadOnlyOutputsAndFaceMatching) {
  const fs::path dir = psm::test::scratch_dir("cli_ranges");
  const std::string cube = (dir / "cube.ply").string(), out = (dir / "out.ply").string();
  write_cube(dir / "cube.ply");
  // More threads than cores: runs on the cores (TBB would otherwise reserve memory for each);
  // "threads" is the limit TBB reports in force.
  CliRun r = psm_run("smooth " + cube + " -o " + out + " -n 1 --threads 1000000 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_LE(nlohmann::json::parse(r.out)["threads"].get<int>(),
            int(std::max(1u, std::thread::hardware_concurrency())));
  // Out-of-range values: one readable line naming the option (no 300-digit DBL_MAX).
  for (const char* bad : {"--threads 0", "--threads 2000000", "--noise-sigma -1",
                          "--normal-sigma-s 0", "--lambda-factor nan", "--normal-sigma-s inf"}) {
    r = psm_run("smooth " + cube + " -o " + out + " " + bad);
    EXPECT_EQ(r.status, 1) << bad;
    EXPECT_EQ(r.err.rfind("psm: error: --", 0), 0u) << bad << ": " << r.err;
    EXPECT_LT(r.err.size(), 200u) << r.err;
  }
  for (const char* bad : {"--seed=-1", "--seed 18446744073709551616", "--seed 1.5",
                          "--sigma 0.3 --sigma-abs 0.1", "--sigma-abs 0"}) {
    r = psm_run("noise " + cube + " -o " + out + " " + bad);
    EXPECT_EQ(r.status, 1) << bad << ": " << r.err;
  }
  r = psm_run("noise " + cube + " -o " + out + " --seed 18446744073709551615 --json");
  EXPECT_EQ(r.status, 0) << r.err;
  // A parameter the engine refuses: its message names the file (and the function).
  r = psm_run("noise " + cube + " -o " + out + " --sigma 1e300");
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.err.rfind("psm: error: " + cube + ": add_noise: sigma ", 0), 0u) << r.err;
  r = psm_run("smooth " + cube + " -o " + out + " --method bilateral --sigma-c-rel 9");
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.err, "psm: error: " + cube + ": bilateral_smooth: sigma_c_rel must be in (0, 8], "
                   "got 9\n");

  // An existing output without write permission is not replaced.
  fs::permissions(out, fs::perms::owner_read);
  const std::string kept = slurp(out);
  r = psm_run("smooth " + cube + " -o " + out + " -n 1");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("read-only"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(out), kept);
  fs::permissions(out, fs::perms::owner_write, fs::perm_options::add);

  // An output that cannot be written fails before the work: before the input is even read
  // (here a file that is not a mesh, which would fail too).
  std::ofstream(dir / "junk.ply") << "junk";
  const std::string junk = (dir / "junk.ply").string(), nowhere = (dir / "no" / "x").string();
  for (const std::string& cmd : {"smooth " + junk + " -o " + nowhere + ".ply",
                                "noise " + junk + " -o " + nowhere + ".obj",
                                "convert " + junk + " -o " + nowhere + ".off",
                                "render " + junk + " -o " + nowhere + ".png",
                                "smooth " + junk + " -o " + (dir / "out.xyz").string(),
                                "demo -o " + nowhere + ".stl"}) {
    r = psm_run(cmd);
    EXPECT_EQ(r.status, 2) << cmd;
    EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << r.err;
    EXPECT_EQ(r.err.find("junk"), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  EXPECT_FALSE(fs::exists(dir / "no"));

  // eval matches faces by index: a reordered face list gives a null normal error and a warning.
  const auto s = psm::shapes::cube(3);
  std::vector<psm::Index> reversed(s.tri.size());
  const std::size_t nf = s.tri.size() / 3;
  for (std::size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) reversed[3 * f + k] = s.tri[3 * (nf - 1 - f) + k];
  const std::string shuffled = (dir / "reordered.ply").string();
  psm::io::write_mesh(shuffled, s.x, s.y, s.z, reversed);
  r = psm_run("eval " + cube + " " + shuffled + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["normal_error_deg"].is_null()) << r.out;
  EXPECT_EQ(j["ev"].get<double>(), 0.0);
  EXPECT_NE(r.err.find("psm: warning: "), std::string::npos) << r.err;
}

TEST(Cli, InvalidFilesGiveClearErrors) {
  PSM_REQUIRE_DATA();
  for (const auto& e : fs::directory_iterator(psm::test::data_dir() / "invalid")) {
    const std::string name = e.path().filename().string();
    const CliRun r = psm_run("info " + e.path().string() + " --json");
    if (name == "venus_duplicate_face.obj" || name == "malformed2.obj") {
      EXPECT_EQ(r.status, 0) << r.err;
      EXPECT_NE(r.err.find("psm: warning: "), std::string::npos) << r.err;
      continue;
    }
    EXPECT_NE(r.status, 0) << name;
    EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << name << ": " << r.err;
    EXPECT_NE(r.err.find(name), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
}

TEST(Cli, ConvertRoundTripAndProtectsInput) {
  const fs::path dir = psm::test::scratch_dir("cli_convert");
  write_cube(dir / "a.ply");
  CliRun r = psm_run("convert " + (dir / "a.ply").string() + " -o " + (dir / "b.obj").string());
  ASSERT_EQ(r.status, 0) << r.err;
  r = psm_run("convert " + (dir / "b.obj").string() + " -o " + (dir / "c.ply").string());
  ASSERT_EQ(r.status, 0) << r.err;
  const auto a = psm::io::read_mesh((dir / "a.ply").string());
  const auto c = psm::io::read_mesh((dir / "c.ply").string());
  EXPECT_EQ(a.x, c.x);
  EXPECT_EQ(a.triangles, c.triangles);

  // Output == input is refused without the explicit flag; the file stays as it was.
  const std::string before = slurp(dir / "a.ply");
  r = psm_run("convert " + (dir / "a.ply").string() + " -o " + (dir / "a.ply").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--overwrite-input"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(dir / "a.ply"), before);
  r = psm_run("convert " + (dir / "a.ply").string() + " -o " + (dir / "a.ply").string() +
              " --overwrite-input --ascii");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(slurp(dir / "a.ply").rfind("ply\nformat ascii", 0), 0u);

  // A failed conversion leaves an existing output untouched and no temporary file behind.
  std::ofstream(dir / "bad.off") << "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n";
  const std::string kept = slurp(dir / "b.obj");
  r = psm_run("convert " + (dir / "bad.off").string() + " -o " + (dir / "b.obj").string());
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(slurp(dir / "b.obj"), kept);
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

TEST(Cli, SmoothNoiseEvalPipeline) {
  const fs::path dir = psm::test::scratch_dir("cli_smooth");
  auto soup = psm::shapes::cube(12);
  psm::io::write_mesh((dir / "clean.ply").string(), soup.x, soup.y, soup.z, soup.tri);
  const std::string clean = (dir / "clean.ply").string(), noisy = (dir / "noisy.ply").string();
  CliRun r = psm_run("noise " + clean + " -o " + noisy + " --sigma 0.3 --seed 5 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_GT(nlohmann::json::parse(r.out)["sigma"].get<double>(), 0.0);

  // Smoothing with 1 and 2 threads writes the same bytes; --json has the SPEC 5 keys.
  const std::string s1 = (dir / "s1.ply").string(), s2 = (dir / "s2.ply").string();
  r = psm_run("smooth " + noisy + " -o " + s1 + " --threads 1 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key : {"vertices", "faces", "iterations", "seconds", "threads"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["threads"], 1);
  // The default is variant robust: an automatic stop within at most 40 iterations.
  EXPECT_EQ(j["variant"], "robust");
  EXPECT_GE(j["iterations"].get<int>(), 1);
  EXPECT_LE(j["iterations"].get<int>(), 40);
  r = psm_run("smooth " + noisy + " -o " + s2 + " --threads 2 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(slurp(s1), slurp(s2));
  // The paper's method: its default n = 8, thread-count independent too.
  const std::string p1 = (dir / "p1.ply").string(), p2 = (dir / "p2.ply").string();
  r = psm_run("smooth " + noisy + " -o " + p1 + " --variant paper --threads 1 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["iterations"], 8);
  r = psm_run("smooth " + noisy + " -o " + p2 + " --variant paper --threads 2 -n 8 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(slurp(p1), slurp(p2));
  r = psm_run("smooth " + noisy + " -o " + p2 + " --back-step 0 --lambda-factor 1 --mollify 1"
              " --stop none -n 3 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["iterations"], 3);
  // The default stop is the risk estimate, with the noise level estimated from the input (as
  // `psm info` prints it) unless given.
  EXPECT_EQ(j["stop"], "risk");
  r = psm_run("info " + noisy + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const double est = nlohmann::json::parse(r.out)["noise_sigma_estimate"].get<double>();
  EXPECT_GT(est, 0.0);
  EXPECT_DOUBLE_EQ(j["noise_sigma"].get<double>(), est);
  r = psm_run("smooth " + noisy + " -o " + p2 + " --noise-sigma 0 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["iterations"], 0);  // "clean": nothing to remove
  r = psm_run("smooth " + noisy + " -o " + p2 + " --stop ratio --stop-ratio 0.9 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["stop"], "ratio");
  // The normal-filtering stage after the stop: on this cube (CAD-like) the risk takes normal
  // iterations; --normal-filter 0 turns it off, and the result then differs.
  EXPECT_GT(j["normal_iterations"].get<int>(), 0);
  r = psm_run("smooth " + noisy + " -o " + p2 + " --normal-filter 0 --threads 1 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["normal_iterations"], 0);
  EXPECT_NE(slurp(p2), slurp(s1));
  r = psm_run("smooth " + noisy + " -o " + p2 + " --normal-filter 201");
  EXPECT_NE(r.status, 0);
  r = psm_run("smooth " + noisy + " -o " + p2 + " --normal-sigma-s 0");
  EXPECT_NE(r.status, 0);
  r = psm_run("smooth " + noisy + " -o " + p2 + " --stop 0.9");
  EXPECT_NE(r.status, 0);
  r = psm_run("smooth " + noisy + " -o " + p2 + " --back-step 1");
  EXPECT_NE(r.status, 0);
  // Lengths and scales that cannot be are refused while parsing: before the input is read (a
  // missing one is not what the error is about) and before any warning calls them ignored.
  for (const char* bad : {"--tau 0", "--tau-rel -1", "--lambda -1", "--lambda-rel 0",
                          "--sigma-c-rel 0", "--sigma-s-rel -2", "--sigma-f-rel 0",
                          "--sigma-g-rel 0", "--dt-rel 0", "--tau nan"}) {
    r = psm_run("smooth " + (dir / "missing.ply").string() + " -o " + p2 + " " + bad);
    EXPECT_EQ(r.status, 1) << bad;
    EXPECT_NE(r.err.find(std::string(bad).substr(0, std::string(bad).find(' ')) + ": expected"),
              std::string::npos)
        << bad << ": " << r.err;
    EXPECT_EQ(r.err.find("ignored"), std::string::npos) << bad << ": " << r.err;
  }

  // Smoothing brings the mesh closer to the clean one than the noise left it.
  r = psm_run("eval " + clean + " " + noisy + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto before = nlohmann::json::parse(r.out);
  r = psm_run("eval " + clean + " " + s1 + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto after = nlohmann::json::parse(r.out);
  for (const char* key : {"ev", "ev_rel", "normal_error_deg", "hausdorff", "volume_change"})
    EXPECT_TRUE(after.contains(key)) << key;
  // Hausdorff over the surfaces by default (its spacing given), or at the vertices only, which
  // can only read lower.
  EXPECT_GT(after["hausdorff_spacing"].get<double>(), 0.0);
  r = psm_run("eval " + clean + " " + s1 + " --json --hausdorff vertices");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto at_vertices = nlohmann::json::parse(r.out);
  EXPECT_TRUE(at_vertices["hausdorff_spacing"].is_null());
  EXPECT_LE(at_vertices["hausdorff"].get<double>(), after["hausdorff"].get<double>());
  EXPECT_EQ(at_vertices["ev"], after["ev"]);
  r = psm_run("eval " + clean + " " + s1 + " --hausdorff faces");
  EXPECT_NE(r.status, 0);
  // A mesh eval cannot measure (no faces) is named in the error, in either role.
  const std::string empty = (dir / "empty.ply").string();
  {
    std::ofstream f(empty, std::ios::binary);
    f << "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
         "property float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n";
  }
  for (const bool ref : {true, false}) {
    r = psm_run("eval " + (ref ? empty + " " + s1 : s1 + " " + empty));
    EXPECT_EQ(r.status, 1);
    EXPECT_EQ(r.err.rfind("psm: error: " + empty + ": evaluate: ", 0), 0u) << r.err;
  }
  EXPECT_LT(after["normal_error_deg"].get<double>(), 0.5 * before["normal_error_deg"].get<double>());
  EXPECT_LT(after["ev"].get<double>(), before["ev"].get<double>());

  // Every baseline runs through the same command.
  for (const char* m : {"laplacian", "taubin", "hc", "bilateral", "nim", "mcf", "normal-filter"}) {
    r = psm_run("smooth " + noisy + " -o " + (dir / "b.obj").string() + " --method " + m +
                " -n 2 --json");
    EXPECT_EQ(r.status, 0) << m << ": " << r.err;
  }

  // Bad parameters: a clear error, no output written.
  r = psm_run("smooth " + noisy + " -o " + (dir / "bad.ply").string() + " --tau-rel -1");
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << r.err;
  EXPECT_FALSE(fs::exists(dir / "bad.ply"));
  r = psm_run("smooth " + noisy + " -o " + (dir / "bad.ply").string() + " --tau 1 --tau-rel 1");
  EXPECT_EQ(r.status, 1);
  r = psm_run("smooth " + noisy + " -o " + noisy);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--overwrite-input"), std::string::npos) << r.err;
}

// A PLY's vertex normals describe the surface that is written: `noise` and `smooth` recompute
// nx, ny, nz for their new positions (the old code wrote the input's normals back beside the
// moved vertices), keep the other attributes, and `smooth -n 0` leaves the normals as read.
TEST(Cli, NormalsInTheFileFollowTheSurface) {
  const fs::path dir = psm::test::scratch_dir("cli_normals");
  const auto soup = psm::shapes::icosphere(4);
  const std::size_t n = soup.x.size();
  std::vector<float> radial[3];
  for (auto& v : radial) v.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const float r =
        std::sqrt(soup.x[i] * soup.x[i] + soup.y[i] * soup.y[i] + soup.z[i] * soup.z[i]);
    radial[0][i] = soup.x[i] / r, radial[1][i] = soup.y[i] / r, radial[2][i] = soup.z[i] / r;
  }
  std::vector<psm::io::VertexAttribute> attrs;
  for (int d = 0; d < 3; ++d) {
    psm::io::VertexAttribute a{std::string("n") + "xyz"[d], psm::io::ScalarType::f32,
                               std::vector<std::byte>(n * 4)};
    std::memcpy(a.data.data(), radial[d].data(), n * 4);
    attrs.push_back(std::move(a));
  }
  attrs.push_back({"confidence", psm::io::ScalarType::u8, std::vector<std::byte>(n, std::byte{9})});
  const std::string clean = (dir / "clean.ply").string(), noisy = (dir / "noisy.ply").string(),
                    smooth = (dir / "smooth.ply").string(), same = (dir / "same.ply").string();
  psm::io::write_mesh(clean, soup.x, soup.y, soup.z, soup.tri, attrs);
  ASSERT_EQ(psm_run("noise " + clean + " -o " + noisy + " --sigma 0.3").status, 0);
  ASSERT_EQ(psm_run("smooth " + noisy + " -o " + smooth + " -q").status, 0);
  ASSERT_EQ(psm_run("smooth " + clean + " -o " + same + " -q -n 0").status, 0);
  // Mean angle (degrees) of a file's normals to the clean sphere's; whether they are the vertex
  // normals of its own positions, bit for bit.
  const auto read = [&](const std::string& path, bool& own) {
    const psm::io::MeshData d = psm::io::read_mesh(path);
    const psm::Mesh m = psm::build_mesh(d.x, d.y, d.z, d.triangles);
    std::vector<float> e[3];
    for (auto& v : e) v.resize(n);
    psm::vertex_normals(psm::view(m), e[0], e[1], e[2]);
    EXPECT_EQ(d.vertex_attributes.size(), 4u);
    EXPECT_EQ(d.vertex_attributes.at(3).data, attrs[3].data) << path;
    own = true;
    double sum = 0;
    for (std::size_t i = 0; i < n; ++i) {
      float g[3];
      for (int k = 0; k < 3; ++k)
        std::memcpy(&g[k], d.vertex_attributes.at(k).data.data() + 4 * i, 4);
      own = own && g[0] == e[0][i] && g[1] == e[1][i] && g[2] == e[2][i];
      const double c = g[0] * radial[0][i] + g[1] * radial[1][i] + g[2] * radial[2][i];
      sum += std::acos(std::clamp(c, -1.0, 1.0)) * 180 / 3.141592653589793;
    }
    return sum / double(n);
  };
  bool own_noisy = false, own_smooth = false;
  const double a_noisy = read(noisy, own_noisy), a_smooth = read(smooth, own_smooth);
  std::printf("[ normals ] mean angle to the clean normals: noisy %.2f, smoothed %.2f degrees\n",
              a_noisy, a_smooth);
  EXPECT_TRUE(own_noisy);
  EXPECT_TRUE(own_smooth);
  EXPECT_GT(a_noisy, 5.0);             // the noise tilts them
  EXPECT_LT(a_smooth, 0.5 * a_noisy);  // smoothing straightens them again
  // Nothing moved: the file's own normals, byte for byte.
  const psm::io::MeshData d = psm::io::read_mesh(same);
  ASSERT_EQ(d.vertex_attributes.size(), 4u);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(d.vertex_attributes[k].data, attrs[k].data) << k;
}

// A scanner's grid with NaN at its empty points, which no face uses: psm reads it with a
// warning, smooths the rest as if those vertices were anywhere else, and writes them back as
// read; info counts them.
TEST(Cli, NonFiniteVerticesNoFaceUsesAreKept) {
  psm::shapes::Soup s = psm::shapes::icosphere(3);
  psm::shapes::jitter(s, 0.02);
  const std::size_t nv = s.x.size();
  const fs::path dir = psm::test::scratch_dir("cli_nonfinite");
  // Vertex 5 and the last are the empty points: faces renumbered past vertex 5.
  auto file = [&](const std::string& empty) {
    std::string t = "ply\nformat ascii 1.0\nelement vertex " + std::to_string(nv + 2) +
                    "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                    std::to_string(s.tri.size() / 3) +
                    "\nproperty list uchar int vertex_indices\nend_header\n";
    char b[96];
    for (std::size_t i = 0; i < nv; ++i) {
      if (i == 5) t += empty + "\n";
      std::snprintf(b, sizeof b, "%.9g %.9g %.9g\n", double(s.x[i]), double(s.y[i]),
                    double(s.z[i]));
      t += b;
    }
    t += empty + "\n";
    for (std::size_t f = 0; f < s.tri.size() / 3; ++f) {
      t += "3";
      for (int k = 0; k < 3; ++k) {
        const psm::Index c = s.tri[3 * f + k];
        t += " " + std::to_string(c + (c >= 5));
      }
      t += "\n";
    }
    return t;
  };
  const std::string with_nan = (dir / "nan.ply").string(), with_zero = (dir / "zero.ply").string();
  {
    std::ofstream(with_nan, std::ios::binary) << file("nan nan nan");
    std::ofstream(with_zero, std::ios::binary) << file("0 0 0");
  }
  const std::string a = (dir / "a.ply").string(), b = (dir / "b.ply").string();
  auto r = psm_run("smooth " + with_nan + " -o " + a);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("2 vertices that no face uses have a non-finite coordinate (the first is "
                       "vertex 5, line 15); kept as read"), std::string::npos) << r.err;
  ASSERT_EQ(psm_run("smooth " + with_zero + " -o " + b).status, 0);
  const psm::io::MeshData ra = psm::io::read_mesh(a), rb = psm::io::read_mesh(b);
  ASSERT_EQ(ra.x.size(), nv + 2);
  EXPECT_EQ(ra.nonfinite_vertices, (std::vector<psm::Index>{5, psm::Index(nv + 1)}));
  EXPECT_TRUE(std::isnan(ra.x[5]) && std::isnan(ra.y[5]) && std::isnan(ra.z[nv + 1]));
  const psm::io::MeshData in = psm::io::read_mesh(with_zero);
  std::size_t moved = 0;
  for (std::size_t i = 0; i < nv + 2; ++i) {
    if (i == 5 || i == nv + 1) continue;
    ASSERT_EQ(ra.x[i], rb.x[i]) << i;
    ASSERT_EQ(ra.y[i], rb.y[i]) << i;
    ASSERT_EQ(ra.z[i], rb.z[i]) << i;
    moved += ra.x[i] != in.x[i];
  }
  EXPECT_GT(moved, nv / 2) << "the smoother did nothing: the comparison would be empty";
  // noise and convert write them back as read too; info counts them.
  const std::string n = (dir / "n.obj").string(), c = (dir / "c.off").string();
  ASSERT_EQ(psm_run("noise " + with_nan + " -o " + n + " --sigma 0.1").status, 0);
  EXPECT_EQ(psm::io::read_mesh(n).nonfinite_vertices, ra.nonfinite_vertices);
  ASSERT_EQ(psm_run("convert " + with_nan + " -o " + c).status, 0);
  EXPECT_EQ(psm::io::read_mesh(c).nonfinite_vertices, ra.nonfinite_vertices);
  r = psm_run("info " + with_nan + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["nonfinite_vertices"], 2);
  EXPECT_EQ(j["isolated_vertices"], 2);
  EXPECT_EQ(j["vertices"], nv + 2);
}

TEST(Cli, QuadsStayQuads) {
  // A quad-meshed torus (a modeller's mesh), noisy: smooth, noise and convert write its quads
  // back, not their triangles; STL, which has none, gets the triangles and a warning.
  const fs::path dir = psm::test::scratch_dir("cli_quads");
  const int nu = 24, nv = 12;
  std::string obj;
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const double u = 2 * std::numbers::pi * i / nu, v = 2 * std::numbers::pi * j / nv;
      const double r = 1 + 0.4 * std::cos(v) + 0.01 * std::sin(7.0 * i + 3.0 * j);
      obj += "v " + std::to_string(r * std::cos(u)) + " " + std::to_string(r * std::sin(u)) +
             " " + std::to_string(0.4 * std::sin(v)) + "\n";
    }
  auto at = [&](int i, int j) { return std::to_string((j % nv) * nu + (i % nu) + 1); };
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i)
      if (i == 0 && j == 0)  // one quad as two triangles: a mesh of both
        obj += "f " + at(0, 0) + " " + at(1, 0) + " " + at(1, 1) + "\nf " + at(0, 0) + " " +
               at(1, 1) + " " + at(0, 1) + "\n";
      else
        obj += "f " + at(i, j) + " " + at(i + 1, j) + " " + at(i + 1, j + 1) + " " +
               at(i, j + 1) + "\n";
  const std::string in = (dir / "in.obj").string();
  {
    std::ofstream f(in, std::ios::binary);
    f << obj;
  }
  const psm::io::MeshData a = psm::io::read_mesh(in);
  ASSERT_EQ(a.polygons.size(), std::size_t(nu * nv - 1));
  for (const char* out : {"s.obj", "s.ply", "s.off"}) {
    const std::string o = (dir / out).string();
    ASSERT_EQ(psm_run("smooth " + in + " -o " + o + " -q").status, 0) << out;
    const psm::io::MeshData b = psm::io::read_mesh(o);
    EXPECT_EQ(b.polygons.corners, a.polygons.corners) << out;
    EXPECT_EQ(b.polygons.offsets, a.polygons.offsets) << out;
    EXPECT_EQ(b.triangles, a.triangles) << out;
    EXPECT_NE(b.x, a.x) << out;  // smoothed
  }
  const std::string n = (dir / "n.ply").string(), c = (dir / "c.off").string();
  ASSERT_EQ(psm_run("noise " + in + " -o " + n + " --sigma 0.1").status, 0);
  auto r = psm_run("convert " + n + " -o " + c);
  ASSERT_EQ(r.status, 0);
  EXPECT_NE(r.err.find("(288 vertices, 289 faces, 576 triangles)"), std::string::npos) << r.err;
  EXPECT_EQ(psm::io::read_mesh(c).polygons.corners, a.polygons.corners);
  r = psm_run("convert " + in + " -o " + (dir / "t.stl").string());
  ASSERT_EQ(r.status, 0);
  EXPECT_NE(r.err.find("STL holds triangles only"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("(576 triangles)"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("no face uses"), std::string::npos) << r.err;
  // A vertex no face uses: STL cannot hold it, which convert says and counts.
  const std::string lone = (dir / "lone.obj").string();
  {
    std::ofstream f(lone, std::ios::binary);
    f << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nf 1 2 3\n";
  }
  r = psm_run("convert " + lone + " -o " + (dir / "lone.stl").string());
  ASSERT_EQ(r.status, 0);
  EXPECT_NE(r.err.find("the input's vertices that no face uses (1) are not written"),
            std::string::npos) << r.err;
  EXPECT_NE(r.err.find("(1 triangles)"), std::string::npos) << r.err;
  r = psm_run("convert " + lone + " -o " + (dir / "lone.ply").string());
  ASSERT_EQ(r.status, 0);
  EXPECT_EQ(r.err.find("no face uses"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("(4 vertices, 1 faces)"), std::string::npos) << r.err;
  // info counts the triangles psm works on, and the file's own faces.
  r = psm_run("info " + in + " --json");
  ASSERT_EQ(r.status, 0);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["faces"], 576);
  EXPECT_EQ(j["polygons"], 287);
  EXPECT_EQ(j["file_faces"], 289);
  // Its edges: those of the triangles (with each quad's diagonal, 576 + 288) and the file's
  // own (the grid's 576 and the one diagonal of the two triangles), with their mean lengths.
  EXPECT_EQ(j["edges"], 864);
  EXPECT_EQ(j["file_edges"], 577);
  auto len = [&](int p, int q) {
    return std::hypot(double(a.x[p]) - a.x[q], double(a.y[p]) - a.y[q], double(a.z[p]) - a.z[q]);
  };
  auto id = [&](int i, int k) { return (k % nv) * nu + (i % nu); };
  double grid = 0, diagonals = 0;
  for (int k = 0; k < nv; ++k)
    for (int i = 0; i < nu; ++i) {
      grid += len(id(i, k), id(i + 1, k)) + len(id(i, k), id(i, k + 1));
      diagonals += len(id(i, k), id(i + 1, k + 1));  // each quad fanned from its first corner
    }
  EXPECT_NEAR(j["file_mean_edge"].get<double>(), (grid + len(id(0, 0), id(1, 1))) / 577, 1e-12);
  EXPECT_NEAR(j["mean_edge"].get<double>(), (grid + diagonals) / 864, 1e-6);
  // A polygon that repeats a corner (a unit square written with 5 corners) has its 4 sides.
  const std::string rep = (dir / "rep.off").string();
  {
    std::ofstream f(rep, std::ios::binary);
    f << "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n5 0 1 1 2 3\n";
  }
  r = psm_run("info " + rep + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto jr = nlohmann::json::parse(r.out);
  EXPECT_EQ(jr["file_edges"], 4);
  EXPECT_DOUBLE_EQ(jr["file_mean_edge"].get<double>(), 1.0);
}

// A file whose faces disagree in winding (every third face reversed): info counts the edges,
// smooth (psm and a baseline that reads the normals) and noise say so and work on a consistent
// winding, so the positions come out as from the consistently wound file, and the faces are
// written as read. A file wound inward as a whole is consistent: nothing is said or reversed.
TEST(Cli, FacesWoundInconsistentlySmoothAsIfConsistent) {
  using psm::Index;
  const fs::path dir = psm::test::scratch_dir("cli_winding");
  psm::shapes::Soup s = psm::shapes::icosphere(3);
  psm::shapes::jitter(s, 0.02, 4);
  psm::shapes::Soup third = s, inward = s;
  for (Index f = 0; f < s.num_faces(); ++f) {
    if (f % 3 == 1) std::swap(third.tri[3 * f + 1], third.tri[3 * f + 2]);
    std::swap(inward.tri[3 * f + 1], inward.tri[3 * f + 2]);
  }
  std::map<std::string, psm::io::MeshData> got;
  const std::pair<std::string, const psm::shapes::Soup*> cases[] = {
      {"out", &s}, {"third", &third}, {"inward", &inward}};
  for (const auto& [name, soup] : cases) {
    const std::string in = (dir / (name + ".ply")).string();
    psm::io::write_mesh(in, soup->x, soup->y, soup->z, soup->tri);
    CliRun r = psm_run("info " + in + " --json");
    ASSERT_EQ(r.status, 0) << r.err;
    const Index mis = nlohmann::json::parse(r.out)["misoriented_edges"].get<Index>();
    EXPECT_EQ(mis > 0, name == "third") << name << ": " << mis;
    for (const std::string method : {"psm", "bilateral"}) {
      const std::string o = (dir / (name + "_" + method + ".ply")).string();
      r = psm_run("smooth " + in + " -o " + o + " --method " + method + " --json");
      ASSERT_EQ(r.status, 0) << r.err;
      const auto j = nlohmann::json::parse(r.out);
      EXPECT_EQ(j["misoriented_edges"].get<Index>(), mis) << name;
      EXPECT_EQ(j["reoriented_faces"].get<Index>(), name == "third" ? (s.num_faces() + 1) / 3 : 0)
          << name << " " << method;
      EXPECT_EQ(r.err.find("wound opposite ways") != std::string::npos, mis > 0) << r.err;
      got[name + " " + method] = psm::io::read_mesh(o);
      EXPECT_EQ(got[name + " " + method].triangles, soup->tri) << name;  // the file's faces
    }
    const std::string n = (dir / (name + "_n.ply")).string();
    ASSERT_EQ(psm_run("noise " + in + " -o " + n + " --sigma 0.2").status, 0);
    got[name + " noise"] = psm::io::read_mesh(n);
  }
  for (const char* what : {" psm", " bilateral", " noise"}) {
    EXPECT_EQ(got[std::string("third") + what].x, got[std::string("out") + what].x) << what;
    EXPECT_EQ(got[std::string("third") + what].z, got[std::string("out") + what].z) << what;
  }
  EXPECT_NE(got["out psm"].x, s.x);  // smoothed
}

// A ball cut along its equator into two halves that share no vertex (each seam vertex written
// twice, as a textured export does): info counts the copies, smooth warns and keeps the seam as a
// boundary, and with --weld smooths it as the ball it is: its vertices as smoothing the joined
// file moves them (to the bit, --variant paper), every copy with its partner (no crack).
TEST(Cli, WeldSmoothsAcrossSeams) {
  using psm::Index;
  const fs::path dir = psm::test::scratch_dir("cli_weld");
  psm::shapes::Soup ball = psm::shapes::icosphere(3);
  psm::shapes::jitter(ball, 0.02, 8);
  const Index n = ball.num_vertices();
  psm::shapes::Soup cut = ball;
  std::vector<Index> copy(n, Index(-1)), lower_use(n, 0), upper_use(n, 0);
  auto lower = [&](Index f) {
    const Index* c = ball.tri.data() + 3 * f;
    return ball.z[c[0]] + ball.z[c[1]] + ball.z[c[2]] < 0;
  };
  for (Index f = 0; f < ball.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) (lower(f) ? lower_use : upper_use)[ball.tri[3 * f + k]] = 1;
  for (Index f = 0; f < ball.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      Index& c = cut.tri[3 * f + k];
      if (!lower(f) || !upper_use[c]) continue;
      if (copy[c] == Index(-1)) copy[c] = cut.add(ball.x[c], ball.y[c], ball.z[c]);
      c = copy[c];
    }
  const Index copies = cut.num_vertices() - n;
  ASSERT_GT(copies, 20u);
  const std::string joined = (dir / "ball.obj").string(), halves = (dir / "halves.obj").string();
  psm::io::write_mesh(joined, ball.x, ball.y, ball.z, ball.tri);
  psm::io::write_mesh(halves, cut.x, cut.y, cut.z, cut.tri);
  CliRun r = psm_run("info " + halves + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["seam_copies"].get<Index>(), copies);
  EXPECT_EQ(nlohmann::json::parse(psm_run("info " + joined + " --json").out)["seam_copies"], 0);
  const std::string args = " --variant paper -n 3 --json";
  const std::string a = (dir / "a.obj").string(), b = (dir / "b.obj").string(),
                    c = (dir / "c.obj").string();
  r = psm_run("smooth " + halves + " -o " + a + args);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find(std::to_string(copies) + " boundary vertices lie exactly on another"),
            std::string::npos)
      << r.err;
  r = psm_run("smooth " + halves + " -o " + b + args + " --weld");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err.find("lie exactly"), std::string::npos) << r.err;
  EXPECT_TRUE(nlohmann::json::parse(r.out)["welded"].get<bool>());
  EXPECT_EQ(nlohmann::json::parse(r.out)["fixed_vertices"], 0);  // welded, the ball is closed
  ASSERT_EQ(psm_run("smooth " + joined + " -o " + c + args).status, 0);
  const psm::io::MeshData ma = psm::io::read_mesh(a), mb = psm::io::read_mesh(b),
                          mc = psm::io::read_mesh(c);
  EXPECT_EQ(mb.triangles, cut.tri);  // the file's faces
  int seam_moved_a = 0;
  for (Index i = 0; i < n; ++i) {
    EXPECT_EQ(mb.x[i], mc.x[i]) << i;
    EXPECT_EQ(mb.y[i], mc.y[i]) << i;
    EXPECT_EQ(mb.z[i], mc.z[i]) << i;
    if (copy[i] != Index(-1)) {
      EXPECT_EQ(mb.x[copy[i]], mb.x[i]) << i;
      EXPECT_EQ(mb.y[copy[i]], mb.y[i]) << i;
      EXPECT_EQ(mb.z[copy[i]], mb.z[i]) << i;
      seam_moved_a += ma.x[i] != ball.x[i] || ma.y[i] != ball.y[i] || ma.z[i] != ball.z[i];
    }
  }
  EXPECT_EQ(seam_moved_a, 0);  // without --weld the seam is a boundary, kept
  EXPECT_NE(mb.x, cut.x);
  // psm noise draws once per seam position: the seam stays closed (and --weld finds it again).
  const std::string hn = (dir / "hn.obj").string();
  ASSERT_EQ(psm_run("noise " + halves + " -o " + hn + " --sigma 0.1").status, 0);
  const psm::io::MeshData mn = psm::io::read_mesh(hn);
  for (Index i = 0; i < n; ++i)
    if (copy[i] != Index(-1)) {
      EXPECT_EQ(mn.x[copy[i]], mn.x[i]) << i;
      EXPECT_EQ(mn.y[copy[i]], mn.y[i]) << i;
      EXPECT_EQ(mn.z[copy[i]], mn.z[i]) << i;
    }
  EXPECT_NE(mn.x, cut.x);
  EXPECT_EQ(nlohmann::json::parse(psm_run("info " + hn + " --json").out)["seam_copies"]
                .get<Index>(),
            copies);
  // A PLY's normals after --weld: each copy's is its partner's (the welded surface's), not a
  // one-sided normal of its half.
  std::vector<psm::io::VertexAttribute> normals;
  for (const char* name : {"nx", "ny", "nz"}) {
    psm::io::VertexAttribute attr{name, psm::io::ScalarType::f32, {}};
    for (Index i = 0; i < cut.num_vertices(); ++i) {
      const float v = name[1] == 'x' ? cut.x[i] : name[1] == 'y' ? cut.y[i] : cut.z[i];
      const auto* bytes = reinterpret_cast<const std::byte*>(&v);
      attr.data.insert(attr.data.end(), bytes, bytes + sizeof v);
    }
    normals.push_back(attr);
  }
  const std::string hp = (dir / "halves.ply").string(), hw = (dir / "hw.ply").string();
  psm::io::write_mesh(hp, cut.x, cut.y, cut.z, cut.tri, normals);
  ASSERT_EQ(psm_run("smooth " + hp + " -o " + hw + args + " --weld").status, 0);
  const psm::io::MeshData mw = psm::io::read_mesh(hw);
  ASSERT_EQ(mw.vertex_attributes.size(), 3u);
  int seam_normals = 0;
  for (const psm::io::VertexAttribute& attr : mw.vertex_attributes) {
    const float* v = reinterpret_cast<const float*>(attr.data.data());
    for (Index i = 0; i < n; ++i)
      if (copy[i] != Index(-1)) {
        EXPECT_EQ(v[copy[i]], v[i]) << attr.name << " " << i;
        ++seam_normals;
      }
  }
  EXPECT_EQ(seam_normals, int(3 * copies));
}

// psm noise --boundary fixed leaves the boundary as it was (what psm smooth keeps by default);
// the default gives it noise too.
TEST(Cli, NoiseCanKeepTheBoundary) {
  const fs::path dir = psm::test::scratch_dir("cli_noise_boundary");
  const psm::shapes::Soup s = psm::shapes::plane(16, 0.2);
  const std::string in = (dir / "p.ply").string(), a = (dir / "a.ply").string(),
                    b = (dir / "b.ply").string();
  psm::io::write_mesh(in, s.x, s.y, s.z, s.tri);
  const psm::Mesh m = psm::shapes::mesh(s);
  psm::Index boundary = 0;
  for (const std::uint8_t f : m.vertex_flags) boundary += (f & psm::kBoundary) != 0;
  CliRun r = psm_run("noise " + in + " -o " + a + " --sigma 0.2 --boundary fixed --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["unchanged"].get<psm::Index>(), boundary);
  r = psm_run("noise " + in + " -o " + b + " --sigma 0.2 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["unchanged"].get<psm::Index>(), 0u);
  const psm::io::MeshData ma = psm::io::read_mesh(a), mb = psm::io::read_mesh(b);
  for (psm::Index i = 0; i < m.num_vertices(); ++i)
    if (m.vertex_flags[i] & psm::kBoundary) {
      EXPECT_EQ(ma.z[i], s.z[i]) << i;
      EXPECT_NE(mb.z[i], s.z[i]) << i;
    }
  EXPECT_NE(psm_run("noise " + in + " -o " + a + " --sigma 0.2 --boundary none").status, 0);
}

// A textured OBJ keeps its texture coordinates, materials and library through `smooth` and
// `convert` (only the positions move), and drops its normals (vn), which described the input.
TEST(Cli, ATexturedObjKeepsItsMapping) {
  const fs::path dir = psm::test::scratch_dir("cli_texture");
  const auto soup = psm::shapes::cube(6);
  std::string obj = "mtllib scan.mtl\n";
  for (std::size_t i = 0; i < soup.x.size(); ++i)
    obj += "v " + std::to_string(soup.x[i]) + " " + std::to_string(soup.y[i]) + " " +
           std::to_string(soup.z[i]) + "\nvt " + std::to_string(0.01 * double(i)) + " 0.5\n";
  obj += "vn 0 0 1\nusemtl skin\n";
  for (std::size_t f = 0; f < soup.tri.size() / 3; ++f) {
    if (f == soup.tri.size() / 6) obj += "usemtl bone\n";
    obj += "f";
    for (int k = 0; k < 3; ++k) {
      const std::string v = std::to_string(soup.tri[3 * f + k] + 1);
      obj += " " + v + "/" + v + "/1";
    }
    obj += "\n";
  }
  const std::string in = (dir / "in.obj").string(), out = (dir / "out.obj").string(),
                    conv = (dir / "conv.obj").string();
  {
    std::ofstream f(in, std::ios::binary);
    f << obj;
  }
  ASSERT_EQ(psm_run("noise " + in + " -o " + (dir / "n.obj").string() + " --sigma 0.3").status, 0);
  ASSERT_EQ(psm_run("smooth " + (dir / "n.obj").string() + " -o " + out + " -q").status, 0);
  ASSERT_EQ(psm_run("convert " + in + " -o " + conv).status, 0);
  const psm::io::MeshData a = psm::io::read_mesh(in), b = psm::io::read_mesh(out),
                          c = psm::io::read_mesh(conv);
  for (const psm::io::MeshData* m : {&b, &c}) {
    EXPECT_EQ(m->triangles, a.triangles);
    EXPECT_EQ(m->obj_texture.uv, a.obj_texture.uv);
    EXPECT_EQ(m->obj_texture.corner_uv, a.obj_texture.corner_uv);
    EXPECT_EQ(m->obj_texture.materials, a.obj_texture.materials);
    EXPECT_EQ(m->obj_texture.face_material, a.obj_texture.face_material);
    EXPECT_EQ(m->obj_texture.mtllib, (std::vector<std::string>{"scan.mtl"}));
  }
  EXPECT_FALSE(a.obj_texture.corner_uv.empty());
  EXPECT_NE(b.x, a.x);  // the smooth moved the vertices
  EXPECT_EQ(slurp(out).find("vn "), std::string::npos);
}

TEST(Cli, DemoRuns) {
  const CliRun r = psm_run("demo --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  // The main job does its job: PSM removes most of the noise and beats the uniform Laplacian.
  EXPECT_LT(j["psm"]["normal_error_deg"].get<double>(),
            0.3 * j["noisy"]["normal_error_deg"].get<double>());
  EXPECT_LT(j["psm"]["normal_error_deg"].get<double>(),
            j["laplacian"]["normal_error_deg"].get<double>());
  EXPECT_LT(j["psm"]["ev_rel"].get<double>(), j["laplacian"]["ev_rel"].get<double>());
  // The default of `psm smooth` (variant robust, with its normal-filtering stage on this box)
  // does better than the paper's method.
  EXPECT_LT(j["robust"]["normal_error_deg"].get<double>(),
            0.7 * j["psm"]["normal_error_deg"].get<double>());
  EXPECT_LT(j["robust"]["ev_rel"].get<double>(), j["psm"]["ev_rel"].get<double>());
  EXPECT_GT(j["robust"]["normal_iterations"].get<int>(), 0);
}

}  // namespace
