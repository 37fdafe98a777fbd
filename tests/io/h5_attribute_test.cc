// h5::Object attributes: every supported kind round trips, overwrites work, and reads of a
// missing or mistyped attribute throw naming it.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "h5/file.h"
#include "tests/io/scratch.h"

namespace {

using ::testing::HasSubstr;

class H5Attribute : public ::testing::Test {
 protected:
  io_test::TempDir dir_;
  std::filesystem::path path_ = dir_ / "attributes.h5";
};

TEST_F(H5Attribute, EveryKindRoundTrips) {
  const std::vector<std::int64_t> ints = {1, -2, std::numeric_limits<std::int64_t>::max()};
  const std::vector<double> doubles = {0.1, -0.0, 1e-300, std::numeric_limits<double>::max()};
  const std::vector<std::string> strings = {"periodic", "", "ünïcode"};
  const std::string long_text(200000, 'x');  // beyond the 64 KiB compact-attribute limit
  {
    h5::File file = h5::File::create(path_);
    h5::Group g = file.root().create_group("g");
    g.set_bool_attribute("yes", true);
    g.set_bool_attribute("no", false);
    g.set_int64_attribute("int", -42);
    g.set_uint64_attribute("seed", 18446744073709551615ull);
    g.set_double_attribute("pi", 3.141592653589793);
    g.set_string_attribute("text", "a = 1\n[b]\nc = \"d\"\n");
    g.set_string_attribute("long", long_text);
    g.set_int64_vector_attribute("ints", ints);
    g.set_double_vector_attribute("doubles", doubles);
    g.set_string_vector_attribute("strings", strings);
  }
  const h5::File file = h5::File::open(path_, h5::OpenMode::kReadOnly);
  const h5::Group g = file.root().open_group("g");
  EXPECT_TRUE(g.read_bool_attribute("yes"));
  EXPECT_FALSE(g.read_bool_attribute("no"));
  EXPECT_EQ(g.read_int64_attribute("int"), -42);
  EXPECT_EQ(g.read_uint64_attribute("seed"), 18446744073709551615ull);
  EXPECT_EQ(g.read_double_attribute("pi"), 3.141592653589793);
  EXPECT_EQ(g.read_string_attribute("text"), "a = 1\n[b]\nc = \"d\"\n");
  EXPECT_EQ(g.read_string_attribute("long"), long_text);
  EXPECT_EQ(g.read_int64_vector_attribute("ints"), ints);
  EXPECT_EQ(g.read_double_vector_attribute("doubles"), doubles);
  EXPECT_EQ(g.read_string_vector_attribute("strings"), strings);

  EXPECT_EQ(g.attribute_kind("yes"), h5::AttributeKind::kBool);
  EXPECT_EQ(g.attribute_kind("int"), h5::AttributeKind::kInt64);
  EXPECT_EQ(g.attribute_kind("seed"), h5::AttributeKind::kUInt64);
  EXPECT_EQ(g.attribute_kind("pi"), h5::AttributeKind::kDouble);
  EXPECT_EQ(g.attribute_kind("text"), h5::AttributeKind::kString);
  EXPECT_EQ(g.attribute_kind("ints"), h5::AttributeKind::kInt64Vector);
  EXPECT_EQ(g.attribute_kind("doubles"), h5::AttributeKind::kDoubleVector);
  EXPECT_EQ(g.attribute_kind("strings"), h5::AttributeKind::kStringVector);
  // Creation order, not name order.
  EXPECT_EQ(g.attribute_names(), (std::vector<std::string>{"yes", "no", "int", "seed", "pi", "text",
                                                           "long", "ints", "doubles", "strings"}));
}

TEST_F(H5Attribute, OverwriteInPlaceOrWithAnotherType) {
  {
    h5::File file = h5::File::create(path_);
    h5::Group root = file.root();
    root.set_int64_attribute("complete", 0);
    root.set_int64_attribute("complete", 1);
    root.set_string_attribute("changes", "text");
    root.set_double_attribute("changes", 2.5);
  }
  const h5::File file = h5::File::open(path_, h5::OpenMode::kReadOnly);
  EXPECT_EQ(file.root().read_int64_attribute("complete"), 1);
  EXPECT_EQ(file.root().read_double_attribute("changes"), 2.5);
  EXPECT_EQ(file.root().attribute_names().size(), 2u);
}

TEST_F(H5Attribute, MissingAndMistypedReadsNameTheAttribute) {
  {
    h5::File file = h5::File::create(path_);
    h5::Group g = file.root().create_group("parameters");
    g.set_string_attribute("scene", "x");
    g.set_int64_attribute("negative", -1);
    const std::vector<double> pair = {1.0, 2.0};
    g.set_double_vector_attribute("pair", pair);
  }
  const h5::File file = h5::File::open(path_, h5::OpenMode::kReadOnly);
  const h5::Group g = file.root().open_group("parameters");
  const std::string at = path_.string() + ":/parameters";
  try {
    g.read_int64_attribute("seed");
    FAIL();
  } catch (const h5::Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(at));
    EXPECT_THAT(e.what(), HasSubstr("'seed' is missing"));
  }
  try {
    g.read_double_attribute("scene");
    FAIL();
  } catch (const h5::Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("'scene'"));
    EXPECT_THAT(e.what(), HasSubstr("expected floating-point, stored string"));
  }
  EXPECT_THROW(g.read_uint64_attribute("negative"), h5::Error);
  EXPECT_THROW(g.read_double_attribute("pair"), h5::Error);  // an array is not a scalar
  EXPECT_THROW(g.read_int64_vector_attribute("scene"), h5::Error);
  EXPECT_THROW(g.attribute_kind("nothing"), h5::Error);
}

}  // namespace
