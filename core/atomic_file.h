// Writing a file atomically: everything goes to a hidden temporary beside the target, which
// replaces the target only when complete (fsync, then rename). A failed write leaves the target
// as it was and no temporary behind. Shared by the image writers and the pyramid builder.
#pragma once

#include <string>
#include <utility>

namespace softcam {

class AtomicFile {
public:
    /// Creates ".NAME.tmp-XXXXXX.EXT" (empty, exclusive) in the target's folder; the extension is
    /// kept so that it still selects the format. Throws IoError naming the target.
    explicit AtomicFile(const std::string& target);
    /// Removes the temporary unless Commit() succeeded.
    ~AtomicFile();
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    const std::string& TempPath() const { return temp_; }
    const std::string& Target() const { return target_; }
    /// Flushes the temporary to disk and renames it over the target. Throws IoError.
    void Commit();

private:
    std::string target_;
    std::string temp_;
    bool committed_ = false;
};

/// Creates a new private folder (mode 0700) "PREFIX-XXXXXX" in `parent`, or in $TMPDIR (else
/// /tmp) when `parent` is empty, and returns its path. Throws IoError naming the parent and
/// `what` the folder is for.
std::string MakePrivateFolder(const std::string& prefix, const std::string& what, const std::string& parent = "");

/// A file or folder removed, with everything in it, when its owner goes: D19's temporary pyramid
/// (shared by the frames that read it), a remote pyramid's folder of fetched tiles (a member, so
/// that a constructor that throws after making it still removes it).
class TemporaryPath {
public:
    explicit TemporaryPath(std::string path) : path_(std::move(path)) {}
    ~TemporaryPath();
    TemporaryPath(const TemporaryPath&) = delete;
    TemporaryPath& operator=(const TemporaryPath&) = delete;
    const std::string& Path() const { return path_; }

private:
    std::string path_;
};

}  // namespace softcam
