// h5::Handle and h5::Error: ownership, closing, and error messages from the HDF5 stack.
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <utility>

#include "h5/file.h"
#include "h5/handle.h"
#include "tests/io/scratch.h"

namespace {

bool is_open(hid_t id) { return H5Iis_valid(id) > 0; }

TEST(H5Handle, ClosesOnDestruction) {
  hid_t id = H5I_INVALID_HID;
  {
    const h5::Handle handle(H5Screate(H5S_SCALAR), h5::Kind::kDataspace);
    id = handle.get();
    EXPECT_TRUE(is_open(id));
  }
  EXPECT_FALSE(is_open(id));
}

TEST(H5Handle, MoveTransfersOwnership) {
  h5::Handle a(H5Screate(H5S_SCALAR), h5::Kind::kDataspace);
  const hid_t id = a.get();
  h5::Handle b = std::move(a);
  EXPECT_FALSE(a.valid());  // NOLINT(bugprone-use-after-move): checking the moved-from state
  EXPECT_EQ(b.get(), id);
  h5::Handle c(H5Screate(H5S_SCALAR), h5::Kind::kDataspace);
  const hid_t other = c.get();
  c = std::move(b);
  EXPECT_FALSE(is_open(other));  // the overwritten handle was closed
  EXPECT_TRUE(is_open(id));
  c.close("test");
  EXPECT_FALSE(c.valid());
  EXPECT_FALSE(is_open(id));
}

TEST(H5Handle, CheckThrowsWithCallPathAndInnermostMessage) {
  h5::silence_error_printing();
  io_test::TempDir dir;
  const std::string missing = (dir / "missing.h5").string();
  try {
    h5::check_id(H5Fopen(missing.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "H5Fopen", missing);
    FAIL() << "expected h5::Error";
  } catch (const h5::Error& e) {
    EXPECT_EQ(e.call(), "H5Fopen");
    EXPECT_EQ(e.where(), missing);
    const std::string what = e.what();
    EXPECT_NE(what.find(missing + ": H5Fopen: "), std::string::npos) << what;
    // The innermost record names the system call that failed, not just "unable to open file".
    EXPECT_NE(what.find("open"), std::string::npos) << what;
  }
  // The stack was consumed: the next message is not stale.
  EXPECT_EQ(h5::take_error_message(), "no HDF5 error message");
}

TEST(H5Handle, NotHdf5FileMessage) {
  io_test::TempDir dir;
  const auto path = dir / "text.h5";
  std::ofstream(path) << "this is not HDF5\n";
  EXPECT_FALSE(h5::File::is_hdf5(path));
  try {
    h5::File::open(path, h5::OpenMode::kReadOnly);
    FAIL() << "expected h5::Error";
  } catch (const h5::Error& e) {
    EXPECT_NE(std::string(e.what()).find("signature"), std::string::npos) << e.what();
  }
}

}  // namespace
