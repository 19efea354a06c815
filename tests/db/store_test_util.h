#pragma once
// Helpers shared by the store tests.

#include <string>
#include <utility>

#include <gtest/gtest.h>

#include "db/store.h"

/// Asserts that a Result holds a value and moves it into a new variable `lhs`.
#define DB_ASSERT_OK_AND_ASSIGN(lhs, expr)                                   \
  auto lhs##_result = (expr);                                                \
  ASSERT_TRUE(lhs##_result) << "error: " << lhs##_result.error().ToString(); \
  auto lhs = std::move(*lhs##_result)

/// Asserts that a Result holds a value.
#define DB_ASSERT_OK(expr)                                          \
  do {                                                              \
    auto db_assert_ok_ = (expr);                                    \
    ASSERT_TRUE(db_assert_ok_) << db_assert_ok_.error().ToString(); \
  } while (false)

namespace dismantle::db::testing {

/// A scene record with a small document.
inline SceneRecord MakeScene(const std::string& id, int64_t created_at_ms = 0) {
  SceneRecord scene;
  scene.id = id;
  scene.name = "scene " + id;
  scene.bodies = 3;
  scene.json = R"({"id":")" + id + R"(","bodies":[]})";
  scene.created_at_ms = created_at_ms;
  return scene;
}

/// A plan job request for `scene_id`.
inline JobRecord MakeJob(const std::string& scene_id, int64_t created_at_ms = 0,
                         const std::string& id = "") {
  JobRecord job;
  job.id = id;
  job.scene_id = scene_id;
  job.request_json = R"({"optimizations":["A","C"]})";
  job.request_hash = Sha256Hex(job.request_json);
  job.created_at_ms = created_at_ms;
  return job;
}

}  // namespace dismantle::db::testing
