#include "workload.hpp"

#include <array>
#include <cmath>
#include <stdexcept>

namespace rtms::bench {
namespace {

// The loop alone: what cyclictest measures, plus rtms's accounting.
class NoWorkload final : public Workload {
 public:
  [[nodiscard]] const char* name() const noexcept override { return "none"; }
  void on_cycle(const rt::CycleInfo&) noexcept override {}
};

// A fixed amount of floating-point work on fixed-size state, about the size of a 6-joint
// control step (filters, a 6×6 product, a few transcendental calls): a stand-in that
// needs nothing outside rt/.
class SyntheticWorkload final : public Workload {
 public:
  [[nodiscard]] const char* name() const noexcept override { return "synthetic"; }
  void on_cycle(const rt::CycleInfo& info) noexcept override {
    const double phase = static_cast<double>(info.cycle) * 1e-3;
    std::array<double, 6> in{};
    for (std::size_t i = 0; i < 6; ++i) in[i] = std::sin(phase + static_cast<double>(i));
    for (int pass = 0; pass < 8; ++pass) {
      std::array<double, 6> out{};
      for (std::size_t r = 0; r < 6; ++r) {
        for (std::size_t c = 0; c < 6; ++c) out[r] += m_[r][c] * in[c];
      }
      for (std::size_t i = 0; i < 6; ++i) {
        state_[i] = 0.999 * state_[i] + 0.001 * out[i];  // first-order filter
        in[i] = out[i] * 0.5;
      }
    }
    sink_ = state_[0] + state_[5];
  }

 private:
  std::array<std::array<double, 6>, 6> m_ = [] {
    std::array<std::array<double, 6>, 6> m{};
    for (std::size_t r = 0; r < 6; ++r) {
      for (std::size_t c = 0; c < 6; ++c) m[r][c] = 1.0 / static_cast<double>(1 + r + c);
    }
    return m;
  }();
  std::array<double, 6> state_{};
  volatile double sink_ = 0.0;  // keeps the work observable
};

template <typename W>
std::unique_ptr<Workload> make() {
  return std::make_unique<W>();
}

}  // namespace

const std::vector<WorkloadInfo>& workloads() {
  static const std::vector<WorkloadInfo> table = {
      {"none", "an empty cycle: the loop and its accounting only", make<NoWorkload>},
      {"synthetic", "fixed floating-point work the size of a 6-joint control step",
       make<SyntheticWorkload>},
  };
  return table;
}

std::unique_ptr<Workload> make_workload(std::string_view name) {
  std::string known;
  for (const WorkloadInfo& w : workloads()) {
    if (name == w.name) return w.make();
    known += known.empty() ? "" : ", ";
    known += w.name;
  }
  throw std::invalid_argument("unknown workload '" + std::string(name) + "' (known: " + known +
                              ")");
}

}  // namespace rtms::bench
