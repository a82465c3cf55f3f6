// PNG encoding with libpng's simplified API (png_image_write_to_memory, libpng >= 1.6.24): it
// reports errors through png_image::message instead of longjmp, so no setjmp is needed around
// C++ objects. The atomic write mirrors io/file_io.cpp (temporary file + rename); render does not
// link psm::io, so the dozen lines of POSIX are repeated here rather than exported from io.
#include "render/png.hpp"

#include "engine/types.hpp"

#include <fcntl.h>
#include <png.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>

namespace psm::render {
namespace {

std::string errno_text(int err) {
  return std::strerror(err);
}

}  // namespace

std::vector<std::uint8_t> encode_png(const Image& image) {
  if (image.empty())
    throw InvalidInput("encode_png: image is " + std::to_string(image.width) + "x" +
                       std::to_string(image.height) + ", expected at least 1x1");
  if (image.pixels.size() != std::size_t(image.width) * std::size_t(image.height) * 3)
    throw InvalidInput("encode_png: " + std::to_string(image.pixels.size()) +
                       " pixel bytes for a " + std::to_string(image.width) + "x" +
                       std::to_string(image.height) + " RGB image");
  png_image png;
  std::memset(&png, 0, sizeof png);
  png.version = PNG_IMAGE_VERSION;
  png.width = png_uint_32(image.width);
  png.height = png_uint_32(image.height);
  png.format = PNG_FORMAT_RGB;
  const png_int_32 stride = png_int_32(image.width) * 3;
  png_alloc_size_t size = 0;
  // First call: the exact size; second: the bytes.
  if (!png_image_write_to_memory(&png, nullptr, &size, 0, image.pixels.data(), stride, nullptr)) {
    const std::string msg = png.message;
    png_image_free(&png);
    throw IoError("encode_png: libpng: " + msg);
  }
  std::vector<std::uint8_t> bytes(size);
  if (!png_image_write_to_memory(&png, bytes.data(), &size, 0, image.pixels.data(), stride,
                                 nullptr)) {
    const std::string msg = png.message;
    png_image_free(&png);
    throw IoError("encode_png: libpng: " + msg);
  }
  bytes.resize(size);
  return bytes;
}

void write_png(const std::string& path, const Image& image) {
  const std::vector<std::uint8_t> bytes = encode_png(image);
  namespace fs = std::filesystem;
  const fs::path target(path);
  if (!target.has_filename()) throw IoError(path + ": not a file path (it names a folder)");
  static std::atomic<unsigned> counter{0};
  std::string temp;
  int fd = -1;
  // O_EXCL: never reuse another writer's temporary file; a clash tries the next name.
  for (int attempt = 0;; ++attempt) {
    std::string name(1, '.');
    name += target.filename().string();
    name += ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
    temp = (target.parent_path() / name).string();
    fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd >= 0) break;
    const int err = errno;
    if (err != EEXIST || attempt >= 100)
      throw IoError(path + ": cannot create temporary file " + temp + ": " + errno_text(err));
  }
  auto fail = [&](const std::string& what, int err) {
    if (fd >= 0) ::close(fd);
    ::unlink(temp.c_str());
    throw IoError(path + ": " + what + ": " + errno_text(err));
  };
  const std::uint8_t* p = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0) {
    const ssize_t put = ::write(fd, p, left);
    if (put < 0) {
      if (errno == EINTR) continue;
      fail("write failed", errno);
    }
    if (put == 0) fail("write failed", ENOSPC);
    p += put;
    left -= std::size_t(put);
  }
  const int rc = ::close(fd);
  fd = -1;
  if (rc != 0) fail("close failed", errno);
  if (::rename(temp.c_str(), path.c_str()) != 0)
    fail("cannot rename " + temp + " into place", errno);
}

}  // namespace psm::render
