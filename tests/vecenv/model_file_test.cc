// env.model_file: a user's MJCF in place of a task's built-in model (ecosystem.md §3.2 M1-M9).
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "test_util.h"
#include "vecenv/builtin_models.h"
#include "vecenv/registry.h"

namespace pbac::vecenv {
namespace {

namespace fs = std::filesystem;

std::string HopperXml() { return std::string(BuiltinModelXml("hopper.xml")); }

std::string ReplaceAll(std::string s, const std::string& from, const std::string& to) {
  for (size_t pos = s.find(from); pos != std::string::npos; pos = s.find(from, pos + to.size())) {
    s.replace(pos, from.size(), to);
  }
  return s;
}

class ModelFile : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string templ = (fs::temp_directory_path() / "pbac_model_file_XXXXXX").string();
    ASSERT_NE(mkdtemp(templ.data()), nullptr);
    dir_ = templ;
  }
  void TearDown() override {
    std::error_code ec;
    fs::permissions(dir_, fs::perms::owner_all, fs::perm_options::add, ec);
    for (const auto& entry : fs::directory_iterator(dir_, ec)) {
      fs::permissions(entry.path(), fs::perms::owner_all, fs::perm_options::add, ec);
    }
    fs::remove_all(dir_, ec);
  }
  std::string Write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }

  // Expects MakeTask(id, model_file = path) to throw `kind` with the path (and `needle`) in a
  // one-line message.
  static void ExpectRefused(const std::string& id, const std::string& path, core::ErrorKind kind,
                            const std::string& needle = "") {
    try {
      MakeTask(id, {.model_file = path});
      ADD_FAILURE() << "model " << path << " for " << id << " was accepted";
    } catch (const core::Error& e) {
      const std::string message = e.what();
      EXPECT_EQ(e.kind(), kind) << message;
      EXPECT_NE(message.find(path), std::string::npos) << message;
      EXPECT_EQ(message.find('\n'), std::string::npos) << message;
      if (!needle.empty()) {
        EXPECT_NE(message.find(needle), std::string::npos) << message;
      }
    }
  }

  fs::path dir_;
};

TEST_F(ModelFile, BuiltinHopperFromFileReproducesFingerprint) {  // §14.2
  const std::string path = Write("hopper.xml", HopperXml());
  auto task = testing::MakeMujocoTask("hopper", {.model_file = path});
  ASSERT_NE(task, nullptr);
  const auto f = testing::RunFingerprint(*task, -1, 0.0, /*rne_post=*/true);
  EXPECT_NEAR(f.qpos[0], -0.024634, 1e-6);
  EXPECT_NEAR(f.qpos[1], 1.250467, 1e-6);
  EXPECT_NEAR(f.qpos[2], -0.038279, 1e-6);
  EXPECT_NEAR(f.sum_abs_qpos, 1.631206, 1e-6);
  EXPECT_NEAR(f.sum_abs_qvel, 10.503962, 1e-6);
}

TEST_F(ModelFile, IncludeResolvesRelativeToTheModelsFolder) {
  const std::string xml = HopperXml();
  const size_t open = xml.find("<actuator>");
  const size_t close = xml.find("</actuator>") + std::string("</actuator>").size();
  ASSERT_NE(open, std::string::npos);
  fs::create_directory(dir_ / "sub");
  Write("sub/actuators.xml", "<mujoco>" + xml.substr(open, close - open) + "</mujoco>");
  const std::string path =
      Write("sub/hopper.xml", xml.substr(0, open) + "<include file=\"actuators.xml\"/>" +
                                  xml.substr(close));
  EXPECT_NO_THROW(MakeTask("hopper", {.model_file = path}));
}

// The built-in Meta-World models include the shared arm from memory: CompileModel puts the
// includes into MuJoCo's virtual file system, where MuJoCo 2.2.2 resolves <include>.
TEST(CompileModel, IncludesResolveFromMemory) {
  const std::string body =
      "<mujocoinclude><worldbody><body name=\"b\"><joint type=\"slide\"/>"
      "<geom size=\"0.1\"/></body></worldbody></mujocoinclude>";
  const std::string scene =
      "<mujoco><include file=\"part.xml\"/><worldbody><geom type=\"plane\" size=\"1 1 1\"/>"
      "</worldbody></mujoco>";
  const ModelText part[] = {{"part.xml", body}};
  ModelPtr m = CompileModel("scene.xml", scene, part);
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->nbody, 2);
  EXPECT_EQ(m->nq, 1);
  EXPECT_THROW(CompileModel("scene.xml", scene), core::Error);  // without it: not found
}

TEST_F(ModelFile, MissingPathIsRefused) {
  ExpectRefused("hopper", (dir_ / "nope.xml").string(), core::ErrorKind::kInputData);
}

TEST_F(ModelFile, DirectoryIsRefused) {
  fs::create_directory(dir_ / "a_dir.xml");
  ExpectRefused("hopper", (dir_ / "a_dir.xml").string(), core::ErrorKind::kInputData,
                "directory");
}

TEST_F(ModelFile, UnreadableFileIsRefused) {
  const std::string path = Write("locked.xml", HopperXml());
  ASSERT_EQ(chmod(path.c_str(), 0), 0);
  if (access(path.c_str(), R_OK) == 0) GTEST_SKIP() << "running as root: chmod 000 still reads";
  ExpectRefused("hopper", path, core::ErrorKind::kInputData);
}

TEST_F(ModelFile, EmptyFileIsRefused) {
  ExpectRefused("hopper", Write("empty.xml", ""), core::ErrorKind::kInputData);
}

TEST_F(ModelFile, TruncatedXmlIsRefusedWithMujocosMessage) {
  const std::string xml = HopperXml();
  const std::string path = Write("truncated.xml", xml.substr(0, xml.size() / 2));
  try {
    MakeTask("hopper", {.model_file = path});
    ADD_FAILURE() << "truncated model accepted";
  } catch (const core::Error& e) {
    const std::string message = e.what();
    EXPECT_EQ(e.kind(), core::ErrorKind::kInputData);
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_TRUE(message.find("line") != std::string::npos ||
                message.find("XML") != std::string::npos)
        << message;
  }
}

TEST_F(ModelFile, WrongActuatorCountIsRefusedWithDims) {
  std::string xml = HopperXml();
  const std::string foot =
      "<motor name=\"foot_joint\" joint=\"foot_joint\" gear=\"200\" ctrllimited=\"true\" "
      "ctrlrange=\"-1 1\"/>";
  ASSERT_NE(xml.find(foot), std::string::npos);
  xml = ReplaceAll(xml, foot, "");
  ExpectRefused("hopper", Write("two_actuators.xml", xml), core::ErrorKind::kInputData,
                "expected nq=6 nv=6 nu=3, found nq=6 nv=6 nu=2");
}

TEST_F(ModelFile, ActuatorWithoutControlRangeIsRefused) {
  const std::string path = Write("unlimited.xml", R"(<mujoco>
  <worldbody>
    <body name="b"><joint name="j" type="slide" axis="1 0 0"/><geom size="0.1" mass="1"/></body>
  </worldbody>
  <actuator><motor name="free_motor" joint="j" ctrllimited="false"/></actuator>
</mujoco>)");
  ExpectRefused("hopper", path, core::ErrorKind::kInputData, "free_motor");
}

TEST_F(ModelFile, CartpoleWithoutPoleBodyIsRefused) {
  const std::string path = Write("cartpole_renamed.xml", R"(<mujoco>
  <worldbody>
    <body name="cart" pos="0 0 1">
      <joint name="slider" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.2 0.15 0.1" mass="1"/>
      <body name="stick">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 1" size="0.045" mass="0.1"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="slider" gear="10" ctrllimited="true" ctrlrange="-1 1"/></actuator>
</mujoco>)");
  ExpectRefused("cartpole-swingup", path, core::ErrorKind::kInputData, "pole_1");
}

TEST_F(ModelFile, DivergingModelIsRefusedByTheLoadTimeRollout) {  // M8
  std::string xml = ReplaceAll(HopperXml(), "gear=\"200\"", "gear=\"1e9\"");
  ExpectRefused("hopper", Write("diverging.xml", xml), core::ErrorKind::kInputData,
                "diverges: physics fault at step");
}

TEST_F(ModelFile, PendulumRefusesModelFile) {
  ExpectRefused("pendulum", Write("hopper.xml", HopperXml()), core::ErrorKind::kUsage);
}

}  // namespace
}  // namespace pbac::vecenv
