// palpation force-calibrate: fits the FBG tool's 2x4 matrix and rest wavelengths against a
// reference force sensor (hal/force_calibration.h, docs/force.md).
#include "cli/commands.h"
#include "cli/import_export_common.h"

#include <hal/force_calibration.h>
#include <hal/session/json.h>

#include <ostream>

namespace palpation::cli {
namespace {

const std::vector<OptionSpec>& specs() {
  static const std::vector<OptionSpec> s = {
      {"fbg", "FILE.csv", "the four wavelengths: a session's force.csv (only time_s and wl1_nm..wl4_nm are used)", true},
      {"reference", "FILE.csv", "the reference force sensor: time_s,fx_n,fy_n (its own clock)", true},
      {"out", "FILE.yaml", "the calibration to write (OpenCV YAML: rest_wavelength_nm 1x4, matrix_n_per_nm 2x4)", true},
      {"max-offset", "S", "largest clock offset between the recordings to search, seconds (default 1)", false},
      {"holdout", "F", "fraction of the overlap, at its end, held out for the errors (default 0.25)", false},
  };
  return s;
}

// A whole input file; the error names the option ("--fbg PATH: cannot open (...)").
Result<std::string> read_option_file(const std::string& path, const std::string& option) {
  auto text = io::read_text_file(path);
  if (!text) return Result<std::string>::failure("--" + option + " " + text.error());
  return text;
}

}  // namespace

int run_force_calibrate(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  auto args = Args::parse(argv, specs());
  if (!args) {
    err << "palpation force-calibrate: " << args.error() << "\n";
    return 2;
  }
  if (args->help_requested()) {
    out << usage("force-calibrate", "--fbg FILE.csv --reference FILE.csv --out FILE.yaml [--max-offset S] [--holdout F]",
                 "Fits the FBG force model (the 2x4 matrix on the common-mode-free shifts, and the rest wavelengths) by\n"
                 "least squares against a reference force sensor (e.g. an ATI Gamma under the phantom). The two\n"
                 "recordings are aligned by the clock offset (t_fbg = t_reference + offset_s, searched within\n"
                 "+/-max-offset) that best explains the reference force; the last part is held out. Prints JSON\n"
                 "(offset_s, and per axis rmse_n, max_error_n, r2 on the held-out part) and writes FILE.yaml, which\n"
                 "palpation record / live and the workstation load with --force-calib FILE.",
                 specs());
    return 0;
  }
  const auto fail = [&](const std::string& msg, int code) {
    err << "palpation force-calibrate: " << msg << "\n";
    return code;
  };
  if (!args->positional().empty()) return fail("unexpected argument '" + args->positional().front() + "'", 2);
  hal::ForceCalibrationOptions o;
  auto max_offset = args->get_double("max-offset", 1.0, 0.0, 10.0);
  if (!max_offset) return fail(max_offset.error(), 2);
  o.max_offset_s = *max_offset;
  auto holdout = args->get_double("holdout", 0.25, 0.05, 0.5);
  if (!holdout) return fail(holdout.error(), 2);
  o.holdout_fraction = *holdout;
  const std::string fbg_path = *args->get("fbg"), ref_path = *args->get("reference"), out_path = *args->get("out");

  auto fbg_text = read_option_file(fbg_path, "fbg");
  if (!fbg_text) return fail(fbg_text.error(), 2);
  int fbg_skipped = 0, ref_skipped = 0;
  auto fbg = hal::parse_fbg_csv(*fbg_text, fbg_path, &fbg_skipped);
  if (!fbg) return fail("--fbg " + fbg.error(), 2);
  fbg_text->clear();
  fbg_text->shrink_to_fit();
  auto ref_text = read_option_file(ref_path, "reference");
  if (!ref_text) return fail(ref_text.error(), 2);
  auto ref = hal::parse_reference_csv(*ref_text, ref_path, &ref_skipped);
  if (!ref) return fail("--reference " + ref.error(), 2);

  auto rep = hal::calibrate_force(*fbg, *ref, o);
  if (!rep) return fail(rep.error(), 1);
  if (Status s = hal::save_fbg_calibration(out_path, rep->calibration); !s) return fail("--out " + s.error(), 1);

  using hal::json::Value;
  auto axis = [](const hal::AxisError& a) { return Value{{"rmse_n", a.rmse_n}, {"max_error_n", a.max_error_n}, {"r2", a.r2}}; };
  Value j = Value::object();
  j["offset_s"] = rep->offset_s;
  j["fx"] = axis(rep->fx);
  j["fy"] = axis(rep->fy);
  j["train_rmse_n"] = rep->train_rmse_n;
  j["train_points"] = rep->train_points;
  j["test_points"] = rep->test_points;
  j["fbg_rows_skipped"] = fbg_skipped;
  j["reference_rows_skipped"] = ref_skipped;
  Value rest = Value::array(), matrix = Value::array();
  for (double w : rep->calibration.rest_wavelength_nm) rest.push_back(w);
  for (int r = 0; r < 2; ++r) {
    Value row = Value::array();
    for (int k = 0; k < 4; ++k) row.push_back(rep->calibration.matrix_n_per_nm(r, k));
    matrix.push_back(std::move(row));
  }
  j["rest_wavelength_nm"] = std::move(rest);
  j["matrix_n_per_nm"] = std::move(matrix);
  j["out"] = out_path;
  out << hal::json::dump(j, 2) << "\n";
  return 0;
}

}  // namespace palpation::cli
