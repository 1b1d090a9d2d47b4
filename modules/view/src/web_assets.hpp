#pragma once
// The page's own files (modules/view/web), compiled in (cmake/embed_web.cmake).
#include <map>
#include <string>

namespace gcslam::view {
const std::map<std::string, std::string>& webAssets();  ///< file name -> content
}
