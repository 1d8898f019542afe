/// @file version.hpp
/// @brief Library version.
#pragma once

namespace macronav {
/// Semantic version of the macronav_core library.
constexpr const char* kVersion = "0.1.0";
}  // namespace macronav
