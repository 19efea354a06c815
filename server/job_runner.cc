#include "server/job_runner.h"

#include <chrono>
#include <exception>
#include <new>
#include <string>

#include <spdlog/spdlog.h>

#include "api/motion_job.h"
#include "api/plan_json.h"
#include "api/planning.h"
#include "server/thread_pool.h"

namespace dismantle {

JobRunner::JobRunner(db::Store& store, api::Metrics& metrics, JobRunnerOptions options,
                     api::GeometryCache* geometry)
    : store_(store), metrics_(metrics), options_(options), geometry_(geometry) {}

JobRunner::~JobRunner() {
  Stop();
}

void JobRunner::Start() {
  std::lock_guard<std::mutex> lock(mu_);
  stopping_ = false;
  for (int i = 0; i < options_.workers; ++i)
    threads_.emplace_back([this] {
      WorkerLoop();
    });
}

void JobRunner::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (threads_.empty()) return;
    stopping_ = true;
    for (auto& [id, run] : running_)
      run.cancel.Cancel();
  }
  wake_.notify_all();
  for (std::thread& t : threads_)
    t.join();
  threads_.clear();
}

void JobRunner::Wake() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++wakes_;
  }
  wake_.notify_one();
}

void JobRunner::Cancel(const std::string& job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = running_.find(job_id);
  if (it == running_.end()) return;
  it->second.user_cancel = true;
  it->second.cancel.Cancel();
}

std::optional<std::string> JobRunner::LiveProgress(const std::string& job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = running_.find(job_id);
  if (it == running_.end() || it->second.progress_json.empty()) return std::nullopt;
  return it->second.progress_json;
}

void JobRunner::WorkerLoop() {
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      if (stopping_) return;
    }
    auto claimed = store_.ClaimNextJob();
    if (!claimed) {
      spdlog::error("claiming a job failed: {}", claimed.error().ToString());
    } else if (*claimed) {
      RunJob(**claimed);
      continue;
    }
    // Nothing queued: a good moment to fold the WAL back into the database (bounded WAL).
    if (std::chrono::steady_clock::now() - last_checkpoint_.load() > std::chrono::seconds(30)) {
      last_checkpoint_ = std::chrono::steady_clock::now();
      (void)store_.CheckpointWal();
    }
    // Then sleep until woken (a new job) or the poll interval passes.
    std::unique_lock<std::mutex> lock(mu_);
    if (stopping_) return;
    if (wakes_ == 0) {
      wake_.wait_for(lock, std::chrono::duration<double>(options_.poll_interval_s), [this] {
        return stopping_ || wakes_ > 0;
      });
    }
    if (wakes_ > 0) --wakes_;
  }
}

void JobRunner::RunJob(const db::JobRecord& job) {
  using Clock = std::chrono::steady_clock;
  CancelToken cancel;
  {
    std::lock_guard<std::mutex> lock(mu_);
    Running& run = running_[job.id];
    run.cancel = cancel;
    // A cancel that arrived between the claim and now.
    if (job.cancel_requested || stopping_) {
      run.user_cancel = job.cancel_requested;
      cancel.Cancel();
    }
  }
  spdlog::info("job {} started (attempt {})", job.id, job.attempts);
  auto finish = [&](db::JobState state, const std::string& summary, const std::string& result,
                    const std::string& error, const std::optional<db::GraphRecord>& graph) {
    std::string last_progress;
    {
      std::lock_guard<std::mutex> lock(mu_);
      last_progress = running_[job.id].progress_json;
    }
    if (!last_progress.empty()) (void)store_.UpdateJobProgress(job.id, last_progress);
    auto done = store_.FinishJob(job.id, state, summary, result, error, graph);
    if (!done)
      spdlog::error("job {}: storing the result failed: {}", job.id, done.error().ToString());
    metrics_.JobFinished(db::JobStateName(state));
    spdlog::info("job {} {}", job.id, db::JobStateName(state));
  };
  auto fail = [&](const Error& error) {
    finish(db::JobState::kFailed, "", "", api::ProblemJson(error), std::nullopt);
  };
  // Why the job was stopped: by its user (cancel), or by a graceful shutdown (requeue).
  auto stopped_by = [&]() {
    std::lock_guard<std::mutex> lock(mu_);
    const bool user_cancel = running_[job.id].user_cancel;
    return std::make_pair(user_cancel, stopping_ && !user_cancel);
  };
  auto requeue = [&]() {
    auto requeued = store_.RequeueJob(job.id);
    if (!requeued) spdlog::error("job {}: requeue failed: {}", job.id, requeued.error().ToString());
    spdlog::info("job {} requeued (shutdown)", job.id);
  };
  auto load_scene = [&]() -> Result<Scene> {
    auto record = store_.GetScene(job.scene_id);
    if (!record) return tl::unexpected(record.error());
    return api::ParseStoredScene(store_, record->json);
  };

  auto motion = [&]() {
    auto request = ParseMotionRequest(job.request_json, 1024);
    if (!request) return fail(request.error());
    auto scene = load_scene();
    if (!scene) return fail(scene.error());
    ThreadRunner runner(std::max(1, request->threads));
    auto result = RunMotionJob(*scene, *request, runner, cancel);
    if (!result && result.error().code == ErrorCode::kCancelled) {
      if (stopped_by().second) return requeue();
      return finish(db::JobState::kCancelled, "", "", "", std::nullopt);
    }
    if (!result) return fail(result.error());
    finish(db::JobState::kSucceeded, "", MotionResultToJson(*result, *request), "", std::nullopt);
  };

  // The goals other than the graph: their answer is the job's result, with no graph.
  auto goal = [&](const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                  const PlanRequest& request, TaskRunner& runner, const ProgressFn& progress) {
    std::string result_json;
    PlanCounters counters;
    if (request.goal == PlanGoal::kRemovable) {
      auto r = RunRemovable(scene, geometry, request, runner, progress, cancel);
      if (!r) return fail(r.error());
      result_json = RemovableResultToJson(*r, scene);
      counters = r->counters;
    } else if (request.goal == PlanGoal::kSequence) {
      auto r = RunSequence(scene, geometry, request, runner, progress, cancel);
      if (!r) return fail(r.error());
      result_json = SequenceResultToJson(*r, scene);
      counters = r->counters;
    } else {
      auto r = RunFree(scene, geometry, request, runner, progress, cancel);
      if (!r) return fail(r.error());
      result_json = FreeResultToJson(*r, scene);
      counters = r->counters;
    }
    metrics_.AddSimulations(counters.attempts);
    const auto [user_cancel, shutdown] = stopped_by();
    if (shutdown && counters.truncated) return requeue();
    const std::string summary = GoalSummaryJson(counters, request.goal);
    if (user_cancel && counters.truncated) {
      return finish(db::JobState::kCancelled, summary, result_json, "", std::nullopt);
    }
    finish(counters.truncated ? db::JobState::kTruncated : db::JobState::kSucceeded, summary,
           result_json, "", std::nullopt);
  };

  auto work = [&]() {
    // The request was validated when it was accepted; the limits here only guard a stored row.
    PlanLimits generous;
    generous.max_threads = 1024;
    generous.max_configurations = INT64_MAX;
    generous.max_time_limit_s = 1e9;
    auto scene = load_scene();
    if (!scene) return fail(scene.error());
    auto request = ParsePlanRequest(job.request_json, generous, *scene);
    if (!request) return fail(request.error());
    auto demos = store_.ListDemonstrations(job.scene_id);
    if (!demos) return fail(demos.error());
    std::vector<std::vector<int>> ids;
    for (const db::DemonstrationRecord& d : *demos)
      ids.push_back(d.order);
    auto indices = DemonstrationIndices(*scene, ids, "/demonstrations");
    if (!indices) return fail(indices.error());

    ThreadRunner runner(std::max(1, request->threads));
    auto last_store = Clock::now();
    ProgressFn progress = [&](const PlanProgress& p) {
      const std::string text = PlanProgressToJson(p);
      {
        std::lock_guard<std::mutex> lock(mu_);
        running_[job.id].progress_json = text;
      }
      if (Clock::now() - last_store >
          std::chrono::duration<double>(options_.progress_store_interval_s)) {
        last_store = Clock::now();
        (void)store_.UpdateJobProgress(job.id, text);
      }
    };
    // The scene's geometry is prepared once and shared by its plans (api/geometry_cache.h).
    // The plan's cancel and time limit hold while its geometry is prepared too (a mesh of
    // 200k triangles decomposes for tens of seconds).
    const GeometryOptions geometry_options = PlanGeometryOptions(*request);
    const CancelToken geometry_cancel = cancel.WithDeadline(
        Clock::now() + std::chrono::duration_cast<Clock::duration>(
                           std::chrono::duration<double>(request->time_limit_s)));
    auto geometry = geometry_ != nullptr
                        ? geometry_->Get(job.scene_id, *scene, geometry_options, geometry_cancel)
                        : BuildSceneGeometry(*scene, geometry_options, geometry_cancel);
    if (!geometry && geometry.error().code == ErrorCode::kCancelled) {
      const auto [user_cancel, shutdown] = stopped_by();
      if (shutdown) return requeue();
      if (user_cancel) return finish(db::JobState::kCancelled, "", "", "", std::nullopt);
      return fail(Error{ErrorCode::kDeadlineExceeded,
                        "the plan's time limit (time_limit_s) ran out while its scene's contact "
                        "geometry was prepared",
                        {}});
    }
    if (!geometry) return fail(geometry.error());
    if (request->goal != PlanGoal::kGraph)
      return goal(*scene, *geometry, *request, runner, progress);
    auto result = RunPlan(*scene, *geometry, *indices, *request, runner, progress, cancel);
    if (!result) return fail(result.error());
    metrics_.AddSimulations(result->counters.attempts);
    const auto [user_cancel, shutdown] = stopped_by();
    // Stopped by a graceful shutdown: the job runs again from the start next time.
    if (shutdown && result->counters.truncated) return requeue();
    const std::string summary = PlanSummaryObjectJson(*result, *scene, request->optimizations);
    if (user_cancel && result->counters.truncated) {
      return finish(db::JobState::kCancelled, summary, "", "", std::nullopt);
    }
    db::GraphRecord graph;
    graph.id = db::NewId();
    graph.scene_id = job.scene_id;
    graph.job_id = job.id;
    graph.root = result->graph.root();
    graph.nodes = result->graph.nodes();
    graph.summary_json = summary;
    graph.created_at_ms = db::NowMs();
    finish(result->counters.truncated ? db::JobState::kTruncated : db::JobState::kSucceeded,
           summary, "", "", graph);
  };
  // Nothing a job throws ends the process: it ends that job, failed, with the reason.
  try {
    if (job.kind == "motion") {
      motion();
    } else {
      work();
    }
  } catch (const std::bad_alloc&) {
    spdlog::error("job {}: out of memory", job.id);
    fail(Error{ErrorCode::kInternal, "the job ran out of memory", {}});
  } catch (const std::exception& e) {
    spdlog::error("job {}: {}", job.id, e.what());
    fail(Error{ErrorCode::kInternal, std::string("the job failed: ") + e.what(), {}});
  } catch (...) {
    spdlog::error("job {}: an unknown exception", job.id);
    fail(Error{ErrorCode::kInternal, "the job failed with an unknown exception", {}});
  }
  std::lock_guard<std::mutex> lock(mu_);
  running_.erase(job.id);
}

}  // namespace dismantle
