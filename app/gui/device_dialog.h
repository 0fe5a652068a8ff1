#pragma once
// Capture > Devices...: the video capture devices found (V4L2, as `palpation devices` lists
// them) and the left / right camera to use, offered from what was found (by serial, so the two
// grabbers are never told apart by /dev/videoN order), the simulated rig and the V4L2 emulator.
// "Use these devices" hands the names to MainWindow::use_devices.

#include <hal/v4l2_syscalls.h>

#include <QDialog>

#include <memory>
#include <string>

class QComboBox;
class QLabel;
class QPlainTextEdit;

namespace palpation::gui {

class DeviceDialog final : public QDialog {
  Q_OBJECT

 public:
  // sys: where devices are looked for (the real system calls, or an emulator in tests).
  DeviceDialog(std::shared_ptr<hal::V4l2Syscalls> sys, const std::string& left, const std::string& right,
               QWidget* parent = nullptr);

  std::string left() const;
  std::string right() const;
  QComboBox* left_box() const { return left_; }
  QComboBox* right_box() const { return right_; }
  QPlainTextEdit* listing() const { return listing_; }
  void set_error(const QString& message);

 public slots:
  void refresh();  // looks for devices again

 signals:
  void devicesChosen(const QString& left, const QString& right);

 private:
  std::shared_ptr<hal::V4l2Syscalls> sys_;
  QPlainTextEdit* listing_ = nullptr;
  QComboBox* left_ = nullptr;
  QComboBox* right_ = nullptr;
  QLabel* error_ = nullptr;
};

}  // namespace palpation::gui
