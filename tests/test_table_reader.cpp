#include "src/scene/table_reader.h"

#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/core/errors.h"

namespace colonray::scene_detail {
namespace {

constexpr const char* kFile = "scene.toml";

// The message of the SceneError `f` throws, or "" if it throws none.
template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const SceneError& e) {
    return e.what();
  }
  return "";
}

class TableReaderTest : public ::testing::Test {
 protected:
  toml::table parse(const std::string& text) { return toml::parse(text, std::string(kFile)); }
  TableReader reader(const toml::table& doc, const std::string& section) {
    return TableReader(*doc[section].as_table(), section, kFile, &locations_, &overrides_);
  }
  std::map<std::string, SourceLocation> locations_;
  std::map<std::string, std::string> overrides_;
};

TEST_F(TableReaderTest, ReadsTypedValuesAndRemembersWhereEachCameFrom) {
  const toml::table doc = parse("[camera]\nfov = 45.5\nwidth = 640\nname = \"front\"\nup = [0, 0, 1]\nflag = true\n");
  TableReader r = reader(doc, "camera");
  EXPECT_EQ(r.number("fov", 60.0, Range::open(0.0, 180.0)), 45.5);
  EXPECT_EQ(r.integer("width", 512, 1, 16384), 640);
  EXPECT_EQ(r.string("name", "", {"front", "back"}), "front");
  EXPECT_EQ(r.vec3("up", glm::dvec3(0.0)), glm::dvec3(0.0, 0.0, 1.0));
  EXPECT_TRUE(r.boolean("flag", false));
  // Absent keys give the fallback and record nothing.
  EXPECT_EQ(r.number("near", 0.25), 0.25);
  EXPECT_EQ(locations_.count("camera.near"), 0u);
  ASSERT_EQ(locations_.count("camera.fov"), 1u);
  EXPECT_EQ(locations_["camera.fov"].str(), "scene.toml:2:7");
  EXPECT_EQ(locations_["camera.width"].line, 3);
  EXPECT_NO_THROW(r.finish());
}

TEST_F(TableReaderTest, OutOfRangeAndMistypedValuesNameFileLineAndKey) {
  const toml::table doc = parse("[camera]\nfov = 200.0\nwidth = 6.5\nname = \"side\"\nup = [0, 1]\n");
  TableReader r = reader(doc, "camera");
  const std::string range = error_of([&] { r.number("fov", 60.0, Range::open(0.0, 180.0)); });
  EXPECT_NE(range.find("scene.toml:2:7"), std::string::npos) << range;
  EXPECT_NE(range.find("camera.fov"), std::string::npos) << range;
  EXPECT_NE(range.find("200"), std::string::npos) << range;
  // A float where an integer goes is an error, not a conversion.
  const std::string type = error_of([&] { r.integer("width", 512, 1, 16384); });
  EXPECT_NE(type.find("scene.toml:3:"), std::string::npos) << type;
  EXPECT_NE(type.find("camera.width"), std::string::npos) << type;
  const std::string word = error_of([&] { r.string("name", "", {"front", "back"}); });
  EXPECT_NE(word.find("side"), std::string::npos) << word;
  EXPECT_NE(word.find("front"), std::string::npos) << word;
  const std::string vec = error_of([&] { r.vec3("up", glm::dvec3(0.0)); });
  EXPECT_NE(vec.find("camera.up"), std::string::npos) << vec;
}

TEST_F(TableReaderTest, UnusedKeyIsAnErrorAtTheKey) {
  const toml::table doc = parse("[camera]\nfov = 45.0\n  fvo = 50.0\n");
  TableReader r = reader(doc, "camera");
  (void)r.number("fov", 60.0);
  const std::string message = error_of([&] { r.finish({"fov"}); });
  EXPECT_NE(message.find("scene.toml:3:3"), std::string::npos) << message;
  EXPECT_NE(message.find("unknown key camera.fvo"), std::string::npos) << message;
  EXPECT_NE(message.find("fov"), std::string::npos) << message;
}

TEST_F(TableReaderTest, RequiredKeysSubTablesAndTableLists) {
  const toml::table doc =
      parse("[shading]\nmodel = \"phong\"\n[shading.colors]\nwall = [1.0, 0.5, 0.25]\n"
            "[behind]\ntransfer = [{hu = 100.0}, {hu = 200.0}]\n");
  TableReader shading = reader(doc, "shading");
  EXPECT_NO_THROW(shading.require("model"));
  const std::string missing = error_of([&] { shading.require("scale"); });
  EXPECT_NE(missing.find("shading.scale is required"), std::string::npos) << missing;
  std::optional<TableReader> colors = shading.table("colors");
  ASSERT_TRUE(colors.has_value());
  EXPECT_EQ(colors->prefix(), "shading.colors");
  EXPECT_EQ(colors->color("wall", glm::vec3(0.0f)), glm::vec3(1.0f, 0.5f, 0.25f));
  const std::string not_table = error_of([&] { (void)shading.table("model"); });
  EXPECT_NE(not_table.find("shading.model"), std::string::npos) << not_table;
  TableReader behind = reader(doc, "behind");
  std::vector<TableReader> list = behind.table_list("transfer");
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[1].prefix(), "behind.transfer[1]");
  EXPECT_EQ(list[1].number("hu", 0.0), 200.0);
  EXPECT_TRUE(behind.table_list("absent").empty());
}

TEST(TableReaderOverrides, SetValuesReplaceTheFileAndAreReportedAsTheirArgument) {
  toml::table doc = toml::parse("[camera]\nfov = 45.0\n", std::string(kFile));
  const std::map<std::string, std::string> overrides =
      apply_overrides(doc, {"camera.fov=30", "output.image=out/x.png", "camera.width=320"});
  ASSERT_EQ(overrides.count("camera.fov"), 1u);
  EXPECT_EQ(overrides.at("camera.fov"), "--set camera.fov=30");
  // A bare word that is not TOML is a string; new tables are created.
  ASSERT_NE(doc["output"]["image"].as_string(), nullptr);
  EXPECT_EQ(doc["output"]["image"].as_string()->get(), "out/x.png");
  std::map<std::string, SourceLocation> locations;
  TableReader r(*doc["camera"].as_table(), "camera", kFile, &locations, &overrides);
  EXPECT_EQ(r.number("fov", 60.0), 30.0);
  EXPECT_EQ(r.integer("width", 512, 1, 16384), 320);
  EXPECT_EQ(locations["camera.fov"].file, "--set camera.fov=30");
  // Errors in an override name the argument.
  toml::table bad = toml::parse("[camera]\n", std::string(kFile));
  const auto bad_overrides = apply_overrides(bad, {"camera.fov=-5"});
  TableReader b(*bad["camera"].as_table(), "camera", kFile, &locations, &bad_overrides);
  const std::string message = error_of([&] { b.number("fov", 60.0, Range::open(0.0, 180.0)); });
  EXPECT_NE(message.find("--set camera.fov=-5"), std::string::npos) << message;
}

TEST(TableReaderRange, DescribesAndContainsItsBounds) {
  EXPECT_TRUE(Range::closed(0.0, 1.0).contains(1.0));
  EXPECT_FALSE(Range::open(0.0, 1.0).contains(1.0));
  EXPECT_FALSE(Range::positive().contains(0.0));
  EXPECT_TRUE(Range::non_negative().contains(0.0));
  EXPECT_FALSE(Range::closed(0.0, 1.0).contains(std::numeric_limits<double>::quiet_NaN()));
}

}  // namespace
}  // namespace colonray::scene_detail
