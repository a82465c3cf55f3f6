// PNG encoding with libpng's simplified API (png_image_write_to_memory, libpng >= 1.6.24): it
// reports errors through png_image::message instead of longjmp, so no setjmp is needed around
// C++ objects. The file is written by io::write_file, as every output of psm (temporary file +
// rename, read-only files kept, the temporary file removed on failure or a signal).
#include "render/png.hpp"

#include "engine/types.hpp"
#include "io/mesh_io.hpp"

#include <png.h>

#include <cstddef>
#include <cstring>
#include <memory>

namespace psm::render {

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
  // Compressed once into a buffer of libpng's bound (left uninitialised: for a large image it
  // is as large as the pixels); asking for the exact size first would compress twice.
  png_alloc_size_t size = PNG_IMAGE_PNG_SIZE_MAX(png);
  std::unique_ptr<std::uint8_t[]> buffer(new std::uint8_t[size]);
  if (png_image_write_to_memory(&png, buffer.get(), &size, 0, image.pixels.data(), stride,
                                nullptr))
    return std::vector<std::uint8_t>(buffer.get(), buffer.get() + size);
  buffer.reset();
  std::memset(&png, 0, sizeof png);
  png.version = PNG_IMAGE_VERSION;
  png.width = png_uint_32(image.width);
  png.height = png_uint_32(image.height);
  png.format = PNG_FORMAT_RGB;
  size = 0;
  // The bound did not hold (it should): the exact size, then the bytes.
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
  io::write_file(path, Span<const std::byte>(reinterpret_cast<const std::byte*>(bytes.data()),
                                             bytes.size()));
}

}  // namespace psm::render
