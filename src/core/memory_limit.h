// The default memory limit of colonray's readers (volumes, meshes, images): a file's
// header can claim any size, so every reader checks the memory its claim would need
// against a limit before allocating, and callers may raise or lower it.
#pragma once

#include <cstdint>

namespace colonray {

// Half the physical memory of this machine (8 GiB if the system does not say).
std::uint64_t memory_limit_bytes();

}  // namespace colonray
