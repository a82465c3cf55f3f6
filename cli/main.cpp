// psm: the command-line program. Parses arguments (CLI11), runs one subcommand, and turns every
// failure into one `psm: error: ...` line on stderr with a non-zero exit status:
// 1 for bad input or arguments, 2 for I/O errors, 3 for anything unexpected.
#include "cli/common.hpp"

#include <exception>
#include <new>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"psm: feature-preserving probabilistic mesh smoothing (El Ouafdi et al. 2008)"};
  app.require_subcommand(1);
  psm::cli::add_smooth(app);
  psm::cli::add_noise(app);
  psm::cli::add_eval(app);
  psm::cli::add_render(app);
  psm::cli::add_info(app);
  psm::cli::add_convert(app);
  psm::cli::add_demo(app);
  app.set_version_flag("--version", std::string("psm ") + PSM_VERSION);
  psm::io::remove_partial_outputs_on_signals();  // Ctrl-C during a write leaves no temp file
  // CLI11 answers an unknown first word with "A subcommand is required".
  std::string names;
  bool known = false;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    names += (names.empty() ? "" : ", ") + sub->get_name();
    known = known || (argc > 1 && sub->check_name(argv[1]));
  }
  if (argc > 1 && argv[1][0] != '-' && !known) {
    std::cerr << "psm: error: unknown subcommand '" << argv[1] << "' (expected one of " << names
              << "; run psm --help)\n";
    return 1;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "psm: error: " << e.what() << " (run psm --help)\n";
    return 1;
  } catch (const psm::InvalidInput& e) {
    std::cerr << "psm: error: " << e.what() << "\n";
    return 1;
  } catch (const psm::IoError& e) {
    std::cerr << "psm: error: " << e.what() << "\n";
    return 2;
  } catch (const std::bad_alloc&) {
    std::cerr << "psm: error: out of memory (the input, or the work its options ask for, needs "
                 "more than this machine or its limits allow)\n";
    return 3;
  } catch (const std::exception& e) {
    std::cerr << "psm: error: " << e.what() << "\n";
    return 3;
  }
  return 0;
}
