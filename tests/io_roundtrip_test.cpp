#include "io/mesh_io.hpp"

#include <gtest/gtest.h>

TEST(Io, FormatFromPath) {
  EXPECT_EQ(psm::io::format_from_path("a/b.PLY"), psm::io::Format::ply_binary);
  EXPECT_THROW(psm::io::format_from_path("a.xyz"), psm::IoError);
}
