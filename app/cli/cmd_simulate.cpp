// palpation simulate: renders a simulated-rig scenario into a session folder through the
// same SessionWriter a recording uses, plus its ground truth (docs/session-format.md).
// The folder is built as DIR.partial-XXXXXX beside DIR and renamed into place only when
// complete, so a failure or a kill never leaves a half-written DIR that looks valid.

#include <pipeline/command_line.h>
#include "cli/commands.h"
#include "cli/import_export_common.h"

#include <core/numbers.h>
#include <hal/session/session_writer.h>
#include <hal/sim/sim_rig.h>
#include <pipeline/device_options.h>
#include <pipeline/recording.h>
#include <tracking/calibration_io.h>

#include <opencv2/imgcodecs.hpp>

#include <locale>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <sys/stat.h>
#include <unistd.h>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <ostream>
#include <sstream>

namespace palpation::cli {

namespace fs = std::filesystem;
using hal::sim::SimRig;

namespace {

const std::vector<OptionSpec> kSpecs = {
    {"scenario", "NAME", "phantom, lung or stage", true},
    {"tumor", "SHAPE", "phantom inclusion: oval (default), arbitrary, multi or none", false},
    {"seed", "N", "random seed, 0 .. 2^63-1 (default 1)", false},
    {"operator", "NAME", "phantom: steady (default) or variable (per press: loading 2-3 s, unloading 0.6-1 s, "
                         "lambda 4-10 % of K, n 1.2-1.6, depth at the target +/-10 %)", false},
    {"operator-error", "N", "phantom: peak force error of the operator, uniform +/- N (default 1; a bad day: 2)", false},
    {"hc-lambda-ratio", "R", "phantom: Hunt-Crossley damping lambda / K in s/mm, 0 .. 0.5 (default 0.05; 0: an "
                              "elastic target, as temporal calibration wants)", false},
    {"seconds", "S", "length of the run, 0 < S <= 600 (default 30)", false},
    {"force-offset-ms", "MS", "shift the force stream's timestamps: its clock runs MS ahead of the cameras' "
                              "(-1000 .. 1000, default 0; session.json scenario.force_offset_s says so)", false},
    {"out", "DIR", "session folder to create", true},
    {"force", "", "replace DIR if it exists and is not empty", false},
};

constexpr double kMaxSeconds = 600.0;  // 10 min of two FFV1 streams is already ~20 GB

std::string fmt(double v) { return numbers::format_fixed(v, 6); }     // "" when not finite
std::string fmt_px(double v) { return numbers::format_fixed(v, 4); }

class TruthFile {
 public:
  Status open(const fs::path& path, const std::string& header) {
    out_.open(path, std::ios::binary | std::ios::trunc);
    if (!out_) return Status::failure(path.string() + ": cannot write");
    out_.imbue(std::locale::classic());
    out_ << header << "\n";
    return Status::success();
  }
  std::ofstream& row() { return out_; }
  Status close(const fs::path& path) {
    out_.close();
    if (out_.fail()) return Status::failure(path.string() + ": write failed");
    return Status::success();
  }

 private:
  std::ofstream out_;
};

constexpr const char* kToolHeader =
    "frame,time_s,x_mm,y_mm,z_mm,xl_px,yl_px,xr_px,yr_px,disparity_px,scale,rotation_deg,visible,in_contact,press,"
    "indentation_mm,force_n";

void tool_row(std::ostream& o, std::int64_t frame, double t, const hal::sim::ToolTruth& tt) {
  o << frame << ',' << fmt(t) << ',' << fmt(tt.tip_mm.x) << ',' << fmt(tt.tip_mm.y) << ',' << fmt(tt.tip_mm.z) << ','
    << fmt_px(tt.left_px.x) << ',' << fmt_px(tt.left_px.y) << ',' << fmt_px(tt.right_px.x) << ','
    << fmt_px(tt.right_px.y) << ',' << fmt_px(tt.disparity_px) << ',' << fmt(tt.scale) << ',' << fmt(tt.rotation_deg)
    << ',' << (tt.visible ? 1 : 0) << ',' << (tt.in_contact ? 1 : 0) << ',' << tt.press_index << ','
    << fmt(tt.indentation_mm) << ',' << fmt(tt.force_n) << '\n';
}

// Writes the per-scenario truth files that do not depend on the frame loop.
Status write_static_truth(const SimRig& rig, const fs::path& dir) {
  if (rig.options().scenario != hal::sim::Scenario::Phantom) return Status::success();
  TruthFile presses;
  const fs::path p = dir / "truth_presses.csv";
  if (Status s = presses.open(p,
                              "press,t_contact_s,t_peak_s,t_release_s,contact_x_mm,contact_y_mm,contact_z_mm,"
                              "contact_xl_px,contact_yl_px,peak_force_n,d_max_mm,max_indentation_mm,hc_k,hc_n,"
                              "hc_lambda,stiff,load_s,unload_s,elastic_depth_at_target_mm");
      !s)
    return s;
  for (const auto& pr : rig.presses()) {
    presses.row() << pr.index << ',' << fmt(pr.t_contact_s) << ',' << fmt(pr.t_peak_s) << ',' << fmt(pr.t_release_s)
                  << ',' << fmt(pr.contact_mm.x) << ',' << fmt(pr.contact_mm.y) << ',' << fmt(pr.contact_mm.z) << ','
                  << fmt_px(pr.contact_left_px.x) << ',' << fmt_px(pr.contact_left_px.y) << ','
                  << fmt(pr.peak_force_n) << ',' << fmt(pr.d_max_mm) << ',' << fmt(pr.max_indentation_mm) << ','
                  << fmt(pr.hc_k) << ',' << fmt(pr.hc_n) << ',' << fmt(pr.hc_lambda) << ',' << (pr.stiff ? 1 : 0)
                  << ',' << fmt(pr.load_s) << ',' << fmt(pr.unload_s) << ',' << fmt(pr.elastic_depth_at_target_mm) << '\n';
  }
  if (Status s = presses.close(p); !s) return s;

  // Stiffness map as 16-bit PNG: value = K / 1e-4 N/mm^n (0 where the phantom is not seen).
  cv::Mat k = rig.stiffness_map_left();
  cv::Mat mask = rig.inclusion_mask_left();
  if (k.empty() || mask.empty()) return Status::failure("sim rig: phantom without a stiffness map or inclusion mask");
  cv::Mat k16;
  k.convertTo(k16, CV_16U, 1e4);
  if (!cv::imwrite((dir / "truth_stiffness.png").string(), k16))
    return Status::failure((dir / "truth_stiffness.png").string() + ": cannot write");
  if (!cv::imwrite((dir / "truth_inclusion_mask.png").string(), mask))
    return Status::failure((dir / "truth_inclusion_mask.png").string() + ": cannot write");
  return Status::success();
}

struct SimulateOptions {
  hal::sim::SimRigOptions rig;
  fs::path out;
  bool replace = false;
};

// Parses and checks everything before anything is written; the error is the one line.
Result<SimulateOptions> parse_options(const Args& args) {
  using R = Result<SimulateOptions>;
  SimulateOptions o;
  auto scenario = hal::sim::parse_scenario(*args.get("scenario"));
  if (!scenario) return R::failure("--scenario: " + scenario.error());
  o.rig.scenario = *scenario;
  if (auto tumor = args.get("tumor")) {
    if (o.rig.scenario != hal::sim::Scenario::Phantom)
      return R::failure("--tumor applies to --scenario phantom only, not " + std::string(hal::sim::to_string(*scenario)));
    auto shape = hal::sim::parse_tumor(*tumor);
    if (!shape) return R::failure("--tumor: " + shape.error());
    o.rig.tumor = *shape;
  }
  const bool phantom = o.rig.scenario == hal::sim::Scenario::Phantom;
  if (auto op = args.get("operator")) {
    if (!phantom) return R::failure("--operator applies to --scenario phantom only, not " + std::string(hal::sim::to_string(*scenario)));
    auto variable = hal::sim::parse_operator(*op);
    if (!variable) return R::failure("--operator: " + variable.error());
    if (*variable) o.rig.variability = hal::sim::OperatorVariability::variable();
  }
  if (args.get("operator-error")) {
    if (!phantom) return R::failure("--operator-error applies to --scenario phantom only, not " + std::string(hal::sim::to_string(*scenario)));
    auto err = args.get_double("operator-error", 1.0, 0.0, 4.0);
    if (!err) return R::failure(err.error());
    o.rig.operator_error_n = *err;
  }
  if (args.get("hc-lambda-ratio")) {
    if (!phantom) return R::failure("--hc-lambda-ratio applies to --scenario phantom only, not " + std::string(hal::sim::to_string(*scenario)));
    auto ratio = args.get_double("hc-lambda-ratio", o.rig.hc_lambda_ratio, 0.0, 0.5);
    if (!ratio) return R::failure(ratio.error());
    o.rig.hc_lambda_ratio = *ratio;
  }
  auto seed = args.get_int("seed", 1, 0, pipeline::kMaxSeed);
  if (!seed) return R::failure(seed.error());
  o.rig.seed = static_cast<std::uint64_t>(*seed);
  auto seconds = args.get_double("seconds", 30.0, 0.0, kMaxSeconds);
  if (!seconds) return R::failure(seconds.error());
  if (*seconds * o.rig.fps < 1.0)
    return R::failure("--seconds: " + args.get_or("seconds", "") + " is shorter than one frame (1/" +
                      std::to_string(static_cast<int>(o.rig.fps)) + " s)");
  o.rig.seconds = *seconds;
  auto offset_ms = args.get_double("force-offset-ms", 0.0, -1000.0, 1000.0);
  if (!offset_ms) return R::failure(offset_ms.error());
  o.rig.force_time_offset_s = *offset_ms / 1000.0;
  const std::string out = *args.get("out");
  if (out.empty()) return R::failure("--out: empty path");
  o.out = fs::path(out);
  if (o.out.filename().empty()) o.out = o.out.parent_path();  // "dir/" -> "dir"
  o.replace = args.flag("force");
  std::error_code ec;
  if (fs::exists(o.out, ec)) {
    if (!fs::is_directory(o.out, ec)) return R::failure("--out: " + out + " exists and is not a folder");
    if (!fs::is_empty(o.out, ec) && !o.replace)
      return R::failure("--out: " + out + " exists and is not empty (use --force to replace it)");
  }
  return o;
}


// Moves the finished folder into place (replacing DIR when --force).
Status publish(const fs::path& partial, const fs::path& out) {
  std::error_code ec;
  fs::path old;
  if (fs::exists(out, ec) && !fs::is_empty(out, ec)) {
    old = partial.string() + ".old";
    fs::rename(out, old, ec);
    if (ec) return Status::failure(out.string() + ": cannot replace (" + ec.message() + ")");
  } else if (fs::exists(out, ec)) {
    fs::remove(out, ec);  // an empty folder
  }
  fs::rename(partial, out, ec);
  if (ec) {
    if (!old.empty()) fs::rename(old, out, ec);
    return Status::failure(out.string() + ": cannot move the session into place (" + ec.message() + ")");
  }
  if (!old.empty()) fs::remove_all(old, ec);
  return Status::success();
}

struct RunFigures {
  std::int64_t frames = 0;
  std::int64_t force_samples = 0;
};

Result<RunFigures> write_session(const SimRig& rig, const fs::path& dir) {
  using R = Result<RunFigures>;
  const auto& opt = rig.options();
  const auto& model = rig.model();
  auto cal = pipeline::sim_rig_calibration_yaml(rig);
  if (!cal) return R::failure(cal.error());

  hal::session::SessionWriterOptions wo;
  auto& m = wo.metadata;
  m.fps = opt.fps;
  m.force_rate_hz = opt.force_rate_hz;
  m.left_camera = "sim:left";
  m.right_camera = "sim:right";
  m.force_sensor = "sim";
  m.video.width = model.width;
  m.video.height = model.height;
  m.video.color = true;
  m.video.frames_per_segment = static_cast<int>(std::lround(opt.fps));  // 1 s segments
  hal::session::ScenarioRecord sc;
  sc.name = hal::sim::to_string(opt.scenario);
  if (opt.scenario == hal::sim::Scenario::Phantom) sc.tumor = hal::sim::to_string(opt.tumor);
  sc.seed = opt.seed;
  sc.seconds = opt.seconds;
  sc.force_offset_s = opt.force_time_offset_s;
  wo.calibration_yaml = *cal;

  std::vector<std::string>& truth_files = sc.truth_files;
  const bool tool = opt.scenario != hal::sim::Scenario::Lung;
  if (tool) truth_files.push_back("truth_tool.csv");
  if (opt.scenario == hal::sim::Scenario::Phantom)
    truth_files.insert(truth_files.end(), {"truth_presses.csv", "truth_stiffness.png", "truth_inclusion_mask.png"});
  if (opt.scenario == hal::sim::Scenario::Lung) truth_files.push_back("truth_landmarks.csv");
  if (opt.scenario == hal::sim::Scenario::Stage) truth_files.push_back("truth_stage.csv");
  m.scenario = sc;
  // The writer wants an empty folder, so it starts before the truth files are added.
  auto writer = hal::session::SessionWriter::create(dir.string(), wo);
  if (!writer) return R::failure(writer.error());
  if (Status s = write_static_truth(rig, dir); !s) return R::failure(s.error());

  TruthFile tool_csv, landmarks_csv, stage_csv;
  if (tool)
    if (Status s = tool_csv.open(dir / "truth_tool.csv", kToolHeader); !s) return R::failure(s.error());
  if (opt.scenario == hal::sim::Scenario::Lung)
    if (Status s = landmarks_csv.open(dir / "truth_landmarks.csv",
                                      "frame,time_s,id,xl_px,yl_px,xr_px,yr_px,x_mm,y_mm,z_mm,in_stiff_patch");
        !s)
      return R::failure(s.error());
  if (opt.scenario == hal::sim::Scenario::Stage)
    if (Status s = stage_csv.open(dir / "truth_stage.csv", "frame,time_s,displacement_mm"); !s)
      return R::failure(s.error());

  RunFigures fig;
  const std::int64_t n = rig.frame_count();
  const double end_s = rig.duration_s();
  cv::Mat left, right;
  for (std::int64_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) / opt.fps;
    // Force samples around this frame: [t - T/2, t + T/2), so the nearest one is among them.
    const double t0 = k == 0 ? 0.0 : (static_cast<double>(k) - 0.5) / opt.fps;
    const double t1 = k + 1 == n ? end_s : (static_cast<double>(k) + 0.5) / opt.fps;
    auto right_job = std::async(std::launch::async, [&] { rig.render_eye(k, hal::SourceId::Right, right); });
    rig.render_eye(k, hal::SourceId::Left, left);
    std::vector<hal::ForceSample> samples = rig.force_samples(t0, t1);
    right_job.get();

    hal::StereoPair pair;
    pair.index = k;
    pair.left = {left, t, k, hal::SourceId::Left};
    pair.right = {right, t, k, hal::SourceId::Right};
    pair.force = hal::session::nearest_force_sample(samples, t);
    if (Status s = (*writer)->write_force(samples); !s) return R::failure(s.error());
    if (Status s = (*writer)->write_pair(pair); !s) return R::failure(s.error());
    fig.force_samples += static_cast<std::int64_t>(samples.size());

    if (tool) tool_row(tool_csv.row(), k, t, rig.tool_truth(t));
    if (opt.scenario == hal::sim::Scenario::Lung) {
      for (const auto& lm : rig.landmarks(t))
        landmarks_csv.row() << k << ',' << fmt(t) << ',' << lm.id << ',' << fmt_px(lm.left_px.x) << ','
                            << fmt_px(lm.left_px.y) << ',' << fmt_px(lm.right_px.x) << ',' << fmt_px(lm.right_px.y)
                            << ',' << fmt(lm.p_mm.x) << ',' << fmt(lm.p_mm.y) << ',' << fmt(lm.p_mm.z) << ','
                            << (lm.in_stiff_patch ? 1 : 0) << '\n';
    }
    if (opt.scenario == hal::sim::Scenario::Stage)
      stage_csv.row() << k << ',' << fmt(t) << ',' << fmt(rig.stage_displacement_mm(t)) << '\n';
  }
  fig.frames = n;
  if (tool)
    if (Status s = tool_csv.close(dir / "truth_tool.csv"); !s) return R::failure(s.error());
  if (opt.scenario == hal::sim::Scenario::Lung)
    if (Status s = landmarks_csv.close(dir / "truth_landmarks.csv"); !s) return R::failure(s.error());
  if (opt.scenario == hal::sim::Scenario::Stage)
    if (Status s = stage_csv.close(dir / "truth_stage.csv"); !s) return R::failure(s.error());
  if (Status s = (*writer)->close(); !s) return R::failure(s.error());
  return fig;
}

}  // namespace

int run_simulate(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  auto args = Args::parse(argv, kSpecs);
  if (!args) {
    err << "palpation simulate: " << args.error() << "\n";
    return 2;
  }
  if (args->help_requested()) {
    out << usage("simulate", "--scenario phantom|lung|stage [--tumor SHAPE] [--operator steady|variable] [--operator-error N] [--hc-lambda-ratio R] [--seed N] [--seconds S] [--force-offset-ms MS] --out DIR",
                 "Renders a simulated-rig scenario into a session folder (session.json, left/right FFV1\n"
                 "video, frames.csv, force.csv) with its ground truth files beside them.",
                 kSpecs);
    return 0;
  }
  if (!args->positional().empty()) {
    err << "palpation simulate: unexpected argument '" << args->positional().front() << "'\n";
    return 2;
  }
  auto opt = parse_options(*args);
  if (!opt) {
    err << "palpation simulate: " << opt.error() << "\n";
    return 2;
  }
  auto rig = SimRig::create(opt->rig);
  if (!rig) {
    err << "palpation simulate: " << rig.error() << "\n";
    return 2;
  }
  auto partial = io::make_partial_dir(opt->out);
  if (!partial) {
    err << "palpation simulate: " << partial.error() << "\n";
    return 2;
  }
  const auto t_start = std::chrono::steady_clock::now();
  auto fig = write_session(**rig, *partial);
  Status placed = fig ? publish(*partial, opt->out) : Status::failure(fig.error());
  if (!placed) {
    std::error_code ec;
    fs::remove_all(*partial, ec);
    err << "palpation simulate: " << placed.error() << "\n";
    return 1;
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  out << "wrote " << opt->out.string() << ": " << hal::sim::to_string(opt->rig.scenario);
  if (opt->rig.scenario == hal::sim::Scenario::Phantom) out << " (" << hal::sim::to_string(opt->rig.tumor) << ")";
  out << ", seed " << opt->rig.seed << ", " << fig->frames << " frames, " << fig->force_samples << " force samples in "
      << fmt_px(wall_s) << " s\n";
  return 0;
}

}  // namespace palpation::cli
