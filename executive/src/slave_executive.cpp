#include "rtms/executive/slave_executive.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <fstream>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "rtms/control/hard_stop.hpp"
#include "rtms/control/limits.hpp"
#include "rtms/drivers/can/candump.hpp"
#include "rtms/drivers/can/replay.hpp"
#include "rtms/executive/fault_codes.hpp"
#include "rtms/executive/json.hpp"
#include "rtms/executive/record_fields.hpp"

namespace rtms::executive {

using control::kRadToDeg;

template <typename V>
void SlaveRecord::visit(V& v) const {
  v.real("t_s", t_s, 6);
  v.text("state", rt::to_string(static_cast<rt::SupervisorState>(state)));
  const std::pair<const char*, const std::array<double, 6>*> sixes[] = {
      {"m", &m_deg}, {"th", &th_deg}, {"thd", &thd_deg}, {"q", &q_deg}};
  for (const auto& [p, a] : sixes)
    for (std::size_t i = 0; i < 6; ++i) v.real(indexed_name(p, i + 1, "_deg"), (*a)[i], 6);
  for (std::size_t i = 0; i < 6; ++i) v.real(indexed_name("u", i + 1, ""), u_nm[i], 6);
  for (std::size_t i = 0; i < 3; ++i) v.real(indexed_name("tau", i + 1, ""), tau[i], 6);
  const std::pair<const char*, const std::array<double, 3>*> threes[] = {
      {"F_", &F}, {"Ft_", &Ft}, {"Fd_", &Fd}};
  for (const auto& [p, a] : threes)
    for (std::size_t i = 0; i < 3; ++i) v.real(std::string(p) + "xyz"[i], (*a)[i], 6);
  v.real("wake_us", wake_us, 3);
  v.real("compute_us", compute_us, 3);
  v.real("rx_age_ms", rx_age_ms, 3);
  v.count("flags", flags);
  v.count("rx_seq", rx_seq);
  v.count("buttons", buttons);
  v.count("engaged", engaged);
  for (std::size_t i = 0; i < 6; ++i) v.real(indexed_name("off", i + 1, "_deg"), offset_deg[i], 6);
}

void SlaveRecord::csv_header(std::FILE* f) { write_csv_header<SlaveRecord>(f); }
void SlaveRecord::csv_row(std::FILE* f) const { write_csv_row(f, *this); }
Json SlaveRecord::to_json() const { return record_json(*this); }
Json SlaveRecord::json_schema() {
  return record_schema<SlaveRecord>(
      "rtms.SlaveCycle", "one cycle of rtms-slave: the telemetry CSV's columns (docs/programs.md)");
}

// `--record-can`: a non-rt thread drains every recording monitor every 10 ms into one
// candump file. A batch from all interfaces is sorted by time before it is written, so
// the file is in time order across interfaces (each monitor's own frames already are).
// The rt thread never touches the file: it only fills the monitors' rings.
class SlaveExecutive::CanRecorder {
 public:
  static constexpr auto kDrainInterval = std::chrono::milliseconds(10);

  /// Opens (truncates) `path`. Set-up: throws naming the file and the system's reason.
  explicit CanRecorder(std::string path) : path_(std::move(path)) {
    out_.open(path_, std::ios::out | std::ios::trunc);
    if (!out_)
      throw std::runtime_error("--record-can: cannot open '" + path_ +
                               "' for writing: " + std::strerror(errno));
  }
  CanRecorder(const CanRecorder&) = delete;
  CanRecorder& operator=(const CanRecorder&) = delete;
  ~CanRecorder() { stop(); }

  /// The monitors that record, one candump writer each. Set-up, before start().
  void attach(const std::vector<std::shared_ptr<drivers::can::BusMonitor>>& monitors) {
    for (const auto& m : monitors)
      if (m->recording())
        sources_.push_back({m, drivers::can::CandumpWriter(out_, m->interface())});
    // A batch holds at most one full ring per interface.
    batch_.reserve(sources_.size() * drivers::can::RecordingTransport::kRingCapacity);
  }
  [[nodiscard]] bool empty() const noexcept { return sources_.empty(); }

  /// Starts the writer thread from the main thread, so it keeps its normal scheduler
  /// (the rt thread alone is SCHED_FIFO), as the telemetry writer does.
  void start() {
    if (thread_.joinable()) return;
    stopping_ = false;
    thread_ = std::thread([this] { write_loop(); });
  }
  /// Stops the writer, then writes what the rt thread left (call it after the rt thread
  /// stopped). Idempotent.
  void stop() {
    if (thread_.joinable()) {
      {
        const std::lock_guard<std::mutex> lock(mutex_);
        stopping_ = true;
      }
      wake_.notify_one();
      thread_.join();
    }
    drain();
    out_.flush();
  }

  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  /// Lines written so far. Any thread.
  [[nodiscard]] std::uint64_t frames() const noexcept {
    return frames_.load(std::memory_order_relaxed);
  }
  /// Frames the monitors' rings lost (their reports' recording_dropped, summed).
  [[nodiscard]] std::uint64_t dropped() const {
    std::uint64_t d = 0;
    for (const auto& s : sources_) d += s.monitor->report().recording_dropped;
    return d;
  }

 private:
  struct Source {
    std::shared_ptr<drivers::can::BusMonitor> monitor;
    drivers::can::CandumpWriter writer;
  };
  struct Entry {
    std::int64_t t_ns;
    std::size_t source;
    drivers::can::CanFrame frame;
  };

  /// A batch every kDrainInterval until stop(), which writes the last one itself.
  void write_loop() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!wake_.wait_for(lock, kDrainInterval, [this] { return stopping_; })) {
      lock.unlock();
      drain();
      lock.lock();
    }
  }

  /// One batch: everything each monitor holds now (at most a ring's worth each, so a
  /// busy bus cannot keep the batch open), sorted by time, written, flushed.
  void drain() {
    batch_.clear();
    drivers::can::RecordedFrame r;
    for (std::size_t i = 0; i < sources_.size(); ++i)
      for (std::size_t n = 0; n < drivers::can::RecordingTransport::kRingCapacity &&
                              sources_[i].monitor->pop_recorded(r);
           ++n)
        batch_.push_back({r.t_ns, i, r.frame});
    if (batch_.empty()) return;
    std::stable_sort(batch_.begin(), batch_.end(),
                     [](const Entry& a, const Entry& b) { return a.t_ns < b.t_ns; });
    for (const Entry& e : batch_) sources_[e.source].writer.write(e.t_ns, e.frame);
    out_.flush();
    frames_.fetch_add(batch_.size(), std::memory_order_relaxed);
  }

  std::string path_;
  std::ofstream out_;
  std::vector<Source> sources_;
  std::vector<Entry> batch_;  ///< the writer thread's, reused
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;  ///< under mutex_
  std::atomic<std::uint64_t> frames_{0};
};

// The cycle. Everything it touches was allocated before the first cycle; each step is
// rt-safe (noexcept, no allocation, bounded).
class SlaveExecutive::Task final : public rt::CycleTask {
 public:
  /// Until the first master sample, the master is taken to be where the arm is (the
  /// inverse of the joint map), so HOLD's target and the telemetry start there.
  Task(SlaveExecutive& e, const kinematics::JointVec& q_now) : e_(e) {
    const auto& map = e.config_.control.joint_map;
    const kinematics::JointVec m =
        control::master_angles_for(map, control::initial_state(map, q_now), q_now);
    for (std::size_t i = 0; i < 6; ++i) theta_m_[i] = m[static_cast<int>(i)];
  }

  void on_cycle(const rt::CycleInfo& info) noexcept override {
    // First thing after the wake-up: a CAN bus in cycle_start placement sends its SYNC
    // here, before the encoder read and the compute, so the SYNC's timing is the
    // wake-up's alone; the other drivers do nothing. One send each: on a rig the order
    // costs a few µs; on the virtual rig the drives' bus runs the simulated arm inside
    // its sends, so it goes second and delays neither SYNC.
    e_.encoder_->cycle_start();
    e_.servo_->cycle_start();
    now_ns_ = info.wake_ns;
    t_ns_ = e_.core_.session_time_ns(info);
    if (e_.options_.inject_rt_hang_after_s > 0 &&
        rt::ns_to_s(t_ns_) >= e_.options_.inject_rt_hang_after_s)
      for (;;) ::pause();  // the injected hang: blocked, no heartbeat, no CPU burnt

    read_inputs();
    // The phase lock moves the next deadline towards guard after the master's arrivals.
    e_.core_.loop().shift_next_deadline(e_.phase_.update(info.deadline_ns, rx_new_, in_.rx_ns));
    supervise();
    const control::ControlOutput& o = compute(info);
    judge(o);
    actuate(o);
    publish(o);
  }

  void after_cycle(const rt::CycleTiming& t) noexcept override {
    rec_.wake_us = rt::ns_to_us(t.info.wake_latency_ns);
    rec_.compute_us = rt::ns_to_us(t.compute_ns);
    // Replay runs in virtual time, as fast as it can: there it waits for the writer
    // rather than drop a row. (The rt loop never waits: a full ring drops and counts.)
    e_.telemetry_.offer(rec_, e_.options_.track != nullptr);
  }

 private:
  /// The encoder, the servo's status and the newest master sample.
  void read_inputs() noexcept {
    rx_new_ = false;
    enc_ = e_.encoder_->read(reading_);
    servo_ = e_.servo_->status();
    if (e_.options_.track != nullptr) {
      const drivers::MasterTrack& track = *e_.options_.track;
      const kinematics::JointVec m = track.sample(track.start_s() + rt::ns_to_s(t_ns_));
      for (int i = 0; i < 6; ++i) theta_m_[static_cast<std::size_t>(i)] = m[i];
      buttons_ = track.buttons_at(track.start_s() + rt::ns_to_s(t_ns_));
      last_rx_ns_ = now_ns_;
      have_master_ = true;
      e_.supervisor_.note_input(now_ns_);
    } else if ((rx_new_ = e_.link_->poll_newest(in_))) {
      // The link passes each session's samples in sequence order only (sequence.hpp), so
      // a sample popped is a new one: its sequence number advanced. A master whose device
      // faulted says so in its samples: their angles are not followed, so the input goes
      // stale and the arm holds (HOLD after input_timeout_ms) until it is well again.
      if (in_.message.state != net::PeerState::kFault) {
        theta_m_ = in_.message.joint_rad;
        buttons_ = in_.message.buttons;
        last_rx_ns_ = in_.rx_ns;
        have_master_ = true;
        e_.supervisor_.note_input(in_.rx_ns);
      } else {
        e_.master_fault_samples_.fetch_add(1, std::memory_order_relaxed);
      }
    }
  }

  /// The drivers' faults, start-up, the operator's requests, then the state's actions on
  /// the servos.
  void supervise() noexcept {
    rt::Supervisor& sup = e_.supervisor_;
    // In BOOT the drivers may still be starting (a CANopen encoder reads kDown until its
    // start-up is done): not a fault yet, and BOOT → READY waits for a good reading.
    const bool booting = sup.state() == rt::SupervisorState::kBoot;
    if (!booting && (enc_ == drivers::IoStatus::kFault || enc_ == drivers::IoStatus::kDown))
      sup.fault(now_ns_, rt::Reason::kDriverFault, kFaultDetailEncoder);
    if (servo_.fault)
      sup.fault(now_ns_, rt::Reason::kDriverFault, servo_fault_detail(servo_.fault_axes));

    if (sup.state() == rt::SupervisorState::kBoot && enc_ == drivers::IoStatus::kOk)
      sup.mark_ready(now_ns_);
    if (e_.options_.autostart && sup.state() == rt::SupervisorState::kReady) sup.start(now_ns_);
    if (e_.core_.stop_requested() && !stopping_) {
      sup.stop(now_ns_);
      stopping_ = true;
    }
    operator_reset(sup);
    sup.note_phase_lock(e_.phase_.locked());
    sup.update(now_ns_);

    act_ = sup.actions();
    if (act_.servos_enabled) {
      if (!servo_.enabled && !servo_.enabling && !servo_.fault) e_.servo_->enable();
    } else if (servo_.enabled || servo_.enabling) {
      e_.servo_->disable();
    }
  }

  /// The operator's reset (SIGUSR1): the drives first, then the supervisor. A CANopen
  /// drive takes cycles to leave fault (the reset edge, or the whole start-up after a lost
  /// bus), so the supervisor leaves FAULT only once the servo reports no fault — else it
  /// would latch the same fault again the next cycle. A request while one runs is
  /// ignored (a second reset edge would restart the drives' start-up); one that has not
  /// cleared the servo after kResetTimeout_s ends, FAULT stays, and a new request retries.
  void operator_reset(rt::Supervisor& sup) noexcept {
    const bool requested = e_.reset_requested_.exchange(false, std::memory_order_acq_rel);
    if (sup.state() != rt::SupervisorState::kFault) {
      resetting_ = false;
      return;
    }
    if (requested && !resetting_) {
      e_.servo_->reset_fault();
      resetting_ = true;
      reset_started_ns_ = now_ns_;
      return;  // this cycle's status was read before the reset began
    }
    if (!resetting_) return;
    if (!servo_.fault) {
      sup.reset(now_ns_);
      resetting_ = false;
    } else if (now_ns_ - reset_started_ns_ > rt::s_to_ns(kResetTimeout_s)) {
      resetting_ = false;
    }
  }

  /// The control chain in the mode the supervisor allows.
  const control::ControlOutput& compute(const rt::CycleInfo& info) noexcept {
    in_ctl_.mode = act_.follow_master    ? control::ControlMode::kRun
                   : act_.servos_enabled ? control::ControlMode::kHold
                                         : control::ControlMode::kOff;
    for (int i = 0; i < 6; ++i) in_ctl_.theta_m_rad[i] = theta_m_[static_cast<std::size_t>(i)];
    in_ctl_.master_joint_rad = in_ctl_.theta_m_rad.head<3>();
    in_ctl_.q_rad = reading_.q_rad;
    in_ctl_.qdot_rad_s = reading_.qdot_rad_s;
    in_ctl_.qdot_measured = reading_.qdot_valid;
    in_ctl_.dt_s = e_.core_.cycle_dt_s(info);
    in_ctl_.buttons = buttons_;
    // A scale request from the main thread (reload, tests): the step applies it once the
    // operator is disengaged.
    if (std::array<double, 6> scale{}; e_.scale_requests_.fetch(scale))
      (void)e_.control_.request_scale(scale);
    return e_.control_.step(in_ctl_);
  }

  /// The limits the arm must never pass: a measurement that cannot be trusted, a joint
  /// beyond its hard stop (a broken sensor or a broken arm). Either faults, and actuate()
  /// then sends zero torque in this very cycle.
  void judge(const control::ControlOutput& o) noexcept {
    rt::Supervisor& sup = e_.supervisor_;
    if (o.flags & control::kFlagMeasurementInvalid)
      sup.fault(now_ns_, rt::Reason::kNonFinite, kFaultDetailMeasurement);
    if (const int joint =
            control::first_joint_beyond_hard_stop(e_.config_.hard_stops, reading_.q_rad);
        joint != 0)
      sup.fault(now_ns_, rt::Reason::kLimitViolation, joint);
  }

  void actuate(const control::ControlOutput& o) noexcept {
    const bool drive = e_.supervisor_.actions().servos_enabled;
    (void)e_.servo_->command(drive ? o.u_nm : kinematics::JointVec::Zero());
  }

  /// Feedback to the master, the telemetry row, the heartbeat; and the stop's end.
  void publish(const control::ControlOutput& o) noexcept {
    if (e_.link_) {
      net::SlaveFeedback fb;
      for (int i = 0; i < 3; ++i) {
        fb.force_n[static_cast<std::size_t>(i)] = o.Fd_n[i];
        fb.master_torque_nm[static_cast<std::size_t>(i)] = o.tau_m_nm[i];
      }
      fb.has_master_torque = true;
      for (int i = 0; i < 6; ++i) fb.joint_rad[static_cast<std::size_t>(i)] = reading_.q_rad[i];
      fb.state = net::to_peer_state(e_.supervisor_.state());
      (void)e_.link_->send(fb);
    }

    fill_record(o);
    publish_operator(o);
    // The link's quality over the cycles that follow the master.
    if (e_.link_ && act_.follow_master) {
      e_.rx_quality_.note(rx_new_);
      if (rx_new_) e_.counted_age_.record_ns(now_ns_ - in_.rx_ns);
    }
    for (std::size_t i = 0; i < control::kControlFlagCount; ++i)
      if (o.flags & (1u << i))
        e_.flag_cycles_[i].store(e_.flag_cycles_[i].load(std::memory_order_relaxed) + 1,
                                 std::memory_order_relaxed);
    e_.core_.beat();
    if (!e_.operational_.load(std::memory_order_relaxed) && e_.servo_->status().enabled)
      e_.operational_.store(true, std::memory_order_release);

    if (stopping_) {
      // Torque is already zero and the drives disable; end once the force the master
      // renders has faded through the slew limiter (kStopTimeout_s at the most).
      if (stop_started_ns_ < 0) stop_started_ns_ = now_ns_;
      if ((o.Fd_n.isZero(0.0) && !e_.servo_->status().enabled) ||
          now_ns_ - stop_started_ns_ > rt::s_to_ns(kStopTimeout_s))
        e_.core_.end_loop();
    }
  }

  /// The operator's controls for the status line and the summary (relaxed stores).
  void publish_operator(const control::ControlOutput& o) noexcept {
    auto& r = e_.operator_;
    const control::ControlState& cs = e_.control_.state();
    r.phase.store(static_cast<std::uint8_t>(o.engage), std::memory_order_relaxed);
    r.buttons.store(buttons_, std::memory_order_relaxed);
    for (std::size_t i = 0; i < 6; ++i) {
      r.offset_rad[i].store(cs.map.offset_rad[i], std::memory_order_relaxed);
      r.scale[i].store(cs.map.scale[i], std::memory_order_relaxed);
    }
    r.scale_pending.store(cs.op.scale_pending, std::memory_order_relaxed);
    r.engagements.store(cs.op.engagements, std::memory_order_relaxed);
    r.clutches.store(cs.op.clutches, std::memory_order_relaxed);
    r.deadman_releases.store(cs.op.deadman_releases, std::memory_order_relaxed);
    r.scale_changes.store(cs.op.scale_changes, std::memory_order_relaxed);
    r.engage_step_max_rad.store(cs.op.engage_step_max_rad, std::memory_order_relaxed);
  }

  void fill_record(const control::ControlOutput& o) noexcept {
    rec_.t_s = rt::ns_to_s(t_ns_);
    rec_.state = static_cast<std::uint8_t>(e_.supervisor_.state());
    for (std::size_t i = 0; i < 6; ++i) {
      const int k = static_cast<int>(i);
      rec_.m_deg[i] = theta_m_[i] * kRadToDeg;
      rec_.th_deg[i] = o.theta_rad[k] * kRadToDeg;
      rec_.thd_deg[i] = o.theta_d_rad[k] * kRadToDeg;
      rec_.q_deg[i] = reading_.q_rad[k] * kRadToDeg;
      rec_.u_nm[i] = o.u_nm[k];
    }
    for (std::size_t i = 0; i < 3; ++i) {
      const int k = static_cast<int>(i);
      rec_.tau[i] = o.tau_d_nm[k];
      rec_.F[i] = o.F_n[k];
      rec_.Ft[i] = o.Ft_n[k];
      rec_.Fd[i] = o.Fd_n[k];
    }
    rec_.rx_age_ms = have_master_ ? rt::ns_to_ms(now_ns_ - last_rx_ns_) : -1.0;
    rec_.flags = o.flags;
    rec_.rx_seq = in_.meta.seq;
    rec_.buttons = buttons_;
    rec_.engaged = o.engage != control::EngagePhase::kDisengaged ? 1 : 0;
    const auto& offsets = e_.control_.state().map.offset_rad;
    for (std::size_t i = 0; i < 6; ++i) rec_.offset_deg[i] = offsets[i] * kRadToDeg;
  }

  SlaveExecutive& e_;
  // This cycle's facts, written by the steps in order.
  std::int64_t now_ns_ = 0;  ///< wake time on the loop's clock
  std::int64_t t_ns_ = 0;    ///< the same on the telemetry's time base
  drivers::IoStatus enc_ = drivers::IoStatus::kDown;
  drivers::JointReading reading_{};
  drivers::ServoStatus servo_{};
  rt::SupervisorActions act_{};
  // Kept across cycles.
  net::Received<net::MasterSample> in_{};
  bool rx_new_ = false;  ///< this cycle consumed a new master sample
  std::array<double, 6> theta_m_{};
  std::uint32_t buttons_ = 0;  ///< the newest followed sample's stylus buttons
  std::int64_t last_rx_ns_ = 0;
  bool have_master_ = false;
  control::ControlInput in_ctl_{};
  SlaveRecord rec_{};
  bool stopping_ = false;
  bool resetting_ = false;  ///< the operator's reset waits for the servo
  std::int64_t reset_started_ns_ = 0;
  std::int64_t stop_started_ns_ = -1;
};

namespace {
/// The supervisor's config, with the wait for the phase lock when the lock is on and
/// samples come over the link (a replayed track has no arrivals to lock to).
rt::SupervisorConfig supervisor_config(const config::SlaveConfig& config,
                                       const SlaveOptions& options) {
  rt::SupervisorConfig s = config.supervisor;
  const bool lock = config.loop.phase.mode != rt::PhaseLockMode::kOff && options.track == nullptr;
  s.phase_lock_wait_ns = lock ? config.loop.phase.wait_ns : 0;
  return s;
}
}  // namespace

SlaveExecutive::SlaveExecutive(const config::SlaveConfig& config, rt::Clock& clock,
                               SlaveOptions options)
    : config_(config),
      options_(std::move(options)),
      core_("rtms-slave", config.loop, config.config_dir, clock, options_),
      control_(config.control),
      supervisor_(supervisor_config(config, options_)),
      phase_(config.loop.phase, config.loop.loop.period_ns),
      telemetry_(config.telemetry, options_.telemetry_path, "rtms-slave", "slave"),
      counted_age_(config.net.rx_age_histogram_max_ns, config.net.histogram_bin_ns) {
  // The log file first: a path that cannot be written fails before any bus opens.
  if (!options_.record_can_path.empty()) {
    can_recorder_ = std::make_unique<CanRecorder>(options_.record_can_path);
    core_.drivers().record_can = true;
  }
  encoder_ = drivers::open_encoder(config.encoder.name, config.encoder.params, core_.drivers());
  ExecutiveCore::reject_unused(config.encoder.params);
  servo_ = drivers::open_servo(config.servo.name, config.servo.params, core_.drivers());
  ExecutiveCore::reject_unused(config.servo.params);
  if (options_.on_drivers_opened) options_.on_drivers_opened(core_.drivers());
  can_monitors_ = core_.drivers().find<drivers::can::BusMonitors>(drivers::can::kBusMonitorsKey);
  driver_log_ = core_.drivers().find<drivers::DriverLog>(drivers::kDriverLogKey);
  if (can_recorder_) {
    can_recorder_->attach(can_monitors());
    if (can_recorder_->empty())
      throw std::runtime_error(
          "--record-can: no CAN driver in this config (drivers.servo/encoder are " +
          config.servo.name + " and " + config.encoder.name + ")");
  }
  if (options_.wrap_encoder) encoder_ = options_.wrap_encoder(std::move(encoder_));
  if (options_.wrap_servo) servo_ = options_.wrap_servo(std::move(servo_));
  if (options_.track == nullptr) {
    net::LinkConfig net = config.net;
    net.send_period_ns = config.loop.loop.period_ns;  // the link thread paces to our sends
    link_ = std::make_unique<net::SlaveLink>(net, clock);
  }
  // The arm's position now is where the shaped target starts: enabling never jumps.
  drivers::JointReading first;
  (void)encoder_->read(first);
  control_.reset(first.q_rad);
  core_.loop().attach_supervisor(&supervisor_);
  requested_scale_ = config.control.joint_map.scale;
  for (std::size_t i = 0; i < 6; ++i) {
    operator_.scale[i].store(control_.state().map.scale[i], std::memory_order_relaxed);
    operator_.offset_rad[i].store(control_.state().map.offset_rad[i], std::memory_order_relaxed);
  }
  task_ = std::make_unique<Task>(*this, first.q_rad);
}

bool SlaveExecutive::request_scale(const std::array<double, 6>& scale) noexcept {
  if (!control::scale_within_bounds(scale)) return false;
  requested_scale_ = scale;
  scale_requests_.publish(scale);
  return true;
}

std::vector<std::string> SlaveExecutive::reload() {
  const std::string restart = "; other keys take effect only on a restart";
  if (config_.file.empty()) return {core_.line("reload: no config file to re-read")};
  config::SlaveConfig fresh;
  try {
    fresh = config::load_slave_config(config_.file, config_.overrides);
  } catch (const config::ConfigErrors& e) {
    std::vector<std::string> lines{core_.line("reload: " + config_.file + " has " +
                                              std::to_string(e.errors().size()) +
                                              " error(s); nothing changed:")};
    for (const auto& err : e.errors()) lines.push_back(core_.line("  " + err));
    return lines;
  } catch (const std::exception& e) {
    return {core_.line(std::string("reload: ") + e.what() + "; nothing changed")};
  }
  const std::array<double, 6>& scale = fresh.control.joint_map.scale;
  auto text = [](const std::array<double, 6>& a) {
    std::string t = "[";
    char b[24];
    for (std::size_t i = 0; i < a.size(); ++i) {
      std::snprintf(b, sizeof b, "%s%g", i ? ", " : "", a[i]);
      t += b;
    }
    return t + "]";
  };
  if (scale == requested_scale_)
    return {core_.line("reload: joint_map.scale unchanged " + text(scale) + restart)};
  const std::string was = text(requested_scale_);
  (void)request_scale(scale);  // the schema bounded it
  return {core_.line("reload: joint_map.scale " + was + " -> " + text(scale) +
                     ", applied when the operator is next disengaged" + restart)};
}

SlaveExecutive::~SlaveExecutive() { finish(); }

void SlaveExecutive::start_io() {
  for (auto& l : telemetry_.start(status_json(), wall_clock_ns()))
    pending_lines_.push_back(core_.line(l));
  if (link_) link_->start(config_.loop.rt.require_rt);
  if (can_recorder_) can_recorder_->start();
}

std::uint64_t SlaveExecutive::run(std::uint64_t max_cycles) noexcept {
  return core_.run(*task_, max_cycles);
}

void SlaveExecutive::finish() {
  if (link_) link_->stop();
  // The session's last status, into the recording and to the live clients.
  publish_status();
  telemetry_.stop();
  if (can_recorder_) can_recorder_->stop();
}

const std::vector<std::shared_ptr<drivers::can::BusMonitor>>& SlaveExecutive::can_monitors()
    const noexcept {
  static const std::vector<std::shared_ptr<drivers::can::BusMonitor>> kNone;
  return can_monitors_ ? can_monitors_->list : kNone;
}

std::uint64_t SlaveExecutive::can_frames_recorded() const noexcept {
  return can_recorder_ ? can_recorder_->frames() : 0;
}

namespace {

/// 1234567 → "1,234,567".
std::string with_thousands(std::uint64_t v) {
  std::string digits = std::to_string(v);
  std::string out;
  for (std::size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return out;
}

/// "can0: 1000 kbit/s, load mean 47.2 % max 49.0 %, 1,234 frames, …".
std::string can_line(const drivers::can::BusReport& r) {
  char buf[160];
  std::string line = r.interface;
  std::snprintf(buf, sizeof buf, ": %g kbit/s, ", r.bitrate_bps / 1000.0);
  line += buf;
  if (r.timed) {
    std::snprintf(buf, sizeof buf, "load mean %.1f %% max %.1f %%", r.load_mean * 100.0,
                  r.load_max * 100.0);
    line += buf;
  } else {
    line += "load not measured (real bus)";
  }
  line += ", " + with_thousands(r.frames) + " frames, ";
  std::snprintf(buf, sizeof buf,
                "%" PRIu64 " TPDOs missing (%" PRIu64 " late), %" PRIu64 " RPDO deadline faults",
                r.tpdo_missing, r.tpdo_late, r.rpdo_deadline_faults);
  line += buf;
  if (r.timed) {
    std::snprintf(buf, sizeof buf, " (longest RPDO gap %.1f ms)", r.rpdo_gap_max_ms);
    line += buf;
  }
  std::snprintf(buf, sizeof buf, ", %" PRIu64 " tx queue full, ", r.tx_queue_full);
  line += buf;
  if (r.tpdo_after_sync_count > 0) {
    std::snprintf(buf, sizeof buf, "TPDO after SYNC p50 %.0f us p99 %.0f us",
                  r.tpdo_after_sync_p50_us, r.tpdo_after_sync_p99_us);
    line += buf;
  } else {
    line += "no TPDO after SYNC measured";
  }
  return line;
}

/// One element of the summary's `can` array (docs/programs.md).
Json can_json(const drivers::can::BusReport& r) {
  Json o;
  o["interface"] = r.interface;
  o["bitrate"] = std::uint64_t{r.bitrate_bps};
  const bool timed = r.timed;
  if (timed) {
    o["load_mean"] = r.load_mean;
    o["load_max"] = r.load_max;
  } else {
    o["load_mean"] = nullptr;
    o["load_max"] = nullptr;
  }
  o["cycles"] = r.cycles;
  o["frames"] = r.frames;
  o["tpdo_missing"] = r.tpdo_missing;
  o["tpdo_late"] = r.tpdo_late;
  o["rpdo_deadline_faults"] = r.rpdo_deadline_faults;
  if (timed)
    o["rpdo_gap_max_ms"] = r.rpdo_gap_max_ms;
  else
    o["rpdo_gap_max_ms"] = nullptr;
  o["tx_queue_full"] = r.tx_queue_full;
  const bool measured = r.tpdo_after_sync_count > 0;
  for (const auto& [key, v] : {std::pair{"tpdo_after_sync_p50_us", r.tpdo_after_sync_p50_us},
                               std::pair{"tpdo_after_sync_p99_us", r.tpdo_after_sync_p99_us},
                               std::pair{"tpdo_after_sync_max_us", r.tpdo_after_sync_max_us}}) {
    if (measured)
      o[key] = v;
    else
      o[key] = nullptr;
  }
  o["recording_dropped"] = r.recording_dropped;
  return o;
}

}  // namespace

std::vector<std::string> SlaveExecutive::final_lines() const {
  std::vector<std::string> lines;
  for (const auto& m : can_monitors()) lines.push_back(core_.line(can_line(m->report())));
  if (driver_log_ && driver_log_->dropped() > 0)
    lines.push_back(core_.line("driver log: " + std::to_string(driver_log_->dropped()) +
                               " lines lost (the log thread fell behind)"));
  if (can_recorder_)
    lines.push_back(core_.line("recorded " + std::to_string(can_recorder_->frames()) +
                               " CAN frames to " + can_recorder_->path() + " (" +
                               std::to_string(can_recorder_->dropped()) + " dropped)"));
  return lines;
}

namespace {

Json transition_json(const rt::Transition& t) {
  Json o;
  o["t_s"] = rt::ns_to_s(t.t_ns);
  o["from"] = rt::to_string(t.from);
  o["to"] = rt::to_string(t.to);
  o["reason"] = rt::to_string(t.reason);
  o["detail"] = static_cast<std::int64_t>(t.detail);
  return o;
}

}  // namespace

std::vector<std::string> SlaveExecutive::drain_log(std::int64_t now_ns) {
  std::vector<std::string> lines = std::move(pending_lines_);
  pending_lines_.clear();
  rt::Transition t;
  while (supervisor_.pop_transition(t)) {
    t.t_ns -= core_.origin_ns();
    transitions_.push_back(t);
    lines.push_back(core_.line(rt::to_string(t)));
    telemetry_.event(t.t_ns, transition_json(t));
  }
  if (auto w = core_.overrun_line(now_ns)) lines.push_back(std::move(*w));
  if (driver_log_) {
    drivers::LogLine l;
    while (driver_log_->pop(l))
      lines.push_back(core_.line((l.warning ? "warning: " : "") + std::string(l.text())));
  }
  return lines;
}

bool SlaveExecutive::ended_in_fault() const noexcept {
  if (supervisor_.state() == rt::SupervisorState::kFault) return true;
  for (auto it = transitions_.rbegin(); it != transitions_.rend(); ++it)
    if (it->to == rt::SupervisorState::kStopping) return it->from == rt::SupervisorState::kFault;
  return false;
}

std::string SlaveExecutive::status_line() const {
  std::string line = "state=";
  line += rt::to_string(supervisor_.state());
  line += ' ';
  line += core_.loop_status();
  if (link_) {
    const net::LinkStats s = link_->stats();
    char buf[224];
    std::snprintf(buf, sizeof buf,
                  " rx_accepted=%" PRIu64 " rx_rejected=%" PRIu64 " rx_lost=%" PRIu64
                  " rx_age_p99_ms=%.3f rx_success_rate=%.2f rx_consecutive_misses_max=%" PRIu64,
                  s.accepted, s.rejected_total(), s.lost,
                  rt::ns_to_ms(link_->rx_age_histogram().percentile_ns(0.99)),
                  rx_quality_.window_rate(), rx_quality_.consecutive_misses_max());
    line += buf;
  }
  {
    const auto phase =
        static_cast<control::EngagePhase>(operator_.phase.load(std::memory_order_relaxed));
    line += " engage=";
    line += control::to_string(phase);
    char buf[48];
    std::snprintf(buf, sizeof buf, " buttons=%" PRIu32 " offsets_deg=",
                  operator_.buttons.load(std::memory_order_relaxed));
    line += buf;
    for (std::size_t i = 0; i < 6; ++i) {
      std::snprintf(buf, sizeof buf, "%s%.2f", i ? "," : "",
                    operator_.offset_rad[i].load(std::memory_order_relaxed) * kRadToDeg);
      line += buf;
    }
    if (operator_.scale_pending.load(std::memory_order_relaxed)) line += " scale_pending";
  }
  {
    char buf[96];
    std::snprintf(buf, sizeof buf, " overrun_storms=%" PRIu64 " overrun_hold_s=%.3f",
                  supervisor_.overrun_storms(), rt::ns_to_s(supervisor_.overrun_hold_ns()));
    line += buf;
  }
  if (phase_.enabled()) {
    char buf[96];
    std::snprintf(buf, sizeof buf, " phase=%s phase_err_us=%.1f phase_shift_us=%.1f",
                  phase_.locked() ? "locked" : "unlocked", rt::ns_to_us(phase_.error_ns()),
                  rt::ns_to_us(core_.loop().grid_shift_ns()));
    line += buf;
  }
  return core_.line(line);
}

Json SlaveExecutive::status_json() const {
  Json j;
  j["t_s"] = rt::ns_to_s(session_now_ns());
  j["state"] = rt::to_string(supervisor_.state());
  const auto& w = core_.loop().wake_latency();
  j["cycles"] = core_.loop().cycles();
  j["overruns"] = core_.loop().overruns();
  j["wake_p99_us"] = rt::ns_to_us(w.percentile_ns(0.99));
  j["wake_max_us"] = rt::ns_to_us(w.max_ns());
  j["compute_p99_us"] = rt::ns_to_us(core_.loop().compute().percentile_ns(0.99));
  j["wake_histogram"] = histogram_json(w);
  if (link_) {
    const net::LinkStats s = link_->stats();
    j["rx_accepted"] = s.accepted;
    j["rx_rejected"] = s.rejected_total();
    j["rx_lost"] = s.lost;
    j["rx_age_p99_ms"] = rt::ns_to_ms(link_->rx_age_histogram().percentile_ns(0.99));
  } else {
    for (const char* k : {"rx_accepted", "rx_rejected", "rx_lost"}) j[k] = std::uint64_t{0};
    j["rx_age_p99_ms"] = 0.0;
  }
  // −1: no cycle counted yet (the page shows "—").
  j["rx_success_rate"] = rx_quality_.cycles() > 0 ? rx_quality_.window_rate() : -1.0;
  j["rx_consecutive_misses_max"] = rx_quality_.consecutive_misses_max();
  j["engage"] = control::to_string(
      static_cast<control::EngagePhase>(operator_.phase.load(std::memory_order_relaxed)));
  j["buttons"] = operator_.buttons.load(std::memory_order_relaxed);
  const auto degs = [](const auto& a) {
    Json t = Json::array();
    for (const auto& v : a) t.push_back(static_cast<double>(v) * kRadToDeg);
    return t;
  };
  Json off = Json::array(), scale = Json::array();
  for (std::size_t i = 0; i < 6; ++i) {
    off.push_back(operator_.offset_rad[i].load(std::memory_order_relaxed) * kRadToDeg);
    scale.push_back(operator_.scale[i].load(std::memory_order_relaxed));
  }
  j["offsets_deg"] = std::move(off);
  j["scale"] = std::move(scale);
  j["scale_pending"] = operator_.scale_pending.load(std::memory_order_relaxed);
  const control::JointMapConfig& map = config_.control.joint_map;
  j["joint_lower_deg"] = degs(map.lower_rad);
  j["joint_upper_deg"] = degs(map.upper_rad);
  j["hard_stop_lower_deg"] = degs(config_.hard_stops.lower_rad);
  j["hard_stop_upper_deg"] = degs(config_.hard_stops.upper_rad);
  j["force_limit_n"] = config_.control.limiter.limit_n;
  j["overrun_storms"] = supervisor_.overrun_storms();
  j["overrun_hold_s"] = rt::ns_to_s(supervisor_.overrun_hold_ns());
  j["phase_locked"] = phase_.enabled() && phase_.locked();
  j["phase_err_us"] = rt::ns_to_us(phase_.error_ns());
  j["telemetry_dropped"] = telemetry_.dropped();
  return j;
}

void SlaveExecutive::publish_status() { telemetry_.status(session_now_ns(), status_json()); }

std::int64_t SlaveExecutive::session_now_ns() const {
  return core_.origin_ns() == 0 ? 0 : core_.clock().now_ns() - core_.origin_ns();
}

std::string SlaveExecutive::summary_json() const {
  Json j;
  core_.add_loop_summary(j);
  if (link_) {
    const net::LinkStats s = link_->stats();
    j["rx_received"] = s.datagrams_received;
    j["rx_accepted"] = s.accepted;
    j["rx_rejected"] = s.rejected_total();
    j["rx_lost"] = s.lost;
    j["rx_reordered"] = s.reordered;
    j["rx_session_changes"] = s.session_changes;
    j["rx_kernel_drops"] = s.kernel_drops;
    j["rx_ring_drops"] = s.rx_ring_drops;
    Json by;
    for (std::size_t r = 1; r < net::kRejectReasonCount; ++r)
      by[net::to_string(static_cast<net::RejectReason>(r))] = s.rejected[r];
    j["rx_rejected_by"] = by;
    j["rx_age_p99_ms"] = rt::ns_to_ms(link_->rx_age_histogram().percentile_ns(0.99));
    j["rx_age_max_ms"] = rt::ns_to_ms(link_->rx_age_histogram().max_ns());
    j["tx_sent"] = s.sent;
    add_rx_quality(j, rx_quality_);
    j["rx_counted_age_p50_ms"] = rt::ns_to_ms(counted_age_.percentile_ns(0.5));
    j["rx_counted_age_p99_ms"] = rt::ns_to_ms(counted_age_.percentile_ns(0.99));
    j["rx_counted_age_max_ms"] = rt::ns_to_ms(counted_age_.max_ns());
    j["rx_master_fault_samples"] = master_fault_samples_.load(std::memory_order_relaxed);
  } else {
    for (const char* k : {"rx_accepted", "rx_rejected", "rx_lost"}) j[k] = std::uint64_t{0};
  }
  {
    const control::OperatorConfig& oc = config_.control.op;
    auto button = [](control::OperatorButton b) {
      return b == control::OperatorButton::kNone ? std::string("none")
                                                 : std::to_string(static_cast<int>(b));
    };
    auto list = [](const std::array<std::atomic<double>, 6>& a, double k) {
      Json t = Json::array();
      for (const auto& v : a) t.push_back(v.load(std::memory_order_relaxed) * k);
      return t;
    };
    Json o;
    o["deadman_button"] = button(oc.deadman_button);
    o["clutch_button"] = button(oc.clutch_button);
    o["engage"] = control::to_string(oc.engage);
    o["approach_deg_per_s"] = oc.approach_rad_s * kRadToDeg;
    o["phase"] = control::to_string(
        static_cast<control::EngagePhase>(operator_.phase.load(std::memory_order_relaxed)));
    o["engagements"] = operator_.engagements.load(std::memory_order_relaxed);
    o["clutches"] = operator_.clutches.load(std::memory_order_relaxed);
    o["deadman_releases"] = operator_.deadman_releases.load(std::memory_order_relaxed);
    o["scale_changes"] = operator_.scale_changes.load(std::memory_order_relaxed);
    o["scale_pending"] = operator_.scale_pending.load(std::memory_order_relaxed);
    o["engage_step_max_deg"] =
        operator_.engage_step_max_rad.load(std::memory_order_relaxed) * kRadToDeg;
    o["offsets_deg"] = list(operator_.offset_rad, kRadToDeg);
    o["scale"] = list(operator_.scale, 1.0);
    j["operator"] = o;
  }
  Json flags;
  for (std::size_t i = 0; i < control::kControlFlagCount; ++i)
    flags[control::kControlFlags[i].name] = flag_cycles(i);
  j["flag_cycles"] = flags;
  {
    Json p;
    p["mode"] = phase_.enabled() ? "master" : "off";
    p["locked"] = phase_.locked();
    p["locks"] = phase_.locks();
    p["locked_cycles"] = phase_.locked_cycles();
    p["guard_us"] = rt::ns_to_us(phase_.config().guard_ns);
    p["error_us"] = rt::ns_to_us(phase_.error_ns());
    p["shift_total_us"] = rt::ns_to_us(core_.loop().grid_shift_ns());
    p["shift_abs_us"] = rt::ns_to_us(phase_.shift_abs_ns());
    p["max_step_us"] = rt::ns_to_us(phase_.max_step_ns());
    p["wait_ms"] = rt::ns_to_ms(supervisor_.config().phase_lock_wait_ns);
    p["waits_over"] = supervisor_.phase_lock_waits_over();
    j["phase_lock"] = p;
  }
  telemetry_.add_summary(j);
  j["state"] = rt::to_string(supervisor_.state());
  j["overrun_action"] = rt::to_string(supervisor_.config().overrun_action);
  j["overrun_storms"] = supervisor_.overrun_storms();
  j["overrun_hold_s"] = rt::ns_to_s(supervisor_.overrun_hold_ns());
  Json list = Json::array();
  for (const auto& t : transitions_) list.push_back(transition_json(t));
  j["transitions"] = std::move(list);
  Json can = Json::array();
  for (const auto& m : can_monitors()) can.push_back(can_json(m->report()));
  j["can"] = std::move(can);
  return j.dump();
}

}  // namespace rtms::executive
