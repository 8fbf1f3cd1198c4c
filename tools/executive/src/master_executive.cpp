#include "rtms/executive/master_executive.hpp"

#include <cinttypes>
#include <filesystem>

#include "json.hpp"
#include "rtms/control/limits.hpp"

namespace rtms::executive {

void MasterRecord::csv_header(std::FILE* f) {
  std::fputs("t_s", f);
  for (int i = 1; i <= 6; ++i) std::fprintf(f, ",m%d_deg", i);
  for (const char* p : {"Fs", "Fd"})
    for (const char* a : {"x", "y", "z"}) std::fprintf(f, ",%s_%s", p, a);
  std::fputs(",fb_age_ms,rtt_ms,slave_state,wake_us,compute_us\n", f);
}

void MasterRecord::csv_row(std::FILE* f) const {
  std::fprintf(f, "%.6f", t_s);
  for (double v : m_deg) std::fprintf(f, ",%.6f", v);
  for (const auto* a : {&Fs, &Fd})
    for (double v : *a) std::fprintf(f, ",%.6f", v);
  std::fprintf(f, ",%.3f,%.3f,%s,%.3f,%.3f\n", fb_age_ms, rtt_ms,
               net::to_string(static_cast<net::PeerState>(slave_state)), wake_us, compute_us);
}

class MasterExecutive::Task final : public rt::CycleTask {
 public:
  explicit Task(MasterExecutive& e) : e_(e) {}

  void on_cycle(const rt::CycleInfo& info) noexcept override {
    MasterExecutive& e = e_;
    const std::int64_t now = info.wake_ns;
    const drivers::IoStatus hs = e.haptic_->read(reading_);
    const bool device_ok = hs == drivers::IoStatus::kOk || hs == drivers::IoStatus::kStale;

    net::MasterSample s;
    for (int i = 0; i < 6; ++i) s.joint_rad[static_cast<std::size_t>(i)] = reading_.angles_rad[i];
    s.buttons = static_cast<std::uint8_t>(reading_.buttons & 0xffu);
    s.state = device_ok ? net::PeerState::kRunning : net::PeerState::kFault;
    if (!stopping_) (void)e.link_->send(s);

    if (e.link_->poll_newest(fb_)) {
      have_fb_ = true;
      last_fb_ns_ = fb_.rx_ns;
      for (int i = 0; i < 3; ++i) target_[i] = fb_.message.force_n[static_cast<std::size_t>(i)];
    }
    const std::int64_t timeout_ns = static_cast<std::int64_t>(e.config_.feedback_timeout_s * 1e9);
    const bool live = have_fb_ && now - last_fb_ns_ <= timeout_ns;
    if (e.feedback_live_.load(std::memory_order_relaxed) && !live)
      e.feedback_losses_.store(e.feedback_losses_.load(std::memory_order_relaxed) + 1,
                               std::memory_order_relaxed);
    e.feedback_live_.store(live, std::memory_order_relaxed);
    if (e.stop_requested_.load(std::memory_order_acquire)) stopping_ = true;

    // Whatever the slave sends, the Touch gets at most limit_n, slewed; stale feedback,
    // a device fault or a stop fade it to zero.
    const kinematics::Vec3 want =
        (live && device_ok && !stopping_) ? target_ : kinematics::Vec3::Zero();
    const double dt_s = info.period_ns > 0 ? 1e-9 * static_cast<double>(info.period_ns)
                                           : 1e-9 * static_cast<double>(e.loop_.config().period_ns);
    (void)control::limit_force(e.config_.force, limiter_, want, dt_s, out_);
    (void)e.haptic_->apply_force(out_);

    rec_.t_s =
        1e-9 * static_cast<double>(info.deadline_ns - e.start_ns_ - e.loop_.config().period_ns);
    for (std::size_t i = 0; i < 6; ++i)
      rec_.m_deg[i] = reading_.angles_rad[static_cast<int>(i)] * control::kRadToDeg;
    for (std::size_t i = 0; i < 3; ++i) {
      rec_.Fs[i] = target_[static_cast<int>(i)];
      rec_.Fd[i] = out_[static_cast<int>(i)];
    }
    rec_.fb_age_ms = have_fb_ ? 1e-6 * static_cast<double>(now - last_fb_ns_) : -1.0;
    const auto& rtt = e.link_->rtt_histogram();
    rec_.rtt_ms = rtt.count() ? 1e-6 * static_cast<double>(rtt.last_ns()) : -1.0;
    rec_.slave_state = static_cast<std::uint8_t>(fb_.message.state);
    e.heartbeat_.store(e.heartbeat_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    if (stopping_ && out_.isZero(0.0)) e.loop_.request_stop();
  }

  void after_cycle(const rt::CycleTiming& t) noexcept override {
    rec_.wake_us = 1e-3 * static_cast<double>(t.info.wake_latency_ns);
    rec_.compute_us = 1e-3 * static_cast<double>(t.compute_ns);
    if (e_.telemetry_) (void)e_.telemetry_->offer(rec_);
  }

 private:
  MasterExecutive& e_;
  drivers::HapticReading reading_{};
  net::Received<net::SlaveFeedback> fb_{};
  bool have_fb_ = false;
  bool stopping_ = false;
  std::int64_t last_fb_ns_ = 0;
  kinematics::Vec3 target_ = kinematics::Vec3::Zero();
  kinematics::Vec3 out_ = kinematics::Vec3::Zero();
  control::ForceLimiterState limiter_{};
  MasterRecord rec_{};
};

MasterExecutive::MasterExecutive(const config::MasterConfig& config, rt::Clock& clock,
                                 MasterOptions options)
    : config_(config),
      options_(std::move(options)),
      clock_(clock),
      loop_(clock, config.loop.loop),
      overruns_(rt::kNsPerS) {
  context_.period_s = 1e-9 * static_cast<double>(config.loop.loop.period_ns);
  context_.config_dir = config.config_dir.empty() ? "." : config.config_dir;
  context_.use_clock(clock);
  haptic_ = drivers::open_haptic(config.haptic.name, config.haptic.params, context_);
  if (const auto unused = config.haptic.params.unused(); !unused.empty()) {
    std::string m = "unknown driver parameter(s):";
    for (const auto& u : unused) {
      m += "\n  ";
      m += u;
    }
    throw drivers::ParamError(m);
  }
  link_ = std::make_unique<net::MasterLink>(config.net, clock);
  telemetry_path_ =
      options_.telemetry_path.empty() ? config.telemetry.path : options_.telemetry_path;
  if (config.telemetry.enabled)
    telemetry_ = std::make_unique<rt::Telemetry<MasterRecord>>(config.telemetry.writer);
  guard_.set_abort_on_alloc(options_.abort_on_alloc);
  loop_.attach_guard(&guard_);
  task_ = std::make_unique<Task>(*this);
}

MasterExecutive::~MasterExecutive() { finish(); }

void MasterExecutive::start_io() {
  if (telemetry_) {
    const std::filesystem::path dir = std::filesystem::path(telemetry_path_).parent_path();
    if (!dir.empty()) std::filesystem::create_directories(dir);
    telemetry_->start(telemetry_path_);
  }
  link_->start();
}

std::uint64_t MasterExecutive::run(std::uint64_t max_cycles) noexcept {
  start_ns_ = clock_.now_ns();
  return loop_.run(*task_, max_cycles);
}

void MasterExecutive::finish() {
  if (link_) link_->stop();
  if (telemetry_) telemetry_->stop();
}

std::vector<std::string> MasterExecutive::drain_log(std::int64_t now_ns) {
  std::vector<std::string> lines;
  const bool live = feedback_live_.load(std::memory_order_relaxed);
  if (live != reported_live_) {
    lines.emplace_back(
        live ? "rtms-master: feedback from the slave: rendering its force"
             : "rtms-master: no feedback for longer than the timeout: force fading to zero");
    reported_live_ = live;
  }
  if (auto w = overruns_.poll(loop_, now_ns)) {
    std::string line = "rtms-master: ";
    line += *w;
    lines.push_back(std::move(line));
  }
  return lines;
}

std::string MasterExecutive::status_line() const {
  const auto& w = loop_.wake_latency();
  const auto& rtt = link_->rtt_histogram();
  const net::LinkStats s = link_->stats();
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "rtms-master: feedback=%s cycles=%" PRIu64 " overruns=%" PRIu64
                " wake_p99_us=%.1f wake_max_us=%.1f rx_accepted=%" PRIu64 " rx_rejected=%" PRIu64
                " rx_lost=%" PRIu64 " rtt_p50_ms=%.3f rtt_p99_ms=%.3f rtt_max_ms=%.3f",
                feedback_live_.load(std::memory_order_relaxed) ? "live" : "none", loop_.cycles(),
                loop_.overruns(), 1e-3 * static_cast<double>(w.percentile_ns(0.99)),
                1e-3 * static_cast<double>(w.max_ns()), s.accepted, s.rejected_total(), s.lost,
                1e-6 * static_cast<double>(rtt.percentile_ns(0.5)),
                1e-6 * static_cast<double>(rtt.percentile_ns(0.99)),
                1e-6 * static_cast<double>(rtt.max_ns()));
  return buf;
}

std::string MasterExecutive::summary_json() const {
  const auto& w = loop_.wake_latency();
  const auto& rtt = link_->rtt_histogram();
  const net::LinkStats s = link_->stats();
  Json j;
  j.num("cycles", loop_.cycles());
  j.num("overruns", loop_.overruns());
  j.num("wake_p99_us", 1e-3 * static_cast<double>(w.percentile_ns(0.99)));
  j.num("wake_max_us", 1e-3 * static_cast<double>(w.max_ns()));
  j.num("allocations", guard_.counts().allocations());
  j.num("minor_faults", guard_.page_faults().minor);
  j.num("rx_accepted", s.accepted);
  j.num("rx_rejected", s.rejected_total());
  j.num("rx_lost", s.lost);
  j.num("tx_sent", s.sent);
  j.num("rtt_count", rtt.count());
  j.num("rtt_p50_ms", 1e-6 * static_cast<double>(rtt.percentile_ns(0.5)));
  j.num("rtt_p99_ms", 1e-6 * static_cast<double>(rtt.percentile_ns(0.99)));
  j.num("rtt_p999_ms", 1e-6 * static_cast<double>(rtt.percentile_ns(0.999)));
  j.num("rtt_max_ms", 1e-6 * static_cast<double>(rtt.max_ns()));
  j.num("feedback_losses", feedback_losses_.load(std::memory_order_relaxed));
  j.num("telemetry_rows", telemetry_ ? telemetry_->rows_written() : 0);
  j.num("telemetry_dropped", telemetry_ ? telemetry_->dropped() : 0);
  return j.str();
}

}  // namespace rtms::executive
