// affordbench: language-conditioned grasp benchmarking (3DAPNet engine + Bullet trials).
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

#include "affordbench/core/error.h"
#include "commands.h"

namespace {

// The engine's floating point depends on the matrix-product kernels OpenBLAS picks for the
// processor (Haswell on AMD Zen, SkylakeX on Intel AVX-512 parts: different bits, different
// trials; docs/reproducibility.md). Commands that run the engine pin them to one documented
// set, Haswell (AVX2 + FMA), and LibTorch's own kernels to avx2, on every processor that has
// AVX2 and FMA. OpenBLAS reads its choice before main, so the process re-executes itself once
// with it in the environment (about a second of start-up). A choice already in the
// environment is kept; AFFORDBENCH_KERNELS=native leaves both to the processor.
void PinEngineKernels(int argc, char** argv) {
  if (argc < 2) return;
  static const char* const kEngineCommands[] = {"run", "bench", "detect", "evaluate", "train"};
  bool engine_command = false;
  for (const char* command : kEngineCommands) {
    engine_command = engine_command || std::strcmp(argv[1], command) == 0;
  }
  const char* choice = std::getenv("AFFORDBENCH_KERNELS");
  if (!engine_command || std::getenv("OPENBLAS_CORETYPE") ||
      (choice && std::strcmp(choice, "native") == 0)) {
    return;
  }
  if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) return;
  setenv("OPENBLAS_CORETYPE", "Haswell", 1);
  setenv("ATEN_CPU_CAPABILITY", "avx2", 0);
  execv("/proc/self/exe", argv);
  std::fprintf(stderr,
               "affordbench: warning: could not re-execute with pinned kernels (%s); the "
               "engine's results may differ from another processor's\n",
               std::strerror(errno));
}

}  // namespace

int main(int argc, char** argv) {
  PinEngineKernels(argc, argv);
  // A full disk or `ulimit -f` must be an error message (write() fails with EFBIG and the writer
  // removes its temp file), not death by SIGXFSZ that leaves a partial file behind.
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{
      "AffordBench: does a language-conditioned grasp work, and does it touch the part the "
      "sentence means?\nPredicts affordance maps and 6-DoF poses with an embedded 3DAPNet "
      "engine, executes them with a floating Robotiq 2F-85 in Bullet, and reports per "
      "affordance.",
      "affordbench"};
  app.set_version_flag("--version", std::string(AFFORDBENCH_VERSION) +
                                        (affordbench::cli::MpiBuilt() ? " (MPI)" : " (no MPI)"));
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
  affordbench::cli::AddMergeCommand(app, exit_code);
  affordbench::cli::AddViewCommand(app, exit_code);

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
