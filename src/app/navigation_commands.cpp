// colonray centerline and colonray flythrough.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "render/unfolded_cube_camera.h"
#include "src/app/commands.h"
#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/io/image_io.h"
#include "src/phantom/phantom_cache.h"
#include "src/pipeline/pipeline.h"
#include "src/io/centerline_json.h"

namespace colonray::app {

namespace fs = std::filesystem;

namespace {

bool have_ffmpeg() { return std::system("command -v ffmpeg >/dev/null 2>&1") == 0; }

// Assembles DIR/frame_%05d.png into DIR/flythrough.mp4 (atomically); false if ffmpeg fails.
bool make_video(const fs::path& dir, double fps) {
  AtomicOutput out(dir / "flythrough.mp4");
  std::ostringstream command;
  command << "ffmpeg -y -loglevel error -framerate " << fps << " -i '" << (dir / "frame_%05d.png").string()
          << "' -vf 'pad=ceil(iw/2)*2:ceil(ih/2)*2' -pix_fmt yuv420p '" << out.temp_path().string()
          << "' </dev/null";
  if (std::system(command.str().c_str()) != 0) return false;
  out.commit();
  return true;
}

// The two films side by side (same height), left then right.
Film side_by_side(const Film& left, const Film& right) {
  Film out(left.width() + right.width(), std::max(left.height(), right.height()));
  for (int y = 0; y < out.height(); ++y) {
    for (int x = 0; x < out.width(); ++x) {
      const bool in_left = x < left.width();
      const Film& src = in_left ? left : right;
      const int sx = in_left ? x : x - left.width();
      out.color()[out.pixel_index(x, y)] = y < src.height() ? src.color()[src.pixel_index(sx, y)] : glm::vec3(0.0f);
    }
  }
  return out;
}

}  // namespace

int run_centerline(const CenterlineArgs& args, const CommonArgs& common) {
  Scene scene = scene_for_input(args.input, args.sets);
  apply_threads_option(scene, common);
  Timings timings;
  StageCache cache;
  Pipeline pipeline(std::move(scene), cache, timings, default_phantom_cache_dir());
  return run_with_threads(pipeline.scene().render.threads, [&]() -> int {
    const std::shared_ptr<const Centerline> c = pipeline.centerline();
    {
      ScopedTiming t(timings, "write");
      write_centerline_json(*c, args.output);
    }
    std::cout << "wrote " << args.output << " (" << c->points.size() << " points, " << std::fixed
              << std::setprecision(1) << c->length_mm() << " mm)\n";
    print_timing_summary(timings, common, false);
    return 0;
  });
}

int run_flythrough(const FlythroughArgs& args, const CommonArgs& common) {
  Scene scene = load_scene(args.scene, args.sets);
  if (args.frames) {
    scene.flythrough.frames = *args.frames;
    scene.locations["flythrough.frames"] = SourceLocation{"--frames"};
  }
  if (args.step_mm) {
    scene.flythrough.frames.reset();
    scene.flythrough.step_mm = *args.step_mm;
    scene.locations["flythrough.step"] = SourceLocation{"--step"};
  }
  if (scene.camera.type == CameraType::kFlattenedWall) {
    throw SceneError(concat(scene.where("camera.type").str(),
                            ": camera.type: a fly-through needs a pinhole or unfolded_cube camera; render the "
                            "flattened wall with `colonray render`"));
  }
  apply_threads_option(scene, common);
  return run_with_threads(scene.render.threads, [&]() -> int {
    Timings timings;
    StageCache cache;  // shared: both scenes of a side-by-side reuse one volume, mesh and BVH
    Pipeline main(scene, cache, timings, default_phantom_cache_dir());
    main.set_progress_lines(false);
    std::optional<Pipeline> second;
    if (!args.side_by_side.empty()) {
      second.emplace(load_scene(args.side_by_side, args.sets), cache, timings, default_phantom_cache_dir());
      second->set_progress_lines(false);
    }
    const CameraPath path = main.camera_path();
    const FlythroughSpec& fly = main.scene().flythrough;
    const std::vector<double> stations = fly.frames ? flythrough_stations_by_count(path.length_mm(), *fly.frames)
                                                    : flythrough_stations_by_step(path.length_mm(), fly.step_mm);
    const fs::path dir = args.output;
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) throw IoError(concat(dir.string(), ": cannot create the output folder: ", ec.message()));

    const CameraSpec& cam = main.scene().camera;
    Progress progress(concat("flythrough (", stations.size(), " frames)"), stations.size());
    for (std::size_t i = 0; i < stations.size(); ++i) {
      std::unique_ptr<Camera> camera;
      if (cam.type == CameraType::kUnfoldedCube) {
        const CameraFrame f = path.frame_at(stations[i]);
        camera = std::make_unique<UnfoldedCubeCamera>(
            UnfoldedCubeCameraParams{f.position, f.position + f.forward, f.up, cam.face_size});
      } else {
        camera = std::make_unique<PinholeCamera>(
            path.camera_at(stations[i], cam.pinhole.fov_degrees, cam.pinhole.width, cam.pinhole.height));
      }
      Film frame = main.render(*camera, main.scene().render.path);
      if (second) frame = side_by_side(frame, second->render(*camera, second->scene().render.path));
      std::ostringstream name;
      name << "frame_" << std::setw(5) << std::setfill('0') << i << ".png";
      {
        ScopedTiming t(timings, "write");
        write_color_image(dir / name.str(), frame.color_view());
      }
      progress.advance();
    }
    progress.finish();
    std::cout << "wrote " << stations.size() << " frames to " << dir.string() << " (" << std::fixed
              << std::setprecision(1) << path.length_mm() << " mm of centerline)\n";
    if (!args.no_video) {
      if (!have_ffmpeg()) {
        std::cout << "ffmpeg not found: no MP4 (the frames are complete)\n";
      } else {
        ScopedTiming t(timings, "video");
        if (make_video(dir, fly.fps)) {
          std::cout << "wrote " << (dir / "flythrough.mp4").string() << '\n';
        } else {
          std::cerr << "colonray: warning: ffmpeg failed to assemble " << (dir / "flythrough.mp4").string()
                    << "; the frames are complete\n";
        }
      }
    }
    print_timing_summary(timings, common);
    return 0;
  });
}

}  // namespace colonray::app
