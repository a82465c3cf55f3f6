#include <CLI/CLI.hpp>

int main(int argc, char** argv) {
  CLI::App app{"psm: probabilistic mesh smoothing"};
  CLI11_PARSE(app, argc, argv);
  return 0;
}
