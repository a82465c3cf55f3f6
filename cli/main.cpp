// psm: the command-line program. Parses arguments (CLI11), runs one subcommand, and turns every
// failure into one `psm: error: ...` line on stderr with a non-zero exit status:
// 1 for bad input or arguments, 2 for I/O errors, 3 for anything unexpected.
#include "cli/common.hpp"

#include <exception>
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
  psm::io::remove_partial_outputs_on_signals();  // Ctrl-C during a write leaves no temp file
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
  } catch (const std::exception& e) {
    std::cerr << "psm: error: " << e.what() << "\n";
    return 3;
  }
  return 0;
}
