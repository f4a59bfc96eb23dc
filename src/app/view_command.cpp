// `colonray view SCENE`: the interactive viewer in the browser (docs/viewer.md).
#include <iostream>

#include "src/app/commands.h"
#include "src/core/errors.h"
#include "src/viewer/view_server.h"
#include "src/viewer/view_session.h"

namespace colonray::app {

int run_view(const ViewArgs& args, const CommonArgs& common) {
  viewer::ViewOptions options;
  options.scene_file = args.scene;
  options.bookmark_dir = args.bookmarks;
  options.threads = common.threads;
  viewer::ViewSession session(options);
  viewer::ViewServer server(session, args.bind, args.port);
  if (!common.quiet) std::cerr << "colonray view: building the scene's stages...\n";
  session.warm_up();
  std::cout << "colonray view: " << server.url() << std::endl;
  if (!common.quiet) {
    std::cerr << "colonray view: scene folder " << session.scene_folder().string() << ", bookmarks in "
              << session.bookmark_folder().string() << "; Ctrl-C stops\n";
  }
  if (!server.run()) throw IoError("colonray view: the server stopped with an error");
  return 0;
}

}  // namespace colonray::app
