#include "shapes.hpp"

#include <benchmark/benchmark.h>

BENCHMARK_MAIN();
