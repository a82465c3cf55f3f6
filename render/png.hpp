#pragma once
// PNG output through libpng (8-bit RGB, no interlacing), written atomically like psm::io.

#include "render/image.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace psm::render {

/// The PNG file bytes of `image` (libpng's simplified write API, default zlib compression).
/// \throws InvalidInput if the image is empty or its pixel buffer does not match its size;
///         IoError if libpng fails (the message is libpng's).
std::vector<std::uint8_t> encode_png(const Image& image);

/// Writes `image` to `path` atomically (io::write_file): the bytes go to a temporary file in the
/// same folder, which is renamed over `path` only when complete. On failure the temporary file is
/// removed and an existing file at `path` is left as it was; a read-only one is not replaced.
/// \throws InvalidInput as encode_png; IoError naming the path and strerror when the folder is
///         not writable, the disk is full, the rename fails or `path` is read-only.
void write_png(const std::string& path, const Image& image);

}  // namespace psm::render
