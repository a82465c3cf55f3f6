// The psm program under bad input and bad luck (issue 5), run as a child process:
//  - the bad-geometry matrix through `psm smooth` for every method: a finite mesh with the same
//    faces, or one clear `psm: error:` line (status 1 or 2); never a signal, status 3 or a hang;
//  - NaN / Inf / overflowing coordinates and headers declaring ~4e9 or ~10 GB worth of elements:
//    fast, clear errors, with the child's peak memory measured (wait4 ru_maxrss);
//  - nothing lost: kill -9 in the middle of writing leaves the old output or none, never a
//    partial one; the input is never touched, also when the output names it (only with
//    --overwrite-input, on every writing subcommand); a full disk (64 kB tmpfs) and unwritable
//    folders (read-only bind mount, a parent that is a file) give one clear error and leave no
//    temporary file.
#include "robustness_cases.hpp"

#include "engine/mesh.hpp"
#include "io/mesh_io.hpp"
#include "test_support.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace {

namespace fs = std::filesystem;
using psm::Index;
using psm::Real;
using psm::shapes::Soup;

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void spit(const fs::path& p, const std::string& s) {
  std::ofstream f(p, std::ios::binary);
  f << s;
}

std::string binary() {
  const char* env = std::getenv("PSM_BINARY");
  return env ? env : PSM_BINARY_PATH;
}

struct ChildRun {
  int status = -1;     ///< exit status, or -1 when killed by a signal
  int signal = 0;      ///< the signal that ended it, or 0
  std::string out, err;
  long maxrss_kb = 0;  ///< the child's peak resident set
  double seconds = 0;
};

// A started `psm ARGS` with stdout/stderr in files.
class Child {
public:
  explicit Child(const std::vector<std::string>& args) {
    static int counter = 0;
    const fs::path dir = fs::temp_directory_path();
    const std::string tag = std::to_string(::getpid()) + "_" + std::to_string(counter++);
    out_ = dir / ("psm_robust_out_" + tag);
    err_ = dir / ("psm_robust_err_" + tag);
    std::vector<std::string> argv_s = {binary()};
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 2, err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    start_ = std::chrono::steady_clock::now();
    const int rc = posix_spawn(&pid_, argv[0], &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    EXPECT_EQ(rc, 0) << "cannot start " << argv[0];
    if (rc != 0) pid_ = -1;
  }
  ~Child() {
    if (pid_ > 0) wait();
  }
  pid_t pid() const { return pid_; }
  /// The caller reaped the child itself (waitpid): nothing left to wait for.
  void forget() {
    pid_ = -1;
    fs::remove(out_);
    fs::remove(err_);
  }
  void kill9() {
    if (pid_ > 0) ::kill(pid_, SIGKILL);
  }
  ChildRun wait() {
    ChildRun r;
    if (pid_ <= 0) return r;
    int st = 0;
    struct rusage ru {};
    while (::wait4(pid_, &st, 0, &ru) < 0 && errno == EINTR) {
    }
    pid_ = -1;
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    r.signal = WIFSIGNALED(st) ? WTERMSIG(st) : 0;
    r.maxrss_kb = ru.ru_maxrss;
    r.out = slurp(out_);
    r.err = slurp(err_);
    fs::remove(out_);
    fs::remove(err_);
    return r;
  }

private:
  pid_t pid_ = -1;
  fs::path out_, err_;
  std::chrono::steady_clock::time_point start_;
};

ChildRun psm_run(const std::vector<std::string>& args) { return Child(args).wait(); }

std::string describe(const ChildRun& r) {
  return "status " + std::to_string(r.status) + " signal " + std::to_string(r.signal) +
         "\nstderr: " + r.err;
}

// The lines of stderr that are not warnings.
std::vector<std::string> error_lines(const std::string& err) {
  std::vector<std::string> lines;
  std::istringstream in(err);
  for (std::string l; std::getline(in, l);)
    if (l.rfind("psm: warning: ", 0) != 0 && !l.empty()) lines.push_back(l);
  return lines;
}

// A failed run must be one clear line: `psm: error: ` + the path it is about, status 1 or 2.
void expect_clear_error(const ChildRun& r, const std::string& path, const std::string& what) {
  EXPECT_EQ(r.signal, 0) << what << ": " << describe(r);
  EXPECT_TRUE(r.status == 1 || r.status == 2) << what << ": " << describe(r);
  const auto lines = error_lines(r.err);
  ASSERT_EQ(lines.size(), 1u) << what << ": " << describe(r);
  EXPECT_EQ(lines[0].rfind("psm: error: ", 0), 0u) << what << ": " << lines[0];
  EXPECT_NE(lines[0].find(fs::path(path).filename().string()), std::string::npos)
      << what << ": the error does not name the file: " << lines[0];
}

std::vector<fs::path> temp_files(const fs::path& dir) {
  std::vector<fs::path> t;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().filename().string().find(".tmp.") != std::string::npos) t.push_back(e.path());
  return t;
}

// ---- bad geometry through psm smooth -----------------------------------------------------

TEST(RobustCli, BadGeometryMatrixEveryMethod) {
  const fs::path dir = psm::test::scratch_dir("robust_cli_matrix");
  const char* methods[] = {"psm", "laplacian", "taubin", "hc", "bilateral", "nim", "mcf"};
  int smoothed = 0, refused = 0;
  for (const auto& [name, soup] : psm::robust::bad_geometry_cases()) {
    const std::string in = (dir / (name + ".ply")).string();
    psm::io::write_mesh(in, soup.x, soup.y, soup.z, soup.tri);
    const psm::io::MeshData before = psm::io::read_mesh(in);
    const std::string in_bytes = slurp(in);
    for (const char* m : methods) {
      const std::string what = name + " / " + m;
      const std::string out = (dir / (name + "_" + m + ".ply")).string();
      const ChildRun r = psm_run({"smooth", in, "-o", out, "--method", m, "-n", "2", "-q"});
      ASSERT_EQ(r.signal, 0) << what << ": " << describe(r);
      ASSERT_LT(r.seconds, 60.0) << what;
      if (r.status == 0) {
        ++smoothed;
        const psm::io::MeshData got = psm::io::read_mesh(out);  // finite by the reader's check
        EXPECT_EQ(got.x.size(), before.x.size()) << what;
        EXPECT_EQ(got.triangles, before.triangles) << what;
        for (std::size_t i = 0; i < got.x.size(); ++i)
          ASSERT_TRUE(std::isfinite(got.x[i]) && std::isfinite(got.y[i]) &&
                      std::isfinite(got.z[i]))
              << what << ": vertex " << i;
      } else {  // no method refuses a mesh for its geometry
        ++refused;
        ADD_FAILURE() << what << ": refused: " << describe(r);
        expect_clear_error(r, in, what);
        EXPECT_FALSE(fs::exists(out)) << what << ": an output was written after an error";
      }
      EXPECT_EQ(slurp(in), in_bytes) << what << ": the input changed";
    }
  }
  std::printf("bad-geometry matrix: %d runs smoothed, %d refused with a clear error\n", smoothed,
              refused);
  EXPECT_GT(smoothed, 0);
}

TEST(RobustCli, NonFiniteCoordinatesAreAClearError) {
  const fs::path dir = psm::test::scratch_dir("robust_cli_nan");
  std::vector<std::pair<std::string, std::string>> files = {
      {"nan.off", "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n"},
      {"inf.obj", "v 0 0 0\nv 1 inf 0\nv 0 1 0\nf 1 2 3\n"},
      {"overflow.obj", "v 0 0 0\nv 1 0 1e39\nv 0 1 0\nf 1 2 3\n"},
      {"ninf.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                   "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                   "end_header\n0 0 0\n1 0 0\n0 -inf 0\n3 0 1 2\n"},
      {"nan.stl", "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                  "vertex 0 NaN 0\nendloop\nendfacet\nendsolid s\n"}};
  {  // binary PLY with a NaN bit pattern
    std::string b = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                    "property float y\nproperty float z\nelement face 1\n"
                    "property list uchar int vertex_indices\nend_header\n";
    const float v[9] = {0, 0, 0, 1, 0, std::nanf(""), 0, 1, 0};
    b.append(reinterpret_cast<const char*>(v), sizeof v);
    const unsigned char f[13] = {3, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0};
    b.append(reinterpret_cast<const char*>(f), sizeof f);
    files.emplace_back("nan_binary.ply", b);
  }
  for (const auto& [name, text] : files) {
    const std::string in = (dir / name).string(), out = (dir / ("out_" + name)).string();
    spit(in, text);
    const ChildRun r = psm_run({"smooth", in, "-o", out, "-q"});
    expect_clear_error(r, in, name);
    EXPECT_EQ(r.status, 2) << name;
    EXPECT_NE(r.err.find("non-finite"), std::string::npos) << name << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << name;
  }
}

// ---- headers that declare far more than the file holds ----------------------------------

TEST(RobustCli, HugeDeclaredCountsFailFastWithoutAllocating) {
  const fs::path dir = psm::test::scratch_dir("robust_cli_huge");
  const Soup s = psm::shapes::icosphere(1);
  const std::string small = (dir / "small.ply").string();
  psm::io::write_mesh(small, s.x, s.y, s.z, s.tri);
  const ChildRun base = psm_run({"info", small});
  ASSERT_EQ(base.status, 0) << describe(base);
  for (const auto& [name, bytes] : psm::robust::huge_header_files()) {
    const std::string in = (dir / name).string();
    spit(in, bytes);
    ASSERT_LT(fs::file_size(in), 2048u);
    for (const char* cmd : {"info", "smooth"}) {
      std::vector<std::string> args = {cmd, in};
      if (std::string(cmd) == "smooth") args.insert(args.end(), {"-o", (dir / "o.ply").string()});
      const ChildRun r = psm_run(args);
      const std::string what = name + " / " + cmd;
      expect_clear_error(r, in, what);
      EXPECT_LT(r.seconds, 5.0) << what << ": not a fast failure";
      // Peak memory: within a few MB of reading a 42-vertex mesh.
      EXPECT_LT(r.maxrss_kb, base.maxrss_kb + 4096)
          << what << ": peak RSS " << r.maxrss_kb << " kB against " << base.maxrss_kb
          << " kB for a small valid file";
    }
  }
}

// ---- nothing lost --------------------------------------------------------------------------

// A 1M-vertex grid written as binary PLY (the input of the kill tests; its ASCII output is 70 MB
// and takes about half a second to write).
const fs::path& big_input() {
  // One folder per process: ctest -j runs the kill tests in parallel processes, and a shared
  // folder would be re-created under a running child's input. Removed when the process exits.
  struct Input {
    fs::path dir, file;
    Input() : dir(psm::test::scratch_dir("robust_cli_big_" + std::to_string(::getpid()))) {
      const Soup s = psm::shapes::plane(1000);  // 1001^2 = 1,002,001 vertices, 2M faces
      file = dir / "big.ply";
      psm::io::write_mesh(file.string(), s.x, s.y, s.z, s.tri);
    }
    ~Input() {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
  };
  static const Input input;
  return input.file;
}

// Where a kill -9 landed.
enum class Kill {
  mid_write,    ///< while the temporary output existed
  outside,      ///< before the write began or after the rename
  too_late,     ///< the child had already finished (a fast machine): nothing was killed
};

// Starts `args`, waits until the temporary output beside `out` has at least `min_bytes` (or
// `delay` seconds when min_bytes is 0), then sends SIGKILL.
Kill kill_during_write(const std::vector<std::string>& args, const fs::path& out, double delay,
                       std::uintmax_t min_bytes) {
  Child c(args);
  const auto t0 = std::chrono::steady_clock::now();
  bool mid_write = false;
  for (;;) {
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::uintmax_t size = 0;
    bool have_temp = false;
    for (const auto& p : temp_files(out.parent_path())) {
      std::error_code ec;
      const auto n = fs::file_size(p, ec);
      if (!ec) size = std::max(size, n), have_temp = true;
    }
    if ((min_bytes > 0 && size >= min_bytes) || (min_bytes == 0 && t >= delay) || t > 60) {
      mid_write = have_temp;
      break;
    }
    int st = 0;
    if (::waitpid(c.pid(), &st, WNOHANG) == c.pid()) {  // finished before we struck
      c.forget();
      EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << "child status " << st;
      return Kill::too_late;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  c.kill9();
  const ChildRun r = c.wait();
  // The child may have exited on its own between the last poll and the signal.
  if (r.signal != SIGKILL) {
    EXPECT_EQ(r.status, 0) << describe(r);
    return Kill::too_late;
  }
  return mid_write ? Kill::mid_write : Kill::outside;
}

// A short, readable account of how two byte strings differ (never the 70 MB themselves).
std::string differ(const std::string& got, const std::string& want) {
  std::size_t i = 0;
  while (i < got.size() && i < want.size() && got[i] == want[i]) ++i;
  return std::to_string(got.size()) + " bytes against " + std::to_string(want.size()) +
         ", first difference at byte " + std::to_string(i);
}

TEST(RobustCli, KillDuringWriteLeavesOldFileOrNone) {
  const fs::path in = big_input();
  const fs::path dir = psm::test::scratch_dir("robust_cli_kill");
  const std::string in_bytes = slurp(in);
  const fs::path out = dir / "out.ply";
  auto clean = [&] {
    fs::remove(out);
    for (const auto& t : temp_files(dir)) fs::remove(t);
  };
  auto args_for = [&](const std::string& cmd) {
    std::vector<std::string> args = {cmd, in.string(), "-o", out.string(), "--ascii"};
    if (cmd == "smooth") args.insert(args.end(), {"--method", "laplacian", "-n", "1", "-q"});
    return args;
  };
  // The complete outputs and how long an uninterrupted run takes on this machine now, so the
  // timed kills below land inside the run whatever the machine's speed.
  std::map<std::string, std::string> full;
  std::map<std::string, double> seconds;
  for (const std::string cmd : {"convert", "smooth"}) {
    clean();
    const ChildRun r = psm_run(args_for(cmd));
    ASSERT_EQ(r.status, 0) << describe(r);
    full[cmd] = slurp(out);
    seconds[cmd] = r.seconds;
    ASSERT_GT(full[cmd].size(), 40u << 20) << cmd << ": output too small for the kill tests";
  }
  struct Attempt {
    const char* cmd;
    bool old_file;
    double at;                ///< kill at this fraction of the uninterrupted run time, or
    std::uintmax_t min_bytes; ///< when the temporary output has reached this size
  };
  // Kills when the temporary output has reached a size (certainly mid-write), and at fractions of
  // the run time (wherever the child is then: reading, smoothing or writing).
  const Attempt attempts[] = {{"convert", false, 0, 1 << 20}, {"convert", true, 0, 24 << 20},
                              {"convert", true, 0.3, 0},      {"convert", true, 0.7, 0},
                              {"smooth", false, 0, 4 << 20},  {"smooth", true, 0, 40 << 20},
                              {"smooth", true, 0.5, 0}};
  int mid_writes = 0, sized = 0;
  for (const Attempt& a : attempts) {
    const std::string old = "old output, must survive\n";
    const std::string what = std::string(a.cmd) + (a.old_file ? " over an old file" : "") +
                             " killed at " + std::to_string(a.at) + " of the run / " +
                             std::to_string(a.min_bytes) + " bytes";
    // A size-triggered kill can miss when the machine writes faster than the test polls; it is
    // retried, and every one must land mid-write at least once.
    const int tries = a.min_bytes > 0 ? 4 : 1;
    bool landed = false;
    for (int k = 0; k < tries && !landed; ++k) {
      clean();
      if (a.old_file) spit(out, old);
      const Kill kill = kill_during_write(args_for(a.cmd), out, a.at * seconds[a.cmd], a.min_bytes);
      landed = kill == Kill::mid_write;
      mid_writes += landed;
      // Whatever the moment: the output is the old file (or none), or the complete new one.
      if (fs::exists(out)) {
        const std::string got = slurp(out);
        if (got != old || !a.old_file) {
          EXPECT_TRUE(got == full[a.cmd])
              << what << ": partial output, " << differ(got, full[a.cmd]);
        }
      } else {
        EXPECT_FALSE(a.old_file) << what << ": the old output was removed";
      }
      if (kill == Kill::too_late) {
        EXPECT_TRUE(slurp(out) == full[a.cmd]) << what;
      }
      // What a kill -9 can leave is the hidden temporary file (nothing can remove it), never a
      // partial file under the output's name.
      for (const auto& t : temp_files(dir))
        EXPECT_EQ(t.filename().string().rfind(".out.ply.tmp.", 0), 0u) << t;
      EXPECT_TRUE(slurp(in) == in_bytes) << what << ": the input changed";
    }
    if (a.min_bytes > 0) {
      ++sized;
      EXPECT_TRUE(landed) << what << ": no kill landed in the middle of the write in " << tries
                          << " tries";
    }
  }
  std::printf("kill -9: %d kills landed in the middle of a write (%d size-triggered attempts)\n",
              mid_writes, sized);
}

TEST(RobustCli, KillDuringOverwriteInputKeepsTheOldOrTheNewInput) {
  const fs::path dir = psm::test::scratch_dir("robust_cli_kill_inplace");
  const fs::path in = dir / "big.ply";
  std::string converted;  // what an uninterrupted in-place convert leaves
  {
    fs::copy_file(big_input(), in, fs::copy_options::overwrite_existing);
    const ChildRun r =
        psm_run({"convert", in.string(), "-o", in.string(), "--overwrite-input", "--ascii"});
    ASSERT_EQ(r.status, 0) << describe(r);
    converted = slurp(in);
  }
  bool landed = false;
  for (int k = 0; k < 4 && !landed; ++k) {
    fs::copy_file(big_input(), in, fs::copy_options::overwrite_existing);
    const std::string old = slurp(in);
    const Kill kill = kill_during_write(
        {"convert", in.string(), "-o", in.string(), "--overwrite-input", "--ascii"}, in, 0,
        4 << 20);
    landed = kill == Kill::mid_write;
    const std::string now = slurp(in);
    // A kill can land between the last look at the temporary file and the rename, so the
    // complete new file is as good as the old one; anything else is damage.
    EXPECT_TRUE(now == old || now == converted)
        << "the input is neither the old nor the new file: " << differ(now, converted);
  }
  EXPECT_TRUE(landed) << "no kill landed in the middle of the write in 4 tries";
}

TEST(RobustCli, OutputEqualToInputNeedsOverwriteInputOnEveryWritingCommand) {
  const fs::path dir = psm::test::scratch_dir("robust_cli_inplace");
  Soup s = psm::shapes::icosphere(2);
  psm::shapes::jitter(s, 0.02);
  const fs::path in = dir / "mesh.ply";
  psm::io::write_mesh(in.string(), s.x, s.y, s.z, s.tri);
  fs::create_symlink(in, dir / "link.ply");
  fs::create_hard_link(in, dir / "hard.ply");
  fs::create_directories(dir / "sub");
  const std::string original = slurp(in);
  const std::vector<std::string> same_file = {
      in.string(), (dir / "sub" / ".." / "mesh.ply").string(), (dir / "link.ply").string(),
      (dir / "hard.ply").string()};
  for (const char* cmd : {"smooth", "noise", "convert"}) {
    const ChildRun help = psm_run({cmd, "--help"});
    EXPECT_NE(help.out.find("--overwrite-input"), std::string::npos) << cmd << " has no flag";
    for (const std::string& out : same_file) {
      const ChildRun r = psm_run({cmd, in.string(), "-o", out});
      EXPECT_EQ(r.status, 1) << cmd << " -o " << out << ": " << describe(r);
      EXPECT_NE(r.err.find("--overwrite-input"), std::string::npos) << r.err;
      EXPECT_EQ(slurp(in), original) << cmd << " -o " << out << " changed the input";
    }
  }
  // With the flag the input is replaced, completely and readably; a failing run with the flag
  // (a bad parameter) leaves it as it was.
  ChildRun r = psm_run({"smooth", in.string(), "-o", in.string(), "--overwrite-input", "--tau-rel",
                   "-1", "-q"});
  EXPECT_EQ(r.status, 1) << describe(r);
  EXPECT_EQ(slurp(in), original);
  r = psm_run({"smooth", in.string(), "-o", in.string(), "--overwrite-input", "-q"});
  ASSERT_EQ(r.status, 0) << describe(r);
  EXPECT_NE(slurp(in), original);
  EXPECT_EQ(psm::io::read_mesh(in.string()).x.size(), s.x.size());
  // Through the symbolic link: the input is replaced (by its ASCII form) and the link stays.
  r = psm_run({"convert", in.string(), "-o", (dir / "link.ply").string(), "--overwrite-input",
               "--ascii"});
  ASSERT_EQ(r.status, 0) << describe(r);
  EXPECT_TRUE(fs::is_symlink(dir / "link.ply"));
  EXPECT_EQ(slurp(in).rfind("ply\nformat ascii 1.0\n", 0), 0u);
  EXPECT_TRUE(temp_files(dir).empty());
}

// Mounts a 64 kB tmpfs (root only); skips the calling test when that is not permitted.
struct TinyDisk {
  fs::path dir;
  bool mounted = false;
  explicit TinyDisk(const fs::path& d) : dir(d) {
    fs::create_directories(dir);
    mounted = ::mount("tmpfs", dir.c_str(), "tmpfs", 0, "size=64k") == 0;
  }
  ~TinyDisk() {
    if (mounted) ::umount2(dir.c_str(), MNT_DETACH);
  }
};

TEST(RobustCli, FullDiskIsAClearErrorAndLeavesNoTemporaryFile) {
  const fs::path dir = psm::test::scratch_dir("robust_cli_full");
  TinyDisk disk(dir / "disk");
  if (!disk.mounted)
    GTEST_SKIP() << "cannot mount a tmpfs here (" << std::strerror(errno)
                 << "; needs root): full-disk test skipped";
  const Soup s = psm::shapes::cube(20);  // about 100 kB as ASCII PLY: more than the disk holds
  const fs::path in = dir / "in.ply";
  psm::io::write_mesh(in.string(), s.x, s.y, s.z, s.tri);
  const std::string old = "an old small file\n";
  spit(disk.dir / "kept.ply", old);
  const std::vector<std::vector<std::string>> runs = {
      {"convert", in.string(), "-o", (disk.dir / "new.ply").string(), "--ascii"},
      {"convert", in.string(), "-o", (disk.dir / "kept.ply").string(), "--ascii"},
      {"smooth", in.string(), "-o", (disk.dir / "kept.ply").string(), "--ascii", "-q"},
      {"noise", in.string(), "-o", (disk.dir / "new.obj").string()}};
  for (const auto& args : runs) {
    const ChildRun r = psm_run(args);
    const std::string what = args[0] + " -> " + args[3];
    expect_clear_error(r, args[3], what);
    EXPECT_EQ(r.status, 2) << what;
    EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << what << ": " << r.err;
    EXPECT_TRUE(temp_files(disk.dir).empty()) << what << ": a temporary file was left";
    EXPECT_FALSE(fs::exists(disk.dir / "new.ply")) << what;
    EXPECT_FALSE(fs::exists(disk.dir / "new.obj")) << what;
    EXPECT_EQ(slurp(disk.dir / "kept.ply"), old) << what << ": the old file was damaged";
  }
  // The library says the same (IoError naming the path).
  try {
    psm::io::write_mesh((disk.dir / "lib.ply").string(), s.x, s.y, s.z, s.tri,
                        {}, psm::io::WriteOptions{true, {}});
    ADD_FAILURE() << "write_mesh succeeded on a full disk";
  } catch (const psm::IoError& e) {
    EXPECT_NE(std::string(e.what()).find("lib.ply"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(temp_files(disk.dir).empty());
}

TEST(RobustCli, UnwritableFoldersAreAClearError) {
  const fs::path dir = psm::test::scratch_dir("robust_cli_ro");
  const Soup s = psm::shapes::cube(3);
  const fs::path in = dir / "in.ply";
  psm::io::write_mesh(in.string(), s.x, s.y, s.z, s.tri);
  spit(dir / "file", "a regular file\n");
  std::vector<fs::path> targets = {dir / "file" / "out.ply", dir / "missing" / "out.ply"};

  // A read-only bind mount: as root, permission bits would not stop the write.
  fs::create_directories(dir / "rw");
  fs::create_directories(dir / "ro");
  spit(dir / "rw" / "kept.ply", "old\n");
  bool ro = ::mount((dir / "rw").c_str(), (dir / "ro").c_str(), nullptr, MS_BIND, nullptr) == 0;
  if (ro &&
      ::mount(nullptr, (dir / "ro").c_str(), nullptr, MS_REMOUNT | MS_BIND | MS_RDONLY, nullptr) != 0) {
    ::umount2((dir / "ro").c_str(), MNT_DETACH);
    ro = false;
  }
  if (ro) {
    targets.push_back(dir / "ro" / "out.ply");
    targets.push_back(dir / "ro" / "kept.ply");
  } else {
    ::chmod((dir / "ro").c_str(), 0555);  // stops a non-root user
    if (::geteuid() != 0) targets.push_back(dir / "ro" / "out.ply");
    std::printf("note: no read-only bind mount (%s); tested %s\n", std::strerror(errno),
                ::geteuid() != 0 ? "a 0555 folder instead" : "only file-parent and missing folders");
  }
  for (const fs::path& t : targets)
    for (const char* cmd : {"convert", "smooth"}) {
      std::vector<std::string> args = {cmd, in.string(), "-o", t.string()};
      const ChildRun r = psm_run(args);
      const std::string what = std::string(cmd) + " -> " + t.string();
      expect_clear_error(r, t.string(), what);
      EXPECT_EQ(r.status, 2) << what;
      EXPECT_TRUE(temp_files(t.parent_path()).empty()) << what;
    }
  if (ro) {
    EXPECT_EQ(slurp(dir / "rw" / "kept.ply"), "old\n");
    EXPECT_FALSE(fs::exists(dir / "rw" / "out.ply"));
    ::umount2((dir / "ro").c_str(), MNT_DETACH);
  }
}

}  // namespace
