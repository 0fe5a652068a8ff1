#pragma once
// Live recording glue shared by the workstation's Record button and `palpation record`:
// what a recording from a set of devices writes into session.json, which calibration it
// carries, and the connections from a CaptureSession to a SessionRecorder.

#include <acquisition/capture_session.h>
#include <acquisition/device_factory.h>
#include <acquisition/session_recorder.h>
#include <core/result.h>
#include <hal/session/session_format.h>

#include <QMetaObject>

#include <string>
#include <vector>

namespace palpation::pipeline {

// devices (as named by the user), fps and force rate from the devices themselves.
hal::session::SessionMetadata recording_metadata(const acquisition::DeviceSelection& selection,
                                                 const acquisition::RigDevices& devices);

// The text of the calibration a recording carries: `calib_file` if given (it must load as
// a stereo calibration); else, when both cameras are the simulated rig's, default_calibration_file() when it
// describes the rig, otherwise the rig's own (regenerated); else empty (no calibration).
Result<std::string> recording_calibration_yaml(const std::string& calib_file, const acquisition::RigDevices& devices);

// The simulated rig's calibration as YAML text (as `palpation simulate` writes it).
Result<std::string> sim_rig_calibration_yaml(const hal::sim::SimRig& rig);

// pairReady / forceSamples (direct: the recorder only queues) and device errors (as
// events) from the capture session to the recorder. Disconnect them before the recorder
// goes away.
std::vector<QMetaObject::Connection> connect_recorder(acquisition::CaptureSession& session,
                                                      acquisition::SessionRecorder& recorder);

}  // namespace palpation::pipeline
