#include "gui/device_dialog.h"

#include <hal/v4l2_camera.h>
#include <pipeline/device_options.h>

#include <QComboBox>
#include <QDialogButtonBox>
#include <QFontDatabase>
#include <QFormLayout>
#include <QLabel>
#include <QPlainTextEdit>
#include <QPushButton>
#include <QVBoxLayout>

namespace palpation::gui {

DeviceDialog::DeviceDialog(std::shared_ptr<hal::V4l2Syscalls> sys, const std::string& left, const std::string& right,
                           QWidget* parent)
    : QDialog(parent), sys_(std::move(sys)) {
  setWindowTitle(tr("Capture devices"));
  auto* layout = new QVBoxLayout(this);
  listing_ = new QPlainTextEdit(this);
  listing_->setReadOnly(true);
  listing_->setFont(QFontDatabase::systemFont(QFontDatabase::FixedFont));
  listing_->setMinimumSize(620, 220);
  layout->addWidget(listing_);
  auto* form = new QFormLayout;
  left_ = new QComboBox(this);
  right_ = new QComboBox(this);
  for (auto* box : {left_, right_}) {
    box->setEditable(true);  // any device name (docs/user-guide.md) may be typed
    box->setMinimumContentsLength(40);
  }
  left_->setEditText(QString::fromStdString(left));
  right_->setEditText(QString::fromStdString(right));
  form->addRow(tr("Left camera"), left_);
  form->addRow(tr("Right camera"), right_);
  layout->addLayout(form);
  error_ = new QLabel(this);
  error_->setStyleSheet("color: #c62828;");
  error_->setWordWrap(true);
  layout->addWidget(error_);
  auto* buttons = new QDialogButtonBox(this);
  QPushButton* use = buttons->addButton(tr("Use these devices"), QDialogButtonBox::AcceptRole);
  QPushButton* again = buttons->addButton(tr("Refresh"), QDialogButtonBox::ActionRole);
  buttons->addButton(QDialogButtonBox::Close);
  connect(again, &QPushButton::clicked, this, &DeviceDialog::refresh);
  connect(buttons, &QDialogButtonBox::rejected, this, &QDialog::reject);
  connect(use, &QPushButton::clicked, this, [this] {
    error_->clear();
    emit devicesChosen(QString::fromStdString(this->left()), QString::fromStdString(this->right()));
  });
  layout->addWidget(buttons);
  refresh();
}

void DeviceDialog::refresh() {
  const hal::V4l2Listing l = hal::list_v4l2_devices(sys_ ? *sys_ : *hal::linux_v4l2_syscalls());
  listing_->setPlainText(QString::fromStdString(pipeline::v4l2_listing_text(l)));
  for (auto* box : {left_, right_}) {
    const QString current = box->currentText();
    box->clear();
    for (const auto& d : l.devices) box->addItem(QString::fromStdString(pipeline::camera_name_for(d)));
    box->addItem("sim");
    box->addItem("v4l2-emulator:fps=30");
    box->addItem("v4l2-emulator:fps=60,format=YUYV");
    box->setEditText(current);
  }
}

std::string DeviceDialog::left() const { return left_->currentText().trimmed().toStdString(); }
std::string DeviceDialog::right() const { return right_->currentText().trimmed().toStdString(); }
void DeviceDialog::set_error(const QString& message) { error_->setText(message); }

}  // namespace palpation::gui
