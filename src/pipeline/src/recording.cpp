#include <pipeline/recording.h>

#include <hal/sim/sim_rig.h>
#include <pipeline/data_files.h>
#include <tracking/calibration_io.h>

#include <opencv2/core.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace palpation::pipeline {

namespace fs = std::filesystem;

namespace {

Result<std::string> slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return Result<std::string>::failure(p.string() + ": cannot read");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

hal::session::SessionMetadata recording_metadata(const acquisition::DeviceSelection& selection,
                                                 const acquisition::RigDevices& devices) {
  hal::session::SessionMetadata m;
  m.created_utc = hal::session::utc_now_iso8601();
  m.left_camera = selection.camera_left;
  m.right_camera = selection.camera_right;
  m.force_sensor = selection.force == "none" ? std::string() : selection.force;
  if (devices.devices.left) m.fps = devices.devices.left->info().fps;
  if (!(m.fps > 0)) m.fps = 30.0;
  m.force_rate_hz = devices.devices.force ? devices.devices.force->info().rate_hz : 0.0;
  return m;
}

Result<std::string> sim_rig_calibration_yaml(const hal::sim::SimRig& rig) {
  const auto& model = rig.model();
  const fs::path repo_file = default_calibration_file();
  std::error_code ec;
  if (fs::exists(repo_file, ec)) {
    auto cal = tracking::load_calibration(repo_file.string());
    if (cal.ok() && cal->image_size == cv::Size(model.width, model.height) && !cal->P2.empty() &&
        cv::norm(cal->P1, model.P1(), cv::NORM_INF) < 1e-6 && cv::norm(cal->P2, model.P2(), cv::NORM_INF) < 1e-6)
      return slurp(repo_file);
  }
  char tmpl[] = "/tmp/palpation-calib-XXXXXX";
  int fd = ::mkstemp(tmpl);
  if (fd < 0) return Result<std::string>::failure("cannot create a temporary calibration file");
  ::close(fd);
  const std::string tmp = std::string(tmpl) + ".yaml";
  fs::rename(tmpl, tmp, ec);
  const bool written = !ec && hal::sim::write_calibration_yaml(model.calibration(), tmp);
  auto text = written ? slurp(tmp) : Result<std::string>::failure("");
  fs::remove(tmp, ec);
  fs::remove(tmpl, ec);
  if (!text || text->empty()) return Result<std::string>::failure("cannot write the simulated rig's calibration");
  return text;
}

Result<std::string> recording_calibration_yaml(const std::string& calib_file, const acquisition::RigDevices& devices) {
  if (!calib_file.empty()) {
    auto cal = tracking::load_calibration(calib_file);
    if (!cal) return Result<std::string>::failure("--calib " + calib_file + ": " + cal.error());
    return slurp(calib_file);
  }
  // The simulated rig's calibration describes its own cameras only (not V4L2 or emulated ones).
  if (devices.sim_rig && devices.cameras_simulated) return sim_rig_calibration_yaml(*devices.sim_rig);
  return std::string();
}

std::vector<QMetaObject::Connection> connect_recorder(acquisition::CaptureSession& session,
                                                      acquisition::SessionRecorder& recorder) {
  using acquisition::CaptureSession;
  acquisition::SessionRecorder* r = &recorder;
  std::vector<QMetaObject::Connection> c;
  c.push_back(QObject::connect(&session, &CaptureSession::pairReady, &recorder,
                               [r](const hal::StereoPair& pair) { r->submit_pair(pair); }, Qt::DirectConnection));
  c.push_back(QObject::connect(&session, &CaptureSession::forceSamples, &recorder,
                               [r](const std::vector<hal::ForceSample>& s) { r->submit_force(s); },
                               Qt::DirectConnection));
  c.push_back(QObject::connect(&session, &CaptureSession::deviceStatusChanged, &recorder,
                               [r](acquisition::CaptureThread t, const QString& msg) {
                                 r->log_event("device", std::string(acquisition::to_string(t)) + ": " +
                                                            (msg.isEmpty() ? std::string("ok again") : msg.toStdString()));
                               },
                               Qt::DirectConnection));
  return c;
}

}  // namespace palpation::pipeline
