#pragma once
// The generators live in the engine (psm demo uses them too); tests and benchmarks include this.
#include "engine/shapes.hpp"
