// rtms-check's readers: CPU lists, the kernel command line, limits (/proc and
// limits.conf), capabilities, systemd units, /proc/interrupts, network and CAN devices,
// ip(8) output and the program runner.

#include "rtms/check/host.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include "fake_machine.hpp"

namespace rtms::check {
namespace {

using testing::FakeMachine;

TEST(CheckCpuList, ParsesRangesAndSingles) {
  EXPECT_EQ(parse_cpu_list("0-3,8,10-11\n"), (CpuSet{0, 1, 2, 3, 8, 10, 11}));
  EXPECT_EQ(parse_cpu_list("1"), (CpuSet{1}));
  EXPECT_EQ(parse_cpu_list(""), CpuSet{});
  EXPECT_EQ(parse_cpu_list("(null)\n"), CpuSet{});  // nohz_full when unset
  EXPECT_FALSE(parse_cpu_list("3-1"));
  EXPECT_FALSE(parse_cpu_list("a"));
  EXPECT_FALSE(parse_cpu_list("1,,2"));
}

TEST(CheckCpuList, FormatsAsTheKernelDoes) {
  EXPECT_EQ(format_cpu_list({0, 1, 2, 3, 8, 10, 11}), "0-3,8,10-11");
  EXPECT_EQ(format_cpu_list({0, 1}), "0-1");
  EXPECT_EQ(format_cpu_list({}), "");
}

TEST(CheckCmdline, TakesTheLastValueAndStopsAtInitArguments) {
  const std::string line =
      "BOOT_IMAGE=/vmlinuz ro isolcpus=2 quiet isolcpus=managed_irq,domain,1-3 "
      "acpi=\"a b\" -- nohz_full=1";
  EXPECT_EQ(cmdline_value(line, "isolcpus"), "managed_irq,domain,1-3");
  EXPECT_EQ(cmdline_value(line, "acpi"), "a b");
  EXPECT_EQ(cmdline_value(line, "ro"), "");
  EXPECT_FALSE(cmdline_value(line, "nohz_full"));  // after "--": init's, not the kernel's
  EXPECT_FALSE(cmdline_value(line, "isol"));
  EXPECT_EQ(parse_isolcpus("managed_irq,domain,1-3"), (CpuSet{1, 2, 3}));
  EXPECT_EQ(parse_isolcpus("nohz,2,4"), (CpuSet{2, 4}));
}

TEST(CheckProcLimits, ReadsTheSoftColumn) {
  const auto l = parse_proc_limits(
      "Limit                     Soft Limit           Hard Limit           Units     \n"
      "Max locked memory         8388608              16777216             bytes     \n"
      "Max realtime priority     0                    95                   \n");
  ASSERT_TRUE(l.memlock && l.rtprio);
  EXPECT_EQ(*l.memlock, (Limit{false, 8388608}));
  EXPECT_EQ(*l.rtprio, (Limit{false, 0}));
  const auto u = parse_proc_limits("Max locked memory         unlimited            unlimited\n");
  ASSERT_TRUE(u.memlock);
  EXPECT_TRUE(u.memlock->unlimited);
  EXPECT_FALSE(u.rtprio);
}

TEST(CheckBytes, FormatsWithBinaryUnits) {
  EXPECT_EQ(format_bytes(8388608), "8 MiB");
  EXPECT_EQ(format_bytes(65536), "64 KiB");
  EXPECT_EQ(format_bytes(std::uint64_t{1} << 30), "1 GiB");
  EXPECT_EQ(format_bytes(1000), "1000 B");
  EXPECT_EQ(format_bytes(Limit{true, 0}), "unlimited");
}

class CheckLoginLimits : public ::testing::Test {
 protected:
  FakeMachine m{"limits"};
  Account rtms{"rtms", 990, 990, {990, 29}, {"rtms", "audio"}};
};

TEST_F(CheckLoginLimits, UserBeatsGroupBeatsDefaultWhateverTheOrder) {
  m.write("etc/security/limits.conf",
          "# comment\n"
          "rtms   -     rtprio   70\n"
          "@audio -     rtprio   95   # the audio group's\n"
          "*      soft  rtprio   10\n"
          "@audio -     memlock  unlimited\n"
          "*      -     memlock  65536\n");
  const LoginLimits l = login_limits(m.root() / "etc", rtms);
  ASSERT_TRUE(l.rtprio && l.memlock);
  EXPECT_EQ(l.rtprio->soft, (Limit{false, 70}));
  EXPECT_NE(l.rtprio->where.find("limits.conf:2"), std::string::npos) << l.rtprio->where;
  EXPECT_TRUE(l.memlock->soft.unlimited);
}

TEST_F(CheckLoginLimits, LimitsDFollowsInNameOrderAndTheLaterEqualWins) {
  m.write("etc/security/limits.conf", "rtms - rtprio 50\n");
  m.write("etc/security/limits.d/90-rtms.conf", "rtms - rtprio 99\nrtms - memlock 1048576\n");
  m.write("etc/security/limits.d/10-audio.conf", "rtms - rtprio 20\n");
  m.write("etc/security/limits.d/95-other.txt", "rtms - rtprio 1\n");  // not *.conf
  const LoginLimits l = login_limits(m.root() / "etc", rtms);
  ASSERT_TRUE(l.rtprio && l.memlock);
  EXPECT_EQ(l.rtprio->soft, (Limit{false, 99}));
  EXPECT_EQ(l.memlock->soft, (Limit{false, std::uint64_t{1} << 30}));  // KiB in the file
  ASSERT_EQ(l.files.size(), 3U);
  EXPECT_NE(l.files[1].find("10-audio.conf"), std::string::npos);
}

TEST_F(CheckLoginLimits, HardCapsSoftAndOtherUsersDoNotCount) {
  m.write("etc/security/limits.conf",
          "rtms soft rtprio 99\nrtms hard rtprio 40\nroot - memlock unlimited\n"
          "@wheel - memlock unlimited\n%audio - maxlogins 2\n");
  const LoginLimits l = login_limits(m.root() / "etc", rtms);
  ASSERT_TRUE(l.rtprio);
  EXPECT_EQ(l.rtprio->soft, (Limit{false, 40}));
  EXPECT_FALSE(l.memlock);
}

TEST_F(CheckLoginLimits, UidAndGidRanges) {
  m.write("etc/security/limits.conf", "900:999 - rtprio 80\n@29:29 - memlock unlimited\n");
  const LoginLimits l = login_limits(m.root() / "etc", rtms);
  ASSERT_TRUE(l.rtprio);
  EXPECT_EQ(l.rtprio->soft, (Limit{false, 80}));
  EXPECT_FALSE(l.memlock);  // a gid range looks at the primary group (990) only
  m.write("etc/security/limits.conf", "@:29 - memlock unlimited\n:991 - rtprio 80\n");
  const LoginLimits e = login_limits(m.root() / "etc", rtms);
  ASSERT_TRUE(e.memlock);  // an exact gid looks at every group
  EXPECT_FALSE(e.rtprio);
}

TEST(CheckAccounts, RootExists) {
  const auto root = lookup_account("root");
  ASSERT_TRUE(root);
  EXPECT_EQ(root->uid, 0U);
  EXPECT_FALSE(lookup_account("no-such-user-rtms-check"));
  const auto self = lookup_account(::geteuid());
  if (self) {
    EXPECT_EQ(self->uid, ::geteuid());
  }
}

TEST(CheckCapabilities, NamesNumbersAndCapEff) {
  EXPECT_EQ(cap_name(kCapSysNice), "CAP_SYS_NICE");
  EXPECT_EQ(cap_number("cap_ipc_lock"), kCapIpcLock);
  EXPECT_EQ(cap_number("SYS_NICE"), kCapSysNice);
  EXPECT_EQ(cap_number("CAP_CHECKPOINT_RESTORE"), kCapLast);
  EXPECT_FALSE(cap_number("CAP_FLY"));
  EXPECT_EQ(format_caps(0x804000), "CAP_IPC_LOCK CAP_SYS_NICE");
  EXPECT_EQ(format_caps(0), "none");
  EXPECT_EQ(parse_cap_eff("CapInh:\t0000000000000000\nCapEff:\t000001fffeffffff\n"),
            CapSet{0x1fffeffffff});
  EXPECT_FALSE(parse_cap_eff("Name:\tx\n"));
}

TEST(CheckUnit, LimitsValues) {
  EXPECT_EQ(parse_unit_limit("infinity", true), (Limit{true, 0}));
  EXPECT_EQ(parse_unit_limit("64M", true), (Limit{false, 64ULL << 20}));
  EXPECT_EQ(parse_unit_limit("8K:16K", true), (Limit{false, 8192}));
  EXPECT_EQ(parse_unit_limit("99", false), (Limit{false, 99}));
  EXPECT_FALSE(parse_unit_limit("lots", false));
  EXPECT_FALSE(parse_unit_limit("", true));
}

TEST(CheckUnit, ReadsServiceSettingsAndDropIns) {
  FakeMachine m("unit");
  m.write("rtms-slave.service",
          "[Unit]\nDescription=rtms slave\nUser=ignored\n\n[Service]\nType=notify\n"
          "User=rtms\nLimitRTPRIO=80\nLimitMEMLOCK=infinity\n"
          "AmbientCapabilities=CAP_SYS_NICE \\\n    CAP_NET_ADMIN\n"
          "# LimitRTPRIO=1\n");
  m.write("rtms-slave.service.d/20-caps.conf",
          "[Service]\nAmbientCapabilities=\nAmbientCapabilities=CAP_SYS_NICE\n"
          "AmbientCapabilities=CAP_IPC_LOCK\n");
  m.write("rtms-slave.service.d/10-prio.conf", "[Service]\nLimitRTPRIO=99\n");
  const auto u = read_unit(m.root() / "rtms-slave.service");
  ASSERT_TRUE(u);
  EXPECT_EQ(u->user, "rtms");
  EXPECT_EQ(u->rtprio, (Limit{false, 99}));
  EXPECT_EQ(u->memlock, (Limit{true, 0}));
  EXPECT_EQ(u->ambient, CapSet{0x804000});  // the empty line reset CAP_NET_ADMIN away
  ASSERT_EQ(u->dropins.size(), 2U);
  EXPECT_TRUE(u->problems.empty());
  EXPECT_FALSE(read_unit(m.root() / "absent.service"));

  // An /etc drop-in of the same name replaces the unit's own; the rest merge by name.
  m.write("etc.d/20-caps.conf",
          "[Service]\nAmbientCapabilities=\nAmbientCapabilities=CAP_SYS_NICE\n");
  m.write("etc.d/30-user.conf", "[Service]\nUser=operator\n");
  const auto e = read_unit(m.root() / "rtms-slave.service", {m.root() / "etc.d"});
  ASSERT_TRUE(e);
  EXPECT_EQ(e->ambient, CapSet{1} << kCapSysNice);
  EXPECT_EQ(e->user, "operator");
  ASSERT_EQ(e->dropins.size(), 3U);
  EXPECT_EQ(e->dropins[1], m.root() / "etc.d/20-caps.conf");
}

TEST(CheckUnit, InvertedCapabilitiesAndBadValues) {
  FakeMachine m("unit-bad");
  m.write("u.service",
          "[Service]\nAmbientCapabilities=~CAP_SYS_ADMIN\nLimitMEMLOCK=plenty\n"
          "AmbientCapabilities=CAP_WISHES\n");
  const auto u = read_unit(m.root() / "u.service");
  ASSERT_TRUE(u);
  EXPECT_TRUE(has_cap(u->ambient, kCapSysNice));
  EXPECT_FALSE(has_cap(u->ambient, 21));  // CAP_SYS_ADMIN
  EXPECT_FALSE(u->memlock);
  EXPECT_EQ(u->problems.size(), 2U);
}

TEST(CheckInterrupts, NumberedLinesWithChipAndActions) {
  const auto lines = parse_interrupts(
      "           CPU0       CPU1       \n"
      "  16:          5          0   IO-APIC  16-fasteoi   ehci_hcd:usb1, eth1\n"
      "  38:          0        651 PCI-MSIX-0000:00:03.0   1-edge      virtio2-input.0\n"
      " NMI:          0          0   Non-maskable interrupts\n"
      " ERR:          0\n");
  ASSERT_EQ(lines.size(), 2U);
  EXPECT_EQ(lines[0].irq, 16);
  EXPECT_EQ(lines[0].chip, "IO-APIC");
  EXPECT_EQ(lines[0].actions, (std::vector<std::string>{"16-fasteoi", "ehci_hcd:usb1", "eth1"}));
  EXPECT_EQ(lines[1].chip, "PCI-MSIX-0000:00:03.0");
}

TEST(CheckInterrupts, DeviceIrqsMatchWholeNamesAndThePciAddress) {
  const auto lines = parse_interrupts(
      "           CPU0\n"
      "  40:  1   PCI-MSI-0000:05:00.0  0-edge  other\n"
      "  41:  1   IO-APIC  17-fasteoi  eth0-TxRx-0\n"
      "  42:  1   IO-APIC  18-fasteoi  eth01\n"
      "  43:  1   IO-APIC  19-fasteoi  virtio2-input.0\n");
  NetDevice d{"eth0", "virtio2", "0000:05:00.0", {}, 0};
  EXPECT_EQ(device_irqs(d, lines), (std::set<int>{40, 41, 43}));
  NetDevice legacy{"eth5", "0000:07:00.0", "0000:07:00.0", {}, 11};
  EXPECT_EQ(device_irqs(legacy, lines), (std::set<int>{11}));
  NetDevice msi{"eth5", "0000:07:00.0", "0000:07:00.0", {60, 61}, 11};
  EXPECT_EQ(device_irqs(msi, lines), (std::set<int>{60, 61}));  // INTx idle under MSI
}

TEST(CheckNetDevices, FindsHardwareAndItsPciAncestor) {
  FakeMachine m("net");
  m.make_ready_rt_pc();
  const auto devs = net_devices(m.root() / "sys");
  ASSERT_EQ(devs.size(), 2U);  // lo has no device
  EXPECT_EQ(devs[0].name, "can0");
  EXPECT_EQ(devs[0].device, "1-2:1.0");
  EXPECT_EQ(devs[0].pci_address, "0000:00:14.0");  // the xHCI controller behind the USB adapter
  EXPECT_EQ(devs[0].msi_irqs, (std::set<int>{124}));
  EXPECT_EQ(devs[1].name, "enp3s0");
  EXPECT_EQ(devs[1].pci_address, "0000:03:00.0");
  EXPECT_EQ(devs[1].msi_irqs, (std::set<int>{125, 126, 127}));
  EXPECT_EQ(devs[1].legacy_irq, 16);
}

TEST(CheckCan, InterfacesAndIpDetails) {
  FakeMachine m("can");
  m.make_ready_rt_pc();
  m.write("sys/class/net/vcan0/type", "280\n");
  m.write("sys/class/net/vcan0/operstate", "unknown\n");
  m.write("sys/class/net/vcan0/flags", "0xc1\n");
  const auto ifs = can_interfaces(m.root() / "sys");
  ASSERT_EQ(ifs.size(), 2U);
  EXPECT_EQ(ifs[0].name, "can0");
  EXPECT_TRUE(ifs[0].admin_up);
  EXPECT_EQ(ifs[0].tx_queue_len, 100);
  EXPECT_EQ(ifs[1].name, "vcan0");  // found by type 280, not by name
  EXPECT_TRUE(ifs[1].admin_up);
  EXPECT_FALSE(ifs[1].tx_queue_len);

  const CanDetails d = parse_ip_details(
      "5: can0: <NOARP,UP,LOWER_UP,ECHO> mtu 16 qdisc pfifo_fast state UP qlen 10\n"
      "    can <BERR-REPORTING> state BUS-OFF (berr-counter tx 248 rx 0) restart-ms 0\n"
      "\t  bitrate 500000 sample-point 0.875\n"
      "\t  dbitrate 2000000 dsample-point 0.750\n");
  EXPECT_EQ(d.bitrate_bps, 500000);
  EXPECT_EQ(d.can_state, "BUS-OFF");
  EXPECT_FALSE(
      parse_ip_details("3: vcan0: <NOARP,UP,LOWER_UP> mtu 72 state UNKNOWN\n").bitrate_bps);
}

TEST(CheckRunProgram, OutputExitCodesAndMissingPrograms) {
  std::string err;
  EXPECT_EQ(run_program({"sh", "-c", "echo hello; echo to-stderr >&2"}, err), "hello\nto-stderr\n");
  EXPECT_FALSE(run_program({"sh", "-c", "echo no such device >&2; exit 1"}, err));
  EXPECT_EQ(err, "sh exited with 1: no such device");
  EXPECT_FALSE(run_program({"/nonexistent/ip", "link"}, err));
  EXPECT_NE(err.find("/nonexistent/ip"), std::string::npos) << err;
}

}  // namespace
}  // namespace rtms::check
