// palpation devices on this machine and on emulated grabbers, and palpation record from two
// emulated V4L2 grabbers of which the right one is unplugged for a while: the recording goes on,
// the unplug and the recovery are in events.csv, the right eye's gap is dropped frames.
#include "cli/commands.h"

#include <hal/session/session_reader.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <QTemporaryDir>

#include <algorithm>
#include <filesystem>
#include <sstream>

#include "file_text.h"

namespace palpation::cli {
namespace {

bool has_video_nodes() {
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec))
    if (e.path().filename().string().rfind("video", 0) == 0) return true;
  return false;
}

TEST(DevicesCli, SaysWhenThereAreNone) {
  std::ostringstream out, err;
  ASSERT_EQ(run_devices({}, out, err), 0) << err.str();
  if (!has_video_nodes()) {
    EXPECT_NE(out.str().find("no video capture devices found"), std::string::npos) << out.str();
  }
  std::ostringstream jout, jerr;
  ASSERT_EQ(run_devices({"--json"}, jout, jerr), 0) << jerr.str();
  const auto j = nlohmann::json::parse(jout.str());
  EXPECT_TRUE(j.at("video_capture_devices").is_array());
  if (!has_video_nodes()) {
    EXPECT_TRUE(j.at("video_capture_devices").empty());
  }
}

TEST(DevicesCli, ListsEmulatedGrabbersAsJson) {
  std::ostringstream out, err;
  ASSERT_EQ(run_devices({"--json", "--emulate", "v4l2-emulator:fps=60;v4l2-emulator:format=MJPG,size=1280x720"}, out, err), 0)
      << err.str();
  const auto j = nlohmann::json::parse(out.str());
  const auto& d = j.at("video_capture_devices");
  ASSERT_EQ(d.size(), 2u);
  EXPECT_EQ(d[0].at("path"), "/dev/video0");
  EXPECT_EQ(d[0].at("serial"), "EMU0001");
  EXPECT_EQ(d[0].at("name"), "v4l2:serial=EMU0001");
  EXPECT_EQ(d[0].at("driver"), "uvcvideo");
  EXPECT_EQ(d[0].at("formats")[0].at("fourcc"), "YUYV");
  EXPECT_EQ(d[0].at("formats")[0].at("sizes")[0].at("fps")[0], 60.0);
  EXPECT_EQ(d[1].at("formats")[0].at("fourcc"), "MJPG");
  EXPECT_EQ(d[1].at("formats")[0].at("sizes")[0].at("width"), 1280);
  std::ostringstream bout, berr;
  EXPECT_EQ(run_devices({"--emulate", "v4l2-emulator:fps=61"}, bout, berr), 2);
  EXPECT_NE(berr.str().find("fps=61: use 30 or 60"), std::string::npos) << berr.str();
}

TEST(RecordV4l2, OneEyeUnpluggedTheRecordingGoesOn) {
  QTemporaryDir tmp;
  const std::string dir = tmp.path().toStdString() + "/rec";
  std::ostringstream out, err;
  const int rc = run_record({"--left", "v4l2-emulator:fps=60,format=YUYV", "--right",
                             "v4l2-emulator:fps=60,format=YUYV,unplug=0.6,replug=1.2", "--force", "sim", "--sim-seconds",
                             "2", "--seconds", "2.5", "--out", dir},
                            out, err);
  ASSERT_EQ(rc, 0) << err.str();
  const std::string events = test::slurp(dir + "/events.csv");
  EXPECT_NE(events.find("device unplugged (ENODEV"), std::string::npos) << events;
  EXPECT_NE(events.find("right camera: ok again"), std::string::npos) << events;
  auto reader = hal::session::SessionReader::open(dir);
  ASSERT_TRUE(reader) << reader.error();
  const auto s = (*reader)->summary();
  EXPECT_GT(s.frames, 20);
  EXPECT_GT(s.force_samples, 2000);      // the force went on through the gap
  double longest_gap_s = 0;  // the right eye's time away: no pairs in it
  const auto& frames = (*reader)->frames();
  for (std::size_t i = 1; i < frames.size(); ++i)
    longest_gap_s = std::max(longest_gap_s, frames[i].time_s() - frames[i - 1].time_s());
  EXPECT_GT(longest_gap_s, 0.45);
  EXPECT_LT(longest_gap_s, 1.3);
  EXPECT_EQ((*reader)->metadata().right_camera, "v4l2-emulator:fps=60,format=YUYV,unplug=0.6,replug=1.2");
  EXPECT_TRUE((*reader)->metadata().calibration_file.empty());  // emulated cameras: no calibration copied in
}

}  // namespace
}  // namespace palpation::cli
