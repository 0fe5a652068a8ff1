// The FTDI USB-serial seam (hal/usb_serial_transport.h): device selection and status stripping
// as pure functions, the baud divisor, and FtdiSerialPort against the emulated FTDI device.
#include <hal/imon_emulator.h>
#include <hal/usb_serial_transport.h>

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

namespace palpation::hal {
namespace {

std::vector<UsbDeviceEntry> bus() {
  return {{0x1d6b, 0x0002, 1, 1, "", "root hub"},
          {0x0403, 0x6001, 1, 5, "FT111", "I-MON"},
          {0x0403, 0x6001, 2, 9, "FT222", "I-MON"},
          {0x0403, 0x6014, 1, 6, "FT333", "other FTDI"}};
}

TEST(UsbSelection, MatchesVidPidBusAddressAndSerial) {
  UsbSelector s;
  s.vid = 0x0403;
  s.pid = 0x6014;
  auto r = select_usb_device(bus(), s);
  ASSERT_TRUE(r.ok()) << r.error.message;
  EXPECT_EQ(*r.value, 3u);
  s.pid = 0x6001;  // two of them
  r = select_usb_device(bus(), s);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error.fault, UsbFault::Ambiguous);
  EXPECT_NE(r.error.message.find("bus 1 address 5 serial FT111"), std::string::npos) << r.error.message;
  EXPECT_NE(r.error.message.find("bus=,address= or serial="), std::string::npos) << r.error.message;
  s.bus = 2;
  s.address = 9;
  r = select_usb_device(bus(), s);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(*r.value, 2u);
  s.bus.reset();
  s.address.reset();
  s.serial = "FT111";
  r = select_usb_device(bus(), s);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(*r.value, 1u);
  s.serial = "nope";
  r = select_usb_device(bus(), s);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error.fault, UsbFault::NotFound);
  EXPECT_NE(r.error.message.find("2 other 0403:6001 present"), std::string::npos) << r.error.message;
  UsbSelector none;
  none.vid = 0x1234;
  none.pid = 0x5678;
  r = select_usb_device(bus(), none);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error.message, "no USB device 1234:5678 found");
}

TEST(FtdiStatus, TwoStatusBytesStrippedFromEveryPacket) {
  // Three 8-byte packets (max packet 8): 6 data bytes each, the last one short, one status-only.
  const std::vector<std::uint8_t> transfer{0x01, 0x60, 'a', 'b', 'c', 'd', 'e', 'f',  //
                                           0x11, 0x60, 'g', 'h', 'i', 'j', 'k', 'l',  //
                                           0x01, 0x62, 'm'};
  std::vector<std::uint8_t> out;
  const FtdiStatusSummary s = strip_ftdi_status(transfer.data(), transfer.size(), 8, out);
  EXPECT_EQ(std::string(out.begin(), out.end()), "abcdefghijklm");
  EXPECT_EQ(s.packets, 3u);
  EXPECT_EQ(s.modem_status, 0x01);
  EXPECT_TRUE(s.line_error());  // 0x02: overrun in the last packet
  out.clear();
  const std::vector<std::uint8_t> idle{0x01, 0x60};
  const FtdiStatusSummary i = strip_ftdi_status(idle.data(), idle.size(), 64, out);
  EXPECT_TRUE(out.empty());
  EXPECT_EQ(i.packets, 1u);
  EXPECT_FALSE(i.line_error());
  // 64-byte packets: status bytes at 0 and 64 only.
  std::vector<std::uint8_t> two(100, 'x');
  two[0] = two[64] = 0x01;
  two[1] = two[65] = 0x60;
  out.clear();
  strip_ftdi_status(two.data(), two.size(), 64, out);
  EXPECT_EQ(out.size(), 96u);
  EXPECT_EQ(std::count(out.begin(), out.end(), 'x'), 96);
}

TEST(FtdiBaud, DivisorsOfTheThreeMegahertzClock) {
  auto d = ftdi::baud_divisor(3'000'000);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->value, 0);
  EXPECT_EQ(d->index, 0);
  d = ftdi::baud_divisor(2'000'000);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->value, 1);
  d = ftdi::baud_divisor(115200);  // 26.04 -> 26
  ASSERT_TRUE(d);
  EXPECT_EQ(d->value, 26);
  EXPECT_NEAR(d->actual_baud, 115384.6, 0.1);
  d = ftdi::baud_divisor(9600);  // 312.5 -> 312 + half (code 1 in bits 14-15)
  ASSERT_TRUE(d);
  EXPECT_EQ(d->value, 0x4138);
  EXPECT_EQ(d->index, 0);
  d = ftdi::baud_divisor(921600);  // 3.255 -> 3.25 (code 2)
  ASSERT_TRUE(d);
  EXPECT_EQ(d->value, 3 | (2 << 14));
  d = ftdi::baud_divisor(300);  // 10000 exactly
  ASSERT_TRUE(d);
  EXPECT_EQ(d->value, 10000);
  EXPECT_FALSE(ftdi::baud_divisor(100));
  EXPECT_FALSE(ftdi::baud_divisor(4'000'000));
}

FtdiPortOptions emulator_port() {
  FtdiPortOptions p;
  p.selector.vid = 0x0403;
  p.selector.pid = 0x6001;
  return p;
}

bool wait_for(std::function<bool()> f, double s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(s);
  while (std::chrono::steady_clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return f();
}

TEST(FtdiPort, ConfiguresTheBridgeAndTalksThroughIt) {
  auto emu = ImonEmulator::create({});
  FtdiSerialPort port(emu, emulator_port());
  auto o = port.open();
  ASSERT_TRUE(o.ok()) << o.error.message;
  EXPECT_EQ(port.serial(), "IMON-EMU-0001");
  const auto req = emu->control_requests();
  auto has = [&](std::uint8_t r, std::uint16_t v) {
    return std::any_of(req.begin(), req.end(), [&](const EmulatedControlRequest& c) { return c.request == r && c.value == v; });
  };
  EXPECT_TRUE(has(ftdi::kReset, ftdi::kResetSio));
  EXPECT_TRUE(has(ftdi::kReset, ftdi::kPurgeRx));
  EXPECT_TRUE(has(ftdi::kReset, ftdi::kPurgeTx));
  EXPECT_TRUE(has(ftdi::kSetBaudRate, 0));          // 3 Mbaud
  EXPECT_TRUE(has(ftdi::kSetData, 0x0008));         // 8N1
  EXPECT_TRUE(has(ftdi::kSetLatencyTimer, 1));
  EXPECT_TRUE(std::any_of(req.begin(), req.end(), [](const EmulatedControlRequest& c) {
    return c.request == ftdi::kSetFlowCtrl && (c.index >> 8) == 1;  // RTS/CTS
  }));
  const std::string idn = "*IDN?\r";
  ASSERT_TRUE(port.write_all(reinterpret_cast<const std::uint8_t*>(idn.data()), idn.size(), 0.1).ok());
  std::string got;
  ASSERT_TRUE(wait_for(
      [&] {
        std::uint8_t b[256];
        auto n = port.read_some(b, sizeof b, 0.01);
        if (n.ok()) got.append(reinterpret_cast<char*>(b), *n.value);
        return !got.empty() && got.back() == '\r';
      },
      1.0));
  EXPECT_EQ(got.substr(1, 15), "Ibsen Photonics");  // after the ACK; no status byte left in it
  EXPECT_EQ(got.find('\x60'), std::string::npos);
  EXPECT_GT(port.stats().packets_in, 0u);
}

TEST(FtdiPort, UnplugIsOneFailureAndTheSameDeviceReopens) {
  auto emu = ImonEmulator::create({});
  FtdiSerialPort port(emu, emulator_port());
  ASSERT_TRUE(port.open().ok());
  emu->unplug();
  std::uint8_t b[64];
  auto n = port.read_some(b, sizeof b, 0.2);
  ASSERT_FALSE(n.ok());
  EXPECT_EQ(n.error.fault, UsbFault::NoDevice);
  EXPECT_NE(n.error.message.find("device unplugged"), std::string::npos) << n.error.message;
  EXPECT_FALSE(port.is_open());
  auto again = port.open();
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error.fault, UsbFault::NotFound);
  EXPECT_NE(again.error.message.find("no USB device 0403:6001 (serial IMON-EMU-0001) found"), std::string::npos)
      << again.error.message;
  emu->replug();
  again = port.open();
  ASSERT_TRUE(again.ok()) << again.error.message;
  EXPECT_EQ(port.stats().unplugs, 1u);
  EXPECT_EQ(port.stats().opens, 2u);
}

TEST(FtdiPort, PermissionDeniedPointsAtTheUdevRule) {
  ImonEmulatorOptions o;
  o.permission_denied = true;
  auto emu = ImonEmulator::create(o);
  FtdiSerialPort port(emu, emulator_port());
  auto r = port.open();
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error.fault, UsbFault::Access);
  EXPECT_NE(r.error.message.find("permission denied"), std::string::npos) << r.error.message;
  EXPECT_NE(r.error.message.find("udev rule in docs/force.md"), std::string::npos) << r.error.message;
  EXPECT_NE(r.error.message.find("ATTR{idVendor}==\"0403\""), std::string::npos) << r.error.message;
  EXPECT_EQ(r.error.message.find('\n'), std::string::npos);
}

}  // namespace
}  // namespace palpation::hal
