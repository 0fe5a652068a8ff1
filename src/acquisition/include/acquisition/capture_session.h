#pragma once
// CaptureSession: synchronised acquisition of left frame, right frame and force (thesis 2.2,
// fig. 2.9-2.11). Two frame-grabber threads (left, right), each owning one camera; a force
// reader thread owning the interrogator; a 30 ms QTimer (on its own thread, so a busy GUI
// does not delay the rounds) triggering each capture round; one mutex serialising the
// grabbers' access to the shared frame buffer. Pairs and force samples leave through Qt
// signals, queued to the receiver's thread. No exception crosses a thread: device errors
// become deviceStatusChanged with a one-line message and the thread state goes to blocked
// (transient, e.g. timeout) or terminated (the device closed, e.g. unplugged).
//
// Control methods (start/stop/trigger) may be called from any thread but are meant for the
// thread that owns the session (the GUI thread).

#include <acquisition/capture_types.h>
#include <core/clock.h>
#include <core/result.h>
#include <hal/devices.h>
#include <hal/types.h>

#include <QMetaType>
#include <QObject>
#include <QString>

#include <array>
#include <memory>
#include <vector>

namespace palpation::acquisition {

// The devices of one capture session; the session takes ownership. `force` may be null
// (video only: pairs then carry no force).
struct CaptureDevices {
  std::unique_ptr<hal::CameraDevice> left;
  std::unique_ptr<hal::CameraDevice> right;
  std::unique_ptr<hal::ForceSensor> force;
};

class CaptureSession final : public QObject {
  Q_OBJECT

 public:
  // Constructs the threads (state Initialised) but opens nothing: that is Start Capturing.
  // left and right must be non-null.
  CaptureSession(CaptureDevices devices, std::shared_ptr<const Clock> clock, CaptureOptions options = {},
                 QObject* parent = nullptr);
  ~CaptureSession() override;  // stops capturing and joins every thread
  CaptureSession(const CaptureSession&) = delete;
  CaptureSession& operator=(const CaptureSession&) = delete;

  bool is_capturing() const;
  bool has_force() const;
  // The force sensor can tare (ForceSensor::supports_tare): the workstation's Tare button.
  bool force_supports_tare() const;
  ThreadState state(CaptureThread thread) const;
  CaptureCounters counters() const;
  const CaptureOptions& options() const;
  // Device names as the devices report them ("sim:left", "/dev/video0", ...).
  QString device_name(CaptureThread thread) const;
  // Last one-line error of a thread's device; empty while it is healthy.
  QString device_status(CaptureThread thread) const;

  // Puts other devices in (the workstation's device dialog): only while not capturing; the old
  // devices are closed and destroyed, the threads are made anew (state Initialised). Left and
  // right must be non-null; force may be null.
  Status replace_devices(CaptureDevices devices);

  class Impl;  // opaque; public only so the thread classes in the .cpp can name it

 public slots:
  // Start Capturing: opens the devices in their threads (Ready), resets the counters and
  // starts the round timer. No-op while capturing.
  void start_capturing();
  // Stop Capturing: stops the timer, wakes and joins every thread, closes the devices,
  // delivers the pairs still waiting for their force sample. No-op when not capturing.
  void stop_capturing();
  // One capture round now. The timer calls it every round_period_s; with timer_enabled =
  // false only explicit calls trigger rounds (tests, stepping). Ignored when not capturing.
  void trigger_round();
  // Tare (tool in air): the force reader thread, which owns the device, calls
  // ForceSensor::tare(samples) before its next read; tareStarted says whether it could. Safe
  // from any thread. Refused (tareStarted(false, why)) when not capturing or not supported.
  void request_tare(int samples = 200);

 signals:
  void pairReady(const palpation::hal::StereoPair& pair);
  // Every interrogator sample, in serial order, in the batches the reader received them.
  void forceSamples(const std::vector<palpation::hal::ForceSample>& samples);
  void threadStateChanged(palpation::acquisition::CaptureThread thread, palpation::acquisition::ThreadState state);
  // One-line device error (e.g. "right camera /dev/video1: device unplugged"); an empty
  // message means the device works again.
  void deviceStatusChanged(palpation::acquisition::CaptureThread thread, const QString& message);
  void capturingChanged(bool capturing);
  // The answer to request_tare: ok, or the one-line reason it could not (emitted on the force
  // reader's thread or the caller's).
  void tareStarted(bool ok, const QString& message);


 private:
  std::unique_ptr<Impl> impl_;
};

// Registers the types above for queued connections (called by the constructor; harmless to repeat).
void register_capture_metatypes();

}  // namespace palpation::acquisition

Q_DECLARE_METATYPE(palpation::hal::StereoPair)
Q_DECLARE_METATYPE(palpation::hal::ForceSample)
Q_DECLARE_METATYPE(std::vector<palpation::hal::ForceSample>)
Q_DECLARE_METATYPE(palpation::acquisition::CaptureThread)
Q_DECLARE_METATYPE(palpation::acquisition::ThreadState)
