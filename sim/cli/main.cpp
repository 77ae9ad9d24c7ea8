// affordbench: language-conditioned grasp benchmarking (3DAPNet engine + Bullet trials).
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <exception>
#include <string>

#include "affordbench/core/error.h"
#include "commands.h"

int main(int argc, char** argv) {
  // A full disk or `ulimit -f` must be an error message (write() fails with EFBIG and the writer
  // removes its temp file), not death by SIGXFSZ that leaves a partial file behind.
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{
      "AffordBench: does a language-conditioned grasp work, and does it touch the part the "
      "sentence means?\nPredicts affordance maps and 6-DoF poses with an embedded 3DAPNet "
      "engine, executes them with a floating Robotiq 2F-85 in Bullet, and reports per "
      "affordance.",
      "affordbench"};
  app.set_version_flag("--version", AFFORDBENCH_VERSION);
  app.require_subcommand(1);
  app.fallthrough(false);

  int exit_code = affordbench::kExitOk;
  affordbench::cli::AddTrialCommands(app, exit_code);
  affordbench::cli::AddObjectCommand(app, exit_code);
  affordbench::cli::AddDatasetCommands(app, exit_code);
  affordbench::cli::AddImport3dapCommand(*app.get_subcommand("dataset"), exit_code);
  affordbench::cli::AddReportCommands(app, exit_code);
  affordbench::cli::AddEngineCommands(app, exit_code);
  affordbench::cli::AddRunCommands(app, exit_code);
  affordbench::cli::AddCrosscheckCommand(app, exit_code);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // One line, like every other input error.
    std::fprintf(stderr, "affordbench: error: %s (see --help)\n", e.what());
    return affordbench::kExitBadInput;
  } catch (const affordbench::InputError& e) {
    std::fprintf(stderr, "affordbench: error: %s\n", e.what());
    return affordbench::kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "affordbench: internal error: %s\n", e.what());
    return 3;
  }
  return exit_code;
}
