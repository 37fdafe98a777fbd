// File: an open HDF5 file, and the entry point of the h5 layer (include this header for all of
// it: Handle, Error, Object, Group, Dataset).
//
// Files are created in the latest file format (libver bounds latest/latest; required for SWMR),
// with creation order tracked on the root group and paged file-space aggregation (4 KiB pages,
// so that no small metadata entry straddles a page boundary; see file.cc). Single-writer/
// multiple-reader use:
//   - the writer creates every object it will ever need, then calls start_swmr_write(); after
//     that it may extend and write datasets but must not create objects or attributes;
//   - readers open with OpenMode::kSwmrRead and call Dataset::refresh() to see new rows, but
//     only while their handle is the file's only one in the process: HDF5 1.10 shares one view
//     of a file between all its opens in a process, and a refresh through one handle corrupts
//     the objects the others hold ("can't insert duplicate key" or rows of the wrong chunk);
//   - data reaches the file (and other processes) at flush(); a writer killed at any moment
//     leaves a file a SWMR reader can open, holding everything flushed before the kill;
//   - a SWMR reader that meets metadata failing its checksum retries for about a second (the
//     writer may be halfway through writing it), then throws.
//
// Not here: parallel (MPI) I/O, file images, external links, and deciding what to flush when
// (that is the caller's policy).
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>

#include "h5/dataset.h"
#include "h5/group.h"
#include "h5/handle.h"
#include "h5/object.h"

namespace h5 {

// Read-only modes do not take HDF5's file lock (a writer reopening the file must not fail
// because a reader has it open).
enum class OpenMode {
  kReadOnly,   // H5F_ACC_RDONLY: fails on a file a writer still has (or had, if killed) open
  kReadWrite,  // H5F_ACC_RDWR
  kSwmrRead,   // H5F_ACC_RDONLY | H5F_ACC_SWMR_READ: works while a SWMR writer runs, or after it
               // was killed; needs a file in the latest format
  // H5F_ACC_RDONLY ignoring the "open for writing" marks in the superblock: for a file whose
  // non-SWMR writer was killed. Data written after that writer's last flush may be missing.
  kReadOnlyIgnoringWriterMarks,
};

class File {
 public:
  File() = default;  // empty; valid() is false

  // Creates a new file; throws h5::Error if it exists.
  static File create(const std::filesystem::path& path);
  static File open(const std::filesystem::path& path, OpenMode mode);
  // True if `path` is a readable file with an HDF5 signature.
  static bool is_hdf5(const std::filesystem::path& path);

  bool valid() const { return handle_.valid(); }
  hid_t id() const { return handle_.get(); }
  const std::string& name() const { return name_; }
  OpenMode mode() const { return mode_; }

  // The root group "/".
  Group root() const;

  // How many File handles of this process have this file open (opening a file twice shares
  // one library-side file, metadata cache and open-object table between the handles).
  std::size_t open_count() const;

  // Enters SWMR write mode (see the header comment); the file must be open read-write.
  void start_swmr_write();
  // Writes every buffered datum and metadata to the file (H5Fflush, global scope). This hands
  // the bytes to the operating system; it does not fsync.
  void flush();
  // Closes now, reporting errors. Objects still open keep the file open until they close.
  void close();

 private:
  File(Handle handle, std::string name, OpenMode mode)
      : handle_(std::move(handle)), name_(std::move(name)), mode_(mode) {}

  Handle handle_;
  std::string name_;
  OpenMode mode_ = OpenMode::kReadOnly;
};

}  // namespace h5
