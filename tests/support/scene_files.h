#pragma once
// Loading scenes and meshes from files for tests and benchmarks, with the real parsers.

#include <memory>
#include <string>

#include "core/common/error.h"
#include "core/scene/mesh.h"
#include "core/scene/pose.h"
#include "core/scene/scene.h"

namespace dismantle::testing {

/// The ASAP beam assembly folder under the shared data.
std::string AsapDir();

/// Reads and parses an OBJ or STL file.
Result<std::shared_ptr<const TriangleMesh>> LoadMeshFile(const std::string& path);

/// Reads a scene JSON file; mesh files are resolved relative to its folder.
Result<Scene> LoadSceneFile(const std::string& path);

/// Reads an example scene from the repository's examples/ folder.
Result<Scene> LoadExample(const std::string& name);

/// The assembled pose (config.json final_state, R = Rz Ry Rx) of an ASAP part, in mesh units.
Pose AsapAssembledPose(int part);

}  // namespace dismantle::testing
