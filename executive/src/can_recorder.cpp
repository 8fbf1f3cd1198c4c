#include "can_recorder.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "rtms/drivers/can/replay.hpp"

namespace rtms::executive {

CanRecorder::CanRecorder(std::string path) : path_(std::move(path)) {
  out_.open(path_, std::ios::out | std::ios::trunc);
  if (!out_)
    throw std::runtime_error("--record-can: cannot open '" + path_ +
                             "' for writing: " + std::strerror(errno));
}

void CanRecorder::attach(const std::vector<std::shared_ptr<drivers::can::BusMonitor>>& monitors) {
  for (const auto& m : monitors)
    if (m->recording()) sources_.push_back({m, drivers::can::CandumpWriter(out_, m->interface())});
  // A batch holds at most one full ring per interface.
  batch_.reserve(sources_.size() * drivers::can::RecordingTransport::kRingCapacity);
}

void CanRecorder::start() {
  if (thread_.joinable()) return;
  stopping_ = false;
  thread_ = std::thread([this] { write_loop(); });
}

void CanRecorder::stop() {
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

std::uint64_t CanRecorder::dropped() const {
  std::uint64_t d = 0;
  for (const auto& s : sources_) d += s.monitor->report().recording_dropped;
  return d;
}

void CanRecorder::write_loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!wake_.wait_for(lock, kDrainInterval, [this] { return stopping_; })) {
    lock.unlock();
    drain();
    lock.lock();
  }
}

void CanRecorder::drain() {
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

}  // namespace rtms::executive
