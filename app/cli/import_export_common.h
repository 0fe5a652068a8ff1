#pragma once
// Helpers shared by `palpation import`, `export` and `simulate`: the --out checks, and building a
// session in DIR.partial-XXXXXX beside DIR that is renamed into place only when complete.

#include <core/numbers.h>
#include <core/result.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace palpation::cli::io {

// Numbers: core/numbers.h (parse_double, parse_uint64, format_round_trip).

// --out DIR: must not be a file and, if it is a folder, must be empty. "dir/" -> "dir".
Result<std::filesystem::path> check_new_out_dir(const std::string& out);

// mkdtemp of DIR.partial-XXXXXX beside DIR (creating DIR's parents), usual permissions.
Result<std::filesystem::path> make_partial_dir(const std::filesystem::path& out);

// Renames the finished partial folder to `out` (which may be an empty folder).
Status publish(const std::filesystem::path& partial, const std::filesystem::path& out);

// The whole file as text.
Result<std::string> read_text_file(const std::filesystem::path& path);

}  // namespace palpation::cli::io
