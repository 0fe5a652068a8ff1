#pragma once
// Helpers shared by `palpation import`, `export` and `simulate`: locale-independent number
// parsing (std::from_chars, never the process locale), the --out checks, and building a
// session in DIR.partial-XXXXXX beside DIR that is renamed into place only when complete.

#include <core/result.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace palpation::cli::io {

// Whole-string parses with std::from_chars: no leading/trailing characters, finite values
// only, no '+' sign, independent of setlocale().
bool parse_double(std::string_view s, double& out);
bool parse_u64(std::string_view s, std::uint64_t& out);

// Shortest text that reads back as the same double (for messages).
std::string format_double(double v);

// --out DIR: must not be a file and, if it is a folder, must be empty. "dir/" -> "dir".
Result<std::filesystem::path> check_new_out_dir(const std::string& out);

// mkdtemp of DIR.partial-XXXXXX beside DIR (creating DIR's parents), usual permissions.
Result<std::filesystem::path> make_partial_dir(const std::filesystem::path& out);

// Renames the finished partial folder to `out` (which may be an empty folder).
Status publish(const std::filesystem::path& partial, const std::filesystem::path& out);

// The whole file as text.
Result<std::string> read_text_file(const std::filesystem::path& path);

}  // namespace palpation::cli::io
