#pragma once
// The executives' JSON: nlohmann::json (Debian's nlohmann-json3-dev) with the keys in the
// order they are set, so a summary line reads in the order the code writes it. Set-up
// and shutdown code, and the live server's pump thread; never the rt thread.

#include <nlohmann/json.hpp>

#include "rtms/executive/executive_core.hpp"  // the Json alias
