#pragma once
// Workloads for rtms-jitter: what the measured loop does in each cycle.
//
// A workload is the loop's CycleTask (one noexcept on_cycle per cycle, on the rt
// thread, no allocation) with a name. Construction, which may allocate, happens before
// the loop starts. To add one, write the class and add a line to the table in
// workload.cpp; `rtms-jitter --workload <name>` and bench/compare-cyclictest find it.

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "rtms/rt/cyclic_loop.hpp"

namespace rtms::bench {

class Workload : public rt::CycleTask {
 public:
  [[nodiscard]] virtual const char* name() const noexcept = 0;
};

struct WorkloadInfo {
  const char* name;
  const char* description;
  std::unique_ptr<Workload> (*make)();
};

/// Every workload rtms-jitter knows, in the order --help lists them.
[[nodiscard]] const std::vector<WorkloadInfo>& workloads();

/// Throws std::invalid_argument naming the known workloads when `name` is not one.
[[nodiscard]] std::unique_ptr<Workload> make_workload(std::string_view name);

}  // namespace rtms::bench
