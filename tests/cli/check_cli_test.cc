// End-to-end tests of the `dismantle` binary: check, validate and import-asap, run as a child
// process on small scene files written to a temporary folder.

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

namespace dismantle {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::HasSubstr;
using ::testing::StartsWith;

// What a finished child process left behind.
struct Outcome {
  int exit_code = -1;
  std::string out;
  std::string err;
};

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

// A box body in scene JSON v1; sizes and positions in metres.
json Box(int id, const std::vector<double>& size, const std::vector<double>& position) {
  return json{{"id", id},
              {"shape", {{"type", "box"}, {"size", size}}},
              {"pose", {{"position", position}}},
              {"density", 600.0},
              {"friction", 0.6}};
}

json SceneOf(const std::vector<json>& bodies) {
  return json{{"version", 1}, {"ground", true}, {"bodies", bodies}};
}

class CheckCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = (fs::temp_directory_path() / "dismantle_cli_XXXXXX").string();
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr) << std::strerror(errno);
    dir_ = pattern;
  }

  void TearDown() override {
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }

  // Writes `text` to dir_/name and returns the full path.
  std::string Write(const std::string& name, const std::string& text) {
    const fs::path path = dir_ / name;
    std::ofstream(path, std::ios::binary) << text;
    return path.string();
  }

  std::string WriteScene(const std::string& name, const json& scene) {
    return Write(name, scene.dump(2));
  }

  // Runs the binary with `args` in dir_; stdout and stderr go to files so that neither pipe can
  // fill up and block the child.
  Outcome Run(const std::vector<std::string>& args) {
    const fs::path out_path = dir_ / "stdout.txt";
    const fs::path err_path = dir_ / "stderr.txt";
    std::vector<std::string> argv_storage = {DISMANTLE_BINARY};
    argv_storage.insert(argv_storage.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& a : argv_storage)
      argv.push_back(a.data());
    argv.push_back(nullptr);

    Outcome outcome;
    const pid_t pid = ::fork();
    if (pid < 0) {
      ADD_FAILURE() << "fork: " << std::strerror(errno);
      return outcome;
    }
    if (pid == 0) {
      // Child: only async-signal-safe calls until exec.
      const int out_fd = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int err_fd = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (out_fd < 0 || err_fd < 0 || ::dup2(out_fd, STDOUT_FILENO) < 0 ||
          ::dup2(err_fd, STDERR_FILENO) < 0 || ::chdir(dir_.c_str()) != 0) {
        ::_exit(127);
      }
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0) {
      if (errno != EINTR) {
        ADD_FAILURE() << "waitpid: " << std::strerror(errno);
        return outcome;
      }
    }
    if (WIFEXITED(status)) {
      outcome.exit_code = WEXITSTATUS(status);
    } else if (WIFSIGNALED(status)) {
      ADD_FAILURE() << "dismantle died of signal " << WTERMSIG(status);
      outcome.exit_code = 128 + WTERMSIG(status);
    }
    outcome.out = ReadAll(out_path);
    outcome.err = ReadAll(err_path);
    return outcome;
  }

  // Parses stdout as one JSON object; fails the test (and returns null) otherwise.
  static json ParseOut(const Outcome& outcome) {
    try {
      return json::parse(outcome.out);
    } catch (const json::exception& e) {
      ADD_FAILURE() << "stdout is not JSON (" << e.what() << "):\n" << outcome.out;
      return json();
    }
  }

  // Two 10 cm boxes stacked centre on centre.
  std::string StableStack() {
    return WriteScene("stack.json", SceneOf({Box(1, {0.1, 0.1, 0.1}, {0, 0, 0.05}),
                                             Box(2, {0.1, 0.1, 0.1}, {0, 0, 0.15})}));
  }

  // The top box's centre of mass lies 2 cm beyond the edge of the box below.
  std::string Overhang() {
    return WriteScene("overhang.json", SceneOf({Box(1, {0.1, 0.1, 0.1}, {0, 0, 0.05}),
                                                Box(2, {0.1, 0.1, 0.1}, {0.07, 0, 0.15})}));
  }

  // A 60 cm plank (id 3) resting on two 10 cm blocks (ids 1, 2) 40 cm apart.
  std::string PlankOnSupports() {
    return WriteScene("plank.json", SceneOf({Box(1, {0.1, 0.1, 0.1}, {-0.2, 0, 0.05}),
                                             Box(2, {0.1, 0.1, 0.1}, {0.2, 0, 0.05}),
                                             Box(3, {0.6, 0.1, 0.02}, {0, 0, 0.11})}));
  }

  fs::path dir_;
};

// A stable stack prints one JSON object with every report field, stable true, exit 0.
TEST_F(CheckCliTest, StableStackJsonReport) {
  const Outcome dut = Run({"check", StableStack(), "--json"});
  ASSERT_EQ(dut.exit_code, 0) << dut.err;
  const json report = ParseOut(dut);
  ASSERT_TRUE(report.is_object()) << dut.out;
  for (const char* key : {"stable", "first_mover", "max_linear_speed", "max_angular_speed",
                          "simulated_time", "wall_time", "steps"}) {
    EXPECT_TRUE(report.contains(key)) << "missing " << key << " in " << dut.out;
  }
  EXPECT_EQ(report.value("stable", false), true) << dut.out;
  EXPECT_TRUE(report["first_mover"].is_null()) << dut.out;
  EXPECT_GT(report.value("simulated_time", 0.0), 0.0);
  EXPECT_GT(report.value("steps", 0), 0);
}

// The readable report of a stable scene is one line starting with "stable".
TEST_F(CheckCliTest, StableStackReadableLine) {
  const Outcome dut = Run({"check", StableStack()});
  ASSERT_EQ(dut.exit_code, 0) << dut.err;
  EXPECT_THAT(dut.out, StartsWith("stable"));
  EXPECT_EQ(dut.out.find('\n'), dut.out.size() - 1) << dut.out;
}

// An overhanging top box is unstable and named as the first mover; a verdict still exits 0.
TEST_F(CheckCliTest, OverhangIsUnstable) {
  const std::string scene = Overhang();
  const Outcome dut = Run({"check", scene, "--json"});
  ASSERT_EQ(dut.exit_code, 0) << dut.err;
  const json report = ParseOut(dut);
  EXPECT_EQ(report.value("stable", true), false) << dut.out;
  EXPECT_EQ(report["first_mover"], 2) << dut.out;

  const Outcome readable = Run({"check", scene});
  ASSERT_EQ(readable.exit_code, 0) << readable.err;
  EXPECT_THAT(readable.out, StartsWith("unstable"));
  EXPECT_THAT(readable.out, HasSubstr("body 2"));
}

// --bodies checks a subset: the plank stands on both supports and falls without one of them.
TEST_F(CheckCliTest, BodiesSelectsSubset) {
  const std::string scene = PlankOnSupports();
  const Outcome all = Run({"check", scene, "--bodies", "1,2,3", "--json"});
  ASSERT_EQ(all.exit_code, 0) << all.err;
  EXPECT_EQ(ParseOut(all).value("stable", false), true) << all.out;

  const Outcome one_support = Run({"check", scene, "--bodies", "1,3", "--json"});
  ASSERT_EQ(one_support.exit_code, 0) << one_support.err;
  const json report = ParseOut(one_support);
  EXPECT_EQ(report.value("stable", true), false) << one_support.out;
  EXPECT_EQ(report["first_mover"], 3) << one_support.out;
}

// A negative box size is bad input: exit 2, the error names the exact JSON pointer.
TEST_F(CheckCliTest, NegativeSizeNamesPointer) {
  const std::string scene =
      WriteScene("bad.json", SceneOf({Box(1, {0.1, -0.1, 0.1}, {0, 0, 0.05})}));
  const Outcome dut = Run({"check", scene});
  EXPECT_EQ(dut.exit_code, 2);
  EXPECT_THAT(dut.err, HasSubstr("/bodies/0/shape/size/1"));
  EXPECT_TRUE(dut.out.empty()) << dut.out;
}

// An id in --bodies that is not in the scene is bad input naming the option and the id.
TEST_F(CheckCliTest, UnknownBodyInSubset) {
  const Outcome dut = Run({"check", StableStack(), "--bodies", "1,99"});
  EXPECT_EQ(dut.exit_code, 2);
  EXPECT_THAT(dut.err, HasSubstr("--bodies"));
  EXPECT_THAT(dut.err, HasSubstr("99"));
}

// A scene file that does not exist is bad input, not an internal error.
TEST_F(CheckCliTest, MissingFile) {
  const Outcome dut = Run({"check", (dir_ / "no_such_scene.json").string()});
  EXPECT_EQ(dut.exit_code, 2);
  EXPECT_THAT(dut.err, HasSubstr("no_such_scene.json"));
}

// Malformed JSON is bad input with a syntax error message.
TEST_F(CheckCliTest, MalformedJson) {
  const std::string scene = Write("broken.json", R"({"version": 1, "bodies": [)");
  const Outcome dut = Run({"check", scene});
  EXPECT_EQ(dut.exit_code, 2);
  EXPECT_THAT(dut.err, HasSubstr("syntax"));
}

// An option value that fails validation names the option.
TEST_F(CheckCliTest, InvalidOptionValue) {
  const Outcome dut = Run({"check", StableStack(), "--option", "simulated_time=-1"});
  EXPECT_EQ(dut.exit_code, 2);
  EXPECT_THAT(dut.err, HasSubstr("simulated_time"));
}

// An unknown option name is bad input naming it; so is a value that is not a number.
TEST_F(CheckCliTest, UnknownOptionName) {
  const std::string scene = StableStack();
  const Outcome unknown = Run({"check", scene, "--option", "nope=1"});
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_THAT(unknown.err, HasSubstr("nope"));

  const Outcome not_number = Run({"check", scene, "--option", "simulated_time=abc"});
  EXPECT_EQ(not_number.exit_code, 2);
  EXPECT_THAT(not_number.err, HasSubstr("simulated_time"));
}

// A command line CLI11 rejects (no subcommand, unknown subcommand) exits 2.
TEST_F(CheckCliTest, BadCommandLine) {
  EXPECT_EQ(Run({}).exit_code, 2);
  EXPECT_EQ(Run({"frobnicate"}).exit_code, 2);
  EXPECT_EQ(Run({"check"}).exit_code, 2);
}

// validate prints the normalised scene, which parses and carries computed mass properties.
TEST_F(CheckCliTest, ValidatePrintsMassProperties) {
  const Outcome dut = Run({"validate", StableStack()});
  ASSERT_EQ(dut.exit_code, 0) << dut.err;
  EXPECT_THAT(dut.out, HasSubstr("mass_properties"));
  const json scene = ParseOut(dut);
  ASSERT_TRUE(scene.contains("bodies")) << dut.out;
  ASSERT_EQ(scene["bodies"].size(), 2u);
  EXPECT_TRUE(scene["bodies"][0].contains("mass_properties")) << dut.out;

  // The normalised output is itself a valid scene.
  const Outcome again = Run({"validate", Write("normalised.json", dut.out)});
  EXPECT_EQ(again.exit_code, 0) << again.err;
}

// validate reports bad input like check does.
TEST_F(CheckCliTest, ValidateRejectsNegativeSize) {
  const std::string scene =
      WriteScene("bad.json", SceneOf({Box(1, {0.1, -0.1, 0.1}, {0, 0, 0.05})}));
  const Outcome dut = Run({"validate", scene});
  EXPECT_EQ(dut.exit_code, 2);
  EXPECT_THAT(dut.err, HasSubstr("/bodies/0/shape/size/1"));
}

// import-asap converts the ASAP beam assembly into a 5-body scene (not checked: it is slow).
TEST_F(CheckCliTest, ImportAsapBeam) {
  const fs::path asap = fs::path(DISMANTLE_SHARED_DATA_DIR) / "asap_beam_assembly";
  if (!fs::exists(asap / "config.json")) GTEST_SKIP() << "no ASAP data at " << asap;
  const Outcome dut = Run({"import-asap", asap.string()});
  ASSERT_EQ(dut.exit_code, 0) << dut.err;
  const json scene = ParseOut(dut);
  ASSERT_TRUE(scene.contains("bodies")) << dut.out;
  EXPECT_EQ(scene["bodies"].size(), 5u);

  // The imported scene validates with its meshes resolved from the absolute prefix.
  const Outcome validated = Run({"validate", Write("beam.json", dut.out)});
  EXPECT_EQ(validated.exit_code, 0) << validated.err;
}

// import-asap on a folder without config.json is bad input.
TEST_F(CheckCliTest, ImportAsapMissingConfig) {
  const Outcome dut = Run({"import-asap", dir_.string()});
  EXPECT_EQ(dut.exit_code, 2);
  EXPECT_THAT(dut.err, HasSubstr("config.json"));
}

// The shipped examples: the tower is stable and the overhang tower is not.
TEST_F(CheckCliTest, ShippedExamples) {
  const fs::path examples = fs::path(DISMANTLE_SOURCE_DIR) / "examples";
  const Outcome tower = Run({"check", (examples / "tower.json").string(), "--json"});
  ASSERT_EQ(tower.exit_code, 0) << tower.err;
  EXPECT_EQ(ParseOut(tower).value("stable", false), true) << tower.out;

  const Outcome overhang = Run({"check", (examples / "overhang.json").string(), "--json"});
  ASSERT_EQ(overhang.exit_code, 0) << overhang.err;
  const json report = ParseOut(overhang);
  EXPECT_EQ(report.value("stable", true), false) << overhang.out;
  EXPECT_EQ(report["first_mover"], 3) << overhang.out;
}

// A check that cannot decide (here: a step budget every attempt exceeds) says so, with exit code
// 3, and is not reported unstable; in words too.
TEST_F(CheckCliTest, UndecidedCheckExitsThree) {
  const fs::path tower = fs::path(DISMANTLE_SOURCE_DIR) / "examples" / "tower.json";
  const Outcome dut = Run({"check", tower.string(), "--json", "--option", "max_steps=2"});
  ASSERT_EQ(dut.exit_code, 3) << dut.err;
  const json report = ParseOut(dut);
  EXPECT_EQ(report["verdict"], "undecided") << dut.out;
  EXPECT_EQ(report["stable"], false);
  EXPECT_EQ(report["first_mover"], nullptr);
  EXPECT_EQ(report["attempts"], 6);  // two islands (the tower, the can), three attempts each
  EXPECT_THAT(report["reason"].get<std::string>(), HasSubstr("could not decide"));

  const Outcome words = Run({"check", tower.string(), "--option", "max_steps=2"});
  EXPECT_EQ(words.exit_code, 3);
  EXPECT_THAT(words.out, HasSubstr("undecided: could not decide"));

  const Outcome decided = Run({"check", tower.string(), "--json"});
  ASSERT_EQ(decided.exit_code, 0) << decided.err;
  EXPECT_EQ(ParseOut(decided)["verdict"], "stable");
}

// `plan --json` prints the summary of Table I's counters for experiment 3.
TEST_F(CheckCliTest, PlanPrintsSummary) {
  const fs::path scene = fs::path(DISMANTLE_SOURCE_DIR) / "examples" / "experiment3.json";
  const Outcome plan = Run({"plan", scene.string(), "--opt", "C", "--json"});
  ASSERT_EQ(plan.exit_code, 0) << plan.err;
  const json summary = ParseOut(plan).at("summary");
  EXPECT_EQ(summary.at("stable_configurations"), 511);
  EXPECT_EQ(summary.at("sequences"), "362880");
  EXPECT_EQ(summary.at("attempts"), 9);
  EXPECT_EQ(summary.at("fully_simulated"), 9);
  EXPECT_EQ(summary.at("decided_by_C"), 511);
  EXPECT_EQ(summary.at("truncated"), false);
  EXPECT_EQ(summary.at("clusters").size(), 9u);
  for (const char* key : {"decided_by_A", "decided_by_B", "wall_seconds"}) {
    EXPECT_TRUE(summary.contains(key)) << key;
  }
}

// Demonstrations from a file override the scene's; bad ones exit 2 naming the entry.
TEST_F(CheckCliTest, PlanDemonstrationsFile) {
  const std::string scene = WriteScene(
      "stack.json",
      SceneOf({Box(1, {0.1, 0.1, 0.1}, {0, 0, 0.05}), Box(2, {0.1, 0.1, 0.1}, {0, 0, 0.15})}));
  const std::string demos = Write("demos.json", "[[1, 2]]");
  const Outcome ok = Run({"plan", scene, "--demos", demos, "--opt", "A", "--json"});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  const json summary = ParseOut(ok).at("summary");
  EXPECT_EQ(summary.at("stable_configurations"), 2);
  EXPECT_EQ(summary.at("sequences"), "1");
  EXPECT_EQ(summary.at("decided_by_A"), 2);
  EXPECT_EQ(summary.at("attempts"), 1);  // {2} alone is no prefix: simulated, it falls
  EXPECT_EQ(summary.at("fully_simulated"), 0);

  const std::string bad = Write("bad.json", "[[1, 7]]");
  const Outcome rejected = Run({"plan", scene, "--demos", bad});
  EXPECT_EQ(rejected.exit_code, 2);
  EXPECT_THAT(rejected.err, HasSubstr("/0/1"));
  const Outcome bad_opt = Run({"plan", scene, "--opt", "X"});
  EXPECT_EQ(bad_opt.exit_code, 2);
  EXPECT_THAT(bad_opt.err, HasSubstr("--opt"));
}

// `dismantle motion --json` removes a two-box stack top first along +z; the bottom box first
// is blocked by the top one (found: false, blocked_by names it); bad ids exit 2 by flag.
TEST_F(CheckCliTest, MotionPrintsStepsAsJson) {
  const std::string scene = StableStack();
  const Outcome ok = Run({"motion", scene, "--sequence", "2,1", "--json", "--seed", "3"});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  const json plan = ParseOut(ok);
  ASSERT_EQ(plan["steps"].size(), 2u) << ok.out;
  EXPECT_TRUE(plan["complete"].get<bool>());
  for (const json& step : plan["steps"]) {
    EXPECT_TRUE(step["found"].get<bool>()) << step.dump();
    EXPECT_EQ(step["method"], "straight");
    EXPECT_EQ(step["direction"], json::array({0.0, 0.0, 1.0}));
    ASSERT_GE(step["path"].size(), 2u);
    EXPECT_GT(step["path"].back()["position"][2].get<double>(),
              step["path"].front()["position"][2].get<double>());
    EXPECT_EQ(step["path"].front()["orientation"].size(), 4u);
  }
  EXPECT_EQ(plan["steps"][0]["body"], 2);
  // The same seed gives the same motions (planning times aside).
  auto timeless = [](json j) {
    j.erase("planning_time_s");
    for (json& s : j["steps"])
      s.erase("planning_time_s");
    return j;
  };
  EXPECT_EQ(
      timeless(ParseOut(Run({"motion", scene, "--sequence", "2,1", "--json", "--seed", "3"}))),
      timeless(plan));

  // Box 1 first: straight up is blocked by box 2; sideways it slides along the ground and under
  // box 2, so a line or the RRT may still free it. Either way the answer says which.
  const Outcome bottom = Run({"motion", scene, "--sequence", "1", "--json"});
  ASSERT_EQ(bottom.exit_code, 0) << bottom.err;
  const json step = ParseOut(bottom)["steps"][0];
  EXPECT_EQ(step["body"], 1);
  if (!step["found"].get<bool>()) {
    EXPECT_THAT(step["blocked_by"].get<std::vector<int>>(), ::testing::Contains(2));
    EXPECT_FALSE(step["reason"].get<std::string>().empty());
  } else {
    EXPECT_NE(step["direction"], json::array({0.0, 0.0, 1.0}));
  }

  const Outcome bad = Run({"motion", scene, "--sequence", "2,9"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_THAT(bad.err, HasSubstr("--sequence/1"));
}

}  // namespace
}  // namespace dismantle
