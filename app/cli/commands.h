#pragma once
// The `palpation` subcommands. Each takes the arguments after its name, writes results to
// `out` (machine-readable where the command says so) and one-line errors to `err`, and
// returns the process exit code (0 success, 2 bad input/usage, 1 runtime failure).

#include <pipeline/command_line.h>

#include <iosfwd>
#include <string>
#include <vector>

namespace palpation::cli {

using CommandArgs = std::vector<std::string>;
// Every subcommand parses its options with the parser the workstation uses too.
using pipeline::Args;
using pipeline::OptionSpec;
using pipeline::usage;

int run_simulate(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_calibrate(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_track(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_analyze(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_live(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_surface(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_record(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_replay(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_import(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_export(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_info(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_devices(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_force_calibrate(const CommandArgs& args, std::ostream& out, std::ostream& err);
int run_time_calibrate(const CommandArgs& args, std::ostream& out, std::ostream& err);

// Dispatches argv[1] to a subcommand; prints the overview for no arguments or --help.
int run_main(const CommandArgs& argv_after_program, std::ostream& out, std::ostream& err);

}  // namespace palpation::cli
