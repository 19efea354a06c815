#include "api/verdict_memory.h"

#include <nlohmann/json.hpp>

#include "api/stability_json.h"

namespace dismantle::api {
namespace {

// Changes whenever a change to the stability check may change a verdict: every verdict
// remembered before is then ignored (its key differs). CheckKeyTest.TheVersionNamesTheVerdicts
// fails when the check's verdicts on the examples change and this does not.
constexpr const char* kCheckVersion = "dismantle-check-1";

constexpr size_t kFlushBatch = 64;
constexpr auto kFlushInterval = std::chrono::seconds(1);

}  // namespace

std::string_view CheckVersion() {
  return kCheckVersion;
}

Result<std::string> CheckKey(const std::string& scene_json, const PlanRequest& request) {
  nlohmann::json scene = nlohmann::json::parse(scene_json, nullptr, false);
  if (scene.is_discarded() || !scene.is_object()) {
    return Fail(ErrorCode::kInternal, "the stored scene document is not a JSON object");
  }
  // What does not decide a check: names, the scene's id and its demonstrations.
  scene.erase("id");
  scene.erase("name");
  scene.erase("demonstrations");
  if (auto bodies = scene.find("bodies"); bodies != scene.end() && bodies->is_array()) {
    for (nlohmann::json& body : *bodies)
      if (body.is_object()) body.erase("name");
  }
  std::string text = kCheckVersion;
  text += '\n';
  text += scene.dump();  // object keys sorted: one text per document
  text += '\n';
  text += GeometryOptionsKey(PlanGeometryOptions(request));
  text += '\n';
  text += StabilityOptionsToJson(request.stability);
  return db::Sha256Hex(text);
}

Result<std::unique_ptr<StoredVerdicts>> StoredVerdicts::Load(db::Store& store,
                                                             const std::string& scene_id,
                                                             std::string key) {
  if (auto named = store.NameCheckKey(scene_id, key); !named) return tl::unexpected(named.error());
  auto rows = store.GetVerdicts(key);
  if (!rows) return tl::unexpected(rows.error());
  std::unique_ptr<StoredVerdicts> memory(new StoredVerdicts(store, std::move(key)));
  memory->known_.reserve(rows->size());
  for (const db::StoredVerdict& v : *rows)
    memory->known_[v.mask] = CheckOutcome{v.verdict, v.decided_by_statics};
  return memory;
}

StoredVerdicts::~StoredVerdicts() {
  (void)Flush();  // a verdict that is not written is only checked again
}

std::optional<CheckOutcome> StoredVerdicts::Recall(uint64_t mask) {
  std::lock_guard lock(mu_);
  auto it = known_.find(mask);
  if (it == known_.end()) return std::nullopt;
  return it->second;
}

void StoredVerdicts::Remember(uint64_t mask, const CheckOutcome& outcome) {
  if (outcome.verdict == Verdict::kUndecided) return;
  bool due = false;
  {
    std::lock_guard lock(mu_);
    if (!known_.emplace(mask, outcome).second) return;
    pending_.push_back(db::StoredVerdict{mask, outcome.verdict, outcome.decided_by_statics});
    due = pending_.size() >= kFlushBatch ||
          std::chrono::steady_clock::now() - last_flush_ > kFlushInterval;
  }
  // A failed write keeps the batch pending for the next one.
  if (due) (void)Flush();
}

Result<void> StoredVerdicts::Flush() {
  std::lock_guard writing(flush_mu_);
  std::vector<db::StoredVerdict> batch;
  {
    std::lock_guard lock(mu_);
    batch.swap(pending_);
    last_flush_ = std::chrono::steady_clock::now();
  }
  if (batch.empty()) return {};
  auto put = store_.PutVerdicts(key_, batch);
  if (!put) {
    std::lock_guard lock(mu_);
    pending_.insert(pending_.end(), batch.begin(), batch.end());
    return tl::unexpected(put.error());
  }
  return {};
}

size_t StoredVerdicts::size() const {
  std::lock_guard lock(mu_);
  return known_.size();
}

}  // namespace dismantle::api
