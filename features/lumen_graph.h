// Internal to colonray_features: the lumen voxels of a mask as a graph, and Dijkstra's
// shortest paths over it (the centerline, features/centerline.cpp).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace colonray {

// A node index that is no node (outside the lumen, or no predecessor).
inline constexpr std::uint32_t kNoLumenNode = std::numeric_limits<std::uint32_t>::max();

namespace centerline_detail {

// The lumen voxels as graph nodes, numbered in storage order, with the 26 neighbour
// moves of the mask's box (linear offset and physical length). Working on node indices
// keeps Dijkstra's arrays as small as the lumen (2.3 M nodes against a 30 M voxel box
// for the full phantom), which is what its random accesses are bound by. Dijkstra is
// written out rather than taken from the Boost Graph Library: the graph is the implicit
// voxel grid (BGL would want it as an explicit graph or an adaptor with property maps
// over every node), and the queue is a radix heap, which BGL does not offer.
struct LumenGraph {
  std::vector<std::uint32_t> box;      // box index of each node
  std::vector<std::uint32_t> node_of;  // node of each box voxel, kNoLumenNode outside the lumen
  std::vector<float> depth;            // D of each node, mm
  std::array<std::ptrdiff_t, 26> offset{};
  std::array<double, 26> length{};
};

// Dijkstra over the lumen graph from node `source`. With weights (per node), a step
// costs its length times the mean of its two nodes' weights; without, its length. Stops
// once `target` is settled (kNoLumenNode: run to exhaustion). Lumen voxels are never on the
// box's one-voxel margin, so every neighbour index is inside the box. Sequential, so the
// order of pushes and pops, and with it the result, is the same on every run.
struct ShortestPaths {
  std::vector<double> dist;
  std::vector<std::uint32_t> previous;
};
ShortestPaths dijkstra(const LumenGraph& g, const std::vector<double>* weight, std::uint32_t source,
                       std::uint32_t target);

}  // namespace centerline_detail
}  // namespace colonray
