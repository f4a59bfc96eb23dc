#include "render/embree_device.h"

#include <cmath>
#include <limits>
#include <mutex>
#include <thread>
#include <unordered_map>

#include "src/core/check.h"

namespace colonray {

namespace {

const char* error_code_name(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE: return "RTC_ERROR_NONE";
    case RTC_ERROR_UNKNOWN: return "RTC_ERROR_UNKNOWN";
    case RTC_ERROR_INVALID_ARGUMENT: return "RTC_ERROR_INVALID_ARGUMENT";
    case RTC_ERROR_INVALID_OPERATION: return "RTC_ERROR_INVALID_OPERATION";
    case RTC_ERROR_OUT_OF_MEMORY: return "RTC_ERROR_OUT_OF_MEMORY";
    case RTC_ERROR_UNSUPPORTED_CPU: return "RTC_ERROR_UNSUPPORTED_CPU";
    case RTC_ERROR_CANCELLED: return "RTC_ERROR_CANCELLED";
  }
  return "unknown Embree error code";
}

RTCBuildQuality to_embree(BvhQuality quality) {
  switch (quality) {
    case BvhQuality::kLow: return RTC_BUILD_QUALITY_LOW;
    case BvhQuality::kMedium: return RTC_BUILD_QUALITY_MEDIUM;
    case BvhQuality::kHigh: return RTC_BUILD_QUALITY_HIGH;
  }
  CHECK(false, "unknown BvhQuality ", static_cast<int>(quality));
  return RTC_BUILD_QUALITY_MEDIUM;
}

struct GeometryRelease {
  void operator()(RTCGeometryTy* geometry) const { rtcReleaseGeometry(geometry); }
};
using GeometryHandle = std::unique_ptr<RTCGeometryTy, GeometryRelease>;

}  // namespace

// The callback's record: Embree's message for each thread that reported an error. The
// error code itself is read back with rtcGetDeviceError, which Embree keeps per thread.
struct EmbreeDevice::ErrorLog {
  std::mutex mutex;
  std::unordered_map<std::thread::id, std::string> messages;

  static void callback(void* user, RTCError code, const char* text) {
    auto* log = static_cast<ErrorLog*>(user);
    std::lock_guard lock(log->mutex);
    std::string& message = log->messages[std::this_thread::get_id()];
    // Keep the first message (Embree keeps the first code too), mention later ones.
    if (message.empty()) {
      message = text ? text : error_code_name(code);
    } else if (message.size() < 1000) {
      message += concat("; then ", text ? text : error_code_name(code));
    }
  }

  std::string take() {
    std::lock_guard lock(mutex);
    const auto it = messages.find(std::this_thread::get_id());
    if (it == messages.end()) return {};
    std::string message = std::move(it->second);
    messages.erase(it);
    return message;
  }
};

void EmbreeDevice::DeviceRelease::operator()(RTCDeviceTy* device) const {
  rtcReleaseDevice(device);
}

EmbreeDevice::EmbreeDevice(std::string_view config)
    : config_(config), log_(std::make_unique<ErrorLog>()) {
  device_.reset(rtcNewDevice(config_.empty() ? nullptr : config_.c_str()));
  if (!device_) {
    // Without a device there is no callback: Embree keeps the code per thread only.
    const RTCError code = rtcGetDeviceError(nullptr);
    throw EmbreeError(concat("Embree: cannot create a device with configuration \"", config_,
                             "\": ", error_code_name(code),
                             " (expected a valid rtcNewDevice configuration string and a CPU "
                             "with at least SSE2)"));
  }
  rtcSetDeviceErrorFunction(device_.get(), &ErrorLog::callback, log_.get());
  check("rtcSetDeviceErrorFunction");
}

EmbreeDevice::~EmbreeDevice() = default;

void EmbreeDevice::check(std::string_view what) const {
  const RTCError code = rtcGetDeviceError(device_.get());
  if (code == RTC_ERROR_NONE) return;
  std::string message = log_->take();
  if (message.empty()) message = "(no message)";
  throw EmbreeError(concat("Embree: ", what, " failed: ", error_code_name(code), ": ", message));
}

void EmbreeScene::SceneRelease::operator()(RTCSceneTy* scene) const { rtcReleaseScene(scene); }

EmbreeScene::EmbreeScene(std::shared_ptr<const EmbreeDevice> device,
                         const EmbreeSceneOptions& options)
    : device_(std::move(device)), options_(options) {
  CHECK(device_ != nullptr, "EmbreeScene needs a device");
  scene_.reset(rtcNewScene(device_->handle()));
  device_->check("rtcNewScene");
  CHECK(scene_ != nullptr, "rtcNewScene returned null without reporting an error");
  int flags = RTC_SCENE_FLAG_NONE;
  if (options_.robust) flags |= RTC_SCENE_FLAG_ROBUST;
  if (options_.compact) flags |= RTC_SCENE_FLAG_COMPACT;
  rtcSetSceneFlags(scene_.get(), static_cast<RTCSceneFlags>(flags));
  rtcSetSceneBuildQuality(scene_.get(), to_embree(options_.quality));
  device_->check("rtcSetSceneFlags / rtcSetSceneBuildQuality");
}

EmbreeScene::~EmbreeScene() = default;

unsigned EmbreeScene::add_triangle_mesh(std::span<const glm::vec3> vertices,
                                        std::span<const std::array<std::uint32_t, 3>> triangles) {
  CHECK(!committed_, "geometry added to an EmbreeScene after commit()");
  if (triangles.empty()) return RTC_INVALID_GEOMETRY_ID;
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    const glm::vec3& p = vertices[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
      throw InvalidInput(concat("triangle mesh: vertex ", i, " is not finite (", p.x, ", ", p.y,
                                ", ", p.z, "); expected finite coordinates in mm"));
    }
  }
  for (std::size_t f = 0; f < triangles.size(); ++f) {
    for (const std::uint32_t index : triangles[f]) {
      if (index >= vertices.size()) {
        throw InvalidInput(concat("triangle mesh: triangle ", f, " uses vertex ", index,
                                  " but the mesh has ", vertices.size(), " vertices"));
      }
    }
  }
  const RTCDevice device = device_->handle();
  // 1. new
  GeometryHandle geometry(rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE));
  device_->check("rtcNewGeometry(TRIANGLE)");
  CHECK(geometry != nullptr);
  rtcSetGeometryBuildQuality(geometry.get(), to_embree(options_.quality));
  // 2. buffers (Embree-owned and padded, so no over-read past the last vertex)
  auto* vertex_buffer = static_cast<float*>(rtcSetNewGeometryBuffer(
      geometry.get(), RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float),
      vertices.size()));
  device_->check("rtcSetNewGeometryBuffer(VERTEX)");
  auto* index_buffer = static_cast<std::uint32_t*>(rtcSetNewGeometryBuffer(
      geometry.get(), RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(std::uint32_t),
      triangles.size()));
  device_->check("rtcSetNewGeometryBuffer(INDEX)");
  CHECK(vertex_buffer != nullptr && index_buffer != nullptr);
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    vertex_buffer[3 * i + 0] = vertices[i].x;
    vertex_buffer[3 * i + 1] = vertices[i].y;
    vertex_buffer[3 * i + 2] = vertices[i].z;
  }
  for (std::size_t f = 0; f < triangles.size(); ++f) {
    index_buffer[3 * f + 0] = triangles[f][0];
    index_buffer[3 * f + 1] = triangles[f][1];
    index_buffer[3 * f + 2] = triangles[f][2];
  }
  // 3. commit the geometry, 4. attach, 5. release (by the handle's destructor)
  rtcCommitGeometry(geometry.get());
  device_->check("rtcCommitGeometry");
  const unsigned id = rtcAttachGeometry(scene_.get(), geometry.get());
  device_->check("rtcAttachGeometry");
  triangle_count_ += triangles.size();
  return id;
}

void EmbreeScene::commit() {
  CHECK(!committed_, "EmbreeScene::commit() called twice");
  rtcCommitScene(scene_.get());
  device_->check("rtcCommitScene");
  committed_ = true;
}

void set_packet_lane_inactive(RTCRayHit16& packet, int lane, int* valid) {
  set_packet_ray(packet, lane, glm::vec3(0.0f), glm::vec3(0.0f, 0.0f, 1.0f), 1.0f, 0.0f,
                 RTC_INVALID_GEOMETRY_ID);
  packet.ray.mask[lane] = 0;
  valid[lane] = 0;
}

void set_packet_lane_inactive(RTCRay16& packet, int lane, int* valid) {
  set_packet_ray(packet, lane, glm::vec3(0.0f), glm::vec3(0.0f, 0.0f, 1.0f), 1.0f, 0.0f,
                 RTC_INVALID_GEOMETRY_ID);
  packet.mask[lane] = 0;
  valid[lane] = 0;
}

RTCIntersectContext make_intersect_context(bool coherent) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT
                           : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  return context;
}

std::string_view to_string(BvhQuality quality) {
  switch (quality) {
    case BvhQuality::kLow: return "low";
    case BvhQuality::kMedium: return "medium";
    case BvhQuality::kHigh: return "high";
  }
  return "unknown";
}

}  // namespace colonray
