#include "features/lumen_graph.h"

#include <limits>

#include "features/radix_heap.h"

namespace colonray::centerline_detail {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::uint32_t kNone = kNoLumenNode;
}  // namespace

ShortestPaths dijkstra(const LumenGraph& g, const std::vector<double>* weight, std::uint32_t source,
                       std::uint32_t target) {
  const std::size_t n = g.box.size();
  ShortestPaths sp;
  sp.dist.assign(n, kInf);
  sp.previous.assign(n, kNone);
  std::vector<std::uint8_t> settled(n, 0);
  RadixHeap heap;
  sp.dist[source] = 0.0;
  heap.push(0.0, source);
  while (!heap.empty()) {
    const auto [key, v] = heap.pop();
    const double d = RadixHeap::value_of(key);
    if (settled[v]) continue;
    settled[v] = 1;
    if (v == target) break;
    const double wv = weight ? (*weight)[v] : 1.0;
    const std::ptrdiff_t bv = static_cast<std::ptrdiff_t>(g.box[v]);
    for (std::size_t m = 0; m < g.offset.size(); ++m) {
      const std::uint32_t u = g.node_of[static_cast<std::size_t>(bv + g.offset[m])];
      if (u == kNone || settled[u]) continue;
      const double step = weight ? g.length[m] * 0.5 * (wv + (*weight)[u]) : g.length[m];
      const double nd = d + step;
      if (nd < sp.dist[u]) {
        sp.dist[u] = nd;
        sp.previous[u] = v;
        heap.push(nd, u);
      }
    }
  }
  return sp;
}

}  // namespace colonray::centerline_detail
