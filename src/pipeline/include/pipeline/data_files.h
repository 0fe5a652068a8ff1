#pragma once
// Where the programs find the files they ship with (the default calibration, ...) and where a
// user's own files go. The programs never rely on the source folder they were built from:
//
//   1. $PALPATION_DATA_DIR, when set (a folder laid out as share/palpation);
//   2. <executable's folder>/../share/palpation (GNUInstallDirs' bin -> share/palpation, so an
//      installed or unpacked package works wherever its prefix is: /usr, /opt/x, a dpkg -x dir);
//   3. only when the executable runs from the build tree (it lives under the build folder):
//      the source tree's data/ (same layout: calib/sim_rig.yaml);
//   4. the configured install prefix's share/palpation (CMAKE_INSTALL_PREFIX).
// When none holds the folder, (2) is returned, so errors name the installed place.

#include <string>

namespace palpation::pipeline {

std::string data_dir();

// data_dir() / relative ("calib/sim_rig.yaml").
std::string data_file(const std::string& relative);

// The simulated rig's calibration: the default --calib of the workstation and `palpation live`.
std::string default_calibration_file();

// A writable per-user folder for calibrations the user makes (the calibration dialog's
// default): QStandardPaths' GenericDataLocation/palpation/calib (~/.local/share/palpation/calib).
// Not created here.
std::string user_calibration_dir();

}  // namespace palpation::pipeline
