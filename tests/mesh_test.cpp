#include <gtest/gtest.h>
TEST(Mesh, Placeholder) {}
