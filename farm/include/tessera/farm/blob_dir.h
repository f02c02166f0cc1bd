// The content-addressed blob directory shared by the coordinator (uploads) and the worker
// (its cache): blobs as files named by their SHA-256 under one folder.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "tessera/digest.h"

namespace tessera::farm {

// Blobs as files named by their SHA-256 under one folder; a file is written to a temporary
// name and renamed once its bytes were checked, so a present file is always complete.
class BlobDir {
public:
    explicit BlobDir(std::filesystem::path dir);
    const std::filesystem::path& dir() const { return dir_; }
    std::filesystem::path pathOf(const Digest& d) const;
    // True when the blob is present with the right size (its hash was checked on entry).
    bool has(const Digest& d) const;
    // Stores `data` if it matches `d`; throws tessera::Error otherwise.
    void put(const Digest& d, const std::string& data);
    std::string read(const Digest& d) const;
    // Total bytes of the blobs present.
    uint64_t totalBytes() const;
    // Deletes the temporary files of writes that never finished (a process killed mid-upload
    // or mid-fetch); call at start, when no writer of this folder runs. Returns their number.
    size_t removeTemporaries();

    // Writes one blob that arrives in chunks into a temporary file, which it owns: move-only,
    // and the file is closed once and removed unless commit() put it in place.
    class Writer {
    public:
        Writer(BlobDir& dir, Digest d);
        Writer(Writer&& other) noexcept;
        Writer& operator=(Writer&& other) noexcept;
        Writer(const Writer&) = delete;
        Writer& operator=(const Writer&) = delete;
        ~Writer();
        void append(const std::string& chunk);
        uint64_t received() const { return received_; }
        bool complete() const { return received_ == digest_.size; }
        // Checks the hash and renames into place; throws on a mismatch.
        void commit();

    private:
        struct FileCloser {
            void operator()(std::FILE* f) const { std::fclose(f); }
        };
        void discard() noexcept;

        BlobDir* dir_;
        Digest digest_;
        std::filesystem::path tmp_;  // empty once committed or moved from
        std::unique_ptr<std::FILE, FileCloser> f_;
        Sha256 hash_;
        uint64_t received_ = 0;
    };

private:
    std::filesystem::path dir_;
};

}  // namespace tessera::farm
