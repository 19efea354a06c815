#include "server/job_runner.h"

#include <algorithm>
#include <chrono>
#include <exception>
#include <new>
#include <string>
#include <thread>

#include <spdlog/spdlog.h>

#include "api/motion_job.h"
#include "api/plan_json.h"
#include "api/planning.h"
#include "api/verdict_memory.h"
#include "server/remote_checks.h"
#include "server/thread_pool.h"

namespace dismantle {

JobRunner::JobRunner(db::Store& store, api::Metrics& metrics, JobRunnerOptions options,
                     api::GeometryCache* geometry, db::Store* tasks)
    : store_(store),
      tasks_(tasks != nullptr ? *tasks : store),
      metrics_(metrics),
      options_(options),
      geometry_(geometry) {}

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
  if (store_.shared() && options_.workers > 0) {
    keeper_ = std::thread([this] {
      KeeperLoop();
    });
    watcher_ = std::thread([this] {
      WatchJobs();
    });
  }
}

void JobRunner::WatchJobs() {
  uint64_t seen = 0;
  (void)store_.WaitForQueuedJob(&seen, 0);  // from now on
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stopping_) return;
    }
    if (store_.WaitForQueuedJob(&seen, 200)) Wake();
  }
}

int JobRunner::PlanThreads(int requested) const {
  const int threads = std::max(1, requested);
  return options_.max_plan_threads > 0 ? std::min(threads, options_.max_plan_threads) : threads;
}

void JobRunner::KeeperLoop() {
  using Clock = std::chrono::steady_clock;
  auto last_renew = Clock::now();
  auto last_recover = Clock::now() - std::chrono::hours(1);
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      if (keeper_wake_.wait_for(lock, std::chrono::duration<double>(options_.cancel_poll_s),
                                [this] {
                                  return stopping_;
                                })) {
        return;
      }
    }
    std::vector<std::string> ids;
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (const auto& [id, run] : running_)
        if (!run.lease_lost) ids.push_back(id);
    }
    // Cancels asked of another server reach this process through the store.
    for (const std::string& id : ids) {
      auto requested = store_.IsCancelRequested(id);
      if (requested && *requested) Cancel(id);
    }
    if (Clock::now() - last_renew > std::chrono::duration<double>(options_.lease_renew_s)) {
      last_renew = Clock::now();
      auto lost = store_.RenewLeases(ids);
      if (!lost) {
        spdlog::warn("renewing job leases failed: {}", lost.error().ToString());
      } else {
        for (const std::string& id : *lost) {
          spdlog::warn("job {}: its lease ran out and another process took it; stopping here", id);
          std::lock_guard<std::mutex> lock(mu_);
          auto it = running_.find(id);
          if (it == running_.end()) continue;
          it->second.lease_lost = true;
          it->second.cancel.Cancel();
        }
      }
    }
    if (Clock::now() - last_recover > std::chrono::duration<double>(options_.recover_interval_s)) {
      last_recover = Clock::now();
      auto recovered = store_.RecoverJobs(options_.lost_error_json);
      if (recovered && recovered->requeued + recovered->failed + recovered->cancelled > 0) {
        spdlog::warn("jobs of a lost process: {} requeued, {} failed, {} cancelled",
                     recovered->requeued, recovered->failed, recovered->cancelled);
        if (recovered->requeued > 0) Wake();
      }
    }
  }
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
  keeper_wake_.notify_all();
  for (std::thread& t : threads_)
    t.join();
  threads_.clear();
  if (keeper_.joinable()) keeper_.join();
  if (watcher_.joinable()) watcher_.join();
}

void JobRunner::Wake() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    // Each worker needs one to look again; more would only make claims that find nothing.
    wakes_ = std::min(wakes_ + 1, std::max(1, options_.workers));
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

void JobRunner::RetryUnstored() {
  std::vector<Unstored> pending;
  {
    std::lock_guard<std::mutex> lock(mu_);
    pending.swap(unstored_);
  }
  std::vector<Unstored> still;
  for (Unstored& u : pending) {
    auto done =
        store_.FinishJob(u.job_id, db::JobState::kFailed, "", "", u.error_json, std::nullopt);
    if (done || done.error().code == ErrorCode::kFailedPrecondition ||
        done.error().code == ErrorCode::kNotFound) {
      if (done) spdlog::info("job {} failed (its result could not be stored)", u.job_id);
      continue;
    }
    still.push_back(std::move(u));
  }
  std::lock_guard<std::mutex> lock(mu_);
  for (Unstored& u : still)
    unstored_.push_back(std::move(u));
}

void JobRunner::WorkerLoop() {
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      if (stopping_) return;
    }
    RetryUnstored();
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
    if (job.cancel_requested || stopping_) {
      run.user_cancel = job.cancel_requested;
      cancel.Cancel();
    }
  }
  // A cancel between the claim and the registration above found no running job to stop; it
  // is in the store, which a cancel writes before it looks for the job here: read it again.
  if (!cancel.cancelled()) {
    auto requested = store_.IsCancelRequested(job.id);
    if (requested && *requested) {
      std::lock_guard<std::mutex> lock(mu_);
      running_[job.id].user_cancel = true;
      cancel.Cancel();
    }
  }
  spdlog::info("job {} started (attempt {})", job.id, job.attempts);
  auto lease_lost = [&]() {
    std::lock_guard<std::mutex> lock(mu_);
    return running_[job.id].lease_lost;
  };
  auto finish = [&](db::JobState state, const std::string& summary, const std::string& result,
                    const std::string& error, const std::optional<db::GraphRecord>& graph) {
    if (lease_lost()) {
      spdlog::info("job {}: ended here after its lease was lost; nothing stored", job.id);
      return;
    }
    std::string last_progress;
    {
      std::lock_guard<std::mutex> lock(mu_);
      last_progress = running_[job.id].progress_json;
    }
    if (!last_progress.empty()) (void)store_.UpdateJobProgress(job.id, last_progress);
    // A failed write (disk full, database locked) is tried again; then the job is failed with
    // a small error document instead, so that it never stays running with nobody running it.
    auto store_end = [&](db::JobState s, const std::string& sum, const std::string& res,
                         const std::string& err, const std::optional<db::GraphRecord>& g) {
      Result<bool> done = store_.FinishJob(job.id, s, sum, res, err, g);
      // An unreachable database (a restart, a network cut) is waited for, with backoff, for up
      // to unavailable_retry_s: the result is kept rather than the job failed.
      const auto start = Clock::now();
      double pause = options_.finish_retry_s;
      for (int attempt = 1; !done; ++attempt) {
        const bool unavailable = store_.shared() && done.error().code == ErrorCode::kUnavailable;
        const double waited = std::chrono::duration<double>(Clock::now() - start).count();
        if (unavailable ? waited >= options_.unavailable_retry_s
                        : attempt >= options_.finish_attempts) {
          break;
        }
        spdlog::warn("job {}: storing its end failed (attempt {}): {}", job.id, attempt,
                     done.error().ToString());
        std::this_thread::sleep_for(std::chrono::duration<double>(pause));
        if (unavailable) pause = std::min(pause * 2, 4.0);
        done = store_.FinishJob(job.id, s, sum, res, err, g);
      }
      return done;
    };
    auto done = store_end(state, summary, result, error, graph);
    if (!done) {
      spdlog::error("job {}: storing its result failed: {}", job.id, done.error().ToString());
      const std::string why =
          api::ProblemJson(Error{ErrorCode::kUnavailable,
                                 "the job ended " + std::string(db::JobStateName(state)) +
                                     " but its result could not be stored: " + done.error().message,
                                 {}});
      state = db::JobState::kFailed;
      if (!store_end(state, "", "", why, std::nullopt)) {
        std::lock_guard<std::mutex> lock(mu_);
        unstored_.push_back({job.id, why});
      }
    }
    metrics_.JobFinished(db::JobStateName(state));
    spdlog::info("job {} {}", job.id, db::JobStateName(state));
  };
  auto fail = [&](const Error& error) {
    // A shared store that could not be read (a restart, a network cut) did not fail the job:
    // it goes back in the queue as soon as the store answers (or its lease runs out and another
    // process recovers it).
    if (store_.shared() && error.code == ErrorCode::kUnavailable && !lease_lost()) {
      const auto start = Clock::now();
      double pause = options_.finish_retry_s;
      for (;;) {
        auto requeued = store_.RequeueJob(job.id);
        if (requeued || requeued.error().code != ErrorCode::kUnavailable) {
          spdlog::warn("job {}: the store was unavailable ({}); requeued", job.id, error.message);
          return;
        }
        if (std::chrono::duration<double>(Clock::now() - start).count() >=
            options_.unavailable_retry_s) {
          return;  // left running: its lease runs out and another process recovers it
        }
        std::this_thread::sleep_for(std::chrono::duration<double>(pause));
        pause = std::min(pause * 2, 4.0);
      }
    }
    finish(db::JobState::kFailed, "", "", api::ProblemJson(error), std::nullopt);
  };
  // Why the job was stopped: by its user (cancel), or by a graceful shutdown (requeue).
  auto stopped_by = [&]() {
    std::lock_guard<std::mutex> lock(mu_);
    const bool user_cancel = running_[job.id].user_cancel;
    return std::make_pair(user_cancel, stopping_ && !user_cancel);
  };
  auto requeue = [&]() {
    if (lease_lost()) return;
    auto requeued = store_.RequeueJob(job.id);
    if (!requeued) spdlog::error("job {}: requeue failed: {}", job.id, requeued.error().ToString());
    spdlog::info("job {} requeued (shutdown)", job.id);
  };
  std::string scene_json;  // the stored document, for the check key
  auto load_scene = [&]() -> Result<Scene> {
    auto record = store_.GetScene(job.scene_id);
    if (!record) return tl::unexpected(record.error());
    scene_json = record->json;
    return api::ParseStoredScene(store_, record->json);
  };
  // The verdicts remembered for this scene's geometry and the request's stability options
  // (null, and every check simulated, if the store cannot read them).
  auto remembered = [&](const PlanRequest& request) -> std::unique_ptr<api::StoredVerdicts> {
    auto key = api::CheckKey(scene_json, request);
    if (!key) return nullptr;
    auto memory = api::StoredVerdicts::Load(store_, job.scene_id, *key);
    if (!memory) {
      spdlog::warn("job {}: remembered verdicts unavailable: {}", job.id,
                   memory.error().ToString());
      return nullptr;
    }
    spdlog::info("job {}: {} verdicts remembered for its checks", job.id, (*memory)->size());
    return std::move(*memory);
  };

  auto motion = [&]() {
    auto request = ParseMotionRequest(job.request_json, 1024);
    if (!request) return fail(request.error());
    auto scene = load_scene();
    if (!scene) return fail(scene.error());
    ThreadRunner runner(std::max(1, request->threads));
    // The whole job is bounded, not only each removal's RRT.
    const CancelToken budget = cancel.WithDeadline(
        Clock::now() + std::chrono::duration_cast<Clock::duration>(
                           std::chrono::duration<double>(request->total_time_limit_s)));
    auto result = RunMotionJob(*scene, *request, runner, budget);
    if (!result && result.error().code == ErrorCode::kCancelled) {
      const auto [user_cancel, shutdown] = stopped_by();
      if (shutdown) return requeue();
      if (!user_cancel && budget.expired()) {
        return fail(Error{ErrorCode::kDeadlineExceeded,
                          "the motion job's total_time_limit_s ran out before every removal "
                          "was planned",
                          {}});
      }
      return finish(db::JobState::kCancelled, "", "", "", std::nullopt);
    }
    if (!result) return fail(result.error());
    finish(db::JobState::kSucceeded, "", MotionResultToJson(*result, *request), "", std::nullopt);
  };

  // A plan stopped while its scene was prepared (geometry, contact graph), before any check:
  // put back on a shutdown, cancelled on a cancel, failed when its time limit ran out.
  auto stopped_preparing = [&](const std::string& while_what) {
    const auto [user_cancel, shutdown] = stopped_by();
    if (shutdown) return requeue();
    if (user_cancel) return finish(db::JobState::kCancelled, "", "", "", std::nullopt);
    fail(Error{ErrorCode::kDeadlineExceeded,
               "the plan's time limit (time_limit_s) ran out while " + while_what,
               {}});
  };
  // A plan or goal that returned an error: its searches turn a cancel into a truncated result,
  // so a cancel or deadline error comes from its contact graph.
  auto failed_plan = [&](const Error& error) {
    if (error.code == ErrorCode::kCancelled || error.code == ErrorCode::kDeadlineExceeded) {
      return stopped_preparing("the contact graph of its scene was built");
    }
    fail(error);
  };

  // The goals other than the graph: their answer is the job's result, with no graph.
  auto goal = [&](const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                  const PlanRequest& request, TaskRunner& runner, const ProgressFn& progress,
                  const CheckServices& services, api::StoredVerdicts* memory) {
    std::string result_json;
    PlanCounters counters;
    if (request.goal == PlanGoal::kRemovable) {
      auto r = RunRemovable(scene, geometry, request, runner, progress, cancel, services);
      if (!r) return failed_plan(r.error());
      result_json = RemovableResultToJson(*r, scene);
      counters = r->counters;
    } else if (request.goal == PlanGoal::kSequence) {
      auto r = RunSequence(scene, geometry, request, runner, progress, cancel, services);
      if (!r) return failed_plan(r.error());
      result_json = SequenceResultToJson(*r, scene);
      counters = r->counters;
    } else {
      auto r = RunFree(scene, geometry, request, runner, progress, cancel, services);
      if (!r) return failed_plan(r.error());
      result_json = FreeResultToJson(*r, scene);
      counters = r->counters;
    }
    // Checks run as tasks are counted by the workers that ran them.
    if (!services.remote) metrics_.AddSimulations(counters.attempts - counters.remembered);
    if (memory != nullptr) (void)memory->Flush();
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

    ThreadRunner runner(PlanThreads(request->threads));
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
      return stopped_preparing("its scene's contact geometry was prepared");
    }
    if (!geometry) return fail(geometry.error());
    const std::unique_ptr<api::StoredVerdicts> memory = remembered(*request);
    // On a shared store the checks run as tasks on every worker with free threads
    // (server/remote_checks.h, server/task_worker.h); the plan waits for them here.
    std::unique_ptr<RemoteChecks> remote;
    if (store_.shared() && options_.spread_checks && memory) {
      // A graph plan needs every check of a level: they all go out. A goal search checks
      // batches of `threads` candidates and stops at the first answer: a larger batch would
      // only simulate configurations it does not need.
      const int in_flight = request->goal == PlanGoal::kGraph ? RemoteChecks::kInFlight
                                                              : PlanThreads(request->threads);
      remote = std::make_unique<RemoteChecks>(tasks_, job.id, job.scene_id, job.request_json,
                                              memory->key(), in_flight);
      if (ChecksEveryChildOfStable(*request)) remote->PublishChildrenOfStable(memory.get());
    }
    TaskRunner& plan_runner = remote ? remote->runner() : static_cast<TaskRunner&>(runner);
    CheckServices services;
    services.memory = memory.get();
    if (remote) services.remote = remote->Fn();
    if (request->goal != PlanGoal::kGraph)
      return goal(*scene, *geometry, *request, plan_runner, progress, services, memory.get());
    auto result =
        RunPlan(*scene, *geometry, *indices, *request, plan_runner, progress, cancel, services);
    if (memory) (void)memory->Flush();
    if (!result) return failed_plan(result.error());
    if (!remote) metrics_.AddSimulations(result->counters.attempts - result->counters.remembered);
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
