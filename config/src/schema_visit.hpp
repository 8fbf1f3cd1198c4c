#pragma once
// The schema's entry points (config/src only).

#include "rtms/config/programs.hpp"
#include "rtms/config/schema.hpp"

namespace rtms::config {

void visit(Visitor& v, SlaveConfig& c);
void visit(Visitor& v, MasterConfig& c);

}  // namespace rtms::config
