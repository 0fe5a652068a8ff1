// palpation calibrate: stereo chessboard calibration of the endoscope from image pairs
// (or import of an OpenCV stereo_calib / ROS camera_info calibration), written as a
// calibration file and summarised as JSON on stdout. See docs/calibration.md.
#include <pipeline/command_line.h>
#include "cli/commands.h"

#include <core/numbers.h>
#include <hal/session/json.h>

#include <tracking/calibration.h>
#include <tracking/calibration_images.h>
#include <tracking/calibration_io.h>

#include <opencv2/imgcodecs.hpp>

#include <locale>
#include <optional>
#include <cmath>
#include <iomanip>
#include <ostream>
#include <sstream>

namespace palpation::cli {
namespace {

using namespace palpation::tracking;

const std::vector<OptionSpec> kSpecs = {
    {"left", "GLOB", "left images, e.g. 'DIR/left*.jpg' (quote it: expanded here, natural order)", false},
    {"right", "GLOB", "right images, paired with the left ones by order", false},
    {"board", "COLSxROWS", "inner corners of the chessboard (default 7x5)", false},
    {"square", "SIZE", "edge length of one square; T and the baseline come out in this unit", false},
    {"unit", "NAME", "length unit of --square (default mm)", false},
    {"focus", "N", "endoscope focus setting this calibration belongs to (0-99); merged into --out", false},
    {"out", "FILE.yaml", "calibration file to write", true},
    {"min-pairs", "N", "fewest usable pairs accepted (default 5)", false},
    {"subpix-window", "PX", "cornerSubPix window, full width in pixels (default 11)", false},
    {"max-blur", "PX", "reject boards whose mean edge rise is wider than PX (default 4)", false},
    {"alpha", "A", "rectification scaling: 0 only valid pixels (default), 1 all pixels", false},
    {"refine-intrinsics", "", "let stereoCalibrate refine the intrinsics (default: fixed)", false},
    {"fix-aspect", "", "force fx = fy (off by default: endoscope pixels are often not square)", false},
    {"zero-tangent", "", "no tangential distortion (p1 = p2 = 0)", false},
    {"fix-k3", "", "k3 = 0", false},
    {"coverage", "PREFIX", "write PREFIX_left.png and PREFIX_right.png coverage pictures", false},
    {"opencv-intrinsics", "FILE", "import OpenCV stereo_calib intrinsics.yml (M1 D1 M2 D2) instead", false},
    {"opencv-extrinsics", "FILE", "... with its extrinsics.yml (R T [R1 R2 P1 P2 Q]); default: same file", false},
    {"image-size", "WxH", "image size for --opencv-intrinsics (those files do not hold it)", false},
    {"ros-left", "FILE", "import a ROS camera_info YAML pair instead: left camera", false},
    {"ros-right", "FILE", "... and the right camera", false},
};

Result<cv::Size> parse_size(const std::string& text) {
  const auto x = text.find_first_of("xX");
  std::int64_t w = 0, h = 0;
  if (x == std::string::npos || !numbers::parse_int64(std::string_view(text).substr(0, x), w) ||
      !numbers::parse_int64(std::string_view(text).substr(x + 1), h) || w <= 0 || h <= 0 || w > 65535 || h > 65535)
    return Result<cv::Size>::failure("--image-size '" + text + "' is not WxH");
  return cv::Size(static_cast<int>(w), static_cast<int>(h));
}

void print_summary(std::ostream& out, const StereoCalibration& c, const CalibrationReport* rep, const std::string& path) {
  using hal::json::Value;  // NaN (unknown, e.g. an import's RMS) is written null, never 0
  Value j = Value::object();
  j["pairs_found"] = rep ? Value(rep->pairs_found) : Value();
  j["pairs_used"] = rep ? Value(rep->pairs_used) : Value();
  j["rms_left"] = c.rms_left_px;
  j["rms_right"] = c.rms_right_px;
  j["rms_stereo"] = c.rms_stereo_px;
  j["epipolar_mean_px"] = rep ? rep->epipolar.mean_px : kNaN;
  j["epipolar_rms_px"] = rep ? rep->epipolar.rms_px : kNaN;
  j["epipolar_max_px"] = rep ? rep->epipolar.max_px : kNaN;
  j["baseline"] = c.baseline();
  j["unit"] = c.unit;
  j["T"] = Value::array({c.T.at<double>(0), c.T.at<double>(1), c.T.at<double>(2)});
  j["fx"] = c.K1.at<double>(0, 0);
  j["fy"] = c.K1.at<double>(1, 1);
  j["fx_right"] = c.K2.at<double>(0, 0);
  j["fy_right"] = c.K2.at<double>(1, 1);
  j["f_rectified_px"] = c.rectified_focal_px();
  j["image_size"] = Value::array({c.image_size.width, c.image_size.height});
  j["focus"] = c.focus ? Value(*c.focus) : Value();
  if (rep) {
    j["coverage_left"] = rep->coverage_left_fraction;
    j["coverage_right"] = rep->coverage_right_fraction;
    Value views = Value::array();
    for (const auto& p : rep->pairs)
      views.push_back(Value{{"pair", p.name},
                            {"status", to_string(p.verdict)},
                            {"rms_left", p.rms_left_px},
                            {"rms_right", p.rms_right_px},
                            {"rms_stereo", p.rms_stereo_px},
                            {"edge_width_left_px", p.edge_width_left_px},
                            {"edge_width_right_px", p.edge_width_right_px}});
    j["views"] = std::move(views);
  }
  j["out"] = path;
  out << hal::json::dump(j, 2);
}

// --opencv-intrinsics (with --image-size) or --ros-left/--ros-right: the imported calibration;
// nullopt when neither was asked for. Errors are bad input (exit 2).
std::optional<Result<StereoCalibration>> imported_calibration(const Args& args) {
  using R = Result<StereoCalibration>;
  if (args.has("opencv-intrinsics")) {
    if (!args.has("image-size")) return R::failure("--opencv-intrinsics needs --image-size WxH");
    auto size = parse_size(*args.get("image-size"));
    if (!size) return R::failure(size.error());
    const std::string intr = *args.get("opencv-intrinsics");
    return import_opencv_stereo(intr, args.get_or("opencv-extrinsics", intr), *size);
  }
  if (args.has("ros-left") || args.has("ros-right")) {
    if (!args.has("ros-left") || !args.has("ros-right")) return R::failure("--ros-left and --ros-right go together");
    return import_ros_camera_info(*args.get("ros-left"), *args.get("ros-right"));
  }
  return std::nullopt;
}

// The options of a calibration from images (--left, --right and --square required).
Result<CalibrationOptions> image_calibration_options(const Args& args) {
  using R = Result<CalibrationOptions>;
  for (const char* req : {"left", "right", "square"})
    if (!args.has(req)) return R::failure(std::string("missing required option --") + req);
  CalibrationOptions opt;
  auto board = parse_board_size(args.get_or("board", "7x5"));
  if (!board) return R::failure("--board: " + board.error());
  opt.board = *board;
  auto square = args.get_double("square", 1.0, 1e-9, 1e9);
  auto min_pairs = args.get_int("min-pairs", 5, 1, 10000);
  auto max_blur = args.get_double("max-blur", 4.0, 0.1, 1000.0);
  auto alpha = args.get_double("alpha", 0.0, -1.0, 1.0);
  auto window = args.get_int("subpix-window", 11, 3, 101);
  for (const std::string* e : {square ? nullptr : &square.error(), min_pairs ? nullptr : &min_pairs.error(),
                               max_blur ? nullptr : &max_blur.error(), alpha ? nullptr : &alpha.error(),
                               window ? nullptr : &window.error()})
    if (e) return R::failure(*e);
  opt.board.square_size = *square;
  opt.board.unit = args.get_or("unit", "mm");
  opt.min_pairs = static_cast<int>(*min_pairs);
  opt.detection.max_edge_width_px = *max_blur;
  opt.rectify_alpha = *alpha;
  opt.detection.subpixel_window_px = static_cast<int>(*window);
  opt.refine_intrinsics_in_stereo = args.flag("refine-intrinsics");
  opt.fix_aspect_ratio = args.flag("fix-aspect");
  opt.zero_tangential = args.flag("zero-tangent");
  opt.fix_k3 = args.flag("fix-k3");
  return opt;
}

// PREFIX_left.png and PREFIX_right.png: where the boards' corners fell in each view.
Status write_coverage(const std::string& prefix, const CalibrationReport& report) {
  for (const auto& [side, img] : {std::pair<const char*, const cv::Mat*>{"left", &report.coverage_left},
                                  {"right", &report.coverage_right}}) {
    const std::string file = prefix + "_" + side + ".png";
    bool ok = false;
    try {
      ok = cv::imwrite(file, *img);
    } catch (const cv::Exception&) {
    }
    if (!ok) return Status::failure(file + ": cannot write the coverage picture");
  }
  return Status::success();
}

}  // namespace

int run_calibrate(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  const std::string synopsis = "--left 'DIR/left*.jpg' --right 'DIR/right*.jpg' --square SIZE [--board 7x5] [--focus N] --out FILE.yaml";
  auto parsed = Args::parse(argv, kSpecs);
  if (!parsed) {
    err << "palpation calibrate: " << parsed.error() << "\n";
    return 2;
  }
  const Args& args = *parsed;
  if (args.help_requested()) {
    out << usage("calibrate", synopsis,
                 "Stereo-calibrates the endoscope from chessboard image pairs (each camera, then the pair, then\n"
                 "rectification) and writes an OpenCV YAML calibration file; prints a JSON summary. With\n"
                 "--opencv-intrinsics or --ros-left/--ros-right it imports an existing calibration instead.",
                 kSpecs);
    return 0;
  }
  const auto fail = [&](const std::string& message, int code) {
    err << "palpation calibrate: " << message << "\n";
    return code;
  };
  if (!args.positional().empty())
    return fail("unexpected argument '" + args.positional().front() +
                    "' (quote the globs so the shell does not expand them)",
                2);
  const std::string out_path = *args.get("out");
  auto focus = args.get_int("focus", -1, 0, 99);
  if (!focus) return fail(focus.error(), 2);
  const std::optional<int> focus_setting = args.has("focus") ? std::optional<int>(static_cast<int>(*focus)) : std::nullopt;
  auto write = [&](StereoCalibration calib, const CalibrationReport* rep) {
    calib.focus = focus_setting;
    if (auto st = store_calibration(out_path, calib); !st) return fail(st.error(), 1);
    print_summary(out, calib, rep, out_path);
    return 0;
  };

  if (auto imported = imported_calibration(args)) {
    if (!imported->ok()) return fail(imported->error(), 2);
    return write(**imported, nullptr);
  }
  auto opt = image_calibration_options(args);
  if (!opt) return fail(opt.error(), 2);
  auto paths = pair_image_globs(*args.get("left"), *args.get("right"));
  if (!paths) return fail(paths.error(), 2);
  auto pairs = load_image_pairs(*paths);
  if (!pairs) return fail(pairs.error(), 2);
  auto outcome = calibrate_stereo(*pairs, *opt);
  if (!outcome) return fail(outcome.error(), 1);
  if (auto prefix = args.get("coverage"))
    if (auto st = write_coverage(*prefix, outcome->report); !st) return fail(st.error(), 1);
  return write(outcome->calibration, &outcome->report);
}

}  // namespace palpation::cli
