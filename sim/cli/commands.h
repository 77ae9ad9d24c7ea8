// Each `affordbench` subcommand lives in its own cli/cmd_*.cpp and registers itself here.
// A command's callback sets `exit_code`; library errors (InputError) propagate to main(),
// which prints one message and exits 2.
#pragma once

namespace CLI {
class App;
}

namespace affordbench::cli {

void AddTrialCommands(CLI::App& app, int& exit_code);    // trial, bench-trial

}  // namespace affordbench::cli
