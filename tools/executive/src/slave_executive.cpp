#include "rtms/executive/slave_executive.hpp"

#include <unistd.h>

#include <cinttypes>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "json.hpp"
#include "rtms/control/limits.hpp"
#include "rtms/kinematics/limits.hpp"

namespace rtms::executive {

using control::kRadToDeg;

void SlaveRecord::csv_header(std::FILE* f) {
  std::fputs("t_s,state", f);
  for (const char* p : {"m", "th", "thd", "q"})
    for (int i = 1; i <= 6; ++i) std::fprintf(f, ",%s%d_deg", p, i);
  for (int i = 1; i <= 6; ++i) std::fprintf(f, ",u%d", i);
  for (int i = 1; i <= 3; ++i) std::fprintf(f, ",tau%d", i);
  for (const char* p : {"F", "Ft", "Fd"})
    for (const char* a : {"x", "y", "z"}) std::fprintf(f, ",%s_%s", p, a);
  std::fputs(",wake_us,compute_us,rx_age_ms\n", f);
}

void SlaveRecord::csv_row(std::FILE* f) const {
  std::fprintf(f, "%.6f,%s", t_s, rt::to_string(static_cast<rt::SupervisorState>(state)));
  for (const auto* a : {&m_deg, &th_deg, &thd_deg, &q_deg})
    for (double v : *a) std::fprintf(f, ",%.6f", v);
  for (double v : u_nm) std::fprintf(f, ",%.6f", v);
  for (double v : tau) std::fprintf(f, ",%.6f", v);
  for (const auto* a : {&F, &Ft, &Fd})
    for (double v : *a) std::fprintf(f, ",%.6f", v);
  std::fprintf(f, ",%.3f,%.3f,%.3f\n", wake_us, compute_us, rx_age_ms);
}

// The cycle. Everything it touches was allocated before the first cycle.
class SlaveExecutive::Task final : public rt::CycleTask {
 public:
  /// Until the first master sample, the master is taken to be where the arm is (the
  /// inverse of the joint map), so HOLD's target and the telemetry start there.
  Task(SlaveExecutive& e, const kinematics::JointVec& q_now) : e_(e) {
    const auto& map = e.config_.control.joint_map;
    for (std::size_t i = 0; i < 6; ++i)
      theta_m_[i] = (q_now[static_cast<int>(i)] - map.offset_rad[i]) / map.sign[i];
  }

  void on_cycle(const rt::CycleInfo& info) noexcept override {
    SlaveExecutive& e = e_;
    rt::Supervisor& sup = e.supervisor_;
    const std::int64_t now = info.wake_ns;
    // Telemetry time is the wake time: the period the slew limiter scales by is the
    // difference of two rows' t_s. (On the virtual clock wake = deadline.)
    const std::int64_t t_ns = info.wake_ns - e.start_ns_ - e.loop_.config().period_ns;

    if (e.options_.inject_rt_hang_after_s > 0 &&
        1e-9 * static_cast<double>(t_ns) >= e.options_.inject_rt_hang_after_s)
      for (;;) ::pause();  // the injected hang: blocked, no heartbeat, no CPU burnt

    const drivers::IoStatus enc = e.encoder_->read(reading_);
    // In BOOT the drivers may still be starting (a CANopen encoder reads kDown until its
    // start-up is done): not a fault yet, and BOOT → READY waits for a good reading.
    const bool booting = sup.state() == rt::SupervisorState::kBoot;
    if (!booting && (enc == drivers::IoStatus::kFault || enc == drivers::IoStatus::kDown))
      sup.fault(now, rt::Reason::kDriverFault, 1);
    const drivers::ServoStatus servo = e.servo_->status();
    if (servo.fault) sup.fault(now, rt::Reason::kDriverFault, 100 + lowest_bit(servo.fault_axes));

    if (e.options_.track != nullptr) {
      const kinematics::JointVec m =
          e.options_.track->sample(e.options_.track->start_s() + 1e-9 * static_cast<double>(t_ns));
      for (int i = 0; i < 6; ++i) theta_m_[static_cast<std::size_t>(i)] = m[i];
      last_rx_ns_ = now;
      have_master_ = true;
      sup.note_input(now);
    } else if (e.link_->poll_newest(in_)) {
      theta_m_ = in_.message.joint_rad;
      last_rx_ns_ = in_.rx_ns;
      have_master_ = true;
      sup.note_input(in_.rx_ns);
    }

    if (sup.state() == rt::SupervisorState::kBoot && enc == drivers::IoStatus::kOk)
      sup.mark_ready(now);
    if (e.options_.autostart && sup.state() == rt::SupervisorState::kReady) sup.start(now);
    if (e.stop_requested_.load(std::memory_order_acquire) && !stopping_) {
      sup.stop(now);
      stopping_ = true;
    }
    sup.update(now);
    const rt::SupervisorState state = sup.state();
    if (was_fault_ && state != rt::SupervisorState::kFault)
      e.servo_->reset_fault();  // the operator's reset
    was_fault_ = state == rt::SupervisorState::kFault;

    const rt::SupervisorActions act = sup.actions();
    if (act.servos_enabled) {
      if (!servo.enabled && !servo.enabling && !servo.fault) e.servo_->enable();
    } else if (servo.enabled || servo.enabling) {
      e.servo_->disable();
    }

    in_ctl_.mode = act.follow_master    ? control::ControlMode::kRun
                   : act.servos_enabled ? control::ControlMode::kHold
                                        : control::ControlMode::kOff;
    for (int i = 0; i < 6; ++i) in_ctl_.theta_m_rad[i] = theta_m_[static_cast<std::size_t>(i)];
    in_ctl_.master_joint_rad = in_ctl_.theta_m_rad.head<3>();
    in_ctl_.q_rad = reading_.q_rad;
    in_ctl_.qdot_rad_s = reading_.qdot_rad_s;
    in_ctl_.qdot_measured = reading_.qdot_valid;
    in_ctl_.dt_s = info.period_ns > 0 ? 1e-9 * static_cast<double>(info.period_ns)
                                      : 1e-9 * static_cast<double>(e.loop_.config().period_ns);
    const control::ControlOutput& o = e.control_.step(in_ctl_);

    if (o.flags & control::kFlagMeasurementInvalid) sup.fault(now, rt::Reason::kNonFinite, 1);
    for (int i = 0; i < 6; ++i) {
      const auto& r = kinematics::kHp3jRangeDeg[static_cast<std::size_t>(i)];
      const double q_deg = reading_.q_rad[i] * kRadToDeg;
      // The hard stops are the range; 1° past them is a broken sensor or a broken arm.
      if (q_deg > r.upper_deg + 1.0 || q_deg < r.lower_deg - 1.0)
        sup.fault(now, rt::Reason::kLimitViolation, i + 1);
    }

    const bool drive = sup.actions().servos_enabled;
    (void)e.servo_->command(drive ? o.u_nm : kinematics::JointVec::Zero());

    if (e.link_) {
      net::SlaveFeedback fb;
      for (int i = 0; i < 3; ++i) {
        fb.force_n[static_cast<std::size_t>(i)] = o.Fd_n[i];
        fb.master_torque_nm[static_cast<std::size_t>(i)] = o.tau_m_nm[i];
      }
      fb.has_master_torque = true;
      for (int i = 0; i < 6; ++i) fb.joint_rad[static_cast<std::size_t>(i)] = reading_.q_rad[i];
      fb.state = net::to_peer_state(sup.state());
      (void)e.link_->send(fb);
    }

    rx_age_ms_ = have_master_ ? 1e-6 * static_cast<double>(now - last_rx_ns_) : -1.0;
    fill_record(o, t_ns);
    e.heartbeat_.store(e.heartbeat_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    if (!e.operational_.load(std::memory_order_relaxed) && e.servo_->status().enabled)
      e.operational_.store(true, std::memory_order_release);

    if (stopping_) {
      // Torque is already zero and the drives disabled; end once the force the master
      // renders has faded through the slew limiter (at most 3.3 N / 0.002 N/ms = 1.65 s).
      ++stop_cycles_;
      if ((o.Fd_n.isZero(0.0) && !e.servo_->status().enabled) || stop_cycles_ > 5000)
        e.loop_.request_stop();
    }
  }

  void after_cycle(const rt::CycleTiming& t) noexcept override {
    rec_.wake_us = 1e-3 * static_cast<double>(t.info.wake_latency_ns);
    rec_.compute_us = 1e-3 * static_cast<double>(t.compute_ns);
    if (!e_.telemetry_) return;
    // Replay runs in virtual time, as fast as it can: there it waits for the writer
    // rather than drop a row, so its output is complete and deterministic. (The rt loop
    // never waits: a full ring drops and counts.)
    if (e_.options_.track != nullptr)
      while (e_.telemetry_->pending() + 1 >= e_.telemetry_->capacity()) std::this_thread::yield();
    (void)e_.telemetry_->offer(rec_);
  }

 private:
  static int lowest_bit(std::uint32_t v) noexcept {
    for (int i = 0; i < 32; ++i)
      if (v & (1u << i)) return i + 1;
    return 0;
  }

  void fill_record(const control::ControlOutput& o, std::int64_t t_ns) noexcept {
    rec_.t_s = 1e-9 * static_cast<double>(t_ns);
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
    rec_.rx_age_ms = rx_age_ms_;
  }

  SlaveExecutive& e_;
  drivers::JointReading reading_{};
  net::Received<net::MasterSample> in_{};
  std::array<double, 6> theta_m_{};
  std::int64_t last_rx_ns_ = 0;
  bool have_master_ = false;
  control::ControlInput in_ctl_{};
  SlaveRecord rec_{};
  double rx_age_ms_ = -1.0;
  bool stopping_ = false;
  bool was_fault_ = false;
  std::uint64_t stop_cycles_ = 0;
};

namespace {

rt::LoopConfig loop_config(const config::SlaveConfig& c) { return c.loop.loop; }

drivers::DriverContext make_context(const config::SlaveConfig& c) {
  drivers::DriverContext ctx;
  ctx.period_s = 1e-9 * static_cast<double>(c.loop.loop.period_ns);
  ctx.config_dir = c.config_dir.empty() ? "." : c.config_dir;
  return ctx;
}

void reject_unused(const drivers::Params& p) {
  const auto unused = p.unused();
  if (unused.empty()) return;
  std::string m = "unknown driver parameter(s):";
  for (const auto& u : unused) {
    m += "\n  ";
    m += u;
  }
  throw drivers::ParamError(m);
}

}  // namespace

SlaveExecutive::SlaveExecutive(const config::SlaveConfig& config, rt::Clock& clock,
                               SlaveOptions options)
    : config_(config),
      options_(std::move(options)),
      clock_(clock),
      context_(make_context(config)),
      control_(config.control),
      supervisor_(config.supervisor),
      loop_(clock, loop_config(config)),
      overruns_(rt::kNsPerS) {
  context_.use_clock(clock);  // one time base for the loop and the drivers
  encoder_ = drivers::open_encoder(config.encoder.name, config.encoder.params, context_);
  reject_unused(config.encoder.params);
  servo_ = drivers::open_servo(config.servo.name, config.servo.params, context_);
  reject_unused(config.servo.params);
  if (options_.track == nullptr) link_ = std::make_unique<net::SlaveLink>(config.net, clock);
  // The arm's position now is where the shaped target starts: enabling never jumps.
  drivers::JointReading first;
  (void)encoder_->read(first);
  control_.reset(first.q_rad);
  telemetry_path_ =
      options_.telemetry_path.empty() ? config.telemetry.path : options_.telemetry_path;
  if (config.telemetry.enabled)
    telemetry_ = std::make_unique<rt::Telemetry<SlaveRecord>>(config.telemetry.writer);
  guard_.set_abort_on_alloc(options_.abort_on_alloc);
  loop_.attach_supervisor(&supervisor_);
  loop_.attach_guard(&guard_);
  task_ = std::make_unique<Task>(*this, first.q_rad);
}

SlaveExecutive::~SlaveExecutive() { finish(); }

void SlaveExecutive::start_io() {
  if (telemetry_) {
    const std::filesystem::path dir = std::filesystem::path(telemetry_path_).parent_path();
    if (!dir.empty()) std::filesystem::create_directories(dir);
    telemetry_->start(telemetry_path_);
  }
  if (link_) link_->start();
}

std::uint64_t SlaveExecutive::run(std::uint64_t max_cycles) noexcept {
  start_ns_ = clock_.now_ns();
  return loop_.run(*task_, max_cycles);
}

void SlaveExecutive::finish() {
  if (link_) link_->stop();
  if (telemetry_) telemetry_->stop();
}

std::vector<std::string> SlaveExecutive::drain_log(std::int64_t now_ns) {
  std::vector<std::string> lines;
  rt::Transition t;
  while (supervisor_.pop_transition(t)) {
    t.t_ns -= start_ns_;
    transitions_.push_back(t);
    std::string line = "rtms-slave: ";
    line += rt::to_string(t);
    lines.push_back(std::move(line));
  }
  if (auto w = overruns_.poll(loop_, now_ns)) {
    std::string line = "rtms-slave: ";
    line += *w;
    lines.push_back(std::move(line));
  }
  return lines;
}

bool SlaveExecutive::ended_in_fault() const noexcept {
  if (supervisor_.state() == rt::SupervisorState::kFault) return true;
  for (auto it = transitions_.rbegin(); it != transitions_.rend(); ++it)
    if (it->to == rt::SupervisorState::kStopping) return it->from == rt::SupervisorState::kFault;
  return false;
}

std::uint64_t SlaveExecutive::telemetry_rows() const noexcept {
  return telemetry_ ? telemetry_->rows_written() : 0;
}
std::uint64_t SlaveExecutive::telemetry_dropped() const noexcept {
  return telemetry_ ? telemetry_->dropped() : 0;
}

std::string SlaveExecutive::status_line() const {
  const auto& w = loop_.wake_latency();
  char buf[512];
  int n = std::snprintf(buf, sizeof buf,
                        "rtms-slave: state=%s cycles=%" PRIu64 " overruns=%" PRIu64
                        " wake_p99_us=%.1f wake_max_us=%.1f",
                        rt::to_string(supervisor_.state()), loop_.cycles(), loop_.overruns(),
                        1e-3 * static_cast<double>(w.percentile_ns(0.99)),
                        1e-3 * static_cast<double>(w.max_ns()));
  if (link_ && n > 0 && static_cast<std::size_t>(n) < sizeof buf) {
    const net::LinkStats s = link_->stats();
    std::snprintf(buf + n, sizeof buf - static_cast<std::size_t>(n),
                  " rx_accepted=%" PRIu64 " rx_rejected=%" PRIu64 " rx_lost=%" PRIu64
                  " rx_age_p99_ms=%.3f",
                  s.accepted, s.rejected_total(), s.lost,
                  1e-6 * static_cast<double>(link_->rx_age_histogram().percentile_ns(0.99)));
  }
  return buf;
}

std::string SlaveExecutive::summary_json() const {
  const auto& w = loop_.wake_latency();
  const auto& c = loop_.compute();
  Json j;
  j.num("cycles", loop_.cycles());
  j.num("overruns", loop_.overruns());
  j.num("missed_cycles", loop_.missed_cycles());
  j.num("wake_p50_us", 1e-3 * static_cast<double>(w.percentile_ns(0.5)));
  j.num("wake_p99_us", 1e-3 * static_cast<double>(w.percentile_ns(0.99)));
  j.num("wake_p999_us", 1e-3 * static_cast<double>(w.percentile_ns(0.999)));
  j.num("wake_max_us", 1e-3 * static_cast<double>(w.max_ns()));
  j.num("compute_p50_us", 1e-3 * static_cast<double>(c.percentile_ns(0.5)));
  j.num("compute_p99_us", 1e-3 * static_cast<double>(c.percentile_ns(0.99)));
  j.num("compute_max_us", 1e-3 * static_cast<double>(c.max_ns()));
  j.num("allocations", guard_.counts().allocations());
  j.num("heap_calls", guard_.counts().total());
  j.num("minor_faults", guard_.page_faults().minor);
  j.num("major_faults", guard_.page_faults().major);
  if (link_) {
    const net::LinkStats s = link_->stats();
    j.num("rx_received", s.datagrams_received);
    j.num("rx_accepted", s.accepted);
    j.num("rx_rejected", s.rejected_total());
    j.num("rx_lost", s.lost);
    j.num("rx_reordered", s.reordered);
    j.num("rx_session_changes", s.session_changes);
    j.num("rx_kernel_drops", s.kernel_drops);
    j.num("rx_ring_drops", s.rx_ring_drops);
    Json by;
    for (std::size_t r = 1; r < net::kRejectReasonCount; ++r)
      by.num(net::to_string(static_cast<net::RejectReason>(r)), s.rejected[r]);
    j.raw("rx_rejected_by", by.str());
    j.num("rx_age_p99_ms",
          1e-6 * static_cast<double>(link_->rx_age_histogram().percentile_ns(0.99)));
    j.num("rx_age_max_ms", 1e-6 * static_cast<double>(link_->rx_age_histogram().max_ns()));
    j.num("tx_sent", s.sent);
  } else {
    for (const char* k : {"rx_accepted", "rx_rejected", "rx_lost"}) j.num(k, std::uint64_t{0});
  }
  j.num("telemetry_rows", telemetry_rows());
  j.num("telemetry_dropped", telemetry_dropped());
  j.str("state", rt::to_string(supervisor_.state()));
  std::string list = "[";
  for (std::size_t i = 0; i < transitions_.size(); ++i) {
    const auto& t = transitions_[i];
    Json o;
    o.num("t_s", 1e-9 * static_cast<double>(t.t_ns));
    o.str("from", rt::to_string(t.from));
    o.str("to", rt::to_string(t.to));
    o.str("reason", rt::to_string(t.reason));
    o.num("detail", static_cast<std::int64_t>(t.detail));
    if (i) list += ',';
    list += o.str();
  }
  list += ']';
  j.raw("transitions", list);
  return j.str();
}

}  // namespace rtms::executive
