// Embree 3 behind one small RAII layer (STYLE.md, pattern 9).
//
// EmbreeDevice owns an RTCDevice whose error callback is registered at creation; every
// call site in colonray calls check() after talking to Embree, which turns an error
// Embree reported on this thread into an EmbreeError carrying Embree's own message.
// EmbreeScene owns an RTCScene and builds its geometry in Embree's order: new geometry
// -> fill buffers -> commit geometry -> attach -> release our reference; then commit
// the scene. No rtcRelease* is called anywhere but in the deleters below.
//
// Facts this layer encodes (shared/LIBS.md): vertex and index buffers are allocated by
// Embree (rtcSetNewGeometryBuffer pads them, a shared buffer would need n + 1 vertices);
// RTC_SCENE_FLAG_ROBUST makes shared edges and vertices watertight (0 % edge misses
// against 3.8 % without) at a cost of a few per cent, measured in bench/bench_render.cpp.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include <embree3/rtcore.h>
#include <glm/glm.hpp>

#include "src/core/errors.h"

namespace colonray {

// Embree reported an error (invalid argument, out of memory, unsupported CPU, ...).
// The message names the operation and quotes Embree's text.
class EmbreeError : public Error {
 public:
  using Error::Error;
};

class EmbreeDevice {
 public:
  // `config` is Embree's device configuration string ("threads=2,verbose=1", see the
  // rtcNewDevice documentation); empty means Embree's defaults (TBB tasking, all cores).
  // Throws EmbreeError if Embree refuses the configuration or the CPU.
  explicit EmbreeDevice(std::string_view config = {});
  ~EmbreeDevice();
  EmbreeDevice(const EmbreeDevice&) = delete;
  EmbreeDevice& operator=(const EmbreeDevice&) = delete;

  RTCDevice handle() const { return device_.get(); }
  const std::string& config() const { return config_; }

  // Throws EmbreeError ("Embree: <what> failed: <code>: <Embree's message>") if Embree
  // reported an error on the calling thread since the previous check, and clears it.
  // Embree keeps one error code per thread and device, so concurrent callers each see
  // their own errors.
  void check(std::string_view what) const;

 private:
  struct ErrorLog;
  struct DeviceRelease {
    void operator()(RTCDeviceTy* device) const;
  };
  std::string config_;
  // Declared before device_ so that it outlives the device (the callback writes into it).
  std::unique_ptr<ErrorLog> log_;
  std::unique_ptr<RTCDeviceTy, DeviceRelease> device_;
};

enum class BvhQuality : std::uint8_t { kLow, kMedium, kHigh };
// "low", "medium", "high" (the scene key render.bvh_quality).
std::string_view to_string(BvhQuality quality);

struct EmbreeSceneOptions {
  // LOW builds about 3x faster than MEDIUM, HIGH about 4x slower and traces packets a
  // little faster (LIBS.md; bench_render re-measures on the current mesh).
  BvhQuality quality = BvhQuality::kMedium;
  // RTC_SCENE_FLAG_ROBUST: watertight edges and vertices. Off only for measurements.
  bool robust = true;
  // RTC_SCENE_FLAG_COMPACT: about 40 % less BVH memory, slightly slower traversal.
  bool compact = false;
};

// A scene of triangle meshes. Build: add geometry, commit(), then trace (rtcIntersect*
// and rtcOccluded* on handle() are thread-safe after commit()).
class EmbreeScene {
 public:
  // Throws EmbreeError if Embree cannot create the scene. `device` must not be null.
  EmbreeScene(std::shared_ptr<const EmbreeDevice> device, const EmbreeSceneOptions& options);
  ~EmbreeScene();
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;

  // Copies a triangle mesh into Embree-owned buffers (new -> buffers -> commit -> attach
  // -> release) and returns its geometry id. Vertices are in whatever frame the caller
  // traces in (the mesh tracer uses a local frame). An empty triangle list adds nothing
  // and returns RTC_INVALID_GEOMETRY_ID. Throws InvalidInput if an index is out of range
  // or a vertex is not finite, InternalError after commit(), EmbreeError if Embree fails.
  unsigned add_triangle_mesh(std::span<const glm::vec3> vertices,
                             std::span<const std::array<std::uint32_t, 3>> triangles);

  // Builds the BVH. Throws EmbreeError if Embree fails (e.g. out of memory).
  void commit();

  RTCScene handle() const { return scene_.get(); }
  const EmbreeDevice& device() const { return *device_; }
  const std::shared_ptr<const EmbreeDevice>& device_ptr() const { return device_; }
  const EmbreeSceneOptions& options() const { return options_; }
  bool committed() const { return committed_; }
  std::size_t triangle_count() const { return triangle_count_; }

 private:
  struct SceneRelease {
    void operator()(RTCSceneTy* scene) const;
  };
  std::shared_ptr<const EmbreeDevice> device_;
  EmbreeSceneOptions options_;
  std::unique_ptr<RTCSceneTy, SceneRelease> scene_;
  bool committed_ = false;
  std::size_t triangle_count_ = 0;
};

// Fills every field of lane `lane` of a ray packet (origin, direction, tnear, tfar,
// time 0, mask 0xFFFFFFFF — masks are compiled into Debian's Embree, a zero mask hits
// nothing —, id, flags 0) and, for RTCRayHit16, resets the hit record (geomID invalid).
// Coordinates are in the scene's frame. Inline: it runs once per ray.
template <typename Packet16>
inline void set_packet_ray_fields(Packet16& r, int lane, const glm::vec3& origin,
                                  const glm::vec3& direction, float tnear, float tfar,
                                  unsigned id) {
  r.org_x[lane] = origin.x;
  r.org_y[lane] = origin.y;
  r.org_z[lane] = origin.z;
  r.tnear[lane] = tnear;
  r.dir_x[lane] = direction.x;
  r.dir_y[lane] = direction.y;
  r.dir_z[lane] = direction.z;
  r.time[lane] = 0.0f;
  r.tfar[lane] = tfar;
  r.mask[lane] = 0xFFFFFFFFu;
  r.id[lane] = id;
  r.flags[lane] = 0;
}

inline void set_packet_ray(RTCRay16& packet, int lane, const glm::vec3& origin,
                           const glm::vec3& direction, float tnear, float tfar, unsigned id) {
  set_packet_ray_fields(packet, lane, origin, direction, tnear, tfar, id);
}

inline void set_packet_ray(RTCRayHit16& packet, int lane, const glm::vec3& origin,
                           const glm::vec3& direction, float tnear, float tfar, unsigned id) {
  set_packet_ray_fields(packet.ray, lane, origin, direction, tnear, tfar, id);
  packet.hit.Ng_x[lane] = 0.0f;
  packet.hit.Ng_y[lane] = 0.0f;
  packet.hit.Ng_z[lane] = 0.0f;
  packet.hit.u[lane] = 0.0f;
  packet.hit.v[lane] = 0.0f;
  packet.hit.primID[lane] = RTC_INVALID_GEOMETRY_ID;
  packet.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
  for (int level = 0; level < RTC_MAX_INSTANCE_LEVEL_COUNT; ++level) {
    packet.hit.instID[level][lane] = RTC_INVALID_GEOMETRY_ID;
  }
}

// Marks lane `lane` inactive in both ways Embree needs (LIBS.md): valid[lane] = 0 and
// tnear > tfar, with a zero mask, so no code path can report a hit for it.
void set_packet_lane_inactive(RTCRayHit16& packet, int lane, int* valid);
void set_packet_lane_inactive(RTCRay16& packet, int lane, int* valid);

// An intersection context for primary packets (coherent) or secondary rays (incoherent).
RTCIntersectContext make_intersect_context(bool coherent);

}  // namespace colonray
