#include "h5/file.h"

namespace h5 {
namespace {

constexpr unsigned kTrackOrder = H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED;
constexpr unsigned kSwmrReadAttempts = 30;
constexpr hsize_t kPageSize = 4096;  // the operating system's page

Handle latest_format_access(std::string_view where) {
  Handle plist = make_handle(H5Pcreate(H5P_FILE_ACCESS), Kind::kPropertyList, "H5Pcreate", where);
  check(H5Pset_libver_bounds(plist.get(), H5F_LIBVER_LATEST, H5F_LIBVER_LATEST),
        "H5Pset_libver_bounds", where);
  return plist;
}

}  // namespace

File File::create(const std::filesystem::path& path) {
  silence_error_printing();
  const std::string name = path.string();
  const Handle access = latest_format_access(name);
  const Handle creation =
      make_handle(H5Pcreate(H5P_FILE_CREATE), Kind::kPropertyList, "H5Pcreate", name);
  check(H5Pset_link_creation_order(creation.get(), kTrackOrder), "H5Pset_link_creation_order",
        name);
  check(H5Pset_attr_creation_order(creation.get(), kTrackOrder), "H5Pset_attr_creation_order",
        name);
  // NOTE: paged aggregation keeps every metadata entry smaller than a page inside one page.
  // SWMR writers rewrite object headers in place; one that straddles a page boundary can be
  // torn by a SIGKILL (Linux stops copying a write() into the page cache between pages when a
  // fatal signal is pending), and a torn header fails its checksum for good. Measured on
  // HDF5 1.10.8: about 1 in 200 random kills corrupted a file without this, none of 2000 with.
  check(H5Pset_file_space_strategy(creation.get(), H5F_FSPACE_STRATEGY_PAGE, false, 1),
        "H5Pset_file_space_strategy", name);
  check(H5Pset_file_space_page_size(creation.get(), kPageSize), "H5Pset_file_space_page_size",
        name);
  return File(make_handle(H5Fcreate(name.c_str(), H5F_ACC_EXCL, creation.get(), access.get()),
                          Kind::kFile, "H5Fcreate", name),
              name, OpenMode::kReadWrite);
}

File File::open(const std::filesystem::path& path, OpenMode mode) {
  silence_error_printing();
  const std::string name = path.string();
  const Handle access = latest_format_access(name);
#if H5_VERSION_GE(1, 10, 7)
  if (mode != OpenMode::kReadWrite) {
    // NOTE: a reader holding HDF5's lock on the file would make a writer's non-SWMR reopen
    // (RunFileWriter::finish) fail with "unable to lock file". SWMR readers need no lock.
    check(H5Pset_file_locking(access.get(), false, true), "H5Pset_file_locking", name);
  }
#endif
  unsigned flags = H5F_ACC_RDONLY;
  switch (mode) {
    case OpenMode::kReadOnly:
      break;
    case OpenMode::kReadWrite:
      flags = H5F_ACC_RDWR;
      break;
    case OpenMode::kSwmrRead:
      flags = H5F_ACC_RDONLY | H5F_ACC_SWMR_READ;
      // NOTE: a SWMR reader re-reads metadata whose checksum fails, sleeping 1, 2, 4, ... ns
      // in between (HDF5 1.10.8), in case the writer is halfway through writing it. The
      // default of 100 attempts makes a truly corrupt entry hang the reader for centuries;
      // 30 attempts give up after about one second.
      check(H5Pset_metadata_read_attempts(access.get(), kSwmrReadAttempts),
            "H5Pset_metadata_read_attempts", name);
      break;
    case OpenMode::kReadOnlyIgnoringWriterMarks: {
      // NOTE: "clear_status_flags" is the file-access property h5clear sets (HDF5 1.10 has no
      // public call for it). With a read-only open the marks are ignored in memory only; the
      // file is not modified.
      hbool_t clear = true;
      check(H5Pset(access.get(), "clear_status_flags", &clear), "H5Pset clear_status_flags", name);
      break;
    }
  }
  return File(make_handle(H5Fopen(name.c_str(), flags, access.get()), Kind::kFile, "H5Fopen", name),
              name, mode);
}

bool File::is_hdf5(const std::filesystem::path& path) {
  silence_error_printing();
  const htri_t result = H5Fis_hdf5(path.string().c_str());
  if (result < 0) H5Eclear2(H5E_DEFAULT);
  return result > 0;
}

Group File::root() const {
  return Group(make_handle(H5Gopen2(id(), "/", H5P_DEFAULT), Kind::kGroup, "H5Gopen2", name_),
               name_, "/");
}

std::size_t File::open_count() const {
  const ssize_t count = H5Fget_obj_count(id(), H5F_OBJ_FILE);
  if (count < 0) throw Error("H5Fget_obj_count", name_, take_error_message());
  return static_cast<std::size_t>(count);
}

void File::start_swmr_write() { check(H5Fstart_swmr_write(id()), "H5Fstart_swmr_write", name_); }

void File::flush() { check(H5Fflush(id(), H5F_SCOPE_GLOBAL), "H5Fflush", name_); }

void File::close() { handle_.close(name_); }

}  // namespace h5
